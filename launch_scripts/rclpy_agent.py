#!/usr/bin/env python3
"""One agent of the formation as a plain rclpy node: the peer of `agent_node` (issue 11).

The same agent protocol as agent_node (agent/src/node.rs), written the way a Python
ROS 2 user would write it, for the benchmark that compares the Rust agents with it
(launch_scripts/bench_runtime.sh) and for `launch.sh --rclpy-agents`:

- subscribes to its own state and neighbour set (published by the world), to
  /formation/certificate and /formation/status, and to the state topics of the agents in its
  neighbour set's prefetch list, following that list as it changes;
- no command before a certificate for this scenario with `certified = true` (unless
  --allow-uncertified); a refusal ends the agent;
- lockstep: u_i(k) of (16) once its own state, its neighbour set and every neighbour's state
  of step k are in; realtime: on every new own state, from the latest neighbour states;
- samples are ordered by (incarnation, step); older ones and malformed ones are ignored.

The design data (radii, mu_1, mu_2 of Remark 2, tau, E^f, the scenario digest, the exit
codes) come from `world_node info --scenario FILE --design` (JSON), so nothing of the
scenario format or of Remark 2 is re-implemented here. `control_input` evaluates (16) with
the same floating-point operations in the same order as formation_agent::control_input, so in
lockstep these agents drive the world to the same bits as the Rust ones.

Usage (venv of launch_scripts/setup_venv.sh, in the system's network namespace and domain):

    .venv/bin/python launch_scripts/rclpy_agent.py --design DESIGN.json --id I
        [--mode lockstep|realtime] [--allow-uncertified] [--idle-timeout S]
        [--certificate-timeout S]

Exit status: the system's table (`world_node exit-codes`): 0 the world finished, 2 bad
input, 4 refuted, 5 lost (aborted run, timeout), 6 inconclusive, 130/143 on SIGINT/SIGTERM.
"""

import os
import sys

# This folder holds inspect.py, named like the standard library's `inspect` that rclpy
# imports: drop it from the module path (as inspect.py itself does).
_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != _HERE]

# As in inspect.py: UDP only (Fast DDS's shared memory crosses network namespaces).
os.environ.setdefault("FASTDDS_BUILTIN_TRANSPORTS", "UDPv4")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import signal  # noqa: E402
import time  # noqa: E402

import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402

from formation_msgs.msg import (  # noqa: E402
    AgentState,
    Certificate,
    ControlInput,
    NeighborSet,
    RunStatus,
)

# The QoS of the per-step topics, as formation_ros::qos::state(): reliable, transient-local,
# keep-last 1 (a new subscription gets the latest sample at once).
STATE_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
)


def psi_e_gradient_factor(s, r_hat, mu1):
    """formation_agent::barrier::psi_e_gradient_factor (13), same operations."""
    a = r_hat + r_hat * r_hat / mu1
    return (2.0 * a - s) / ((a - s) * (a - s))


def psi_c_gradient_factor(d, t, d_s, mu2):
    """formation_agent::barrier::psi_c_gradient_factor (14), same operations."""
    b = (d_s - t) * (d_s - t) / mu2 - d_s
    return (d - t) * (d + 2.0 * b + t) / ((d + b) * (d + b)) / d


def control_input(p, x, v, tau, neighbors):
    """u_i of (16), as formation_agent::control_input: `neighbors` are (x_j, v_j, tau_j, G_ij,
    formation) in ascending id order; every sum in the Rust order, so the bits agree."""
    n = len(x)
    u = [0.0] * n
    for xj, vj, tauj, w, formation in neighbors:
        x2 = y2 = t2 = 0.0
        for k in range(n):
            dx = x[k] - xj[k]
            dtau = tau[k] - tauj[k]
            dy = dx - dtau
            x2 += dx * dx
            y2 += dy * dy
            t2 += dtau * dtau
        d, t = math.sqrt(x2), math.sqrt(t2)
        ky = w
        if formation:
            ky += psi_e_gradient_factor(math.sqrt(y2), p["r_s"] - t, p["mu1"])
        kx = psi_c_gradient_factor(d, t, p["d_s"], p["mu2"]) if d < p["r_z"] else 0.0
        for k in range(n):
            dx = x[k] - xj[k]
            dy = dx - (tau[k] - tauj[k])
            rho = v[k] - vj[k]
            u[k] -= ky * dy + kx * dx + w * rho
    return u


def stamp(msg):
    return (msg.incarnation, msg.step)


class Agent(Node):
    def __init__(self, design, me, args):
        super().__init__(f"agent_{me}", namespace="/formation")
        self.p, self.me, self.args = design, me, args
        self.dim = design["dimension"]
        self.exit_codes = design["exit_codes"]
        self.formation = {tuple(e) for e in design["formation_edges"]}
        self.certified = args.allow_uncertified
        self.own = None
        self.neighbors = None
        self.others = {}  # j (1-based) -> [subscription, latest state or None]
        self.last_sent = None
        self.sent = 0
        self.outcome = None
        self.last_progress = time.monotonic()
        ns = f"/formation/agent_{me}"
        self.cmd = self.create_publisher(ControlInput, f"{ns}/cmd", STATE_QOS)
        self.create_subscription(AgentState, f"{ns}/state", self.on_own_state, STATE_QOS)
        self.create_subscription(NeighborSet, f"{ns}/neighbors", self.on_neighbor_set, STATE_QOS)
        self.create_subscription(Certificate, "/formation/certificate", self.on_certificate, STATE_QOS)
        self.create_subscription(RunStatus, "/formation/status", self.on_status, STATE_QOS)
        self.create_timer(0.5, self.check_timeout)

    def log(self, text):
        print(f"agent {self.me} (rclpy): {text}", file=sys.stderr, flush=True)

    def finish(self, name, text):
        if self.outcome is None:
            self.log(text)
            self.outcome = self.exit_codes[name]

    def valid_state(self, s, j):
        return (
            s.id == j
            and len(s.position) == self.dim
            and len(s.velocity) == self.dim
            and all(math.isfinite(c) for c in (*s.position, *s.velocity))
        )

    def on_own_state(self, s):
        if not self.valid_state(s, self.me):
            self.log(f"ignored a malformed state of agent {s.id}")
        elif self.own is None or stamp(s) >= stamp(self.own):
            self.own = s
            self.last_progress = time.monotonic()
            self.maybe_publish()

    def on_neighbor_state(self, j, s):
        slot = self.others.get(j)
        if slot is None:
            return
        if not self.valid_state(s, j):
            self.log(f"ignored a malformed state of agent {s.id}")
        elif slot[1] is None or stamp(s) >= stamp(slot[1]):
            slot[1] = s
            self.maybe_publish()

    def on_neighbor_set(self, m):
        if m.id != self.me or len(m.weights) != len(m.neighbors) or not set(m.neighbors) <= set(m.prefetch):
            self.log(f"ignored a malformed neighbour set (id {m.id})")
            return
        if self.neighbors is not None and stamp(m) < stamp(self.neighbors):
            return
        self.neighbors = m
        self.follow_prefetch(set(m.prefetch))
        self.maybe_publish()

    def follow_prefetch(self, want):
        for j in [j for j in self.others if j not in want]:
            self.destroy_subscription(self.others.pop(j)[0])
        for j in sorted(want - self.others.keys()):
            topic = f"/formation/agent_{j}/state"
            sub = self.create_subscription(
                AgentState, topic, lambda s, j=j: self.on_neighbor_state(j, s), STATE_QOS
            )
            self.others[j] = [sub, None]

    def on_certificate(self, c):
        if c.scenario_digest != self.p["digest"]:
            self.log(f"ignored a certificate for '{c.scenario}' (another scenario digest)")
        elif c.certified:
            if not self.certified:
                self.log(f"certificate received ({c.verdict}), control enabled")
            self.certified = True
            self.maybe_publish()
        elif not self.args.allow_uncertified:
            self.finish(refusal(c.verdict), f"certificate REFUSED ({c.verdict}): {c.reason}")

    def on_status(self, g):
        if g.status == RunStatus.STATUS_FINISHED:
            self.finish("EXIT_OK", f"the world finished at step {g.step}; {self.sent} commands sent")
        elif g.status == RunStatus.STATUS_ABORTED:
            self.finish("EXIT_LOST", f"the world aborted the run at step {g.step}: {g.reason}")
        elif g.status == RunStatus.STATUS_REFUSED and not self.args.allow_uncertified:
            self.finish(refusal(g.verdict), f"the world reports the refusal: {g.reason}")

    def check_timeout(self):
        limit = self.args.idle_timeout if self.certified else self.args.certificate_timeout
        if time.monotonic() - self.last_progress > limit:
            self.finish("EXIT_LOST", f"LOST: nothing new for {limit} s")

    def maybe_publish(self):
        """Publishes u_i once the data of a new step is complete (lockstep: all of step k)."""
        own, nset = self.own, self.neighbors
        if not self.certified or self.outcome is not None or own is None or nset is None:
            return
        k = stamp(own)
        lockstep = self.args.mode == "lockstep"
        if (self.last_sent is not None and self.last_sent >= k) or (lockstep and stamp(nset) != k):
            return
        offsets = self.p["offsets"]
        neighbors = []
        for j, w in zip(nset.neighbors, nset.weights):
            s = self.others.get(j, (None, None))[1]
            if s is None or (lockstep and stamp(s) != k):
                return
            key = (min(j, self.me), max(j, self.me))
            neighbors.append((s.position, s.velocity, offsets[j - 1], w, key in self.formation))
        u = control_input(self.p, own.position, own.velocity, offsets[self.me - 1], neighbors)
        msg = ControlInput(step=own.step, incarnation=own.incarnation, id=self.me, u=u)
        msg.header.stamp = own.header.stamp
        msg.header.frame_id = "world"
        self.cmd.publish(msg)
        self.last_sent = k
        self.sent += 1


def refusal(verdict):
    return "EXIT_REFUTED" if verdict == "refuted" else "EXIT_INCONCLUSIVE"


def positive(text):
    x = float(text)
    if not (math.isfinite(x) and x > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text}")
    return x


def main():
    ap = argparse.ArgumentParser(description="One agent of the formation as a plain rclpy node")
    ap.add_argument("--design", required=True, help="world_node info --scenario FILE --design")
    ap.add_argument("--id", type=int, required=True, help="agent id, 1-based")
    ap.add_argument("--mode", choices=["lockstep", "realtime"], default="lockstep")
    ap.add_argument("--allow-uncertified", action="store_true")
    ap.add_argument("--idle-timeout", type=positive, default=60.0)
    ap.add_argument("--certificate-timeout", type=positive, default=900.0)
    args = ap.parse_args()
    try:
        with open(args.design) as f:
            design = json.load(f)
        n = design["n_agents"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        print(f"error: --design: {args.design}: {e}", file=sys.stderr)
        return 2
    if not 1 <= args.id <= n:
        print(f"error: --id: {args.id} is not an agent of the scenario (1..={n})", file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, lambda *_: leave(design["exit_codes"]["EXIT_SIGTERM"]))
    rclpy.init()
    agent = Agent(design, args.id, args)
    executor = SingleThreadedExecutor()
    executor.add_node(agent)
    try:
        while agent.outcome is None:
            executor.spin_once(timeout_sec=0.5)
    except KeyboardInterrupt:
        leave(design["exit_codes"]["EXIT_SIGINT"])
    leave(agent.outcome)


def leave(code):
    """Ends the process with `code` at once, without deleting the node's DDS endpoints.

    Deleting a reader can deadlock in Fast DDS 2.14 (the Jazzy wheels' RMW): the deleting
    thread waits in ResourceEvent::unregister_timer for the event thread, which is in a timer
    callback (a remote participant's removal, a heartbeat) that needs a mutex the deleting
    thread holds (open upstream: Fast-DDS issues 6193, 6502). The main thread never returns to
    Python, so SIGTERM is ignored too, until SIGKILL. Seen once in CI: an agent that had the
    world's final status (its subscriptions were gone) still there 15 s later. Nothing is left
    to send when an agent leaves; the others notice its end by the lease, as after a crash.
    See docs/decisions.md."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    sys.exit(main())
