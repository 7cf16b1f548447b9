"""Failure costs and expected success under failing sensors (tactopt.analysis.robustness).

A known-answer stand-in first: an "env" whose episode succeeds when the policy reports the
true contact state of channel ``b``, and a policy that reports what it reads of ``b``
(abstaining when ``b`` is absent). Then the real env: the ``absent`` failure of a
conditioned policy is exactly the conditioned env's own masking, episode for episode.
"""

from __future__ import annotations

import numpy as np
import pytest

from tactopt.analysis import robustness as R

T = 20  # steps of a stand-in episode
LAYOUT = R.Layout(non_touch=2, channels=("a", "b", "c"), conditioned=True)


def _reports_b(layout):
    """Action +1 / -1: what the policy reads of ``b`` (0: abstains when ``b`` is absent)."""
    jb = layout.index("b")

    def act(o, g):
        reading = o[:, layout.reading(jb)]
        here = o[:, layout.presence(jb)] > 0 if layout.conditioned else np.ones(len(o), bool)
        return np.where(here, np.where(reading > 0.5, 1.0, -1.0), 0.0)[:, None]

    return act


def _stand_in(layout):
    """Episodes: ``b`` is in contact on even seeds; success = the last action's sign is right."""

    def run(act, seeds):
        out = []
        for s in seeds:
            truth = 1.0 if s % 2 == 0 else 0.0
            o = np.zeros((1, layout.non_touch + len(layout.channels) * (2 if layout.conditioned else 1)))
            o[0, layout.reading(layout.index("b"))] = truth
            o[0, layout.reading(layout.index("a"))] = 1.0
            if layout.conditioned:
                o[0, layout.non_touch + len(layout.channels) :] = 1.0
            for _ in range(T):
                u = act(o, np.zeros((1, 1)))
            out.append(float(np.sign(u[0, 0]) == 2 * truth - 1))
        return np.array(out)

    return run


def test_known_answer_failure_costs():
    q = 0.2
    res = R.failure_costs(
        _stand_in(LAYOUT),
        _reports_b(LAYOUT),
        LAYOUT,
        ["a", "b", "c"],
        list(R.Mode),
        episodes=4000,
        q=q,
    )
    assert res.intact == 1.0 and not res.out_of_distribution
    by = {(c.channel, c.mode): c for c in res.costs}
    # the policy depends on b alone: failing a or c costs nothing, exactly
    for ch in ("a", "c"):
        for m in R.MODES:
            assert by[(ch, m)].cost == 0.0
    assert by[("b", "absent")].success == 0.0 and by[("b", "absent")].cost == 1.0
    # stuck on: right only where b really is in contact (even seeds, half of them)
    assert by[("b", "stuck")].success == pytest.approx(0.5)
    # flickering: the last step's reading is flipped with probability q
    fl = by[("b", "flicker")]
    assert abs(fl.success - (1 - q)) < 3 * fl.cost_se and fl.cost_se > 0
    assert res.worst("absent").channel == "b"


def test_known_answer_on_a_plain_policy_is_flagged_out_of_distribution():
    plain = R.Layout(non_touch=2, channels=("a", "b", "c"), conditioned=False)
    res = R.failure_costs(_stand_in(plain), _reports_b(plain), plain, ["b"], [R.Mode.absent], episodes=100)
    assert res.out_of_distribution
    # a plain policy reads a dead sensor as "no contact": right on the odd seeds only
    assert res.costs[0].success == pytest.approx(0.5)


def test_known_answer_expected_success_and_most_robust():
    p = 0.3
    run, act = _stand_in(LAYOUT), _reports_b(LAYOUT)
    e = R.expected_success(run, act, LAYOUT, ["a", "b", "c"], p, patterns=600, episodes=4)
    assert e.intact == 1.0
    # success = P(b did not fail) = 1 - p
    lo, hi = e.interval
    assert lo < 1 - p < hi and e.se < 0.03
    best = R.most_robust(
        run, act, LAYOUT, {1: [("a",), ("b",)], 2: [("a", "c"), ("a", "b")]}, 0.1, patterns=50
    )
    assert best[1].channels == ("b",) and best[2].channels == ("a", "b")
    assert best[1].mean > 0.8 and R.expected_success(run, act, LAYOUT, ["a"], 0.1, patterns=5).mean == 0.0


def test_known_answer_guide_column():
    """The guide's robustness column: a budget without b succeeds never, one with b at 1 - p."""
    run, act = _stand_in(LAYOUT), _reports_b(LAYOUT)
    col = R.guide_robustness(
        run, act, LAYOUT, {0: (), 1: ("a",), 2: ("a", "b")}, 0.2, patterns=400, episodes=2
    )
    assert col[0].mean == 0.0 and col[0].se == 0.0 and col[1].mean == 0.0
    lo, hi = col[2].interval
    assert lo < 0.8 < hi and col[2].intact == 1.0


@pytest.mark.parametrize("p", [1.0, -0.1, 1.5, float("nan")])
def test_failure_probability_outside_0_1(p):
    with pytest.raises(R.RobustnessError, match="outside \\[0, 1\\)"):
        R.expected_success(_stand_in(LAYOUT), _reports_b(LAYOUT), LAYOUT, ["a"], p)


def test_bad_modes_and_channels_name_the_offender():
    with pytest.raises(R.RobustnessError, match="unknown failure mode 'melted'.*absent, stuck, flicker"):
        R.parse_modes("absent,melted")
    assert R.parse_modes("stuck, absent,stuck") == (R.Mode.stuck, R.Mode.absent)
    with pytest.raises(R.RobustnessError, match="channel 'Thumb9' is not in the run's configuration"):
        R.failure_costs(_stand_in(LAYOUT), _reports_b(LAYOUT), LAYOUT, ["Thumb9"])
    with pytest.raises(R.RobustnessError, match="'c' is not in the configuration under test"):
        R.failure_costs(_stand_in(LAYOUT), _reports_b(LAYOUT), LAYOUT, ["c"], present=["a", "b"])


# -- the real env ---------------------------------------------------------------------------


@pytest.fixture
def conditioned(smoke_conditioned_policy):
    from tactopt.training.policy import load_policy

    return load_policy(smoke_conditioned_policy)


def test_absent_is_the_conditioned_envs_own_masking(conditioned):
    """A channel failed ``absent`` gives the actions of the configuration without it, step by step.

    Actions, not successes, are compared: a smoke-budget policy rarely succeeds, so equal
    successes would prove little; the actions differ from the intact policy's, so the
    comparison can fail.
    """
    from tactopt.conditioning import ConditionedConfig
    from tactopt.configs import A21_CHANNELS, mask_to_config, resolve
    from tactopt.training.evaluate import episode_seeds, make_vec_env

    layout = R.policy_layout(conditioned)
    assert layout.conditioned and layout.channels == tuple(A21_CHANNELS) and layout.non_touch == 61
    seeds = episode_seeds(4, 3)
    T = conditioned.max_episode_steps

    def actions(config, act):
        with make_vec_env("block-rotate-z", config, n_envs=4, max_episode_steps=T) as pool:
            return pool.rollout(act, seeds).u

    base = resolve("A21")
    intact = actions(ConditionedConfig.fixed(base, base), R.faulty(conditioned, layout, {}))
    np.testing.assert_array_equal(intact, actions(ConditionedConfig.fixed(base, base), conditioned))
    for ch in ("Thumb2", "Palm"):
        without = mask_to_config(np.array([c != ch for c in A21_CHANNELS]))
        env_masked = actions(ConditionedConfig.fixed(base, without), conditioned)
        ours = actions(
            ConditionedConfig.fixed(base, base), R.faulty(conditioned, layout, {ch: R.Mode.absent})
        )
        np.testing.assert_array_equal(ours, env_masked)
        assert not np.array_equal(ours, intact)  # the failure changes what the policy does
    # the runner evaluates the whole base in the env
    run = R.env_runner(conditioned, n_envs=4, procs=1)
    assert run(R.faulty(conditioned, layout, {}), seeds).shape == (4,)


def test_costs_are_marked_after_holm_over_the_whole_table():
    """63 costs at 5 % each: ~3 pass by chance; Holm keeps the family-wise rate at 5 %."""
    C = R.ChannelCost
    rng = np.random.default_rng(0)
    # 62 null costs drawn as noise (one of them exactly at z = 2.2), and one real one
    null = [C(f"c{i}", "stuck", 0.5, float(z) * 0.01, 0.01) for i, z in enumerate(rng.normal(size=61))]
    costs = [*null, C("edge", "stuck", 0.5, 0.022, 0.01), C("real", "absent", 0.1, 0.40, 0.03)]
    sep = R.separable_costs(costs)
    assert sep[("real", "absent")] and not sep[("edge", "stuck")]  # z = 2.2 > 1.96, but not after Holm
    assert sum(sep.values()) == 1
    # a lone test keeps its unadjusted level, and a zero se decides by the cost itself
    assert R.separable_costs([C("edge", "stuck", 0.5, 0.022, 0.01)])[("edge", "stuck")]
    assert R.separable_costs([C("z", "absent", 0.5, 0.0, 0.0)]) == {("z", "absent"): False}


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"failure_p": 1.5}, "failure_p 1.5 is outside"),
        ({"flicker_q": -0.1}, "flicker_q -0.1 is outside"),
        ({"modes": "absent,melted"}, "unknown failure mode 'melted'"),
    ],
)
def test_measure_checks_its_settings_before_any_episode(kw, match):
    """The Python call refuses what `tactopt robustness` refuses, before it touches the policy
    (None here: reading it would fail differently) or runs an episode."""
    from tactopt.configs import resolve

    args = {"modes": "absent", "failure_p": 0.05, "flicker_q": 0.1, **kw}
    with pytest.raises(R.RobustnessError, match=match):
        R.measure(None, resolve("A21[Thumb2]"), args.pop("modes"), episodes=2, patterns=2, seed=0, **args)


def test_keep_stores_a_result_where_the_report_reads_it(tmp_path):
    """In the store meta namespace the report's robustness section reads, under its key."""
    from tactopt.store import open_store

    result = {
        "run": "k" * 20, "task": "block", "config": "A21", "conditioned": True, "out_of_distribution": False,
        "episodes": 10, "seed": 0, "flicker_q": 0.1, "intact": {"success": 0.5, "se": 0.1}, "costs": [],
        "expected": {"p": 0.05, "patterns": 4, "mean": 0.4},
    }  # fmt: skip
    st = open_store(tmp_path / "s.db")
    key = R.keep(st, result)
    assert key == R.result_key(result) and st.get_meta(R.NAMESPACE, key) == result
