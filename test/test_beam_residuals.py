"""What a move leaves on the real beam (core.beam_residuals), without ROS: each mode's residual against the
sine profile's closed form, the swing and stress of mode 1 against an independent integration, and mode 1 at
large deflection against the linear model where the deflection is small."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flexmove_ros.core.beam import CantileverBeam
from flexmove_ros.core.beam_residuals import beam_residuals
from flexmove_ros.core.profiles import SineProfile

BEAM = CantileverBeam(tip_mass=0.09)
ZETA = 0.005


def sine(length, k, periods, rate=4000.0):
    p = SineProfile(length, k, periods)
    t = np.arange(0.0, p.duration, 1.0 / rate)
    t = np.append(t, p.duration)
    return p, p.sample(t)[2], t


def test_each_mode_leaves_its_participation_times_the_closed_form_residual():
    modes = BEAM.modes(3)
    k1 = modes[0].frequency
    p, u, t = sine(0.41, k1, 2.5)
    r = beam_residuals(u, t, BEAM, 3, ZETA, large_deflection=False)
    assert r.frequencies == tuple(m.frequency for m in modes)
    assert r.participations == tuple(m.tip_participation for m in modes)
    for w, g, res, acc in zip(r.frequencies, r.participations, r.residuals, r.accelerations):
        assert res == pytest.approx(abs(g) * p.residual(w, ZETA), rel=2e-3)
        assert acc == pytest.approx(res * w * w)
    assert math.isnan(r.large_residual)


def test_mode_1_may_be_planned_at_another_k():
    p, u, t = sine(0.41, 6.0, 2)
    r = beam_residuals(u, t, BEAM, 2, ZETA, natural_frequency=6.0, large_deflection=False)
    assert r.frequencies[0] == 6.0 and r.frequencies[1] == BEAM.modes(2)[1].frequency
    assert r.residuals[0] == pytest.approx(abs(r.participations[0]) * p.residual(6.0, ZETA), rel=2e-3)


def test_the_linear_swing_and_root_stress_against_an_integration():
    mode1 = BEAM.modes(1)[0]
    k, g = mode1.frequency, mode1.tip_participation
    _, u, t = sine(0.41, k, 2.5)
    r = beam_residuals(u, t, BEAM, 1, ZETA, large_deflection=False)

    def rhs(time, y):
        a = np.interp(time, t, u)
        return [y[1], -2 * ZETA * k * y[1] - k * k * y[0] - g * a]

    sol = solve_ivp(rhs, (0.0, t[-1]), [0.0, 0.0], t_eval=t, rtol=1e-10, atol=1e-13, max_step=1e-3)
    assert r.peak_deflection == pytest.approx(np.max(np.abs(sol.y[0])), rel=1e-6)
    kappa = r.peak_deflection * mode1.curvature[0]
    assert r.peak_root_stress == pytest.approx(BEAM.youngs_modulus * BEAM.thickness / 2 * abs(kappa))


@pytest.mark.parametrize("zeta", [ZETA, 0.05])
def test_at_small_deflection_the_large_deflection_model_is_the_linear_one(zeta):
    k1 = BEAM.modes(1)[0].frequency
    _, u, t = sine(0.005, k1, 2.5)  # a 5 mm move: the tip swings well under a millimetre
    linear = beam_residuals(u, t, BEAM, 1, zeta, large_deflection=False)
    large = beam_residuals(u, t, BEAM, 1, zeta)
    assert large.peak_deflection < 1e-3
    # (2e-7 apart here: the foreshortening is of the order of the swing over the length, squared)
    assert large.large_residual == pytest.approx(linear.residuals[0], rel=1e-5)
    assert large.peak_deflection == pytest.approx(linear.peak_deflection, rel=1e-5)
