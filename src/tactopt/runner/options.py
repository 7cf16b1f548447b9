"""How runs execute: one frozen, validated :class:`RunOptions` shared by every runner entry point.

:func:`tactopt.runner.train_one`, :func:`tactopt.runner.run_specs` and
:func:`tactopt.runner.run_plan` all take ``options: RunOptions``. None of its fields changes a
run's result, so none of them is in a run key. It is validated once, when built (a bad value is
a :class:`RunOptionsError` naming the field); the executors then fill in the machine-dependent
defaults with :meth:`RunOptions.resolved` and send that copy (without the in-process progress
display and callbacks) to their workers.
"""

from __future__ import annotations

import dataclasses
import enum
import importlib.util
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from tactopt.envs.batched import Stepper
from tactopt.errors import InputError
from tactopt.hands import spec_hand_files
from tactopt.runner.progress import ProgressCallback
from tactopt.training import TrainingCallback
from tactopt.training.device import DeviceError, GpuSlots, check_device, parse_device


class RunOptionsError(InputError):
    """A run option is invalid; the message names the field and the value."""


class Executor(str, enum.Enum):
    """Where runs execute: this process, local spawned processes, a Ray cluster, or this
    process with the runs of one task and budget trained as one batched job."""

    INLINE = "inline"
    POOL = "pool"
    RAY = "ray"
    BATCHED = "batched"

    @classmethod
    def parse(cls, value: Executor | str) -> Executor:
        try:
            return cls(value)
        except ValueError:
            raise InputError(f"unknown executor {value!r}; choose one of {[e.value for e in cls]}") from None


def omp_threads() -> int | None:
    """``OMP_NUM_THREADS`` when it is set to a positive integer (the standard knob a user of a
    shared machine sets to 1), else None."""
    v = os.environ.get("OMP_NUM_THREADS", "").strip()
    return int(v) if v.isdigit() and int(v) > 0 else None


def _positive_int_or_none(name: str, value) -> None:
    if value is None:
        return
    if not isinstance(value, int) or isinstance(value, bool) or value < 1:
        raise RunOptionsError(f"run option {name} must be a positive integer or None, got {value!r}")


@dataclass(frozen=True)
class RunOptions:
    """How runs execute (none of it changes a result, so none of it is in a run key).

    Parameters
    ----------
    artifacts_root : str or Path, optional
        Where runs write ``<artifacts_root>/<key>/{checkpoint.pt, policy.pt, tb/}``. Default:
        ``<store file>.artifacts``; refused if another store owns it
        (:mod:`tactopt.store.artifacts`).
    executor : Executor or str
        ``inline`` (this process, one run at a time), ``pool`` (local spawned processes, the
        default), ``ray``, or ``batched`` (this process: the runs of each task and budget
        trained in lockstep with one stacked learner, :mod:`tactopt.training.batched`).
        :func:`~tactopt.runner.train_one` always trains in this process.
    jobs : int, optional
        Runs at once (pool: processes; Ray with a local instance: its CPUs). Default: the
        machine's cores, at most the number of runs to do; ``inline`` runs one.
    address : str, optional
        Ray only: ``"auto"``, ``"HOST:PORT"``, or None to start a local instance.
    env_procs : int, optional
        Processes (or threads) stepping each run's envs. Default: the cores divided among the
        jobs (:func:`~tactopt.runner.train_one`: all cores).
    torch_threads : int, optional
        Torch threads of each run's learner; default: the run's cores (``env_procs``), at
        most ``OMP_NUM_THREADS`` where that is set.
        Collection and evaluation run the actor on one thread either way
        (:class:`~tactopt.training.loop.PhaseThreads`). With more threads than free cores,
        OpenMP threads wait on each other at every barrier: a batch of 512 took 242 ms with 2
        threads against 30 ms with 1 while other work ran (docs/training.md), so on a shared
        machine give 1.
    device : str
        The learners' device: ``auto`` (CUDA when present, the default), ``cpu``, ``cuda``
        (every GPU, runs spread over them) or ``cuda:N``; not in a run key
        (:mod:`tactopt.training.device`). A CUDA device this machine lacks is refused here
        (for Ray, the cluster places runs on its GPUs).
    runs_per_gpu : int
        Runs that share one GPU at once (the pool executor hands GPUs out round-robin to the
        runs it starts; Ray asks ``1/runs_per_gpu`` of a GPU a run).
    steal : bool
        Also take over runs that other live workers hold. Runs held by a dead process on this
        host are taken over anyway (that is how a killed plan resumes).
    tensorboard : bool
        Write TensorBoard logs next to the checkpoints.
    stepper : Stepper or str
        What steps the envs: ``batched`` (default) or ``gym``; the episodes are the same.
    progress : bool or callable, optional
        True for a live rich table, a callable taking ``list[JobStatus]``, or False/None for
        nothing (the default: library calls do not draw).
    callbacks : sequence of TrainingCallback
        Hooks called in the process that trains (:func:`~tactopt.runner.train_one` and the
        ``inline`` executor); the ``pool`` and ``ray`` executors refuse them.
    poll_s : float
        How often (seconds) the store is polled for progress and finished workers.
    hand_specs : sequence of str or Path
        Hand spec files (:mod:`tactopt.hands.spec`) a worker may need: a run on a spec hand
        registers the file whose content hash its key carries before it builds the env.
        :meth:`resolved` adds every spec hand registered in this process.
    """

    artifacts_root: str | Path | None = None
    executor: Executor | str = Executor.POOL
    jobs: int | None = None
    address: str | None = None
    env_procs: int | None = None
    torch_threads: int | None = None
    device: str = "auto"
    runs_per_gpu: int = 1
    steal: bool = False
    tensorboard: bool = True
    stepper: Stepper | str = Stepper.BATCHED
    progress: bool | ProgressCallback | None = None
    callbacks: Sequence[TrainingCallback] = ()
    poll_s: float = 1.0
    hand_specs: Sequence[str | Path] = ()

    def __post_init__(self):
        try:
            object.__setattr__(self, "executor", Executor.parse(self.executor))
        except InputError as e:
            raise RunOptionsError(f"run option executor: {e}") from None
        try:
            object.__setattr__(self, "stepper", Stepper(self.stepper))
        except InputError as e:
            raise RunOptionsError(f"run option stepper: {e}") from None
        for name in ("jobs", "env_procs", "torch_threads"):
            _positive_int_or_none(name, getattr(self, name))
        _positive_int_or_none("runs_per_gpu", self.runs_per_gpu)
        if self.runs_per_gpu is None:
            raise RunOptionsError("run option runs_per_gpu must be a positive integer, got None")
        try:
            device = parse_device(self.device)
            if self.executor is Executor.RAY and device.startswith("cuda:"):
                raise DeviceError(
                    f"device {self.device!r}: Ray places each run on a GPU itself; use cuda or auto"
                )
            if self.executor is not Executor.RAY:  # a cluster's GPUs are not this machine's
                check_device(device)
        except DeviceError as e:
            raise RunOptionsError(f"run option device: {e}") from None
        object.__setattr__(self, "device", device)
        if self.executor is Executor.BATCHED and self.stepper is Stepper.GYM:
            raise RunOptionsError(
                "run option stepper: the batched executor needs a batched stepper (stepper='batched' or 'warp')"
            )
        if self.stepper is Stepper.WARP and importlib.util.find_spec("mujoco_warp") is None:
            # here, not when the env pool is built: by then a run is claimed in the store
            raise RunOptionsError(
                "run option stepper: 'warp' needs MuJoCo Warp, which is not installed; "
                "pip install 'tactopt[warp]' (or make warp), or use stepper='batched'"
            )
        if self.artifacts_root is not None and not isinstance(self.artifacts_root, (str, Path)):
            raise RunOptionsError(
                f"run option artifacts_root must be a path or None, got {self.artifacts_root!r}"
            )
        if self.address is not None and not (isinstance(self.address, str) and self.address):
            raise RunOptionsError(
                f"run option address must be 'auto', 'HOST:PORT' or None, got {self.address!r}"
            )
        for name in ("steal", "tensorboard"):
            if not isinstance(getattr(self, name), bool):
                raise RunOptionsError(f"run option {name} must be True or False, got {getattr(self, name)!r}")
        if not (self.progress is None or isinstance(self.progress, bool) or callable(self.progress)):
            raise RunOptionsError(
                f"run option progress must be True/False/None or a callable, got {self.progress!r}"
            )
        callbacks = tuple(self.callbacks) if isinstance(self.callbacks, Sequence) else None
        if callbacks is None or not all(isinstance(c, TrainingCallback) for c in callbacks):
            raise RunOptionsError(
                f"run option callbacks must be a sequence of TrainingCallback, got {self.callbacks!r}"
            )
        object.__setattr__(self, "callbacks", callbacks)
        poll = self.poll_s
        if (
            isinstance(poll, bool)
            or not isinstance(poll, (int, float))
            or not math.isfinite(poll)
            or poll <= 0
        ):
            raise RunOptionsError(f"run option poll_s must be a positive number of seconds, got {poll!r}")
        object.__setattr__(self, "poll_s", float(poll))
        specs = self.hand_specs
        if isinstance(specs, (str, Path)) or not all(isinstance(f, (str, Path)) for f in specs):
            raise RunOptionsError(f"run option hand_specs must be a sequence of paths, got {specs!r}")
        object.__setattr__(self, "hand_specs", tuple(str(f) for f in specs))

    def replace(self, **changes) -> RunOptions:
        """A copy with ``changes`` (validated again)."""
        return dataclasses.replace(self, **changes)

    def resolved(self, artifacts_root: str, n_todo: int) -> RunOptions:
        """The copy the workers get: defaults filled in for ``n_todo`` runs on this machine.

        ``jobs`` (1 for ``inline`` and ``batched``), ``env_procs`` (the cores shared among the
        jobs), ``torch_threads`` (default: ``env_procs``) and the claimed ``artifacts_root``
        are set, the spec files of the spec hands registered here are added to ``hand_specs``; ``progress`` and ``callbacks`` (which live in this
        process) are dropped, so the copy pickles to a pool or Ray worker.
        """
        cores = os.cpu_count() or 1
        one = self.executor in (Executor.INLINE, Executor.BATCHED)  # one process, every core
        jobs = 1 if one else max(1, self.jobs or min(cores, max(1, n_todo)))
        if self.executor is Executor.POOL:  # no more at once than the GPUs hold
            jobs = min(jobs, GpuSlots(self.device, self.runs_per_gpu).capacity or jobs)
        env_procs = self.env_procs or max(1, cores // jobs)
        return self.replace(
            artifacts_root=str(artifacts_root),
            jobs=jobs,
            env_procs=env_procs,
            torch_threads=self.torch_threads or min(env_procs, omp_threads() or env_procs),
            progress=None,
            callbacks=(),
            hand_specs=tuple(dict.fromkeys([*self.hand_specs, *spec_hand_files()])),
        )


#: The keyword arguments the runner functions took before :class:`RunOptions` (still accepted
#: for one release; they build a :class:`RunOptions`).
LEGACY_KEYWORDS = frozenset(f.name for f in dataclasses.fields(RunOptions))


def options_from(options: RunOptions | None, legacy: dict, where: str, **defaults) -> RunOptions:
    """``options``, or one built from the legacy keyword arguments ``legacy`` of ``where``.

    ``defaults`` are the old function's own defaults for keywords not given (e.g.
    ``progress=True`` of the old :func:`run_specs`). Unknown keywords are a ``TypeError``
    like any bad call; mixing ``options`` with legacy keywords is a :class:`RunOptionsError`.
    """
    unknown = set(legacy) - LEGACY_KEYWORDS
    if unknown:
        raise TypeError(f"{where}() got unexpected keyword arguments {sorted(unknown)}")
    if options is not None:
        if legacy:
            raise RunOptionsError(
                f"{where}(): pass either options= or the keywords {sorted(legacy)}, not both"
            )
        if not isinstance(options, RunOptions):
            raise RunOptionsError(f"{where}(): options must be a RunOptions, got {options!r}")
        return options
    return RunOptions(**{**defaults, **legacy})
