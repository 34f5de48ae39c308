"""Decodes flystand CDR payloads with two independent ROS 2 decoders, for msgs/tests/peers.rs.

Each decoder is given only the rosbag2 `ros2msg` definition text (as a bag schema carries it):
  mcap_ros2  (mcap-ros2-support's dynamic decoder, what Foxglove-style tools use);
  rosbags    (its type store filled from the same definition text).
stdin: JSON list of {"type_name", "definition", "cdr_hex", "expected"}.
stdout: JSON {type_name: {"mcap_ros2": "ok" | problem, "rosbags": "ok" | problem}}.
"""

import dataclasses
import json
import sys

import numpy
from mcap_ros2._dynamic import generate_dynamic
from rosbags.typesys import Stores, get_typestore, get_types_from_msg


def is_field(name):
    # Skip class constants (UPPER_CASE), dunder attributes and rosidl's empty-message placeholder.
    return not name.startswith("_") and not name.isupper() \
        and name != "structure_needs_at_least_one_member"


def plain(v):
    if isinstance(v, (bytes, bytearray)):
        return list(v)
    if isinstance(v, numpy.ndarray):
        return v.tolist()
    if isinstance(v, numpy.generic):
        return v.item()
    if isinstance(v, (list, tuple)):
        return [plain(x) for x in v]
    if dataclasses.is_dataclass(v):
        return {f.name: plain(getattr(v, f.name)) for f in dataclasses.fields(v) if is_field(f.name)}
    if hasattr(v, "__slots__"):
        return {k: plain(getattr(v, k)) for k in v.__slots__ if is_field(k)}
    return v


def check(expected, got):
    if expected == got:
        return "ok"
    return f"expected {json.dumps(expected)[:400]}, got {json.dumps(got, default=str)[:400]}"


def main() -> None:
    out = {}
    for item in json.load(sys.stdin):
        name, text = item["type_name"], item["definition"]
        data = bytes.fromhex(item["cdr_hex"])
        res = {}
        try:
            res["mcap_ros2"] = check(item["expected"], plain(generate_dynamic(name, text)[name](data)))
        except Exception as exc:  # noqa: BLE001 - report any decoder failure
            res["mcap_ros2"] = f"error: {exc!r}"
        try:
            store = get_typestore(Stores.EMPTY)
            store.register(get_types_from_msg(text, name))
            res["rosbags"] = check(item["expected"], plain(store.deserialize_cdr(data, name)))
        except Exception as exc:  # noqa: BLE001
            res["rosbags"] = f"error: {exc!r}"
        out[name] = res
    json.dump(out, sys.stdout, indent=1)


if __name__ == "__main__":
    main()
