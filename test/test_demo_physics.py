"""The demo's physics column (demo.physics_mm) against an independent numerical integration."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flexmove_ros.tools.demo import physics_mm


@pytest.mark.parametrize("periods,k_plant", [(2.0, 5.666), (2.5, 5.666), (2.0, 11.27 * 1.03)])
def test_physics_column_is_the_damped_modes_free_swing_over_the_window(periods, k_plant):
    distance, k_plan, zeta, window_periods = 0.41, 5.666 if k_plant < 10 else 11.27, 0.005, 3.0
    p = k_plan / periods
    t1 = 2 * math.pi / p
    amp = distance * p**2 / (2 * math.pi)

    def rhs(t, y):  # relative displacement x of the tip: x'' + 2 zeta k x' + k^2 x = -u(t)
        u = amp * math.sin(p * t) if t <= t1 else 0.0
        return [y[1], -u - 2 * zeta * k_plant * y[1] - k_plant**2 * y[0]]

    t_end = t1 + window_periods * 2 * math.pi / k_plan
    tau = np.linspace(t1, t_end, 20001)
    sol = solve_ivp(rhs, (0.0, t_end), [0.0, 0.0], t_eval=tau, rtol=1e-10, atol=1e-13, max_step=1e-3)
    expected = 0.5 * (sol.y[0].max() - sol.y[0].min()) * 1e3
    assert physics_mm(distance, k_plan, periods, k_plant, zeta, window_periods) == pytest.approx(expected, rel=2e-3)


@pytest.mark.parametrize("periods, rel", [(2.5, 0.03)])
def test_physics_column_of_the_beam_rig_against_the_nonlinear_chain(periods, rel):
    """On the beam rig the column is mode 1 at large deflection: checked against the independent 6-link
    chain (test/beam_chain.py) over the window (its modes 2.. are there too, a few um at the tip).  Six
    links at rtol 1e-8 give the 8-link chain's swing at rtol 1e-10 to 2e-4, in a fifth of the time."""
    from beam_chain import matched

    from flexmove_ros.core.beam import CantileverBeam
    from flexmove_ros.core.profiles import SineProfile

    beam = CantileverBeam(tip_mass=0.09)
    k, zeta, window_periods = beam.natural_frequency, 0.005, 3.0
    profile = SineProfile(0.41, k, periods)
    t = np.linspace(0.0, profile.duration, 4001)
    chain = matched(beam, 6, zeta)
    t_end = profile.duration + window_periods * 2 * math.pi / k
    sol = chain.run(t, profile.sample(t)[2], t_end, rtol=1e-8)
    tip, _ = chain.tip(sol.sol(np.linspace(profile.duration, t_end, 6001)))
    expected = 0.5 * (tip.max() - tip.min()) * 1e3
    got = physics_mm(0.41, k, periods, k, zeta, window_periods, beam)
    assert got == pytest.approx(expected, rel=rel)
    # and it is not the single mode's: participation and large deflection
    assert abs(got / physics_mm(0.41, k, periods, k, zeta, window_periods) - 1) > 0.01
