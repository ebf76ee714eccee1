#!/usr/bin/env python3
"""Prints, as JSON, what `rosbags` (a reader that shares no code with this project nor with
the `mcap` package) reads of a recording's playback settings: each topic's type, message
count and `offered_qos_profiles` (what `ros2 bag play` offers when it republishes the topic),
and the time range of the messages (log times, nanoseconds since the Unix epoch).

  {"start_ns": N, "end_ns": N,
   "topics": {TOPIC: {"type": "pkg/msg/Name", "count": N,
                      "qos": [{"history": "keep_last", "depth": 1, "reliability": "reliable",
                               "durability": "transient_local", "lifespan_ns": N or null}]}}}

PATH is an MCAP file (launch.sh --record's run.mcap, simulate --mcap's) or a rosbag2
directory (with metadata.yaml, e.g. what `rosbags-convert --dst-storage sqlite3` made of it).

Usage: .venv/bin/python launch_scripts/bag_qos.py PATH
"""
import json
import os
import sys

# This folder holds inspect.py, which would shadow the standard library's inspect module:
# drop the script's folder from the path before importing.
HERE = os.path.dirname(os.path.abspath(__file__))
sys.path = [p for p in sys.path if os.path.abspath(p or ".") != HERE]

from rosbags.rosbag2 import Reader  # noqa: E402

# rmw's RMW_DURATION_INFINITE: a lifespan that never ends.
INFINITE = (9_223_372_036, 854_775_807)


def plain_qos(q):
    lifespan = (q.lifespan.sec, q.lifespan.nsec)
    return {
        "history": q.history.name.lower(),
        "depth": q.depth,
        "reliability": q.reliability.name.lower(),
        "durability": q.durability.name.lower(),
        "lifespan_ns": None if lifespan == INFINITE else lifespan[0] * 1_000_000_000 + lifespan[1],
    }


def main(path):
    with Reader(path) as reader:
        topics = {}
        for c in reader.connections:
            entry = topics.setdefault(c.topic, {"type": c.msgtype, "count": 0, "qos": []})
            entry["count"] += c.msgcount
            entry["qos"] += [plain_qos(q) for q in c.ext.offered_qos_profiles]
        out = {"start_ns": reader.start_time, "end_ns": reader.end_time, "topics": topics}
    json.dump(out, sys.stdout)
    print()


if __name__ == "__main__":
    if len(sys.argv) != 2:
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    main(sys.argv[1])
