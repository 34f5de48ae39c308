#!/usr/bin/env python3
"""A reusable Eclipse Cyclone DDS peer for flystand's interop tests (fly_node's cyclone_interop.rs).

Types are declared with exactly ROS 2's DDS names (``sensor_msgs::msg::dds_::JointState_``) and
``@final`` (XCDR1, what ROS 2's RMWs and rustdds use); topics are raw DDS names (``rt/fly/wing_angle``).

  recv --topic rt/fly/wing_angle --type JointState --count 5 --timeout 20
      prints {"mode": "recv", "received": n, "samples": [...], "matched_writers": k}
  send --topic rt/fly/torque_setpoint --type Vector3Stamped --value '{"vector": {"z": 1e-6}}'
       --count 20 --rate 20 --wait-match 20
      prints {"mode": "send", "sent": n, "matched_readers": k}

QoS: reliable, volatile, keep-last --depth (default 200), as the flystand topic table.
Output: one JSON object on the last line of stdout; exit code 0 unless the count was not reached.
"""

import argparse
import dataclasses
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402

from cyclone_types import TYPES, make, qos  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("mode", choices=["recv", "send"])
    ap.add_argument("--topic", required=True, help="DDS topic name, e.g. rt/fly/wing_angle")
    ap.add_argument("--type", required=True, choices=sorted(TYPES))
    ap.add_argument("--count", type=int, default=1)
    ap.add_argument("--timeout", type=float, default=20.0, help="seconds for the whole run")
    ap.add_argument("--depth", type=int, default=200)
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--value", default="{}", help="send: JSON value, missing fields zero")
    ap.add_argument("--rate", type=float, default=20.0, help="send: messages per second")
    ap.add_argument("--wait-match", type=float, default=20.0, help="send: seconds to wait for a reader")
    a = ap.parse_args()

    cls = TYPES[a.type]
    dp = DomainParticipant(a.domain)
    topic = Topic(dp, a.topic, cls)
    deadline = time.monotonic() + a.timeout
    if a.mode == "recv":
        reader = DataReader(dp, topic, qos=qos(a.depth))
        samples = []
        while len(samples) < a.count and time.monotonic() < deadline:
            for s in reader.take(N=a.count - len(samples)):
                if isinstance(s, cls):
                    samples.append(dataclasses.asdict(s))
            time.sleep(0.005)
        out = {
            "mode": "recv",
            "topic": a.topic,
            "type": a.type,
            "received": len(samples),
            "matched_writers": reader.get_subscription_matched_status().current_count,
            "samples": samples,
        }
        ok = len(samples) >= a.count
    else:
        writer = DataWriter(dp, topic, qos=qos(a.depth))
        msg = make(cls, json.loads(a.value))
        match_deadline = min(deadline, time.monotonic() + a.wait_match)
        while writer.get_publication_matched_status().current_count == 0:
            if time.monotonic() > match_deadline:
                break
            time.sleep(0.01)
        time.sleep(0.2)  # the matched reader also needs to have matched us (SEDP both ways)
        sent = 0
        while sent < a.count and time.monotonic() < deadline:
            writer.write(msg)
            sent += 1
            time.sleep(1.0 / a.rate)
        time.sleep(0.5)  # let reliable retransmissions finish before the writer goes away
        out = {
            "mode": "send",
            "topic": a.topic,
            "type": a.type,
            "sent": sent,
            "matched_readers": writer.get_publication_matched_status().current_count,
        }
        ok = sent >= a.count and out["matched_readers"] > 0
    print(json.dumps(out))
    sys.stdout.flush()
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
