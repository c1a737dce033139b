import numpy as np

from flexmove_ros.core.timecheck import AHEAD_S, BEHIND_S, plausible, why_not

NOW = 1_797_000_000 * 10**9


def test_a_stamp_ahead_or_far_behind_the_clock_is_not_plausible():
    t = NOW + np.array(
        [
            0,
            int(AHEAD_S * 1e9),
            int(AHEAD_S * 1e9) + 1,
            -int(BEHIND_S * 1e9),
            -int(BEHIND_S * 1e9) - 1,
            2_100_000_000 * 10**9 - NOW + NOW,
        ]
    )
    assert plausible(t, NOW).tolist() == [True, True, False, True, False, False]
    assert why_not(NOW, NOW) is None
    assert "ahead" in why_not(2_100_000_000 * 10**9, NOW) and "behind" in why_not(NOW - 61 * 10**9, NOW)


def test_the_bounds_are_inclusive_and_the_reason_gives_the_distance_in_seconds():
    ahead, behind = round(AHEAD_S * 1e9), round(BEHIND_S * 1e9)
    assert why_not(NOW + ahead, NOW) is None and why_not(NOW - behind, NOW) is None
    assert why_not(NOW + 12 * 10**9, NOW) == f"stamped 12 s ahead of this node's clock (more than {AHEAD_S:g} s)"
    assert why_not(NOW - 70 * 10**9, NOW) == f"stamped 70 s behind this node's clock (more than {BEHIND_S:g} s)"


def test_stamps_are_whole_nanoseconds():
    # a stamp given as a float is taken as the integer ns it truncates to, as every stamp is kept
    assert plausible(np.array([AHEAD_S * 1e9 + 0.5]), 0).tolist() == [True]
    assert bool(plausible(AHEAD_S * 1e9 + 0.5, 0))
