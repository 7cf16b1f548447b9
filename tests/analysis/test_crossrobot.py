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
