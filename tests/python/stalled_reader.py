#!/usr/bin/env python3
"""An independent reliable reader (Eclipse Cyclone DDS) of /fly/wing_angle and /fly/body_torque
that a test freezes with SIGSTOP (tests/stand_stalled_reader.rs, nodes/common/tests/).

Reads both topics reliable, volatile, keep-last ``--depth`` (``cyclone_types.qos``) and prints,
every 0.1 s, one JSON line with the monotonic time and, per topic, the cumulative count received,
the header stamps of the first and the last one [s], the matched writers and Cyclone's SAMPLE_LOST count. The test computes rates from these lines; the process exits after
``--timeout-s`` or on SIGTERM.
"""

import argparse
import json
import os
import signal
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from cyclone_types import JointState, WrenchStamped, qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--ns", default="/fly")
    ap.add_argument("--depth", type=int, default=1000, help="reader history depth")
    ap.add_argument("--timeout-s", type=float, default=120.0)
    a = ap.parse_args()
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))

    ns = a.ns.rstrip("/")
    dp = DomainParticipant(a.domain)
    readers = {
        "wing_angle": DataReader(dp, Topic(dp, f"rt{ns}/wing_angle", JointState), qos=qos(a.depth)),
        "body_torque": DataReader(
            dp, Topic(dp, f"rt{ns}/body_torque", WrenchStamped), qos=qos(a.depth)
        ),
    }
    got = {k: 0 for k in readers}
    last_stamp = {k: None for k in readers}
    first_stamp = {k: None for k in readers}
    deadline = time.monotonic() + a.timeout_s
    next_line = time.monotonic()
    while time.monotonic() < deadline:
        idle = True
        for k, r in readers.items():
            samples = r.take(N=1000)
            got[k] += len(samples)
            if samples:
                if first_stamp[k] is None:
                    h = samples[0].header
                    first_stamp[k] = h.stamp.sec + h.stamp.nanosec * 1e-9
                h = samples[-1].header
                last_stamp[k] = h.stamp.sec + h.stamp.nanosec * 1e-9
            idle = idle and not samples
        if idle:
            time.sleep(0.002)
        now = time.monotonic()
        if now >= next_line:
            next_line = now + 0.1
            line = {"t": now}
            for k, r in readers.items():
                line[k] = got[k]
                line[k + "_stamp"] = last_stamp[k]
                line[k + "_first_stamp"] = first_stamp[k]
                line[k + "_lost"] = r.get_sample_lost_status().total_count
                line[k + "_writers"] = r.get_subscription_matched_status().current_count
            print(json.dumps(line), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
