"""The conventions every layer shares (core.units): seconds to ns, stamps, axis names, positions written."""

from types import SimpleNamespace

import numpy as np

from flexmove_ros.core.units import NS, axis_name, fmt_point, stamp_ns, stamps_ns


def test_times_in_seconds_become_int64_ns_from_the_moves_start():
    t = stamps_ns(5 * NS, [1.0, 1.5, 2.000000001], t0=1.0)
    assert t.dtype == np.int64
    assert t.tolist() == [5 * NS, 5 * NS + 500_000_000, 6 * NS + 1]


def test_times_given_in_single_precision_are_converted_before_they_are_scaled():
    t32 = np.array([1.2345678, 3.3333333], dtype=np.float32)
    exact = [round(float(x) * 1e9) for x in t32]  # what the float32 values are, in ns
    assert stamps_ns(0, t32).tolist() == exact
    assert stamps_ns(0, t32, t0=np.float32(0.0)).tolist() == exact


def test_a_message_stamp_is_its_seconds_and_nanoseconds():
    assert stamp_ns(SimpleNamespace(sec=3, nanosec=5)) == 3 * NS + 5
    assert stamp_ns(SimpleNamespace(sec=0, nanosec=999_999_999)) == 999_999_999


def test_a_position_is_written_to_four_significant_digits():
    assert fmt_point([0.205, -1, 1.23456789e-4]) == "(0.205, -1, 0.0001235)"


def test_a_direction_names_its_axis_only_when_it_is_along_one():
    assert axis_name([2.0, 0.0, 0.0]) == "x"
    assert axis_name([0.0, -0.5, 0.0]) == "y"
    assert axis_name([0, 0, 1]) == "z"
    assert axis_name([1.0, 1e-3, 0.0]) is None
    # along an axis within 1e-9 of its cosine, about 45 urad
    assert axis_name([1.0, 1e-4, 0.0]) is None
    assert axis_name([1.0, 3e-5, 0.0]) == "x"
    assert axis_name([-1.0, 0.0, 0.0]) == "x"
