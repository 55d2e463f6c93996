"""`altar keys`: make the key folder for the mutual-TLS MCC link (docs/security.md)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

DEFAULT_DIR = Path("keys")


def register(sub: Any) -> None:
    p = sub.add_parser(
        "keys",
        help="create the CA, robot and MCC certificates for the TLS link",
        description="Certificates for `altar robot --tls DIR` / `altar mcc --tls DIR`: a small "
        "private CA signs the robot's certificate and one certificate per MCC; the robot accepts "
        "only clients whose certificate that CA signed. Private keys are written mode 0600.",
    )
    ksub = p.add_subparsers(dest="keys_command", metavar="ACTION", required=True)

    init = ksub.add_parser(
        "init",
        help="new CA + robot certificate + MCC client `mcc` in DIR",
        description="Creates DIR/ca.crt, ca.key, robot.crt, robot.key and clients/mcc.crt, "
        "mcc.key. Refuses if DIR already holds a CA (a new CA would lock out every MCC). "
        "The robot needs ca.crt, robot.crt, robot.key; an MCC needs ca.crt and its "
        "clients/NAME.*; keep ca.key somewhere safe, off the robot if you can.",
    )
    init.add_argument("dir", type=Path, metavar="DIR", help="key folder (created if missing)")
    init.set_defaults(func=_init)

    add = ksub.add_parser(
        "add-mcc",
        help="issue another MCC client certificate signed by the CA",
        description="Creates DIR/clients/NAME.crt and NAME.key (CN = NAME, the name an "
        "allowlist refers to). Needs DIR/ca.key.",
    )
    add.add_argument("name", metavar="NAME", help="client name: letters, digits, _ . -")
    add.add_argument(
        "--dir", type=Path, default=DEFAULT_DIR, help=f"key folder (default ./{DEFAULT_DIR})"
    )
    add.set_defaults(func=_add)


def _init(args: argparse.Namespace) -> int:
    from altar.tls import TlsError, init_keys

    try:
        init_keys(args.dir)
    except (FileExistsError, TlsError, OSError) as e:
        print(f"altar keys init: {e}", file=sys.stderr)
        return 2
    d = args.dir
    print(f"created CA {d / 'ca.crt'}, robot certificate {d / 'robot.crt'}, client 'mcc'")
    print(f"  robot: altar robot --tls {d} --listen 0.0.0.0:7310")
    print(f"  MCC:   altar mcc --host ROBOT --tls {d} mode get")
    return 0


def _add(args: argparse.Namespace) -> int:
    from altar.tls import TlsError, add_mcc

    try:
        crt = add_mcc(args.dir, args.name)
    except (FileExistsError, TlsError, ValueError, OSError) as e:
        print(f"altar keys add-mcc: {e}", file=sys.stderr)
        return 2
    print(f"issued {crt} (and its key); use: altar mcc --tls {args.dir} --tls-name {args.name}")
    return 0
