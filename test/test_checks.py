"""core.checks: each rule of a value written once, and the core refusing what it refuses, with its reason
(the edges offering the same ranges: test_param_bounds)."""

import math

import pytest

from flexmove_ros.core import checks


@pytest.mark.parametrize("value", [1.0, 5.78, "2.5", 1e-300])
def test_positive_takes_finite_numbers_above_zero(value):
    assert checks.positive("x", value, "m") == float(value)


@pytest.mark.parametrize("value", [0.0, -1.0, math.nan, math.inf, -math.inf, "abc", None, True, [1.0]])
def test_positive_refuses_the_rest_naming_the_value(value):
    with pytest.raises(ValueError, match=r"^max_velocity must"):
        checks.positive("max_velocity", value, "m/s")


def test_fraction_is_half_open():
    assert checks.damping_ratio(0.0) == 0.0 and checks.damping_ratio(0.999) == 0.999
    for bad in (1.0, -1e-12, math.nan):
        with pytest.raises(ValueError, match=r"damping_ratio must lie in \[0, 1\)"):
            checks.damping_ratio(bad)
    with pytest.raises(ValueError, match=r"^frequency_uncertainty"):
        checks.fraction("frequency_uncertainty", 1.5)
    with pytest.raises(ValueError, match=r"^frequency_uncertainty must be a number, got 'abc'$"):
        checks.fraction("frequency_uncertainty", "abc")


def test_periods_is_0_or_at_least_2_and_never_0_for_a_profile():
    assert checks.periods(0.0) == 0.0 and checks.periods(2.0) == 2.0 and checks.periods(2.5) == 2.5
    for bad in (1.0, 1.999, -2.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="periods must be 0"):
            checks.periods(bad)
    with pytest.raises(ValueError, match="resonance"):
        checks.periods(0.0, choose=False)


def test_axis_and_why_not():
    assert [checks.axis(a) for a in "xyz"] == [0, 1, 2]
    assert checks.why_not(checks.axis, "w") == "axis must be x, y or z, got 'w'"
    assert checks.why_not(checks.axis, "z") is None


def test_the_core_and_the_edges_use_these_rules():
    """One rule, one wording: the core's profile, plant and planner refuse what the check refuses, with
    its reason; the planner's, monitor's and command line's k ranges are the checks' range."""
    from flexmove_ros.core.plant import SingleModePlant
    from flexmove_ros.core.profiles import SineProfile
    from flexmove_ros.core.shapers import SHAPERS

    for make in (lambda: SingleModePlant(5.78, 1.0), lambda: SHAPERS["zv"](1.0, 1.0)):
        with pytest.raises(ValueError) as exc:
            make()
        assert str(exc.value) == checks.why_not(checks.damping_ratio, 1.0)
    with pytest.raises(ValueError) as exc:
        SineProfile(0.41, 5.78, 1.5)
    assert str(exc.value) == checks.why_not(checks.periods, 1.5, False)


def test_a_natural_frequency_is_refused_in_its_unit():
    for bad in (0.0, -5.78, math.nan):
        with pytest.raises(ValueError, match=r"^k must be a finite number > 0 rad/s, got"):
            checks.natural_frequency(bad, "k")
    assert checks.natural_frequency("5.78") == 5.78
