"""The FA101 model (core.sensor): volts and m/s² both ways, its range and the ADC's rails, what is refused."""

import numpy as np
import pytest

from flexmove_ros.core.sensor import STANDARD_GRAVITY, SensorModel

G = STANDARD_GRAVITY


def test_volts_are_the_offset_plus_the_sensitivity_per_g_and_back():
    s = SensorModel(sensitivity_v_per_g=0.5, offset_v=0.1)
    assert s.to_accel(0.6) == pytest.approx(G)
    assert s.to_accel([0.1, -0.4]).tolist() == pytest.approx([0.0, -G])
    assert s.to_volts(2 * G) == pytest.approx(1.1)
    a = np.linspace(-40, 40, 9)
    assert s.to_accel(s.to_volts(a)) == pytest.approx(a)


def test_samples_in_single_precision_are_computed_in_double():
    s = SensorModel(offset_v=0.1)
    v32 = np.array([0.123456, 3.3333], dtype=np.float32)
    for out in (s.to_accel(v32), s.to_volts(v32), s.quantize(v32)):
        assert out.dtype == np.float64
    assert s.to_accel(v32) == pytest.approx((v32.astype(float) - 0.1) / 0.5 * G, rel=1e-15)
    assert s.saturated(np.array([s.adc_max_v - 1.5 * s.lsb_v], dtype=np.float32)).dtype == bool


def test_beyond_the_measuring_range_is_saturated_the_range_itself_is_not():
    s = SensorModel(sensitivity_v_per_g=1.0, range_g=5.0)
    assert s.saturated([5.0, -5.0, 1.0, 5.001, -5.001]).tolist() == [False, False, False, True, True]


def test_the_adc_rails_are_saturated_within_half_an_lsb_below_and_one_and_a_half_above():
    s = SensorModel(range_g=100.0)  # the range well beyond the rails: only the rails count
    lsb = s.lsb_v
    assert lsb == pytest.approx(20 / 2**16)
    v = [-10 + 0.5 * lsb, -10 + lsb, 10 - 1.5 * lsb, 10 - 2 * lsb, 0.0]
    assert s.saturated(v).tolist() == [True, False, True, False, False]


def test_the_adc_clips_to_its_rails_and_rounds_to_an_lsb():
    s = SensorModel()
    lsb = s.lsb_v
    assert s.quantize([-12.0, 12.0]).tolist() == pytest.approx([-10.0, 10.0 - lsb])
    assert s.quantize(0.3 * lsb) == pytest.approx(0.0, abs=1e-15)
    assert s.quantize(0.7 * lsb) == pytest.approx(lsb)


@pytest.mark.parametrize(
    "kwargs,why",
    [
        (dict(sensitivity_v_per_g=0.0), "sensitivity_v_per_g must be a finite non-zero number, got 0.0"),
        (dict(offset_v=float("nan")), "offset_v must be finite"),
        (dict(range_g=0.0), "range_g must be > 0, got 0.0"),
        (dict(range_g=float("inf")), "range_g must be > 0, got inf"),
        (dict(adc_min_v=10.0), "adc_min_v must be below adc_max_v"),
        (dict(adc_bits=0), "adc_bits must lie in 1..32"),
        (dict(adc_bits=33), "adc_bits must lie in 1..32"),
    ],
)
def test_a_model_that_cannot_be_is_refused_with_the_reason(kwargs, why):
    with pytest.raises(ValueError) as err:
        SensorModel(**kwargs)
    assert str(err.value) == why


def test_the_edges_of_what_is_allowed_are_allowed():
    for kwargs in (dict(range_g=0.5), dict(adc_bits=1), dict(adc_bits=32), dict(sensitivity_v_per_g=-0.5)):
        SensorModel(**kwargs)
