#!/usr/bin/env python3
"""Independent readers of flystand bags (software nobody here wrote).

For every bag directory given, opens it with
  1. rosbags' rosbag2 directory Reader (metadata.yaml + MCAP), deserializing every message with a
     typestore built from the bag's own definitions,
  2. rosbags' AnyReader (deserializes every message),
  3. mcap + mcap-ros2-support (decodes every message of every file), checking the ros2 profile,
     schema and message encodings, channel metadata and the `rosbag2` metadata record,
and recomputes each type's RIHS01 hash from the stored definition. Prints one JSON object:
  {"<dir>": {"metadata": {topic: n}, "reader": {...}, "anyreader": {...}, "mcap": {...},
             "problems": [...]}}
Exit status 0 even when problems are found: the caller asserts on the JSON.
"""

import json
import sys
from collections import Counter
from pathlib import Path



def metadata_counts(bag: Path, problems: list) -> dict:
    from ruamel.yaml import YAML

    meta = YAML(typ="safe").load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    for key in (
        "version", "storage_identifier", "duration", "starting_time", "message_count",
        "topics_with_message_count", "compression_format", "compression_mode",
        "relative_file_paths", "files", "custom_data", "ros_distro",
    ):
        if key not in meta:
            problems.append(f"metadata.yaml lacks {key}")
    if meta.get("version") != 9:
        problems.append(f"metadata version {meta.get('version')}")
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    if sum(counts.values()) != meta["message_count"]:
        problems.append("message_count differs from the topics' sum")
    if sum(f["message_count"] for f in meta["files"]) != meta["message_count"]:
        problems.append("files' message counts differ from message_count")
    return counts


def rosbags_reader(bag: Path, problems: list) -> dict:
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg

    store = get_typestore(Stores.EMPTY)
    counts = Counter()
    with Reader(bag) as reader:
        types = {}
        for c in reader.connections:
            types.update(get_types_from_msg(c.msgdef.data, c.msgtype))
            if c.msgdef.data:
                # dependencies after the separator lines
                for block in c.msgdef.data.split("=" * 80 + "\n")[1:]:
                    head, _, body = block.partition("\n")
                    name = head.removeprefix("MSG: ").strip()
                    if "/msg/" not in name:
                        name = name.replace("/", "/msg/", 1)
                    types.update(get_types_from_msg(body, name))
        store.register(types)
        for c in reader.connections:
            digest = store.hash_rihs01(c.msgtype)
            if c.digest and c.digest != digest:
                problems.append(f"{c.topic}: type hash {c.digest} but rosbags computes {digest}")
        for conn, _t, raw in reader.messages():
            store.deserialize_cdr(raw, conn.msgtype)
            counts[conn.topic] += 1
        if reader.message_count != sum(counts.values()):
            problems.append(f"reader.message_count {reader.message_count} != read {sum(counts.values())}")
    return dict(counts)


def rosbags_anyreader(bag: Path) -> dict:
    from rosbags.highlevel import AnyReader

    counts = Counter()
    with AnyReader([bag]) as reader:
        for conn, _t, raw in reader.messages(connections=reader.connections):
            reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] += 1
    return dict(counts)


def mcap_decode(bag: Path, files: list, problems: list) -> dict:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    counts = Counter()
    for name in files:
        with open(bag / name, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            header = reader.get_header()
            if header.profile != "ros2":
                problems.append(f"{name}: profile {header.profile!r}")
            summary = reader.get_summary()
            if summary is None:
                problems.append(f"{name}: no summary")
            else:
                for s in summary.schemas.values():
                    if s.encoding != "ros2msg":
                        problems.append(f"{name}: schema {s.name} encoding {s.encoding}")
                for ch in summary.channels.values():
                    if ch.message_encoding != "cdr":
                        problems.append(f"{name}: channel {ch.topic} encoding {ch.message_encoding}")
                    for key in ("offered_qos_profiles", "topic_type_hash"):
                        if key not in ch.metadata:
                            problems.append(f"{name}: channel {ch.topic} lacks {key}")
                if not any(ci.message_index_length > 0 for ci in summary.chunk_indexes) and summary.statistics.message_count:
                    problems.append(f"{name}: no message indexes")
                if any(ci.compression != "zstd" for ci in summary.chunk_indexes):
                    problems.append(f"{name}: chunk not zstd")
            records = {m.name: m.metadata for m in reader.iter_metadata()}
            if "rosbag2" not in records or "serialized_metadata" not in records["rosbag2"]:
                problems.append(f"{name}: no rosbag2 metadata record")
            else:
                from ruamel.yaml import YAML

                sm = YAML(typ="safe").load(records["rosbag2"]["serialized_metadata"])
                if sm.get("version") != 9:
                    problems.append(f"{name}: serialized_metadata version {sm.get('version')}")
            for _schema, channel, _message, _decoded in reader.iter_decoded_messages():
                counts[channel.topic] += 1
    return dict(counts)


def check(bag: Path) -> dict:
    problems: list = []
    out: dict = {"problems": problems}
    try:
        out["metadata"] = metadata_counts(bag, problems)
    except Exception as e:  # noqa: BLE001
        problems.append(f"metadata.yaml: {type(e).__name__}: {e}")
        return out
    from ruamel.yaml import YAML

    files = YAML(typ="safe").load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["relative_file_paths"]
    for key, fn in (
        ("reader", lambda: rosbags_reader(bag, problems)),
        ("anyreader", lambda: rosbags_anyreader(bag)),
        ("mcap", lambda: mcap_decode(bag, files, problems)),
    ):
        try:
            out[key] = fn()
        except Exception as e:  # noqa: BLE001
            problems.append(f"{key}: {type(e).__name__}: {e}")
    return out


def main() -> None:
    result = {arg: check(Path(arg)) for arg in sys.argv[1:]}
    json.dump(result, sys.stdout, indent=1, sort_keys=True)
    print()


if __name__ == "__main__":
    main()
