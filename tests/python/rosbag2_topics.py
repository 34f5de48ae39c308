#!/usr/bin/env python3
"""Topics of rosbag2 bags as independent readers see them (software nobody here wrote).

For every bag directory given: rosbags' rosbag2 Reader gives each topic's type and message count
(from metadata.yaml, as rosbags parses it), and the storage files are counted by a second reader:
the mcap library decodes the .mcap files' messages (channel topic, schema name), Python's sqlite3
queries the .db3 files' `topics` and `messages` tables. Prints one JSON object:
  {"<dir>": {"message_count": n,
             "topics": {name: {"type": t, "count": n, "file_type": t, "file_count": n}}}}
"""

import json
import sys
from collections import Counter
from pathlib import Path


def mcap_topics(bag: Path) -> dict:
    from mcap.reader import make_reader

    types, counts = {}, Counter()
    for path in sorted(bag.glob("*.mcap")):
        with path.open("rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            for ch in summary.channels.values():
                schema = summary.schemas.get(ch.schema_id)
                types[ch.topic] = schema.name if schema else ""
            for _, ch, _ in reader.iter_messages():
                counts[ch.topic] += 1
    return {t: (types[t], counts.get(t, 0)) for t in types}


def sqlite3_topics(bag: Path) -> dict:
    import sqlite3

    types, counts = {}, Counter()
    for path in sorted(bag.glob("*.db3")):
        db = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
        try:
            names = {}
            for tid, name, ty in db.execute("SELECT id, name, type FROM topics"):
                names[tid] = name
                types[name] = ty
            for tid, n in db.execute("SELECT topic_id, count(*) FROM messages GROUP BY topic_id"):
                counts[names[tid]] += n
        finally:
            db.close()
    return {t: (types[t], counts.get(t, 0)) for t in types}


def main() -> None:
    from rosbags.rosbag2 import Reader

    out = {}
    for arg in sys.argv[1:]:
        bag = Path(arg)
        seen = mcap_topics(bag) if any(bag.glob("*.mcap")) else sqlite3_topics(bag)
        with Reader(bag) as reader:
            out[arg] = {
                "message_count": reader.message_count,
                "topics": {
                    c.topic: {
                        "type": c.msgtype,
                        "count": c.msgcount,
                        "file_type": seen.get(c.topic, ("", 0))[0],
                        "file_count": seen.get(c.topic, ("", 0))[1],
                    }
                    for c in reader.connections
                },
            }
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main()
