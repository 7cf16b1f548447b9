"""Tasks that hide parts of the object's state from the policy (``Task.hidden``).

The hidden entries of ``observation`` are zero at every step, of single and batched envs and
of configuration-conditioned ones; everything else, ``achieved_goal`` (the true pose, which
the reward and HER relabelling read) included, equals block-rotate-z's under the same seeds
and actions: the same simulation, only what the policy sees changes.
"""

import numpy as np
import pytest

from tactopt import configs as C
from tactopt.conditioning import ConditionedConfig, MaskDistribution
from tactopt.envs import TASKS, make_env
from tactopt.envs.batched import BatchedHandEnv
from tactopt.envs.tasks import OBJECT_OBS, Task, hidden_indices
from tactopt.errors import InputError
from tactopt.runner import make_spec

HIDDEN_TASKS = sorted(t for t in TASKS if TASKS[t].hidden)


def test_hidden_tasks_exist_and_name_their_parts():
    assert HIDDEN_TASKS == ["block-rotate-z-orientation-only", "block-rotate-z-pose-only"]
    assert set(TASKS["block-rotate-z-pose-only"].hidden) == {"linear-velocity", "angular-velocity"}
    assert set(TASKS["block-rotate-z-orientation-only"].hidden) == {
        "position",
        "linear-velocity",
        "angular-velocity",
    }


def test_indices_are_the_object_entries_before_touch():
    # Shadow Hand: robot qpos 24, qvel 24, object qvel 6 (linear, angular), pose 7
    assert hidden_indices(("linear-velocity",), 61).tolist() == [48, 49, 50]
    assert hidden_indices(("angular-velocity",), 61).tolist() == [51, 52, 53]
    assert hidden_indices(("position",), 61).tolist() == [54, 55, 56]
    assert hidden_indices(("orientation",), 61).tolist() == [57, 58, 59, 60]
    assert hidden_indices((), 61).size == 0


@pytest.mark.parametrize("task", HIDDEN_TASKS)
@pytest.mark.parametrize("config", ["A21", "A0"])
def test_hidden_entries_are_zero_and_the_rest_is_block_rotate_z(task, config):
    idx = hidden_indices(TASKS[task].hidden, 61)
    keep = np.setdiff1d(np.arange(61 + C.resolve(config).n_channels), idx)
    env, ref = make_env(task, config), make_env("block-rotate-z", config)
    rng = np.random.default_rng(0)
    o, _ = env.reset(seed=5)
    r, _ = ref.reset(seed=5)
    for t in range(30):
        assert np.all(o["observation"][idx] == 0.0), t
        np.testing.assert_array_equal(o["observation"][keep], r["observation"][keep])
        np.testing.assert_array_equal(o["achieved_goal"], r["achieved_goal"])
        np.testing.assert_array_equal(o["desired_goal"], r["desired_goal"])
        u = rng.uniform(-1, 1, size=20)
        o, *_ = env.step(u)
        r, *_ = ref.step(u)
    # the hidden entries of the reference move, so zeros above are not a coincidence
    assert np.any(r["observation"][idx] != 0.0)


@pytest.mark.parametrize("task", HIDDEN_TASKS)
def test_batched_and_conditioned_envs_hide_too(task):
    idx = hidden_indices(TASKS[task].hidden, 61)
    cc = ConditionedConfig(C.resolve("A21"), MaskDistribution("keep-p"))
    b = BatchedHandEnv(task, cc, n_envs=2, threads=1)
    try:
        got = b.reset([1, 2])
        rng = np.random.default_rng(1)
        for _ in range(10):
            assert np.all(got["observation"][:, idx] == 0.0)
            # the presence mask follows the channels, after the hidden object entries
            assert got["observation"].shape == (2, 61 + 2 * 21)
            got, _, _ = b.step(rng.uniform(-1, 1, size=(2, 20)))
        assert np.all(got["observation"][:, idx] == 0.0)
        assert np.any(got["achieved_goal"][:, :3] != 0.0)  # the true pose stays in achieved_goal
    finally:
        b.close()


def test_hidden_task_is_a_run_of_its_own():
    a = make_spec("block-rotate-z", "A21", 0, "smoke")
    b = make_spec("block-rotate-z-pose-only", "A21", 0, "smoke")
    assert a.key != b.key


def test_unknown_part_is_an_input_error_naming_it():
    with pytest.raises(InputError, match="'velocity'.*choose from"):
        Task("x", "HandManipulateBlockRotateZ", "", hidden=("velocity",))
    assert list(OBJECT_OBS) == ["linear-velocity", "angular-velocity", "position", "orientation"]
