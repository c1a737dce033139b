"""One process of a burst: ``python burst_client.py SERVICE KIND N`` finds SERVICE, prints ``ready``,
reads an epoch time from its stdin (the parent sends it once every client is ready), sends N
concurrent calls of SERVICE (KIND plan | trigger) at that time and prints, as JSON, each call's
outcome: answered within 5 s or not, its success and its round trip (s).

The client's response queue is 1000 deep, as the planner's request queue: rmw keeps only ``depth``
replies that a client has not taken yet (10 by default), and in a burst from several processes a
client's queue fills with replies to the others too (measured: 4 clients of 25 calls each, depth 25
lost 2 of 100 replies the planner had sent, depth 10 up to 39, depth 1000 none)."""

import json
import sys
import time

import rclpy
from nav_msgs.srv import GetPlan
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

ANSWER_WITHIN = 5.0


def main() -> None:
    service, kind, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
    rclpy.init()
    node = rclpy.create_node("burst_client")
    srv_type = GetPlan if kind == "plan" else Trigger
    client = node.create_client(
        srv_type, service, qos_profile=QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    )
    if not client.wait_for_service(30):
        print(json.dumps({"error": f"{service} not available"}))
        return
    node.get_clock()
    print("ready", flush=True)
    at = float(sys.stdin.readline())
    time.sleep(max(0.0, at - time.time()))
    sent, futures = time.monotonic(), []
    for _ in range(n):
        if kind == "plan":
            req = GetPlan.Request()
            req.goal.pose.position.x = 0.1
        else:
            req = Trigger.Request()
        futures.append(client.call_async(req))
    done_at = {}
    while time.monotonic() < sent + ANSWER_WITHIN and len(done_at) < n:
        rclpy.spin_once(node, timeout_sec=0.005)
        for i, fut in enumerate(futures):
            if i not in done_at and fut.done():
                done_at[i] = time.monotonic() - sent
    out = []
    for i, fut in enumerate(futures):
        if i in done_at:
            res = fut.result()
            ok = bool(res.plan.poses) if kind == "plan" else bool(res.success)
            out.append(
                {"answered": True, "success": ok, "s": done_at[i], "message": "" if kind == "plan" else res.message}
            )
        else:
            out.append({"answered": False})
    print(json.dumps(out))
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
