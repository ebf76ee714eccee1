#!/usr/bin/env python3
"""Reads a run's MCAP recording (launch.sh --record) with the standard Python readers
(`mcap` and `mcap-ros2-support`, which decode each message from the ros2msg schema stored in
the file, not from any package of this project) and prints what it holds as JSON:

  {"profile": "ros2",
   "topics": {TOPIC: {"schema": "formation_msgs/msg/AgentState", "encoding": "cdr", "count": N}},
   "states": {"1": [[step, [position], [velocity]], ...], ...},
   "commands": {"1": [[step, [u]], ...], ...},
   "status": [[step, status], ...], "graph": [[step, status, n_edges], ...],
   "certificates": [certified, ...], "clock": [nanoseconds, ...]}

Usage: .venv/bin/python launch_scripts/read_mcap.py OUT/run.mcap
"""
import json
import os
import re
import sys

# This folder holds inspect.py, which would shadow the standard library's inspect module
# (dataclasses imports it): drop the script's folder from the path before importing.
HERE = os.path.dirname(os.path.abspath(__file__))
sys.path = [p for p in sys.path if os.path.abspath(p or ".") != HERE]

from mcap.reader import make_reader  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402

AGENT_TOPIC = re.compile(r"^/formation/agent_(\d+)/(state|cmd)$")


def main(path):
    out = {"topics": {}, "states": {}, "commands": {}, "status": [], "graph": [],
           "certificates": [], "clock": []}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        out["profile"] = reader.get_header().profile
        for schema, channel, _message, msg in reader.iter_decoded_messages():
            entry = out["topics"].setdefault(channel.topic, {
                "schema": schema.name, "encoding": channel.message_encoding, "count": 0})
            entry["count"] += 1
            agent = AGENT_TOPIC.match(channel.topic)
            if agent and agent.group(2) == "state":
                out["states"].setdefault(agent.group(1), []).append(
                    [msg.step, list(msg.position), list(msg.velocity)])
            elif agent:
                out["commands"].setdefault(agent.group(1), []).append([msg.step, list(msg.u)])
            elif channel.topic == "/formation/status":
                out["status"].append([msg.step, msg.status])
            elif channel.topic == "/formation/graph":
                out["graph"].append([msg.step, msg.status, len(msg.edge_i)])
            elif channel.topic == "/formation/certificate":
                out["certificates"].append(msg.certified)
            elif channel.topic == "/clock":
                out["clock"].append(msg.clock.sec * 1_000_000_000 + msg.clock.nanosec)
    json.dump(out, sys.stdout)
    print()


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
