"""benchmarks/bench_continuous_signal.py: the angle it scores and the summary it commits."""

import numpy as np
import pytest


@pytest.fixture(scope="module")
def bench(load_benchmark):
    return load_benchmark("bench_continuous_signal")


def test_quaternion_angle_is_the_rotation_between_orientations(bench):
    half = np.pi / 8  # a rotation of pi/4 about z: (cos(a/2), 0, 0, sin(a/2))
    q = np.array([[1.0, 0, 0, 0], [np.cos(half), 0, 0, np.sin(half)], [0, 0, 0, 1.0]])
    g = np.array([[1.0, 0, 0, 0], [1.0, 0, 0, 0], [2.0, 0, 0, 0]])  # not normalized
    np.testing.assert_allclose(bench.quaternion_angle(q, g), [0.0, np.pi / 4, np.pi], atol=1e-7)
    # q and -q are the same orientation
    np.testing.assert_allclose(bench.quaternion_angle(-q, q), 0.0, atol=1e-6)


def test_summary_finds_a_difference_only_the_angle_shows(bench):
    rng = np.random.default_rng(0)
    n, configs = 200, [f"c{i}" for i in range(6)]
    difficulty = rng.normal(1.3, 0.4, n)  # shared by every configuration (same episodes)
    success = {c: (rng.random(n) < 0.3).astype(float) for c in configs}
    angle = {c: difficulty + 0.05 * i + rng.normal(0, 0.05, n) for i, c in enumerate(configs)}
    stored = {c: float(success[c].mean()) for c in configs}
    stored["c5"] += 0.01  # one stored evaluation that the re-evaluation does not reproduce
    s = bench.summarize(
        {"episode_seed": 7, "episodes": n, "stored": stored, "success": success, "angle": angle}
    )
    assert s["n_configs"] == 6 and s["episodes"] == n
    assert s["final_angle_rad"]["p_value_all_equal"] < 1e-6
    assert s["success"]["p_value_all_equal"] > 0.01
    assert s["reevaluated_equal_to_stored"] == 5
    assert s["per_config"]["c3"]["final_angle_rad"] == pytest.approx(angle["c3"].mean())


def test_between_sources_ranks_the_shared_configurations(bench):
    a = {c: {"success": v, "final_angle_rad": 2 - v} for c, v in zip("wxyz", (0.1, 0.2, 0.3, 0.4))}
    b = {c: {"success": v, "final_angle_rad": v} for c, v in zip("xyzq", (0.2, 0.3, 0.4, 0.0))}
    r = bench.between_sources({"s1": {"per_config": a}, "s2": {"per_config": b}})
    assert r["n_shared"] == 3 and r["sources"] == ["s1", "s2"]
    assert r["spearman_success"] == pytest.approx(1.0)
    assert r["spearman_final_angle_rad"] == pytest.approx(-1.0)
    assert bench.between_sources({"s1": {"per_config": a}}) == {}
