"""Where a run's learner computes: ``auto``, ``cpu`` or ``cuda[:N]``, and GPU slots for executors.

Only the learner moves: networks, optimisers and each batch's tensors live on the device;
the envs, the replay buffer and the normalisers stay on the host (collection is CPU work,
:mod:`tactopt.training.collect`). A batch is sampled and normalised on the host and copied
to the device once (at batch 3,072 and the Shadow hand's 167 inputs, ~4 MB a batch).

The device does not enter a run key: a run trained on a GPU is the same run as on the CPU.
Its numbers are not bit-identical (a GPU's matrix products sum in another order, so float32
results differ in their last bits and the difference grows over training like any change of
thread count), and a checkpoint resumes on any device (it is loaded onto the host first).

:func:`parse_device` checks the spelling (no torch import: the command line's edge);
:func:`resolve_device` checks that the device exists here; :class:`GpuSlots` hands the GPUs
of a machine round-robin to the runs a local executor starts, ``runs_per_gpu`` at a time.
"""

from __future__ import annotations

import re

from tactopt.errors import InputError

DEVICES = ("auto", "cpu", "cuda", "cuda:N")
_CUDA = re.compile(r"cuda(?::(\d+))?\Z")


class DeviceError(InputError):
    """A device that is misspelt or not on this machine; the message names it and the fix."""


def parse_device(value: str) -> str:
    """``value`` normalised (``auto``, ``cpu``, ``cuda`` or ``cuda:N``); a bad spelling is a
    :class:`DeviceError`. Whether the device exists is :func:`resolve_device`'s question."""
    v = str(value).strip().lower()
    if v in ("auto", "cpu") or _CUDA.match(v):
        return v
    raise DeviceError(f"device {value!r} is not one of {', '.join(DEVICES)}")


def cuda_count() -> int:
    """CUDA devices torch sees here (0 with the CPU wheel or without a GPU)."""
    import torch

    return torch.cuda.device_count() if torch.cuda.is_available() else 0


def check_device(value: str) -> str:
    """``value`` parsed, and refused (:class:`DeviceError`) when it names a CUDA device this
    machine does not have; ``auto`` and ``cpu`` always pass."""
    v = parse_device(value)
    m = _CUDA.match(v)
    if m is None:
        return v
    n = cuda_count()
    if n == 0:
        import torch

        raise DeviceError(
            f"device {value!r}: torch {torch.__version__} sees no CUDA device on this machine"
            " (the CPU wheel, or no GPU); use --device cpu or --device auto, or install a CUDA"
            " torch (docs/training.md#gpu)"
        )
    if m.group(1) is not None and int(m.group(1)) >= n:
        raise DeviceError(f"device {value!r}: this machine has {n} CUDA device(s), cuda:0 to cuda:{n - 1}")
    return v


def resolve_device(value: str = "auto"):
    """The :class:`torch.device` for ``value``: ``auto`` is ``cuda`` when one is present, else
    ``cpu``; a CUDA device this machine lacks is a :class:`DeviceError`."""
    import torch

    v = check_device(value)
    if v == "auto":
        v = "cuda" if cuda_count() else "cpu"
    return torch.device(v)


class GpuSlots:
    """The GPUs a local executor's runs share: each run started takes the least-loaded GPU
    (lowest index first), at most ``runs_per_gpu`` runs on one; :meth:`release` gives it back.

    ``device`` is the runs' device option: ``cpu`` (or ``auto`` without a GPU) needs no slots
    and every run gets ``cpu``; ``cuda`` and ``auto`` share every GPU; ``cuda:N`` only GPU N.
    """

    def __init__(self, device: str, runs_per_gpu: int = 1, n_gpus: int | None = None):
        if not isinstance(runs_per_gpu, int) or isinstance(runs_per_gpu, bool) or runs_per_gpu < 1:
            raise DeviceError(f"runs per GPU must be a positive integer, got {runs_per_gpu!r}")
        v = parse_device(device)
        n = cuda_count() if n_gpus is None else int(n_gpus)
        m = _CUDA.match(v)
        if v == "cpu" or (v == "auto" and n == 0):
            self.gpus: list[int] = []
        elif m is not None and m.group(1) is not None:
            self.gpus = [int(m.group(1))]
        elif n == 0:
            raise DeviceError(f"device {device!r}: no CUDA device on this machine; use cpu or auto")
        else:
            self.gpus = list(range(n))
        self.runs_per_gpu = runs_per_gpu
        self.load = {g: 0 for g in self.gpus}

    @property
    def capacity(self) -> int | None:
        """Runs that fit at once (None: no GPU, the cores decide)."""
        return len(self.gpus) * self.runs_per_gpu if self.gpus else None

    def acquire(self) -> str:
        """The device of the next run: ``cpu``, or ``cuda:N`` of the least-loaded GPU."""
        if not self.gpus:
            return "cpu"
        g = min(self.gpus, key=lambda i: (self.load[i], i))
        if self.load[g] >= self.runs_per_gpu:
            raise RuntimeError(f"every GPU already holds {self.runs_per_gpu} runs")
        self.load[g] += 1
        return f"cuda:{g}"

    def release(self, device: str) -> None:
        m = _CUDA.match(device)
        if m is not None and m.group(1) is not None and int(m.group(1)) in self.load:
            self.load[int(m.group(1))] -= 1
