"""What a planned move leaves on a real beam: each mode's residual, the first modes at large deflection, the
tip's largest swing from the platform and the root's largest bending stress.  Data in, data out: the
base acceleration along the flexible axis ``u(t)`` (linear between samples) and the beam."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .beam import CantileverBeam
from .elastica import MAX_SHAPES, Elastica, root_stress
from .residual import band_residual


@dataclass(frozen=True)
class BeamResiduals:
    frequencies: tuple  # rad/s of each mode
    participations: tuple  # tip participation of each mode
    residuals: tuple  # m of each mode's free swing after the move, linear (mode 1 at natural_frequency)
    accelerations: tuple  # m/s^2 of each mode's free swing (what the accelerometer sees of it)
    large_residual: float  # m, mode 1 at large deflection (NaN without)
    peak_deflection: float  # m, the tip's largest swing from the platform (at large deflection, or linear)
    peak_root_stress: float  # Pa, at the root's surface, the largest on the way
    large_residuals: tuple = ()  # m of each of the first modes' free swing at large deflection (elastica.Elastica)
    large_accelerations: tuple = ()  # m/s^2 of the same


def beam_residuals(
    u,
    t,
    beam: CantileverBeam,
    modes: int,
    damping_ratio: float,
    natural_frequency: float | None = None,
    large_deflection: bool = True,
) -> BeamResiduals:
    """The residuals ``u(t)`` leaves on the first ``modes`` modes of ``beam`` (mode 1 at
    ``natural_frequency``, default the beam's own, the large-deflection model scaled to it)."""
    u, t = np.asarray(u, dtype=float), np.asarray(t, dtype=float)
    found = beam.modes(int(modes))
    k1 = found[0].frequency if natural_frequency is None else float(natural_frequency)
    freqs = [k1] + [m.frequency for m in found[1:]]
    gains = [m.tip_participation for m in found]
    res = [abs(g) * float(band_residual(u, t, [w], damping_ratio)[0]) for w, g in zip(freqs, gains)]
    large, peak, by_mode, by_accel = math.nan, math.nan, (), ()
    mode1 = found[0]
    if large_deflection:
        model = Elastica(beam, min(int(modes), MAX_SHAPES), damping_ratio).scaled(k1 / mode1.frequency)
        swing = model.simulate(u, t)
        wd = model.frequencies * math.sqrt(1 - damping_ratio**2)
        q, v = swing.q[0], swing.v[0]
        amplitudes = np.hypot(q, (v + damping_ratio * model.frequencies * q) / wd)
        by_mode, by_accel = tuple(amplitudes.tolist()), tuple((amplitudes * model.frequencies**2).tolist())
        large, peak = by_mode[0], float(swing.peak_deflection[0])
        curvature = float(swing.peak_root_curvature[0])
    else:
        from .plant import BeamPlant

        plant = BeamPlant([(k1, gains[0])], damping_ratio)
        peak = 0.0
        for i in range(1, t.size):
            plant.step(u[i - 1], u[i], t[i] - t[i - 1])
            peak = max(peak, abs(plant.state[0]))
        curvature = peak * mode1.curvature[0]
    stress = float(root_stress(beam, curvature))
    return BeamResiduals(
        tuple(freqs),
        tuple(gains),
        tuple(res),
        tuple(r * w * w for r, w in zip(res, freqs)),
        large,
        peak_deflection=peak,
        peak_root_stress=stress,
        large_residuals=by_mode,
        large_accelerations=by_accel,
    )
