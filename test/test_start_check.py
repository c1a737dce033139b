"""Without fresh joint_states the caller's start is checked against what the planner knows of where the
robot is (over real DDS): after a restart it had taken (0, 0, 0) with the robot 174 mm away."""

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.srv import GetPlan

from flexmove_ros.io.move_info import values_of
from rosutil import NodeProcess, latest_status

pytestmark = pytest.mark.timeout(240)


def _request(goal_x, start):
    req = GetPlan.Request()
    req.goal.pose.position.x = goal_x
    req.start.header.frame_id = "world"
    req.start.pose.position.x, req.start.pose.position.y, req.start.pose.position.z = map(float, start)
    return req


@pytest.mark.parametrize("args,accepted,why", [
    ([], False, "cannot be checked"),
    (["-p", "start_at_home:=true", "-p", "home:=[-0.06, 0.0, 0.0]"], False, "from home"),
    (["-p", "start_unchecked:=true"], True, ""),
])
def test_a_start_nothing_confirms_is_refused_unless_unchecked(probe, tmp_path, args, accepted, why):
    planner = NodeProcess("flexmove_ros.nodes.planner", args, log_path=tmp_path / "planner.log")
    arrays = []
    sub = probe.create_subscription(DiagnosticArray, "/diagnostics", arrays.append, 50)
    try:
        client = probe.create_client(GetPlan, "plan_move")
        assert client.wait_for_service(60), planner.log()
        probe.destroy_client(client)
        resp = probe.call(GetPlan, "plan_move", _request(0.1, [0.0, 0.0, 0.0]), timeout=30)
        assert bool(resp.plan.poses) == accepted
        last = lambda: latest_status(arrays, lambda n: n == "planner: last plan")
        assert probe.spin_until(lambda: last() is not None and values_of(last())["result"] in ("OK", "refused")
                                and (accepted or why in last().message), 10), last()
        if not accepted:
            assert "start_unchecked" in last().message, last().message
    finally:
        probe.destroy_subscription(sub)
        planner.stop()
