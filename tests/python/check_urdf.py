"""Checks a URDF's structure with the standard library's XML parser and prints it as JSON:
links, joints (type, parent, child, axis), the root link, and problems found (a tree is required)."""
import json
import sys
import xml.etree.ElementTree as ET

root = ET.parse(sys.argv[1]).getroot()
links = [l.get("name") for l in root.findall("link")]
joints = {}
problems = []
for j in root.findall("joint"):
    name = j.get("name")
    axis = j.find("axis")
    joints[name] = {
        "type": j.get("type"),
        "parent": j.find("parent").get("link"),
        "child": j.find("child").get("link"),
        "axis": [float(v) for v in (axis.get("xyz") if axis is not None else "1 0 0").split()],
        "has_limit": j.find("limit") is not None,
    }
children = [j["child"] for j in joints.values()]
for name, j in joints.items():
    for end in ("parent", "child"):
        if j[end] not in links:
            problems.append(f"joint {name}: {end} link {j[end]} not defined")
for c in set(children):
    if children.count(c) > 1:
        problems.append(f"link {c} has more than one parent")
roots = [l for l in links if l not in children]
if len(roots) != 1:
    problems.append(f"expected one root link, found {roots}")
print(json.dumps({"robot": root.get("name"), "links": links, "joints": joints, "roots": roots, "problems": problems}))
