"""Without fresh joint_states the caller's start is checked against what the planner knows of where the
robot is (over real DDS): after a restart it had taken (0, 0, 0) with the robot 174 mm away."""

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.srv import GetPlan
from rosutil import NodeProcess

pytestmark = pytest.mark.timeout(240)


def _request(goal_x, start):
    req = GetPlan.Request()
    req.goal.pose.position.x = goal_x
    req.start.header.frame_id = "world"
    req.start.pose.position.x, req.start.pose.position.y, req.start.pose.position.z = map(float, start)
    return req


CASES = {  # namespace: (parameters, accepted, why)
    "/plain": ([], False, "cannot be checked"),
    "/at_home": (["-p", "start_at_home:=true", "-p", "home:=[-0.06, 0.0, 0.0]"], False, "from home"),
    "/unchecked": (["-p", "start_unchecked:=true"], True, ""),
}


def test_a_start_nothing_confirms_is_refused_unless_unchecked(probe, tmp_path):
    planners = {
        ns: NodeProcess("flexmove_ros.nodes.planner", ["-r", f"__ns:={ns}", *args], log_path=tmp_path / f"{ns[1:]}.log")
        for ns, (args, _, _) in CASES.items()
    }
    arrays = []
    sub = probe.create_subscription(DiagnosticArray, "/diagnostics", arrays.append, 50)
    try:
        for ns, (_, accepted, why) in CASES.items():
            client = probe.create_client(GetPlan, f"{ns}/plan_move")
            assert client.wait_for_service(60), planners[ns].log()
            probe.destroy_client(client)
            resp = probe.call(GetPlan, f"{ns}/plan_move", _request(0.1, [0.0, 0.0, 0.0]), timeout=30)
            assert bool(resp.plan.poses) == accepted, (ns, planners[ns].log()[-600:])
            if not accepted:  # the reason, from this planner's own diagnostics

                def reason():
                    for arr in reversed(arrays):
                        for st in arr.status:
                            if st.name == "planner: last plan" and st.hardware_id == f"{ns}/planner":
                                return st.message
                    return ""

                assert probe.spin_until(lambda: why in reason(), 10), (ns, reason())
                assert "start_unchecked" in reason()
    finally:
        probe.destroy_subscription(sub)
        for p in planners.values():
            p.stop()
