import numpy as np
import pytest

from tactopt.analysis.crossrobot import FOUR_FINGER_CHANNELS, four_finger_coefficients, four_finger_groups
from tactopt.analysis.importance import verification_groups
from tactopt.configs import A21_CHANNELS


def coefs(**kw):
    c = np.zeros(21)
    for k, v in kw.items():
        c[A21_CHANNELS.index(k)] = v
    return c


def test_fourth_finger_inherits_the_higher_of_ring_and_little():
    c = coefs(Ring2=0.01, Little2=0.03, Ring3=-0.02, Little3=-0.005, Fore1=0.004, Mid1=-0.01, Palm=0.002)
    m = dict(zip(FOUR_FINGER_CHANNELS, four_finger_coefficients(c)))
    assert len(FOUR_FINGER_CHANNELS) == 17
    assert m["Ring2"] == 0.03 and m["Ring3"] == -0.005
    assert m["Index1"] == 0.004 and m["Mid1"] == -0.01 and m["Palm"] == 0.002


def test_groups_follow_the_shadow_hand_rules():
    c = coefs(Thumb2=0.02, Ring2=0.01, Little3=0.008, Fore2=0.0005, Mid1=-0.01)
    g = four_finger_groups(c)
    assert g["D1"] == ["Thumb2", "Index2", "Ring2", "Ring3"]
    assert g["D2"] == ["Thumb2", "Ring2", "Ring3"]
    assert g["D3"] == g["D2"]
    assert "Mid1" in g["D6"] and "Thumb2" not in g["D6"]
    assert len(g["D5"]) == 3  # fewer than five above the D3 threshold: D3 = D4 = D5
    # same D1 size as on the Shadow Hand here: Little3 became Ring3, nothing was lost or added
    assert len(g["D1"]) == int(verification_groups(c)["D1"].sum())


def test_d4_d5_drop_the_lowest_ranked_down_to_five():
    vals = dict(
        Thumb1=0.08, Thumb2=0.07, Fore1=0.06, Fore2=0.05, Mid2=0.04, Ring1=0.03, Little2=0.02, Palm=0.01
    )
    g = four_finger_groups(coefs(**vals))
    assert len(g["D3"]) == 8
    assert g["D5"] == ["Thumb1", "Thumb2", "Index1", "Index2", "Mid2"]
    assert g["D4"] == ["Thumb1", "Thumb2", "Index1", "Index2", "Mid2", "Ring1", "Ring2"]  # ceil((8+5)/2) = 7


def test_shape_is_checked():
    with pytest.raises(ValueError, match="shape"):
        four_finger_coefficients(np.zeros(17))


# -- configurations on a four-fingered hand ---------------------------------------------------


def test_cross_robot_configs_are_the_hands_a17_d_groups_and_a0():
    from tactopt.analysis.crossrobot import cross_robot_configs

    c = coefs(Thumb4=0.02, Ring2=0.001, Little2=0.03, Fore4=0.006, Mid1=-0.01, Little3=-0.002, Palm=0.0)
    out = cross_robot_configs(c, "allegro")
    assert list(out) == ["A17", "D1", "D2", "D3", "D4", "D5", "D6", "A0"]
    assert all(cfg.hand == "allegro" for cfg in out.values())
    assert out["A17"].n_channels == 17 and out["A0"].n_channels == 0
    # D1: every channel with a positive mapped coefficient; Ring2 inherits Little2's 0.03
    assert out["D1"].channel_names == ["Thumb4", "Index4", "Ring2"]
    assert out["D1"].name == "A17[Thumb4,Index4,Ring2]"
    assert out["D1"].sensor_names == ["touch_thumb_tip", "touch_index_tip", "touch_ring_middle"]
    # D6: coefficient <= 0 (Ring3 = max(0, -0.002) = 0 is in it; Mid1 too)
    assert {"Mid1", "Ring3", "Palm"} <= set(out["D6"].channel_names)
    assert not {"Thumb4", "Index4", "Ring2"} & set(out["D6"].channel_names)
    # the same groups as four_finger_groups, on the hand's sensors
    assert {g: out[g].channel_names for g in ("D1", "D2", "D6")} == {
        g: four_finger_groups(c)[g] for g in ("D1", "D2", "D6")
    }
    # a mapping gives the same; LEAP gets its own sensors under the same channel names
    assert cross_robot_configs(dict(zip(A21_CHANNELS, c)), "allegro") == out
    leap = cross_robot_configs(c, "leap")
    assert leap["D1"].channel_names == out["D1"].channel_names and leap["D1"] != out["D1"]


def test_cross_robot_configs_name_empty_and_full_groups_canonically():
    from tactopt.analysis.crossrobot import cross_robot_configs

    out = cross_robot_configs(np.full(21, 0.01), "allegro")  # all positive: D1 is all, D6 empty
    assert out["D1"] == out["A17"] and out["D6"].name == "A0"


def test_cross_robot_configs_refuse_a_hand_without_the_17_channels():
    from tactopt.analysis.crossrobot import cross_robot_configs

    with pytest.raises(ValueError, match="hand 'shadow' lacks the four-finger channel"):
        cross_robot_configs(np.zeros(21), "shadow")  # Fore, not Index
    with pytest.raises(ValueError, match=r"lacks the A21 channel\(s\) \['Palm'\]"):
        cross_robot_configs({n: 0.0 for n in A21_CHANNELS[:-1]}, "allegro")


def test_cross_robot_plan_trains_each_distinct_config_on_each_hands_task():
    from tactopt.analysis.crossrobot import cross_robot_configs, cross_robot_plan
    from tactopt.training.spec import spec_config

    c = coefs(Thumb4=0.02, Fore4=0.006, Ring2=0.003, Mid1=-0.01)
    plan = cross_robot_plan(c, hands=("allegro", "leap"), seeds=(0, 1), budget="smoke")
    for hand, task in (("allegro", "allegro-cube"), ("leap", "leap-cube")):
        configs = cross_robot_configs(c, hand)
        assert plan.labels[hand] == {k: v.name for k, v in configs.items()}
        specs = [s for s in plan.specs if s.task == task]
        distinct = {v.name for v in configs.values()}
        assert (
            len(specs) == 2 * len(distinct) < 2 * len(configs)
        )  # D1 = D2 and D3 = D4 = D5 here: each trained once
        assert {s.config for s in specs} == distinct and {s.seed for s in specs} == {0, 1}
        assert all(s.params["hand"] == hand and spec_config(s).hand == hand for s in specs)
    assert len({s.key for s in plan.specs}) == len(plan.specs)
    with pytest.raises(ValueError, match="hand 'shadow' lacks"):
        cross_robot_plan(c, hands=("shadow",))


def test_a_study_t_tests_by_its_hand_the_cross_robot_pairs_it_has():
    """The study's t-tests (Table I) come from the hand: the paper's on the Shadow Hand; on
    another hand (no A92) the cross-robot pairs it has, base vs D1 and D1 vs D6."""
    from tactopt.analysis.stages import cross_robot_comparisons, hand_comparisons
    from tactopt.analysis.stats import DEFAULT_COMPARISONS
    from tactopt.hands import get_hand

    assert hand_comparisons("shadow") == hand_comparisons(get_hand("shadow")) == DEFAULT_COMPARISONS
    for name in ("allegro", "leap"):
        base = get_hand(name).base_config
        assert hand_comparisons(name) == hand_comparisons(get_hand(name)) == ((base, "D1"), ("D1", "D6"))
        assert hand_comparisons(name) == cross_robot_comparisons(base)[:2]
