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

    mk = ksub.add_parser(
        "mavlink",
        help="write a 32-byte MAVLink 2 signing key (mode 0600)",
        description="Writes FILE with a random 32-byte signing key (hex), or with --passphrase "
        "the SHA-256 of a passphrase read from the terminal (or one line of standard input), "
        "the way Mission Planner and QGroundControl derive theirs: type the same passphrase "
        "in the ground station. Use: altar robot --mavlink-key FILE, or [mavlink] "
        "signing_key_file in robot.toml.",
    )
    mk.add_argument("file", type=Path, metavar="FILE", help="key file to write")
    mk.add_argument(
        "--passphrase", action="store_true", help="derive the key from a passphrase (prompted)"
    )
    mk.add_argument("--force", action="store_true", help="replace an existing key file")
    mk.set_defaults(func=_mavlink)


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


def _mavlink(args: argparse.Namespace) -> int:
    import getpass
    import secrets

    from altar.mavlink.signing import KEY_BYTES, SigningError, key_from_passphrase, write_key

    try:
        if args.passphrase:
            if sys.stdin.isatty():
                phrase = getpass.getpass("MAVLink signing passphrase: ")
            else:
                phrase = sys.stdin.readline().rstrip("\n")
            key = key_from_passphrase(phrase)
        else:
            key = secrets.token_bytes(KEY_BYTES)
        write_key(args.file, key, overwrite=args.force)
    except (SigningError, OSError) as e:
        print(f"altar keys mavlink: {e}", file=sys.stderr)
        return 2
    how = "from the passphrase" if args.passphrase else "random"
    print(f"wrote {args.file} (32-byte signing key, {how}, mode 0600)")
    print(f"  robot: altar robot --mavlink-key {args.file} --mavlink udpin:0.0.0.0:14550")
    return 0
