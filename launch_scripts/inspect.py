#!/usr/bin/env python3
"""Inspect a running formation system with the real ROS 2 Jazzy rclpy.

Run it with the venv that launch_scripts/setup_venv.sh creates (it holds the Jazzy wheels
and the built formation_msgs), in the same network namespace as the system:

    .venv/bin/python launch_scripts/inspect.py list [--wait-for NODE ...] [--json]
    .venv/bin/python launch_scripts/inspect.py echo TOPIC [-n N] [--json]
    .venv/bin/python launch_scripts/inspect.py info TOPIC [-v]
    .venv/bin/python launch_scripts/inspect.py hz TOPIC [-w WINDOW] [--wall-time] [--prints N]
    .venv/bin/python launch_scripts/inspect.py first-samples TOPIC [--seconds S]
    .venv/bin/python launch_scripts/inspect.py publish-certificate [--refused] [--scenario NAME]
    .venv/bin/python launch_scripts/inspect.py inject-commands [--agent I] [--count N]
    .venv/bin/python launch_scripts/inspect.py steer --agent I --u X,Y
    .venv/bin/python launch_scripts/inspect.py markers --agents N [--certify --scenario-file F]
    .venv/bin/python launch_scripts/inspect.py params NODE [--set NAME=VALUE]

`list` prints the nodes and the topics with their types (rclpy's graph API: there is no
ros2cli in the wheels). `echo` prints N typed messages of one topic (its type is looked up in
the graph). `info` and `hz` print what `ros2 topic info [-v]` and `ros2 topic hz` print, in
their layout (ros2cli is not in the wheels): the type and the publisher and subscription
counts (-v: every endpoint with its node, GID and QoS), and once a second the average rate
of the messages received (ROS time, or --wall-time) with min, max, std dev and window;
`hz` ends after --prints reports (default: at --timeout). `first-samples` joins a topic late (reliable, transient-local, keep-last 1) and
prints, as JSON, each sample's arrival (seconds after the first) and stamp for S seconds: a
late joiner's first sample must be the newest. `publish-certificate` publishes a formation_msgs/Certificate from rclpy
(reliable, transient-local, published once) and keeps it available until the world reports
a final status:
a certificate from outside the Rust code, for interoperability tests. `inject-commands`
publishes N forged commands of each kind the world must reject (NaN, 1e300, wrong length,
wrong id, a step 10^9 ahead) on agent I's cmd topic and waits until they are acknowledged.
`steer` answers agent I's every new state with a plausible command u (its step, incarnation
and id, finite, in bounds) until the world's final status, and prints how many it published
and how many readers its writer matched (0 against a `--secure` run: the tests of issue 10).
`publish-certificate` prints the matched readers too.
`params` reads a node's parameters as `ros2 param list` and `ros2 param get` do (its
rcl_interfaces services ListParameters and GetParameters: the world and the certifier serve
them with --parameter-services) and prints them as JSON; with --set it also asks the node to
set one (SetParameters) and prints the answer.
`markers` records /formation/markers (visualization_msgs/MarkerArray), every agent's state and
/formation/graph until the world's final status and its final markers, and prints them as
JSON (stamps in nanoseconds); with --certify it first waits until the world publishes them
all, then publishes the certificate itself (run with launch.sh --no-certifier), so nothing
of the run is missed.

Exit status: 0 ok, 1 timeout (the wanted nodes/topics/messages did not show up), 2 usage.
"""

import os
import sys

# This file is named like the standard library's `inspect`, which rclpy imports: drop this
# script's own directory from the module path first so that the standard one is found.
_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != _HERE]

# Fast DDS's shared-memory transport is host-wide (/dev/shm), not scoped by network
# namespace, and useless against RustDDS (UDP only): use UDP alone, so that parallel
# isolated runs cannot meet through shared memory.
os.environ.setdefault("FASTDDS_BUILTIN_TRANSPORTS", "UDPv4")

import argparse  # noqa: E402
import hashlib  # noqa: E402
import importlib  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402

import rclpy  # noqa: E402
from rclpy.duration import Duration  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402


def latched_qos(depth=1):
    return QoSProfile(
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
    )


def clock_qos():
    return QoSProfile(
        reliability=ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.VOLATILE,
        history=HistoryPolicy.KEEP_LAST,
        depth=1,
    )


def tf_qos(depth):
    """/tf as tf2_ros's listener reads it: reliable, volatile (the world's /tf writer is
    volatile, so a transient-local reader would not match it)."""
    return QoSProfile(
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
    )


def echo_qos(topic, count):
    """The reader QoS that matches the world's writer of `topic`."""
    if topic == "/clock":
        return clock_qos()
    if topic == "/tf":
        return tf_qos(max(100, count))
    return latched_qos(depth=max(1, count))


def message_class(type_name):
    """'formation_msgs/msg/AgentState' -> the Python class."""
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def to_plain(msg):
    """A message as plain Python data (fields in definition order)."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {f: to_plain(getattr(msg, f)) for f in msg.get_fields_and_field_types()}
    if isinstance(msg, (list, tuple)) or type(msg).__name__ == "array" or hasattr(msg, "tolist"):
        return [to_plain(x) for x in (msg.tolist() if hasattr(msg, "tolist") else msg)]
    if isinstance(msg, float) and not math.isfinite(msg):
        return str(msg)  # JSON has no NaN/inf
    return msg


def full_node_names(node):
    out = []
    for name, ns in node.get_node_names_and_namespaces():
        out.append((ns.rstrip("/") + "/" + name) if ns != "/" else "/" + name)
    return sorted(set(out))


def spin_for(node, seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=min(0.1, max(0.0, end - time.monotonic())))


def cmd_list(node, args):
    deadline = time.monotonic() + args.timeout
    wanted_nodes = set(args.wait_for or [])
    wanted_topics = set(args.wait_for_topic or [])
    while True:
        nodes = full_node_names(node)
        topics = dict(node.get_topic_names_and_types())
        missing = (wanted_nodes - set(nodes)) | (wanted_topics - set(topics))
        if not missing or time.monotonic() > deadline:
            break
        spin_for(node, 0.2)
    if not missing:
        # Let the topic list settle (discovery is incremental).
        spin_for(node, args.settle)
        nodes = full_node_names(node)
        topics = dict(node.get_topic_names_and_types())
    result = {
        "nodes": nodes,
        "topics": {t: list(types) for t, types in sorted(topics.items())},
        "missing": sorted(missing),
    }
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print("nodes:")
        for n in nodes:
            print(f"  {n}")
        print("topics:")
        for t, types in result["topics"].items():
            print(f"  {t}  [{', '.join(types)}]")
        if missing:
            print(f"missing after {args.timeout} s: {', '.join(sorted(missing))}")
    return 1 if missing else 0


def topic_type(node, topic, deadline):
    """The (first) type of `topic` in the graph, waiting for it until `deadline`; None then."""
    while True:
        types = dict(node.get_topic_names_and_types()).get(topic)
        if types:
            return types[0]
        if time.monotonic() > deadline:
            return None
        spin_for(node, 0.1)


def cmd_echo(node, args):
    deadline = time.monotonic() + args.timeout
    type_name = args.type or topic_type(node, args.topic, deadline)
    if type_name is None:
        print(f"topic {args.topic} not found within {args.timeout} s", file=sys.stderr)
        return 1
    cls = message_class(type_name)
    qos = echo_qos(args.topic, args.count)
    received = []
    node.create_subscription(cls, args.topic, lambda m: received.append(m), qos)
    while len(received) < args.count and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
    plain = [to_plain(m) for m in received[: args.count]]
    if args.json:
        print(json.dumps({"topic": args.topic, "type": type_name, "messages": plain}, indent=2))
    else:
        for m in plain:
            print(f"--- {args.topic} [{type_name}]")
            print(json.dumps(m, indent=2))
    if len(plain) < args.count:
        print(f"only {len(plain)} of {args.count} messages within {args.timeout} s", file=sys.stderr)
        return 1
    return 0


def cmd_info(node, args):
    """`ros2 topic info [-v]`: the topic's type(s), then its publishers and subscriptions
    (with -v each endpoint as rclpy describes it, blank lines between, as ros2cli prints)."""
    deadline = time.monotonic() + args.timeout
    types = None
    while types is None:
        types = dict(node.get_topic_names_and_types()).get(args.topic)
        if types is None and time.monotonic() > deadline:
            print(f"Unknown topic '{args.topic}'", file=sys.stderr)
            return 1
        if types is None:
            spin_for(node, 0.1)
    # Let the endpoint counts settle (discovery is incremental).
    spin_for(node, args.settle)
    end = "\n\n" if args.verbose else "\n"
    print("Type: %s" % (types[0] if len(types) == 1 else types), end=end)
    print("Publisher count: %d" % node.count_publishers(args.topic), end=end)
    if args.verbose:
        for endpoint in node.get_publishers_info_by_topic(args.topic):
            print(endpoint, end=end)
    print("Subscription count: %d" % node.count_subscribers(args.topic), end=end)
    if args.verbose:
        for endpoint in node.get_subscriptions_info_by_topic(args.topic):
            print(endpoint, end=end)
    return 0


class RateWindow:
    """`ros2 topic hz`'s statistics: the gaps between the last `size` arrivals (nanoseconds),
    reported at most once a second of that clock."""

    def __init__(self, size):
        self.size = size
        self.gaps = []
        self.last = None
        self.reported_at = None

    def arrived(self, now_ns):
        if now_ns == 0:  # ROS time not started (or reset): nothing to measure against
            self.gaps, self.last = [], None
            return
        if self.last is None or now_ns < self.last:
            self.gaps, self.last = [], now_ns
            return
        self.gaps.append(now_ns - self.last)
        self.last = now_ns
        if len(self.gaps) > self.size:
            del self.gaps[0]

    def report(self):
        """The report line, or None while there is none due."""
        if not self.gaps:
            return None
        if self.reported_at is None:
            self.reported_at = self.last
            return None
        if self.last < self.reported_at + 1_000_000_000:
            return None
        self.reported_at = self.last
        n = len(self.gaps)
        mean = sum(self.gaps) / n
        rate = 1e9 / mean if mean > 0 else 0.0
        std_dev = math.sqrt(sum((g - mean) ** 2 for g in self.gaps) / n)
        return "average rate: %.3f\n\tmin: %.3fs max: %.3fs std dev: %.5fs window: %s" % (
            rate, min(self.gaps) * 1e-9, max(self.gaps) * 1e-9, std_dev * 1e-9, n)


def cmd_hz(node, args):
    """`ros2 topic hz`: a best-effort reader (the sensor-data QoS, which matches any writer);
    each arrival is timed on ROS time (the node's clock) or, with --wall-time, the system
    clock, and the rate is printed once a second."""
    from rclpy.clock import Clock, ClockType
    from rclpy.qos import qos_profile_sensor_data

    deadline = time.monotonic() + args.timeout
    type_name = topic_type(node, args.topic, deadline)
    if type_name is None:
        print(f"topic {args.topic} not found within {args.timeout} s", file=sys.stderr)
        return 1
    clock = Clock(clock_type=ClockType.SYSTEM_TIME) if args.wall_time else node.get_clock()
    window = RateWindow(args.window)
    node.create_subscription(message_class(type_name), args.topic,
                             lambda _m: window.arrived(clock.now().nanoseconds), qos_profile_sensor_data)
    printed = 0
    while time.monotonic() < deadline and (args.prints is None or printed < args.prints):
        rclpy.spin_once(node, timeout_sec=0.1)
        line = window.report()
        if line is not None:
            print(line, flush=True)
            printed += 1
    if args.prints is not None and printed < args.prints:
        print(f"only {printed} of {args.prints} reports within {args.timeout} s", file=sys.stderr)
        return 1
    return 0


def sample_stamp(msg):
    """Simulation time of a sample in seconds: its header stamp, or its first marker's."""
    header = getattr(msg, "header", None)
    if header is None and getattr(msg, "markers", None):
        header = msg.markers[0].header
    if header is None:
        return None
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def cmd_first_samples(node, args):
    """Joins late, as any ROS tool does (reliable, transient-local, keep-last 1), and records
    each sample's arrival (seconds after the first) with its stamp, for `--seconds` after the
    first arrival: a keep-last-1 writer must hand a late joiner its newest sample first."""
    deadline = time.monotonic() + args.timeout
    type_name = topic_type(node, args.topic, deadline)
    if type_name is None:
        print(f"topic {args.topic} not found within {args.timeout} s", file=sys.stderr)
        return 1
    samples = []
    node.create_subscription(
        message_class(type_name),
        args.topic,
        lambda m: samples.append((time.monotonic(), sample_stamp(m))),
        latched_qos(depth=1),
    )
    while not samples and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    if not samples:
        print(f"no sample of {args.topic} within {args.timeout} s", file=sys.stderr)
        return 1
    end = samples[0][0] + args.seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=max(0.0, min(0.05, end - time.monotonic())))
    first = samples[0][0]
    rows = [[t - first, stamp] for t, stamp in samples if t <= end]
    print(json.dumps({"topic": args.topic, "type": type_name, "samples": rows}))
    return 0


def make_certificate(args):
    from formation_msgs.msg import Certificate

    msg = Certificate()
    msg.header.frame_id = "rclpy"
    msg.scenario = args.scenario
    # The certificate names the file it certifies; nodes ignore one for another scenario.
    if args.scenario_file:
        with open(args.scenario_file, "rb") as f:
            msg.scenario_digest = hashlib.sha256(f.read()).hexdigest()
    msg.certified = not args.refused
    msg.verdict = "refuted" if args.refused else "certified"
    msg.reason = "published by inspect.py (rclpy)" if args.refused else ""
    msg.c_star = float("nan")
    msg.lambda_lower_bound = float("nan")
    msg.lambda_upper_bound = float("nan")
    msg.margin_quantity = ""
    msg.lambda2_lower_bound = float("nan")
    msg.witness_theta = [0.25, -0.5] if args.refused else []
    msg.witness_lambda = -1.0 if args.refused else float("nan")
    msg.solver_status = "external"
    msg.exit_code = 4 if args.refused else 0  # formation_core::Exit::Refuted
    msg.report_json = json.dumps({"source": "rclpy", "certified": msg.certified, "marker": args.marker})
    return msg


def cmd_publish_certificate(node, args):
    from formation_msgs.msg import Certificate, GraphState

    msg = make_certificate(args)
    pub = node.create_publisher(Certificate, "/formation/certificate", latched_qos())
    done = []
    node.create_subscription(
        GraphState,
        "/formation/graph",
        lambda g: done.append(g.status) if g.status >= GraphState.STATUS_FINISHED else None,
        latched_qos(),
    )
    # Published once: transient-local durability hands it to every reader that matches later.
    pub.publish(msg)
    print("published formation_msgs/Certificate on /formation/certificate", file=sys.stderr)
    deadline = time.monotonic() + args.timeout
    matched = 0
    while not done and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
        matched = max(matched, pub.get_subscription_count())
    print(json.dumps({"published": 1, "matched_readers": matched,
                      "world_final_status": done[0] if done else None}))
    return 0 if done else 1


def cmd_steer(node, args):
    """Answers agent I's every new state with a plausible command u (finite, the state's step,
    incarnation and id): what only agent I should publish. Until the world's final status."""
    from formation_msgs.msg import AgentState, ControlInput, RunStatus

    topic = f"/formation/agent_{args.agent}/cmd"
    pub = node.create_publisher(ControlInput, topic, latched_qos())
    seen, latest, published, final = [0], [None], [0], []

    def on_state(s):
        seen[0] += 1
        key = (s.incarnation, s.step)
        if latest[0] is not None and key <= latest[0]:
            return
        latest[0] = key
        msg = ControlInput()
        msg.header = s.header
        msg.step, msg.incarnation, msg.id, msg.u = s.step, s.incarnation, s.id, list(args.u)
        pub.publish(msg)
        published[0] += 1

    node.create_subscription(AgentState, f"/formation/agent_{args.agent}/state", on_state, latched_qos())
    node.create_subscription(
        RunStatus,
        "/formation/status",
        lambda m: final.append(m.status) if m.status >= RunStatus.STATUS_FINISHED else None,
        latched_qos(),
    )
    deadline = time.monotonic() + args.timeout
    matched = 0
    while not final and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
        matched = max(matched, pub.get_subscription_count())
    print(json.dumps({"topic": topic, "states_seen": seen[0], "published": published[0],
                      "matched_readers": matched, "final_status": final[0] if final else None}))
    return 0 if final else 1


# Commands no valid agent sends, one kind each (issue 9): each must be rejected and counted by
# the world, never applied and never the end of the run.
FORGED = {
    "non_finite": lambda agent: (agent, 0, [float("nan"), 0.0]),
    "too_large": lambda agent: (agent, 0, [1e300, 0.0]),
    "wrong_size": lambda agent: (agent, 0, [1.0, 2.0, 3.0]),
    "wrong_id": lambda agent: (agent + 1, 0, [0.0, 0.0]),
    "future_step": lambda agent: (agent, 10**9, [0.0, 0.0]),
}


def cmd_inject_commands(node, args):
    from formation_msgs.msg import ControlInput

    topic = f"/formation/agent_{args.agent}/cmd"
    # Deep enough that no sample is overwritten before the world's reader acknowledged it.
    pub = node.create_publisher(ControlInput, topic, latched_qos(depth=len(FORGED) * args.count))
    deadline = time.monotonic() + args.timeout
    while pub.get_subscription_count() == 0:
        if time.monotonic() > deadline:
            print(f"no reader of {topic} within {args.timeout} s", file=sys.stderr)
            return 1
        spin_for(node, 0.05)
    sent = {}
    for kind, forge in FORGED.items():
        for _ in range(args.count):
            msg = ControlInput()
            msg.header.frame_id = "forged"
            msg.id, msg.step, msg.u = forge(args.agent)
            pub.publish(msg)
        sent[kind] = args.count
    acked = pub.wait_for_all_acked(Duration(seconds=args.timeout))
    print(json.dumps({"topic": topic, "sent": sent, "acked": bool(acked)}))
    return 0 if acked else 1


def stamp_ns(header):
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def plain_marker(m):
    xyz = lambda p: [p.x, p.y, p.z]  # noqa: E731
    return {
        "frame": m.header.frame_id,
        "stamp": stamp_ns(m.header),
        "ns": m.ns,
        "id": m.id,
        "type": m.type,
        "action": m.action,
        "position": xyz(m.pose.position),
        "scale": xyz(m.scale),
        "color": [m.color.r, m.color.g, m.color.b, m.color.a],
        "points": [xyz(p) for p in m.points],
        "text": m.text,
    }


def cmd_markers(node, args):
    from formation_msgs.msg import AgentState, Certificate, GraphState
    from visualization_msgs.msg import MarkerArray

    arrays, states, graphs = [], {i: {} for i in range(1, args.agents + 1)}, []
    deep = latched_qos(depth=100_000)
    node.create_subscription(MarkerArray, "/formation/markers", lambda a: arrays.append(
        [plain_marker(m) for m in a.markers]), deep)
    for i in states:
        node.create_subscription(AgentState, f"/formation/agent_{i}/state", lambda s, i=i: states[i].__setitem__(
            stamp_ns(s.header), list(s.position)), deep)
    node.create_subscription(GraphState, "/formation/graph", lambda g: graphs.append({
        "stamp": stamp_ns(g.header), "status": g.status,
        "edges": [[int(a), int(b)] for a, b in zip(g.edge_i, g.edge_j)]}), deep)
    deadline = time.monotonic() + args.timeout
    topics = ["/formation/markers", "/formation/graph"] + [f"/formation/agent_{i}/state" for i in states]
    while any(node.count_publishers(t) == 0 for t in topics):
        if time.monotonic() > deadline:
            print("the world's publishers did not show up", file=sys.stderr)
            return 1
        spin_for(node, 0.05)
    if args.certify:
        pub = node.create_publisher(Certificate, "/formation/certificate", latched_qos())
        pub.publish(make_certificate(args))

    def final_seen():
        final = [g["stamp"] for g in graphs if g["status"] >= GraphState.STATUS_FINISHED]
        return final and any(a and a[0]["stamp"] == final[0] for a in arrays)

    while not final_seen() and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
    out = {"markers": arrays, "states": {str(i): {str(k): v for k, v in s.items()} for i, s in states.items()},
           "graph": graphs}
    print(json.dumps(out))
    return 0 if final_seen() else 1


def numbers(text):
    """'200,0' -> [200.0, 0.0] (argparse names the flag when this raises)."""
    try:
        return [float(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got '{text}'") from None


def call(node, client, request, deadline):
    """One service call, or None at the deadline."""
    future = client.call_async(request)
    while not future.done() and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
    return future.result() if future.done() else None


def parameter_value(v):
    """rcl_interfaces/msg/ParameterValue as a plain value, by its type."""
    field = {1: "bool_value", 2: "integer_value", 3: "double_value", 4: "string_value",
             5: "byte_array_value", 6: "bool_array_value", 7: "integer_array_value",
             8: "double_array_value", 9: "string_array_value"}.get(v.type)
    return None if field is None else to_plain(getattr(v, field))


def cmd_params(node, args):
    from rcl_interfaces.msg import Parameter, ParameterValue
    from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters
    deadline = time.monotonic() + args.timeout
    lister = node.create_client(ListParameters, f"{args.node}/list_parameters")
    getter = node.create_client(GetParameters, f"{args.node}/get_parameters")
    if not lister.wait_for_service(timeout_sec=args.timeout) or not getter.wait_for_service(
            timeout_sec=max(0.1, deadline - time.monotonic())):
        print(f"params: {args.node} serves no parameters", file=sys.stderr)
        return 1
    listed = call(node, lister, ListParameters.Request(), deadline)
    if listed is None:
        print("params: no answer to ListParameters", file=sys.stderr)
        return 1
    names = list(listed.result.names)
    got = call(node, getter, GetParameters.Request(names=names), deadline)
    if got is None:
        print("params: no answer to GetParameters", file=sys.stderr)
        return 1
    out = {"names": names, "values": {n: parameter_value(v) for n, v in zip(names, got.values)},
           "types": {n: v.type for n, v in zip(names, got.values)}}
    if args.set:
        name, _, text = args.set.partition("=")
        setter = node.create_client(SetParameters, f"{args.node}/set_parameters")
        setter.wait_for_service(timeout_sec=max(0.1, deadline - time.monotonic()))
        value = ParameterValue(type=4, string_value=text)
        answer = call(node, setter, SetParameters.Request(parameters=[Parameter(name=name, value=value)]), deadline)
        out["set"] = None if answer is None else [
            {"successful": r.successful, "reason": r.reason} for r in answer.results]
    print(json.dumps(out))
    return 0


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--timeout", type=float, default=30.0, help="seconds to wait (default 30)")
    sub = p.add_subparsers(dest="command", required=True)
    pl = sub.add_parser("list", help="nodes and topics with their types")
    pl.add_argument("--wait-for", action="append", metavar="NODE", help="wait until this node is seen")
    pl.add_argument("--wait-for-topic", action="append", metavar="TOPIC", help="wait until this topic is seen")
    pl.add_argument("--settle", type=float, default=1.0, help="extra seconds of discovery (default 1)")
    pl.add_argument("--json", action="store_true")
    pe = sub.add_parser("echo", help="print N typed messages of a topic")
    pe.add_argument("topic")
    pe.add_argument("-n", "--count", type=int, default=1)
    pe.add_argument("--type", help="message type, e.g. formation_msgs/msg/AgentState (default: from the graph)")
    pe.add_argument("--json", action="store_true")
    pn = sub.add_parser("info", help="ros2 topic info: type, publisher and subscription counts")
    pn.add_argument("topic")
    pn.add_argument("-v", "--verbose", action="store_true", help="every endpoint: node, GID, QoS")
    pn.add_argument("--settle", type=float, default=1.0, help="seconds of discovery before counting (default 1)")
    ph = sub.add_parser("hz", help="ros2 topic hz: the average rate of a topic, once a second")
    ph.add_argument("topic")
    ph.add_argument("-w", "--window", type=int, default=10000, help="messages in the window (default 10000)")
    ph.add_argument("--wall-time", action="store_true", help="time arrivals on the system clock, not ROS time")
    ph.add_argument("--prints", type=int, help="end after this many reports (default: run until --timeout)")
    pf = sub.add_parser("first-samples", help="join late and record what arrives first (arrival, stamp)")
    pf.add_argument("topic")
    pf.add_argument("--seconds", type=float, default=0.5, help="how long to record after the first sample")
    pc = sub.add_parser("publish-certificate", help="publish a Certificate from rclpy")
    pc.add_argument("--refused", action="store_true")
    pc.add_argument("--scenario", default="external")
    pc.add_argument("--scenario-file", help="the scenario file certified (its SHA-256 goes into the message)")
    pc.add_argument("--marker", default="", help="free text copied into report_json")
    pm = sub.add_parser("markers", help="record the live view with the states and the graph until the run ends")
    pm.add_argument("--agents", type=int, required=True, help="number of agents")
    pm.add_argument("--certify", action="store_true", help="publish the certificate once the world publishes")
    pm.add_argument("--scenario", default="external")
    pm.add_argument("--scenario-file", help="the scenario file certified (with --certify)")
    pm.add_argument("--marker", default="", help="free text copied into report_json")
    pm.add_argument("--refused", action="store_true", help=argparse.SUPPRESS)
    ps = sub.add_parser("steer", help="answer an agent's states with plausible forged commands")
    ps.add_argument("--agent", type=int, default=1)
    ps.add_argument("--u", required=True, type=numbers, help="the command, comma-separated, e.g. 200,0")
    pi = sub.add_parser("inject-commands", help="publish forged commands on an agent's cmd topic")
    pi.add_argument("--agent", type=int, default=1)
    pi.add_argument("--count", type=int, default=10, help="samples of each kind (default 10)")
    pp = sub.add_parser("params", help="ros2 param list/get: a node's parameters as JSON")
    pp.add_argument("node", help="the node's fully qualified name, e.g. /formation/world")
    pp.add_argument("--set", metavar="NAME=VALUE", help="also ask the node to set NAME (a string)")
    args = p.parse_args()
    if args.timeout <= 0 or not math.isfinite(args.timeout):
        p.error("--timeout: must be a positive number")
    if args.command == "echo" and args.count < 1:
        p.error("-n/--count: must be at least 1")
    if args.command == "hz" and args.window < 1:
        p.error("-w/--window: must be at least 1")
    if args.command == "hz" and args.prints is not None and args.prints < 1:
        p.error("--prints: must be at least 1")
    if args.command == "steer" and not all(math.isfinite(x) for x in args.u):
        p.error("--u: expected finite numbers")

    rclpy.init()
    node = Node("inspect", namespace="/formation_tools")
    try:
        code = {
            "list": cmd_list,
            "echo": cmd_echo,
            "info": cmd_info,
            "hz": cmd_hz,
            "first-samples": cmd_first_samples,
            "publish-certificate": cmd_publish_certificate,
            "inject-commands": cmd_inject_commands,
            "steer": cmd_steer,
            "markers": cmd_markers,
            "params": cmd_params,
        }[args.command](node, args)
    except KeyboardInterrupt:
        code = 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    sys.exit(code)


if __name__ == "__main__":
    main()
