#!/usr/bin/env python3
"""ROS 2's own keystore code (sros2 0.13.0, tests/python/vendor/README.md) on a keystore folder,
as `ros2 security` runs it; prints one JSON object line.

  sros2_keystore.py create KEYSTORE --policy POLICY     create-keystore, then create-enclave and
                                                        create-permission for every enclave of POLICY
  sros2_keystore.py add-enclave KEYSTORE NAME [--policy POLICY]
                                                        create-enclave (and create-permission)
  sros2_keystore.py list KEYSTORE                       is_valid_keystore and list-enclaves

The domain is ROS_DOMAIN_ID (default 0), as sros2 reads it.
"""
import argparse
import json
import pathlib
import sys

VENDOR = pathlib.Path(__file__).resolve().parent / 'vendor'
sys.path[:0] = [str(VENDOR / 'sros2'), str(VENDOR / 'ros2_shim')]

from lxml import etree  # noqa: E402
from sros2 import keystore  # noqa: E402


def policy_enclaves(policy):
    return [e.get('path') for e in etree.parse(str(policy)).getroot().iter('enclave')]


def main():
    p = argparse.ArgumentParser()
    sub = p.add_subparsers(dest='cmd', required=True)
    c = sub.add_parser('create')
    c.add_argument('keystore', type=pathlib.Path)
    c.add_argument('--policy', type=pathlib.Path, required=True)
    a = sub.add_parser('add-enclave')
    a.add_argument('keystore', type=pathlib.Path)
    a.add_argument('name')
    a.add_argument('--policy', type=pathlib.Path)
    ls = sub.add_parser('list')
    ls.add_argument('keystore', type=pathlib.Path)
    args = p.parse_args()
    out = {'cmd': args.cmd}
    if args.cmd == 'create':
        keystore.create_keystore(args.keystore)
        names = policy_enclaves(args.policy)
        for n in names:
            keystore.create_enclave(args.keystore, n)
            keystore.create_permission(args.keystore, n, args.policy)
        out['enclaves'] = names
    elif args.cmd == 'add-enclave':
        keystore.create_enclave(args.keystore, args.name)
        if args.policy:
            keystore.create_permission(args.keystore, args.name, args.policy)
        out['enclave'] = args.name
    out['valid'] = keystore.is_valid_keystore(args.keystore)
    out['list'] = sorted(keystore.get_enclaves(args.keystore))
    print(json.dumps(out), flush=True)


if __name__ == '__main__':
    main()
