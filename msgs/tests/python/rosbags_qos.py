"""Parses offered_qos_profiles texts with rosbags' rosbag2 metadata reader (`parse_qos`), for
msgs/tests/topics_rosbags.rs. stdin: JSON list of YAML texts. stdout: JSON list of lists of
profiles, each as rosbags' own v9 dict (`dump_qos_v9`)."""

import json
import sys

from rosbags.rosbag2.metadata import dump_qos_v9, parse_qos


def main() -> None:
    texts = json.load(sys.stdin)
    json.dump([dump_qos_v9(parse_qos(t)) for t in texts], sys.stdout)


if __name__ == "__main__":
    main()
