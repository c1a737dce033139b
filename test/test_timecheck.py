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
