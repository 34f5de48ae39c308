"""`ros2 topic echo` text from PyYAML, the way rosidl_runtime_py's message_to_yaml makes it,
for msgs/tests/echo_pyyaml.rs (runs under the system python3, which has PyYAML).

stdin: JSON list of values; a message is an object (field order kept), `{"$byte": n}` is a
ROS `byte` (rosidl_runtime_py turns bytes into a str of chr()), `{"$float": "nan"|"inf"|"-inf"}`
a non-finite float. Arrays and strings are truncated at 128 as ros2 topic echo does.
stdout: JSON list of the texts, each followed by the `---` line.
"""

import json
import sys
from collections import OrderedDict

import yaml

TRUNCATE = 128


def represent_ordereddict(dumper, data):
    items = [(dumper.represent_data(k), dumper.represent_data(v)) for k, v in data.items()]
    return yaml.nodes.MappingNode("tag:yaml.org,2002:map", items)


yaml.add_representer(OrderedDict, represent_ordereddict)


def convert(v):
    if isinstance(v, OrderedDict):
        if "$byte" in v:
            return chr(v["$byte"])
        if "$float" in v:
            return float(v["$float"])
        return OrderedDict((k, convert(x)) for k, x in v.items())
    if isinstance(v, list):
        if len(v) > TRUNCATE:
            return [convert(x) for x in v[:TRUNCATE]] + ["..."]
        return [convert(x) for x in v]
    if isinstance(v, str) and len(v) > TRUNCATE:
        return v[:TRUNCATE] + "..."
    return v


def main():
    values = json.loads(sys.stdin.read(), object_pairs_hook=OrderedDict)
    out = []
    for v in values:
        text = yaml.dump(convert(v), allow_unicode=True, width=sys.maxsize, default_flow_style=False)
        out.append(text + "---\n")
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main()
