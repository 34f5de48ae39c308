"""Independent RIHS01 hashes from the `rosbags` library, for msgs/tests/hashes.rs.

stdin: JSON list of {"type_name": "pkg/msg/Type", "msg_text": "..."} (every registered type).
stdout: JSON {"from_msg": {type: hash}, "jazzy": {type: hash or null}}:
  from_msg  rosbags' hash of our .msg texts registered in an empty type store;
  jazzy     rosbags' hash from its shipped ROS 2 Jazzy type store (null if the type is not in it).
"""

import json
import sys

from rosbags.typesys import Stores, get_typestore, get_types_from_msg


def main() -> None:
    types = json.load(sys.stdin)
    ours = get_typestore(Stores.EMPTY)
    add = {}
    for t in types:
        add.update(get_types_from_msg(t["msg_text"], t["type_name"]))
    ours.register(add)
    jazzy = get_typestore(Stores.ROS2_JAZZY)
    out = {"from_msg": {}, "jazzy": {}}
    for t in types:
        name = t["type_name"]
        out["from_msg"][name] = ours.hash_rihs01(name)
        out["jazzy"][name] = jazzy.hash_rihs01(name) if name in jazzy.fielddefs else None
    json.dump(out, sys.stdout, indent=1, sort_keys=True)


if __name__ == "__main__":
    main()
