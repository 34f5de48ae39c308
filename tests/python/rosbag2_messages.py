#!/usr/bin/env python3
"""One topic's messages of a rosbag2 bag as rosbags decodes them (software nobody here wrote).

  rosbag2_messages.py BAG TOPIC
prints one JSON object {"topic": ..., "type": ..., "messages": [{field: value, ...}, ...]} in the
bag's order. Types the bag carries no definition of (sqlite3 bags before Iron) come from rosbags'
own ROS 2 Humble type store. The storage files are read themselves (rosbags matches a directory's
files to metadata.yaml's topics by their QoS text, which rosbag2's hand-edited test bags do not
repeat exactly: through the directory it yields no message of them), except for a compressed bag
(metadata.yaml's ``compression_mode``), which rosbags decompresses only through its directory.
"""

import json
import sys
from pathlib import Path


def plain(msg):
    """A decoded message as JSON-able values (nested messages as objects)."""
    if hasattr(msg, "__dataclass_fields__"):
        return {k: plain(getattr(msg, k)) for k in msg.__dataclass_fields__ if k != "__msgtype__"}
    if isinstance(msg, (list, tuple)):
        return [plain(v) for v in msg]
    if hasattr(msg, "tolist"):
        return msg.tolist()
    return msg


def main() -> None:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    bag, topic = Path(sys.argv[1]), sys.argv[2]
    files = sorted(p for p in bag.iterdir() if p.suffix in (".mcap", ".db3")) if bag.is_dir() else [bag]
    meta = bag / "metadata.yaml"
    if meta.is_file() and any(f"compression_mode: {m}" in meta.read_text() for m in ("file", "message")):
        files = [bag]
    out = {"topic": topic, "type": "", "messages": []}
    store = get_typestore(Stores.ROS2_HUMBLE)
    for path in files:
        with AnyReader([path], default_typestore=store) as reader:
            conns = [c for c in reader.connections if c.topic == topic]
            out["type"] = out["type"] or (conns[0].msgtype if conns else "")
            for conn, _, raw in reader.messages(connections=conns):
                out["messages"].append(plain(reader.deserialize(raw, conn.msgtype)))
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main()
