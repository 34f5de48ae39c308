#!/usr/bin/env python3
"""Eclipse Cyclone DDS peer of the running flystand node set (tests/stand_interop.rs runs it).

Uses the ROS 2 types of ``cyclone_types.py`` (exactly ROS 2's DDS names, ``rt/fly/wing_angle``,
``sensor_msgs::msg::dds_::JointState_``; ``@final`` = XCDR1, as ROS 2's RMWs use), then:

1. receives and decodes /fly/wing_angle (sensor_msgs/JointState), /fly/body_torque
   (geometry_msgs/WrenchStamped) and /fly/stroke (fly_msgs/StrokeEstimate);
2. publishes one torque setpoint on /fly/torque_setpoint (geometry_msgs/Vector3Stamped) once the
   controller's reader is matched;
3. keeps receiving strokes for a while after it.

Prints one JSON object on the last line of stdout with what it saw; the Rust test judges it.
"""

import argparse
import json
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from cyclone_types import (  # noqa: E402  (the shared ROS 2 IDL types of the Cyclone peers)
    Header,
    JointState,
    StrokeEstimate,
    Time,
    Vector3,
    Vector3Stamped,
    WrenchStamped,
    qos,
)
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402


def stamp_s(h):
    return h.stamp.sec + h.stamp.nanosec * 1e-9


def mean(xs):
    return sum(xs) / len(xs) if xs else float("nan")


def finite(x):
    return x if math.isfinite(x) else None


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--ns", default="/fly")
    ap.add_argument("--yaw-nm", type=float, default=1e-6, help="yaw setpoint to publish [N m]")
    ap.add_argument("--pitch-nm", type=float, default=0.0, help="pitch setpoint [N m]")
    ap.add_argument("--angles", type=int, default=2000, help="wing angles to receive first")
    ap.add_argument("--torques", type=int, default=1000, help="body torques to receive first")
    ap.add_argument("--strokes", type=int, default=40, help="strokes to receive before the setpoint")
    ap.add_argument("--strokes-after", type=int, default=60, help="strokes after the setpoint")
    ap.add_argument("--timeout-s", type=float, default=60.0)
    a = ap.parse_args()

    ns = a.ns.rstrip("/")
    dp = DomainParticipant(a.domain)

    r_angle = DataReader(dp, Topic(dp, f"rt{ns}/wing_angle", JointState), qos=qos(1000))
    r_torque = DataReader(dp, Topic(dp, f"rt{ns}/body_torque", WrenchStamped), qos=qos(1000))
    r_stroke = DataReader(dp, Topic(dp, f"rt{ns}/stroke", StrokeEstimate), qos=qos(1000))
    w_sp = DataWriter(dp, Topic(dp, f"rt{ns}/torque_setpoint", Vector3Stamped), qos=qos(20))

    angles, torques, strokes, strokes_after = [], [], [], []
    deadline = time.monotonic() + a.timeout_s
    published = None
    out = {"ok": False}

    def drain():
        got = 0
        for s in r_angle.take(N=1000):
            angles.append(s)
            got += 1
        for s in r_torque.take(N=1000):
            torques.append(s)
            got += 1
        for s in r_stroke.take(N=1000):
            (strokes if published is None else strokes_after).append((time.monotonic(), s))
            got += 1
        return got

    while time.monotonic() < deadline:
        if drain() == 0:
            time.sleep(0.002)
        if published is None:
            if (
                len(angles) >= a.angles
                and len(torques) >= a.torques
                and len(strokes) >= a.strokes
                and len(w_sp.get_matched_subscriptions()) >= 1
            ):
                now = time.time()
                msg = Vector3Stamped(
                    Header(Time(int(now), int((now % 1) * 1e9)), "body"),
                    Vector3(0.0, a.pitch_nm, a.yaw_nm),
                )
                w_sp.write(msg)
                published = time.monotonic()
                print(f"published setpoint yaw {a.yaw_nm} pitch {a.pitch_nm}", flush=True)
        elif len(strokes_after) >= a.strokes_after:
            out["ok"] = True
            break

    # Summaries of what was decoded.
    last = angles[-400:]  # the last 0.2 s at 2 kHz: more than one 80 Hz stroke
    names = list(angles[-1].name) if angles else []
    per_joint = {}
    for k, n in enumerate(names):
        pos = [m.position[k] for m in last if len(m.position) == len(names)]
        vel = [m.velocity[k] for m in last if len(m.velocity) == len(names)]
        per_joint[n] = {
            "min_rad": min(pos) if pos else None,
            "max_rad": max(pos) if pos else None,
            "max_abs_velocity_rad_s": max(abs(v) for v in vel) if vel else None,
        }
    tq = torques[-500:]
    stamps = [stamp_s(m.header) for m in angles]
    out.update(
        {
            "published": published is not None,
            "angles": len(angles),
            "angle_names": names,
            "angle_frame": angles[-1].header.frame_id if angles else None,
            "angle_stamps_increasing": all(b > a_ for a_, b in zip(stamps, stamps[1:])),
            "joints": per_joint,
            "torques": len(torques),
            "torque_frame": tq[-1].header.frame_id if tq else None,
            "torque_yaw_mean_nm": finite(mean([m.wrench.torque.z for m in tq])),
            "torque_pitch_mean_nm": finite(mean([m.wrench.torque.y for m in tq])),
            "torque_abs_max_nm": max(
                (max(abs(m.wrench.torque.z), abs(m.wrench.torque.y)) for m in tq), default=None
            ),
            "lift_mean_n": finite(mean([m.wrench.force.x for m in tq])),
            "strokes": len(strokes),
            "stroke_valid": sum(1 for _, s in strokes if s.valid),
            "stroke_frequency_hz": finite(mean([s.frequency_hz for _, s in strokes[-10:]])),
            "stroke_left_total_rad": finite(mean([s.left.total_rad for _, s in strokes[-10:]])),
            "stroke_right_total_rad": finite(mean([s.right.total_rad for _, s in strokes[-10:]])),
            "yaw_before_nm": finite(mean([s.torque_yaw_nm for _, s in strokes[-10:]])),
            "strokes_after": len(strokes_after),
            "yaw_after_nm": finite(mean([s.torque_yaw_nm for _, s in strokes_after[-10:]])),
            "pitch_after_nm": finite(mean([s.torque_pitch_nm for _, s in strokes_after[-10:]])),
            "yaw_after_series_nm": [s.torque_yaw_nm for _, s in strokes_after],
        }
    )
    print(json.dumps(out), flush=True)
    return 0 if out["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
