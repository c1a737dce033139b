"""Experiment sessions: the demo end to end, recording, and the offline report."""

import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from flexmove_ros.io.bags import BagReader, verify_bag
from flexmove_ros.io.config import default_params, robot_from_params
from flexmove_ros.tools.report import analyse, load_session, report_bag

pytestmark = pytest.mark.timeout(600)


def flexmove(*args, timeout=300, env=None):
    return subprocess.run(
        [sys.executable, "-m", "flexmove_ros.tools.cli", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
    )


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    """One demo session.  On a machine as busy as a parallel test run the planner's own stream may fall
    behind further than its look-ahead: the demo must then mark that row INVALID for it and exit 1
    (asserted), and the session is run again (at most twice)."""
    import csv

    for attempt in range(3):
        out = tmp_path_factory.mktemp("demo") / "session"
        proc = flexmove("demo", "--masses", "0.02", "--out", out)  # the stiffest: the shortest moves
        if proc.returncode == 0:
            return out, proc.stdout
        rows = []
        if (out / "table.csv").is_file():
            with open(out / "table.csv") as fh:
                rows = list(csv.DictReader(fh))
        problems = [r["problem"] for r in rows if r["problem"]]
        assert proc.returncode == 1 and problems and all("beyond its look-ahead" in p for p in problems), (
            proc.stdout[-3000:] + proc.stderr[-3000:]
        )
        print(f"demo attempt {attempt + 1}: the stream fell behind its look-ahead ({problems}); running it again")
    raise AssertionError("the stream fell behind its look-ahead in three demo sessions in a row")


def test_demo_table_shows_the_period_tied_move_far_quieter(session):
    out, stdout = session
    import csv

    with open(out / "table.csv") as fh:
        rows = list(csv.DictReader(fh))
    by_case = {r["case"]: r for r in rows}
    tied, regardless = float(by_case["tied"]["amplitude_mm"]), float(by_case["regardless"]["amplitude_mm"])
    assert regardless >= 5 * tied
    for r in rows:  # every row as the rig's physics says (the beam's mode 1 at large deflection), nothing lost
        assert r["problem"] == "" and float(r["amplitude_mm"]) == pytest.approx(float(r["physics_mm"]), rel=0.03), r
    assert by_case["tied"]["periods"] == "2" and by_case["regardless"]["periods"] == "2.5"
    assert "[1/2]" in stdout and "[2/2]" in stdout and "left" in stdout  # progress
    assert "± 7 ÷ 9" in (out / "table.md").read_text()  # the paper's value beside ours (0.02 kg)
    assert (out / "bag" / "metadata.yaml").is_file()
    assert len(list((out / "report").glob("move_*.png"))) == 2


def test_report_of_the_recorded_session_reproduces_the_monitor(session, tmp_path):
    out, _ = session
    reports = report_bag(out / "bag", tmp_path / "rep", plots=False, echo=lambda *a: None)
    assert len(reports) == 2
    for r in reports:
        assert np.isfinite(r.monitor_mm) and r.amplitude_mm == pytest.approx(r.monitor_mm, rel=0.05)
        assert r.energy > 0
    assert (tmp_path / "rep" / "summary.csv").is_file() and (tmp_path / "rep" / "summary.md").is_file()
    proc = flexmove("report", out / "bag", "--out", tmp_path / "cli", "--no-plots")
    assert proc.returncode == 0, proc.stderr
    assert "amplitude" in proc.stdout and len(proc.stdout.strip().splitlines()) >= 4


def copy_bag(src, dest, topics, storage) -> None:
    """``topics`` of the bag ``src`` written to a new bag ``dest`` with the storage plugin ``storage``."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    with BagReader(src) as reader:
        writer = Writer(dest, version=8, storage_plugin=storage)
        writer.open()
        conns = {}
        for msg in reader.messages(topics):
            if msg.topic not in conns:
                conns[msg.topic] = writer.add_connection(msg.topic, msg.msgtype, typestore=store)
            writer.write(conns[msg.topic], msg.timestamp, msg.data)
        writer.close()


def test_report_reads_sqlite3_bags_like_ros2_bag_record(session, tmp_path):
    """Rewrite the session with the other storage plugin, as `ros2 bag record -s sqlite3` would."""
    from rosbags.rosbag2 import StoragePlugin

    out, _ = session
    dest = tmp_path / "sqlite_bag"
    # what the report reads: the samples, the plans, each move's record (its k) and the monitor's report
    topics = ["/accel", "/planned_trajectory", "/planned_move", "/residual_oscillation"]
    copy_bag(out / "bag", dest, topics, StoragePlugin.SQLITE3)
    assert list(dest.glob("*.db3"))
    a = analyse(load_session(out / "bag"), robot_from_params(default_params("planner")))
    b = analyse(load_session(dest), robot_from_params(default_params("planner")))
    assert [r.amplitude_mm for r in a] == pytest.approx([r.amplitude_mm for r in b], rel=2e-3)
    assert all(np.isfinite(r.amplitude_mm) for r in b)
    proc = flexmove("report", "--compare", out / "bag", dest)
    assert proc.returncode == 0 and "B / A" in proc.stdout


def test_a_bag_without_move_records_gives_no_residual_where_the_window_reaches_the_next_move(session, tmp_path):
    """Only the samples and the plans: each move is read with the k it is given, and a window that then
    reaches into the next move gives no number rather than the next move's swing."""
    from rosbags.rosbag2 import StoragePlugin

    from flexmove_ros.core.beam import CantileverBeam

    out, _ = session
    dest = tmp_path / "bare_bag"
    copy_bag(out / "bag", dest, ["/accel", "/planned_trajectory"], StoragePlugin.MCAP)
    assert set(verify_bag(dest)) == {"/accel", "/planned_trajectory"}  # read back by rosbags and mcap
    robot = robot_from_params(default_params("planner"))
    full = analyse(load_session(out / "bag"), robot)
    k_true = CantileverBeam(tip_mass=0.02).natural_frequency
    gap_s = (full[1].move.start_ns - full[0].move.end_ns) * 1e-9
    k_soft = 3 * 2 * np.pi / (2 * gap_s)  # a k whose 3 periods last twice the time between the moves
    bare = analyse(load_session(dest), robot, fallback_k=k_soft)
    assert np.isnan(bare[0].amplitude_mm) and "into the next move" in bare[0].problem
    assert "no planned_move record" in bare[0].problem
    assert np.isnan(bare[1].amplitude_mm) and "the recording ends" in bare[1].problem  # nothing follows it
    told = analyse(load_session(dest), robot, fallback_k=k_true)
    assert all(r.problem == "" for r in told)
    assert [r.amplitude_mm for r in told] == pytest.approx([r.amplitude_mm for r in full], rel=0.02)
    # the command line takes the k of its --params-file
    params = tmp_path / "planner.yaml"
    params.write_text(f"planner:\n  ros__parameters:\n    natural_frequency: {k_soft}\n")
    proc = flexmove("report", dest, "--out", tmp_path / "rep", "--no-plots", "--params-file", params)
    assert proc.returncode == 0 and "move 1: no residual" in proc.stderr and "move 2: no residual" in proc.stderr


def test_report_refuses_bad_inputs_with_one_line(session, tmp_path):
    out, _ = session
    (tmp_path / "notabag.txt").write_text("hello")
    empty = tmp_path / "empty_dir"
    empty.mkdir()
    # a bag without accel/planned_trajectory
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    other = tmp_path / "other_bag"
    w = Writer(other, version=9, storage_plugin=StoragePlugin.MCAP)
    w.open()
    c = w.add_connection("/chatter", "std_msgs/msg/String", typestore=get_typestore(Stores.ROS2_JAZZY))
    w.write(
        c,
        1,
        get_typestore(Stores.ROS2_JAZZY).serialize_cdr(
            get_typestore(Stores.ROS2_JAZZY).types["std_msgs/msg/String"](data="hi"), "std_msgs/msg/String"
        ),
    )
    w.close()
    assert verify_bag(other) == {"/chatter": 1}  # a sound bag, just not a session
    # an MCAP file cut inside its first record
    cut = tmp_path / "cut_bag"
    cut.mkdir()
    src = next((out / "bag").glob("*.mcap"))
    (cut / "cut_bag.mcap").write_bytes(src.read_bytes()[:20])
    for bad, why in [
        (tmp_path / "missing", "no such"),
        (tmp_path / "notabag.txt", "not a bag"),
        (empty, "not a bag"),
        (other, "no accel"),
        (cut, "truncated"),
    ]:
        proc = flexmove("report", bad, "--out", tmp_path / "x", "--no-plots")
        assert proc.returncode != 0, bad
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and "error" in lines[0] and why in lines[0], proc.stderr


def test_a_bag_cut_by_a_crash_is_read_up_to_its_last_chunk(session, tmp_path):
    out, _ = session
    src = next((out / "bag").glob("*.mcap"))
    data = src.read_bytes()
    crashed = tmp_path / "crashed"
    crashed.mkdir()
    (crashed / src.name).write_bytes(data[: int(len(data) * 0.8)])  # no footer, no metadata.yaml
    with BagReader(crashed) as bag:
        assert bag.warning and "cut short" in bag.warning
        n_cut = sum(1 for _ in bag.messages(["/accel"]))
    with BagReader(out / "bag") as bag:
        n_all = sum(1 for _ in bag.messages(["/accel"]))
    assert 0.5 * n_all < n_cut < n_all


def test_recorder_closes_the_bag_on_ctrl_c_and_survives_a_kill(tmp_path):
    from rosutil import NodeProcess, isolate

    isolate()
    accel = NodeProcess("flexmove_ros.nodes.accelerometer", [], log_path=tmp_path / "accel.log")
    try:
        for name, sig in (("clean", signal.SIGINT), ("killed", signal.SIGKILL)):
            bag = tmp_path / name
            # a kilohertz topic and slower ones, drained in batches: their receive stamps interleave
            log = tmp_path / f"{name}.err"
            with log.open("w") as err_file:
                rec = subprocess.Popen(
                    [
                        sys.executable,
                        "-m",
                        "flexmove_ros.tools.cli",
                        "record",
                        "--out",
                        str(bag),
                        "--topics",
                        "accel",
                        "/diagnostics",
                        "/parameter_events",
                        "/rosout",
                    ],
                    stdout=subprocess.DEVNULL,
                    stderr=err_file,
                    text=True,
                    start_new_session=True,
                )
            # until the writer has put its first chunk (about 1 MB, some 3000 samples) in the file: what a
            # kill leaves is then more than the header
            end = time.monotonic() + 60.0
            while time.monotonic() < end and sum(f.stat().st_size for f in bag.glob("*.mcap")) < 500_000:
                assert rec.poll() is None, log.read_text()
                time.sleep(0.1)
            rec.send_signal(sig)
            rec.wait(timeout=30)
            err = log.read_text()
            if sig == signal.SIGINT:
                assert rec.returncode == 0, err
                assert (bag / "metadata.yaml").is_file() and "bag closed" in err
                with BagReader(bag) as r:
                    assert r.warning is None
                    n = sum(1 for _ in r.messages())
                assert n > 1000
                counts = verify_bag(bag)  # rosbags, the mcap reader and metadata.yaml agree
                assert sum(counts.values()) == n and len(counts) >= 2
            else:
                assert not (bag / "metadata.yaml").exists()
                with BagReader(bag) as r:
                    assert r.warning
                    stamps = [m.timestamp for m in r.messages()]
                assert len(stamps) > 500 and stamps == sorted(stamps)
                # what was recovered reads whole, in time order, with both readers
                assert sum(verify_bag(bag).values()) == len(stamps)
    finally:
        accel.stop()


def test_the_recorder_subscribes_once_a_publisher_is_there_with_its_qos(tmp_path):
    """A topic the graph knows only from a subscriber (the rig's, before the stream's publisher is
    discovered) is waited for: subscribed then, the recorder would be best effort and volatile, lose
    a reliable publisher's bursts and miss what a latched one sent before it matched."""
    import rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosutil import isolate
    from std_msgs.msg import String

    isolate()
    rclpy.init()
    node = rclpy.create_node("qos_probe")
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(String, "/early", lambda _m: None, latched)  # the topic exists, no publisher yet
    bag = tmp_path / "bag"
    rec = subprocess.Popen(
        [sys.executable, "-m", "flexmove_ros.tools.cli", "record", "--out", str(bag), "--topics", "/early"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        # the recorder has seen the topic, from the subscription only: it is in the graph, and its
        # discovery (every 0.25 s) has run a few times since
        end = time.monotonic() + 30.0
        while time.monotonic() < end and "recorder" not in node.get_node_names():
            rclpy.spin_once(node, timeout_sec=0.05)
        time.sleep(1.5)
        pub = node.create_publisher(String, "/early", latched)
        pub.publish(String(data="sent before the recorder matched"))

        def theirs():
            return [i for i in node.get_subscriptions_info_by_topic("/early") if i.node_name != "qos_probe"]

        end = time.monotonic() + 30.0
        while time.monotonic() < end and not theirs():
            rclpy.spin_once(node, timeout_sec=0.05)
        end = time.monotonic() + 1.0  # the latched message reaches it
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        # the recorder's subscription, as the graph shows it: the publisher's reliability and durability
        theirs = [i.qos_profile for i in theirs()]
    finally:
        rec.send_signal(signal.SIGINT)
        _, err = rec.communicate(timeout=30)
        node.destroy_node()
        rclpy.shutdown()
    assert rec.returncode == 0, err
    assert len(theirs) == 1, theirs
    assert (
        theirs[0].reliability == ReliabilityPolicy.RELIABLE and theirs[0].durability == DurabilityPolicy.TRANSIENT_LOCAL
    )
    assert verify_bag(bag).get("/early") == 1, err
