"""The numbers each figure shows, checked against hand computations from the inputs."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from tactopt.configs import A21_CHANNELS, builtin
from tactopt.report import builders as B
from tactopt.sensors import shadow_hand_sensors

# -- Fig. 6a ---------------------------------------------------------------------------------


def _epochs():
    # config X: seeds 0,1 over epochs 0..2; config Y: one seed; Z only in another task
    rows = []
    for seed, vals in ((0, [0.1, 0.3, 0.5]), (1, [0.3, 0.5, 0.9])):
        rows += [
            {"task": "block", "config": "X", "seed": seed, "epoch": e, "test_success": v}
            for e, v in enumerate(vals)
        ]
    rows += [
        {"task": "block", "config": "Y", "seed": 0, "epoch": e, "test_success": v}
        for e, v in enumerate([0.2, 0.2, 0.4])
    ]
    rows += [{"task": "egg", "config": "Z", "seed": 0, "epoch": 0, "test_success": 1.0}]
    return pd.DataFrame(rows)


def test_learning_curves_mean_and_seed_band():
    d = B.learning_curve_data(_epochs(), ["Y", "X", "missing"], task="block", final_window=2)
    assert [c.config for c in d.curves] == ["Y", "X"]  # order kept, missing dropped
    x = d.curves[1]
    np.testing.assert_allclose(x.mean, [0.2, 0.4, 0.7])
    # sample std of two values a, b is |a - b| / sqrt(2)
    std = np.array([0.2, 0.2, 0.4]) / np.sqrt(2)
    np.testing.assert_allclose(x.low, x.mean - std)
    np.testing.assert_allclose(x.high, x.mean + std)
    assert x.n_seeds == 2 and x.final_mean == pytest.approx((0.4 + 0.7) / 2)
    y = d.curves[0]
    np.testing.assert_allclose(y.low, y.mean)  # one seed: no band
    assert not d.synthetic


def test_learning_curves_filter_task_and_flag():
    d = B.learning_curve_data(_epochs(), task="egg", synthetic=True)
    assert [c.config for c in d.curves] == ["Z"] and d.synthetic
    assert B.learning_curve_data(pd.DataFrame(), synthetic=True).curves == ()


def test_learning_curves_from_the_pipeline_summary():
    d = B.learning_curve_data_from_summary(
        {"A21": {"epoch": [0, 1, 2], "mean": [0.1, 0.2, 0.4], "std": [0.0, 0.1, None]}, "A0": {}},
        n_seeds={"A21": 3},
        synthetic=True,
        final_window=2,
    )
    (c,) = d.curves
    np.testing.assert_allclose(c.low, [0.1, 0.1, 0.4])
    np.testing.assert_allclose(c.high, [0.1, 0.3, 0.4])
    assert c.n_seeds == 3 and c.final_mean == pytest.approx(0.3) and d.synthetic


# -- Fig. 6b ---------------------------------------------------------------------------------


def test_importance_normalized_to_largest_positive_with_scaled_ci():
    rows = [
        {"name": "A", "coef": 0.02, "ci_low": 0.01, "ci_high": 0.03},
        {"name": "B", "coef": -0.03, "ci_low": -0.05, "ci_high": -0.01},
        {"name": "C", "coef": 0.0},
        {"name": "D", "coef": 0.04, "ci_low": 0.02, "ci_high": 0.06},
    ]
    d = B.importance_data(rows, synthetic=True)
    # 100 % = the largest positive coefficient (0.04), as the paper's "Ring2: +100 %"
    np.testing.assert_allclose(d.normalized, [50.0, -75.0, 0.0, 100.0])
    np.testing.assert_allclose(d.ci_low[[0, 1, 3]], [25.0, -125.0, 50.0])
    np.testing.assert_allclose(d.ci_high[[0, 1, 3]], [75.0, -25.0, 150.0])
    assert np.isnan(d.ci_low[2])
    assert d.colors == (B.POSITIVE_COLOR, B.NEGATIVE_COLOR, B.ZERO_COLOR, B.POSITIVE_COLOR)
    assert d.classes == ("beneficial", "detrimental", "redundant", "beneficial")
    assert d.synthetic
    s = B.importance_data(rows, sort=True)
    assert s.channels == ("D", "A", "C", "B")
    assert s.as_mapping()["B"] == pytest.approx(-75.0)


def test_importance_truth_on_the_same_scale():
    d = B.importance_data([{"name": "A", "coef": 0.02}, {"name": "B", "coef": 0.04}], truth={"A": 0.01})
    np.testing.assert_allclose(d.truth[:1], [25.0])  # 0.01 * 100 / 0.04
    assert np.isnan(d.truth[1])
    assert B.importance_data([{"name": "A", "coef": 0.02}]).truth is None


def test_importance_all_negative_uses_largest_magnitude():
    d = B.importance_data([{"name": "A", "coef": -0.02}, {"name": "B", "coef": -0.01}])
    np.testing.assert_allclose(d.normalized, [-100.0, -50.0])


# -- Fig. 6c ---------------------------------------------------------------------------------


def test_palm_plane_projection():
    p = [(0.01, -0.005, 0.1), (-0.02, 0.004, 0.15)]
    np.testing.assert_allclose(B.project_to_palm_plane(p), [[0.01, 0.1], [-0.02, 0.15]])
    np.testing.assert_allclose(B.project_to_palm_plane(p, "dorsal"), [[-0.01, 0.1], [0.02, 0.15]])
    with pytest.raises(ValueError, match="palmar"):
        B.project_to_palm_plane(p, "side")


def test_hand_a21_channels_at_their_sensor_sites_and_coloured_by_sign():
    sensors = shadow_hand_sensors()
    values = {n: 0.0 for n in A21_CHANNELS} | {"Ring2": 100.0, "Mid1": -65.4, "Thumb2": 10.0}
    d = B.hand_layout_data("A21", values, synthetic=True)
    assert [c.name for c in d.channels] == list(A21_CHANNELS)
    assert d.views == ("palmar",) and d.vmax == 100.0 and d.synthetic
    by = {c.name: c for c in d.channels}
    for ch in builtin("A21").channels:
        shape = by[ch.name]
        expect = np.array([[sensors.get(s).position[0], sensors.get(s).position[2]] for s in ch.sensors])
        np.testing.assert_allclose(shape.points, expect)
        np.testing.assert_allclose(shape.centroid, expect.mean(axis=0))
        # the rounded hull contains every site
        from matplotlib.path import Path as MPath

        assert MPath(shape.outline).contains_points(expect, radius=1e-9).all() or len(expect) == 1
    assert len(by["Palm"].points) == 9
    from matplotlib.colors import to_rgb

    r, g, b = to_rgb(by["Ring2"].color)
    assert r > b  # positive: red
    r, g, b = to_rgb(by["Mid1"].color)
    assert b > r  # negative: blue
    assert by["Fore3"].color == B.ZERO_COLOR
    # a small positive value is paler than the largest one, but still red
    r2, _, b2 = to_rgb(by["Thumb2"].color)
    assert r2 > b2 and to_rgb(by["Thumb2"].color) != to_rgb(by["Ring2"].color)


def test_hand_any_configuration_with_dorsal_sensors_and_missing_values():
    d = B.hand_layout_data("A92", {"thproximal_front_left": 1.0})
    assert len(d.channels) == 92 and d.views == ("palmar", "dorsal")
    dorsal = [c for c in d.channels if c.view == "dorsal"]
    assert len(dorsal) == 30 and all("_back_" in c.name for c in dorsal)
    s = shadow_hand_sensors().get(dorsal[0].sensors[0])
    np.testing.assert_allclose(dorsal[0].points, [[-s.position[0], s.position[2]]])
    colors = {c.name: c.color for c in d.channels}
    assert colors["thproximal_front_left"] != B.NO_VALUE_COLOR
    assert colors["palm_b0"] == B.NO_VALUE_COLOR
    sub = B.hand_layout_data("A21[Thumb2,Ring2]")
    assert [c.name for c in sub.channels] == ["Thumb2", "Ring2"] and sub.vmax == 0.0


# -- Fig. 5a ---------------------------------------------------------------------------------


def test_config_matrix_rows_from_masks_and_names():
    m1 = "1" * 4 + "0" * 17
    d = B.config_matrix_data(
        [
            {"label": "B1", "mask": m1},
            {"label": "D1", "config": "A21[Ring2,Palm]"},
            {"label": "A0", "config": "A0"},
        ],
        synthetic=True,
    )
    assert d.labels == ("B1", "D1", "A0") and d.channels == A21_CHANNELS
    assert d.matrix.shape == (3, 21)
    assert d.matrix[0].tolist() == [1] * 4 + [0] * 17
    assert [A21_CHANNELS[j] for j in np.flatnonzero(d.matrix[1])] == ["Ring2", "Palm"]
    assert d.n_sensors.tolist() == [4, 2, 0] and d.synthetic


# -- Fig. 5b ---------------------------------------------------------------------------------


def test_performance_normalized_to_a92_else_task_max():
    rows = [
        {"task": "block", "config": "A92", "mean": 0.5},
        {"task": "block", "config": "D1", "mean": 0.45},
        {"task": "block", "config": "A0", "mean": 0.3},
        {"task": "pp", "config": "D1", "mean": 0.2},
        {"task": "pp", "config": "A0", "mean": 0.4},
    ]
    d = B.performance_data(rows, configs=["A92", "D1", "A0"], synthetic=True)
    assert d.tasks == ("block", "pp") and d.reference == ("A92", "max")
    np.testing.assert_allclose(d.normalized[0], [100.0, 90.0, 60.0])
    assert np.isnan(d.normalized[1, 0])
    np.testing.assert_allclose(d.normalized[1, 1:], [50.0, 100.0])  # Eq. (1): S / S_max
    np.testing.assert_allclose(d.mean[0], [0.5, 0.45, 0.3])
    assert d.synthetic


# -- Fig. 7 ----------------------------------------------------------------------------------


def test_cross_robot_normalized_to_a21_with_std():
    rows = [
        {"robot": "allegro", "config": "A21", "successes": [0.4, 0.6]},
        {"robot": "allegro", "config": "D1", "successes": [0.5, 0.4, 0.6]},
        {"robot": "allegro", "config": "D6", "successes": [0.2]},
        {"robot": "leap", "config": "A21", "successes": [0.8]},
        {"robot": "leap", "config": "D1", "successes": [0.4, 0.8]},
    ]
    d = B.cross_robot_data(rows, synthetic=True)
    assert d.robots == ("allegro", "leap") and d.configs == ("A21", "D1", "D6") and not d.empty
    np.testing.assert_allclose(d.mean[0], [100.0, 100.0, 40.0])
    np.testing.assert_allclose(d.std[0], [np.std([80, 120], ddof=1), np.std([100, 80, 120], ddof=1), 0.0])
    np.testing.assert_allclose(d.mean[1, :2], [100.0, 75.0])
    assert np.isnan(d.mean[1, 2]) and d.synthetic


def test_cross_robot_empty_has_a_note():
    d = B.cross_robot_data([])
    assert d.empty and "no cross-robot runs" in d.note
    d = B.cross_robot_data([{"robot": "leap", "config": "D1", "successes": [0.5]}])
    assert d.empty and "A21" in d.note


# -- Fig. 8 ----------------------------------------------------------------------------------


def test_cost_gap_fractions_to_percent_and_argmax():
    d = B.cost_gap_data(
        [2, 0, 1], [0.9, 0.0, 0.7], [1.0, 0.0, 0.5], configs=["c2", "c0", "c1"], synthetic=True
    )
    assert d.budgets.tolist() == [0, 1, 2]  # sorted by budget
    np.testing.assert_allclose(d.performance, [0.0, 70.0, 90.0])
    np.testing.assert_allclose(d.cost, [0.0, 50.0, 100.0])
    np.testing.assert_allclose(d.gap, [0.0, 20.0, -10.0])
    assert d.recommended == 1 and d.recommended_index == 1 and d.configs == ("c0", "c1", "c2")
    assert d.synthetic


def test_cost_gap_keeps_sources_in_budget_order():
    d = B.cost_gap_data([1, 0], [0.5, 0.0], sources=["predicted", "measured"])
    assert d.sources == ("measured", "predicted")


def test_cost_gap_default_linear_cost_and_given_recommendation():
    d = B.cost_gap_data([0, 10, 20], [50.0, 90.0, 100.0], recommended=20, percent=True)
    np.testing.assert_allclose(d.cost, [0.0, 50.0, 100.0])
    np.testing.assert_allclose(d.gap, [50.0, 40.0, 0.0])
    assert d.recommended == 20
    with pytest.raises(ValueError, match="not one of the budgets"):
        B.cost_gap_data([0, 1], [0.1, 0.2], recommended=5)


# -- Table I ---------------------------------------------------------------------------------


def test_significance_table_stars_and_text():
    rows = [
        {"task": "block", "comparison": "A92 vs A21", "t": 5.0, "p": 0.0002},
        {"task": "block", "comparison": "A21 vs D1", "t": 0.3, "p": 0.7, "stars": "n.s."},
        {"task": "pp", "comparison": "D1 vs D6", "t": 2.1, "p": 0.03},
        {"task": "pp", "comparison": "A92 vs A21", "t": 3.0, "p": 0.004},
    ]
    d = B.significance_table_data(rows, synthetic=True)
    assert d.tasks == ("block", "pp") and d.comparisons == ("A92 vs A21", "A21 vs D1", "D1 vs D6")
    assert d.cells[("block", "A92 vs A21")].text == "p*** < 0.001"
    assert d.cells[("block", "A21 vs D1")].text == "n.s." and d.cells[("block", "A21 vs D1")].stars == ""
    assert d.cells[("pp", "D1 vs D6")].text == "p* < 0.05"
    assert d.cells[("pp", "A92 vs A21")].stars == "**"
    assert ("block", "D1 vs D6") not in d.cells and d.synthetic
    assert [B.stars_for(p) for p in (0.0005, 0.005, 0.02, 0.5)] == ["***", "**", "*", ""]


def test_importance_bars_tell_one_story():
    """Issue 24 item 3: a bar's colour is its class, the whisker is the interval that decided
    it (none under another rule), and NO SIGNAL withholds both class and colour."""
    rows = [
        # positive, but its interval holds 0: redundant by the interval rule, so grey
        {"name": "A", "coef": 0.02, "ci_low": -0.01, "ci_high": 0.05, "class": "redundant"},
        {"name": "B", "coef": 0.04, "ci_low": 0.01, "ci_high": 0.07, "class": "beneficial"},
        {"name": "C", "coef": -0.03, "ci_low": -0.05, "ci_high": -0.01, "class": "detrimental"},
    ]
    d = B.importance_data(rows, rule="interval")
    assert d.colors == (B.ZERO_COLOR, B.POSITIVE_COLOR, B.NEGATIVE_COLOR)
    assert np.isfinite(d.ci_low).all() and not d.withheld
    # classes from the posterior: the bootstrap interval did not decide them, so it is not drawn
    p = B.importance_data(rows, rule="posterior")
    assert np.isnan(p.ci_low).all() and np.isnan(p.ci_high).all() and p.classes[1] == "beneficial"
    w = B.importance_data(rows, rule="interval", withheld=True)
    assert w.withheld and set(w.classes) == {"withheld"} and set(w.colors) == {B.ZERO_COLOR}
    from tactopt.report import plots as P

    texts = " ".join(P.figure_texts(P.plot_importance(w)))
    assert "not separable from noise" in texts and "beneficial" not in texts
