#!/usr/bin/env python3
"""rosbag2 bags compressed as rosbag2 compresses them, written by rosbags (software nobody here
wrote): for each storage (sqlite3, mcap) and compression mode (file, message), zstd, a bag
``OUT/<storage>_<mode>`` of 25 ``std_msgs/msg/String`` messages on ``/chatter`` and 10
``geometry_msgs/msg/Vector3`` on ``/vector``, 10 ms apart. Prints the bag paths as a JSON list.

  rosbags_write_compressed.py OUT
"""

import json
import sys
from pathlib import Path


def main() -> None:
    from rosbags.rosbag2 import Writer
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    String = store.types["std_msgs/msg/String"]
    Vector3 = store.types["geometry_msgs/msg/Vector3"]
    out = Path(sys.argv[1])
    bags = []
    for storage, plugin in (("sqlite3", StoragePlugin.SQLITE3), ("mcap", StoragePlugin.MCAP)):
        for mode, cmode in (("file", CompressionMode.FILE), ("message", CompressionMode.MESSAGE)):
            path = out / f"{storage}_{mode}"
            writer = Writer(path, version=9, storage_plugin=plugin)
            writer.set_compression(cmode, CompressionFormat.ZSTD)
            with writer:
                chatter = writer.add_connection("/chatter", String.__msgtype__, typestore=store)
                vector = writer.add_connection("/vector", Vector3.__msgtype__, typestore=store)
                t0 = 1_700_000_000_000_000_000
                for i in range(25):
                    msg = String(data=f"hello {i}")
                    writer.write(chatter, t0 + i * 10_000_000, store.serialize_cdr(msg, msg.__msgtype__))
                    if i % 5 == 2 or i % 5 == 4:
                        v = Vector3(x=float(i), y=-0.5 * i, z=1e-6 * i)
                        writer.write(vector, t0 + i * 10_000_000 + 1, store.serialize_cdr(v, v.__msgtype__))
            bags.append(str(path))
    json.dump(bags, sys.stdout)


if __name__ == "__main__":
    main()
