#!/usr/bin/env python3
"""Lists, as Eclipse Cyclone DDS discovers them, the writers and readers of one DDS topic with
their type names (flystand's tests/clock_type.rs: every endpoint of rt/clock must carry
rosgraph_msgs::msg::dds_::Clock_).

  dds_endpoints.py --domain 3 --topic rt/clock --min-writers 1 --min-readers 5 --timeout 30

Waits until at least the given numbers of writers and readers are discovered (or the timeout),
then waits --settle seconds more for late endpoints and prints one JSON object:
  {"topic": "rt/clock", "writers": ["rosgraph_msgs::msg::dds_::Clock_", ...], "readers": [...]}
Exit code 0 if the minimum counts were reached, 1 otherwise.
"""

import argparse
import json
import time

from cyclonedds.builtin import (
    BuiltinDataReader,
    BuiltinTopicDcpsPublication,
    BuiltinTopicDcpsSubscription,
)
from cyclonedds.domain import DomainParticipant


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--topic", required=True, help="DDS topic name, e.g. rt/clock")
    ap.add_argument("--min-writers", type=int, default=1)
    ap.add_argument("--min-readers", type=int, default=1)
    ap.add_argument("--timeout", type=float, default=30.0)
    ap.add_argument("--settle", type=float, default=1.0)
    a = ap.parse_args()

    dp = DomainParticipant(a.domain)
    pubs = BuiltinDataReader(dp, BuiltinTopicDcpsPublication)
    subs = BuiltinDataReader(dp, BuiltinTopicDcpsSubscription)
    writers, readers = {}, {}
    deadline = time.monotonic() + a.timeout
    settle_until = None
    while time.monotonic() < deadline:
        for s in pubs.take(N=100):
            if s.topic_name == a.topic:
                writers[str(s.key)] = s.type_name
        for s in subs.take(N=100):
            if s.topic_name == a.topic:
                readers[str(s.key)] = s.type_name
        if settle_until is None and len(writers) >= a.min_writers and len(readers) >= a.min_readers:
            settle_until = time.monotonic() + a.settle
        if settle_until is not None and time.monotonic() >= settle_until:
            break
        time.sleep(0.05)
    ok = len(writers) >= a.min_writers and len(readers) >= a.min_readers
    print(json.dumps({"topic": a.topic, "writers": sorted(writers.values()),
                      "readers": sorted(readers.values())}))
    raise SystemExit(0 if ok else 1)


if __name__ == "__main__":
    main()
