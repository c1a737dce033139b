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


@pytest.mark.parametrize("kwargs", [dict(length=0), dict(thickness=-1e-3), dict(tip_mass=-0.1),
                                    dict(youngs_modulus=float("nan"))])
def test_bad_beam_refused(kwargs):
    with pytest.raises(ValueError):
        CantileverBeam(**kwargs)
