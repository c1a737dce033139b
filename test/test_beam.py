import math

import pytest

from flexmove_ros.core.beam import CantileverBeam, frequency_equation


def test_no_tip_mass_gives_the_classical_root():
    beam = CantileverBeam(tip_mass=0.0)
    assert beam.beta_l == pytest.approx(1.8751040687, rel=1e-9)
    ei, mu, l = beam.bending_stiffness, beam.mass_per_length, beam.length
    assert beam.natural_frequency == pytest.approx(1.8751040687**2 * math.sqrt(ei / (mu * l**4)), rel=1e-9)


@pytest.mark.parametrize("ratio", [1e3, 1e4, 1e5])
def test_heavy_tip_mass_tends_to_the_spring_mass_limit(ratio):
    beam = CantileverBeam()
    heavy = CantileverBeam(tip_mass=ratio * beam.beam_mass)
    limit = math.sqrt(3 * heavy.bending_stiffness / (heavy.tip_mass * heavy.length**3))
    # the beam's own mass adds about 0.236 m_b to the tip: relative error ~ 0.12 / ratio
    assert heavy.natural_frequency == pytest.approx(limit, rel=0.3 / ratio)
    assert heavy.natural_frequency < limit


def test_paper_beam_close_to_papers_k():
    beam = CantileverBeam(length=0.305, width=0.013, thickness=0.5e-3, youngs_modulus=2.1e11, tip_mass=0.09)
    assert beam.natural_frequency == pytest.approx(5.78, rel=0.05)


@pytest.mark.parametrize("mass", [0.0, 0.02, 0.06, 0.09, 0.5])
def test_root_solves_the_equation_and_frequency_falls_with_mass(mass):
    beam = CantileverBeam(tip_mass=mass)
    assert abs(frequency_equation(beam.beta_l, mass / beam.beam_mass)) < 1e-10
    heavier = CantileverBeam(tip_mass=mass + 0.01)
    assert heavier.natural_frequency < beam.natural_frequency


def test_stiffness_and_effective_mass():
    beam = CantileverBeam(tip_mass=0.09)
    assert beam.stiffness == pytest.approx(3 * beam.bending_stiffness / beam.length**3)
    # the effective mass is the tip mass plus a fraction (~0.24) of the beam's
    assert beam.effective_mass == pytest.approx(0.09 + 0.236 * beam.beam_mass, rel=0.01)


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(length=0),
        dict(thickness=-1e-3),
        dict(tip_mass=-0.1),
        dict(youngs_modulus=float("nan")),
        dict(tip_inertia=-1e-6),
    ],
)
def test_bad_beam_refused(kwargs):
    with pytest.raises(ValueError):
        CantileverBeam(**kwargs)


def fem_modes(beam: CantileverBeam, elements: int = 60, count: int = 3):
    """Independent check: Hermite-cubic finite elements of the same beam, the tip mass and inertia
    lumped on the last node; frequencies (rad/s), tip participations and tip slopes (1/m, the shape 1 at
    the tip) of the first ``count`` modes."""
    import numpy as np
    from scipy.linalg import eigh

    le, ei, mu = beam.length / elements, beam.bending_stiffness, beam.mass_per_length
    k_e = (
        ei
        / le**3
        * np.array(
            [
                [12, 6 * le, -12, 6 * le],
                [6 * le, 4 * le**2, -6 * le, 2 * le**2],
                [-12, -6 * le, 12, -6 * le],
                [6 * le, 2 * le**2, -6 * le, 4 * le**2],
            ]
        )
    )
    m_e = (
        mu
        * le
        / 420
        * np.array(
            [
                [156, 22 * le, 54, -13 * le],
                [22 * le, 4 * le**2, 13 * le, -3 * le**2],
                [54, 13 * le, 156, -22 * le],
                [-13 * le, -3 * le**2, -22 * le, 4 * le**2],
            ]
        )
    )
    n = 2 * (elements + 1)
    k, m = np.zeros((n, n)), np.zeros((n, n))
    for e in range(elements):
        i = slice(2 * e, 2 * e + 4)
        k[i, i] += k_e
        m[i, i] += m_e
    m[-2, -2] += beam.tip_mass
    m[-1, -1] += beam.tip_inertia
    k, m = k[2:, 2:], m[2:, 2:]  # clamped root
    w2, vec = eigh(k, m)
    rigid = np.zeros(n - 2)
    rigid[0::2] = 1.0  # a base translation moves every node's deflection by 1
    out = []
    for i in range(count):
        phi = vec[:, i] / vec[-2, i]  # 1 at the tip
        out.append((math.sqrt(w2[i]), float(phi @ m @ rigid) / float(phi @ m @ phi), float(phi[-1])))
    return out


def test_textbook_modes_without_tip_mass():
    modes = CantileverBeam(tip_mass=0.0).modes(3)
    assert [m.beta_l for m in modes] == pytest.approx([1.87510, 4.69409, 7.85476], abs=1e-5)
    assert [m.tip_participation for m in modes] == pytest.approx([1.566, -0.868, 0.509], abs=1e-3)


@pytest.mark.parametrize("mass, inertia", [(0.0, 0.0), (0.02, 0.0), (0.09, 0.0), (0.09, 4e-6), (0.5, 2e-5)])
def test_modes_agree_with_finite_elements(mass, inertia):
    beam = CantileverBeam(tip_mass=mass, tip_inertia=inertia)
    for mode, (w, g, slope) in zip(beam.modes(3), fem_modes(beam)):
        assert mode.frequency == pytest.approx(w, rel=1e-5)
        assert mode.tip_participation == pytest.approx(g, rel=1e-4, abs=1e-5)
        assert mode.tip_slope == pytest.approx(slope, rel=1e-4)  # the shape's slope at the tip (1/m)


def test_paper_beam_higher_modes():
    """The 0.09 kg beam: mode 2 near the 20 Hz filter cut-off, small participations beyond mode 1."""
    modes = CantileverBeam(tip_mass=0.09).modes(3)
    assert modes[1].frequency == pytest.approx(125.0, abs=0.1)
    assert modes[2].frequency == pytest.approx(402.4, abs=0.5)
    assert [m.tip_participation for m in modes] == pytest.approx([1.023, -0.030, 0.010], abs=1e-3)
    assert modes[0].frequency == pytest.approx(CantileverBeam(tip_mass=0.09).natural_frequency, rel=1e-12)


def test_rotary_inertia_lowers_the_modes_and_participations_sum_to_one():
    plain, spun = CantileverBeam(tip_mass=0.09), CantileverBeam(tip_mass=0.09, tip_inertia=4e-6)
    assert spun.modes(2)[1].frequency < plain.modes(2)[1].frequency
    assert spun.natural_frequency < plain.natural_frequency
    # the participations of all the modes sum to 1 (a rigid base translation); ten come close
    assert sum(m.tip_participation for m in spun.modes(10)) == pytest.approx(1.0, abs=2e-3)


@pytest.mark.parametrize("count", [0, 13, 2.5])
def test_bad_mode_count_refused(count):
    with pytest.raises(ValueError):
        CantileverBeam().modes(count)
