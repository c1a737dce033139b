import math

import pytest

from flexmove_ros.core.calibration import bounded_step, combine
from flexmove_ros.core.signal import Identification


def fit(k, zeta=0.005, r2=0.999, valid=True):
    return Identification(k if valid else math.nan, zeta if valid else math.nan, 0.3, r2, 0.001, valid)


def test_combine_trusts_agreeing_good_fits():
    res = combine([fit(6.30), fit(6.31), fit(6.305)])
    assert res.trusted and res.valid == 3
    assert res.natural_frequency == pytest.approx(6.305)
    assert res.k_spread == pytest.approx(0.005 / 6.305, rel=1e-6)


@pytest.mark.parametrize("fits,why", [
    ([fit(6.3), fit(6.9)], "disagree"),
    ([fit(6.3), fit(6.3, r2=0.5)], "quality"),
    ([fit(6.3), fit(0, valid=False), fit(0, valid=False)], "only 1 of 3"),
    ([], "only 0 of 0"),
])
def test_combine_refuses_untrustworthy_data(fits, why):
    res = combine(fits)
    assert not res.trusted and why in res.reason


def test_bounded_step():
    assert bounded_step(5.78, 6.358, 0.1) == pytest.approx(6.358)  # exactly 10 %: allowed
    assert bounded_step(5.78, 7.0, 0.1) == pytest.approx(5.78 * 1.1)
    assert bounded_step(5.78, 5.0, 0.1) == pytest.approx(5.78 * 0.9)
    assert bounded_step(0.0, 0.005, 0.1, floor=0.01) == pytest.approx(0.001)
