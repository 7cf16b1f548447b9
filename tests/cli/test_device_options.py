"""`--device` and `--runs-per-gpu` on the command line (issue 26): refused cleanly where the
machine cannot honour them, and `cpu` / `auto` train here."""

from __future__ import annotations

import pytest
import torch

no_cuda = pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has a CUDA device")

PLAN = 'tasks = ["block-rotate-z"]\nconfigs = ["A0"]\nseeds = [0]\nbudget = "smoke"\n'


@pytest.mark.parametrize(
    "argv, offender",
    [
        (["train", "--budget", "smoke", "--device", "gpu"], "'gpu'"),
        (["run", "plan.toml", "--device", "tpu"], "'tpu'"),
        (["run", "plan.toml", "--runs-per-gpu", "0"], "--runs-per-gpu"),
        (["pipeline", "--evaluator", "rl", "--budget", "smoke", "--device", "cuda:x"], "'cuda:x'"),
        pytest.param(
            ["train", "--budget", "smoke", "--device", "cuda"],
            "'cuda'",
            marks=no_cuda,
            id="train-cuda-absent",
        ),
        pytest.param(
            ["run", "plan.toml", "--device", "cuda:0"], "'cuda:0'", marks=no_cuda, id="run-cuda-absent"
        ),
        pytest.param(
            ["pipeline", "--evaluator", "amortized", "--budget", "smoke", "--device", "cuda"],
            "'cuda'",
            marks=no_cuda,
            id="pipeline-cuda-absent",
        ),
    ],
)
def test_a_device_option_the_machine_cannot_honour_is_one_error_line(argv, offender, bad_input):
    bad_input(argv, {"plan.toml": PLAN}, offender)


@pytest.mark.parametrize("device", ["cpu", "auto"])
def test_train_runs_on_cpu_and_auto(device, tmp_path, capsys):
    from tactopt.cli import main
    from tactopt.store import open_store

    db = tmp_path / "s.db"
    argv = ["train", "--task", "block-rotate-z", "--config", "A0", "--budget", "smoke", "--store", str(db)]
    assert main([*argv, "--device", device, "--no-tensorboard"]) == 0
    st = open_store(db)
    (rec,) = st.runs()
    st.close()
    assert rec.state.value == "complete" and "device" not in rec.spec.params  # not in the key
