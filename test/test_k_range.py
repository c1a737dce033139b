"""Every edge offers core.checks' k range: the planner's parameter table, the monitor's descriptor (a
monitor started in this process) and the command line."""

import pytest

from flexmove_ros.core import checks


def test_every_edge_offers_the_same_k_range():
    from flexmove_ros.nodes.planner.params import TABLE
    from flexmove_ros.tools.cli import build_parser

    (spec,) = [s for s in TABLE if s.name == "natural_frequency"]
    assert (spec.lo, spec.hi) == checks.NATURAL_FREQUENCY
    assert _monitor_k_range() == checks.NATURAL_FREQUENCY
    parser = build_parser()
    lo, hi = checks.NATURAL_FREQUENCY
    with pytest.raises(SystemExit):
        parser.parse_args(["plan", "--distance", "0.41", "--frequency", str(lo * 0.99)])
    args = parser.parse_args(["plan", "--distance", "0.41", "--frequency", str(lo)])
    assert args.frequency == lo and hi > lo


def _monitor_k_range():
    """The range the monitor's natural_frequency descriptor offers, from a monitor started here."""
    from rosutil import node_here, rclpy_here

    from flexmove_ros.nodes.monitor.node import MonitorNode

    with rclpy_here(), node_here(MonitorNode) as node:
        (r,) = node.describe_parameter("natural_frequency").floating_point_range
        return r.from_value, r.to_value
