"""`altar log info | plot | export`: read a flight recording (MCAP) of `altar robot` / `sim`."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any


def register(sub: Any) -> None:
    p = sub.add_parser(
        "log",
        help="inspect a flight recording (.mcap): info, plot, export",
        description=(
            "Read a recording of `altar robot --record` or `altar sim --record` "
            "(docs/recorder.md). A file cut short (the robot killed) is read up to its last "
            "complete chunk."
        ),
    )
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])
    cmds = p.add_subparsers(dest="log_command", metavar="SUBCOMMAND")

    i = cmds.add_parser(
        "info",
        help="topics, counts, duration, configuration",
        description="Topics with message counts and schemas, duration, the recorded "
        "configuration and attachments, and whether an export comes from the truth or the "
        "estimate.",
    )
    i.add_argument("file", nargs="+", metavar="FILE.mcap", help="recording (several: in order)")
    i.add_argument("--json", action="store_true", help="print one JSON object")
    i.set_defaults(func=_info)

    pl = cmds.add_parser(
        "plot",
        help="PNGs of the path, cross-track, speed, innovations and failsafes",
        description="Write path.png, xte.png, speed.png, innovations.png (measurement − estimate "
        "residuals) and failsafes.png into DIR.",
    )
    pl.add_argument("file", nargs="+", metavar="FILE.mcap")
    pl.add_argument("--out", required=True, metavar="DIR", help="directory for the PNGs")
    pl.set_defaults(func=_plot)

    ex = cmds.add_parser(
        "export",
        help="the simulation contract's trajectory CSV",
        description="Write simulation.md's trajectory CSV: from the true pose in a simulation, "
        "from the estimate on hardware (then the file is named *.estimate.csv). "
        "`altar sim --score-log OUT.csv` scores it.",
    )
    ex.add_argument("file", nargs="+", metavar="FILE.mcap")
    ex.add_argument("--csv", required=True, metavar="OUT.csv", help="CSV file to write")
    ex.set_defaults(func=_export)


def _read(args: argparse.Namespace) -> Any:
    from altar.recorder.reader import read_log

    return read_log([Path(f) for f in args.file])


def _fail(message: str) -> int:
    print(f"altar log: {message}", file=sys.stderr)
    return 2


def _info(args: argparse.Namespace) -> int:
    from altar.recorder.logtools import info
    from altar.recorder.reader import LogError

    try:
        data = info(_read(args))
    except LogError as e:
        return _fail(str(e))
    if args.json:
        print(json.dumps(data))
        return 0
    print(
        ", ".join(data["files"])
        + (" (cut short: read to its last chunk)" if data["truncated"] else "")
    )
    run = data["run"]
    print(
        f"  {run.get('source', '?')} run, {data['duration_s']:.1f} s, {data['messages']} messages; "
        f"controller {data['controller']}, estimator {data['estimator']}"
    )
    src = data["trajectory_source"]
    print(f"  export: trajectory from the {'TRUE pose' if src == 'truth' else 'ESTIMATE'}")
    print(f"  metadata: {', '.join(data['metadata']) or '-'}")
    print(f"  attachments: {', '.join(data['attachments']) or '-'}")
    width = max((len(t) for t in data["topics"]), default=0)
    for topic, t in data["topics"].items():
        print(f"  {topic:<{width}}  {t['count']:>7}  {t['schema']}")
    return 0


def _plot(args: argparse.Namespace) -> int:
    from altar.recorder.logtools import plot
    from altar.recorder.reader import LogError

    try:
        paths = plot(_read(args), Path(args.out))
    except LogError as e:
        return _fail(str(e))
    except OSError as e:
        return _fail(f"--out {args.out}: {e.strerror or e}")
    for p in paths:
        print(p)
    return 0


def _export(args: argparse.Namespace) -> int:
    from altar.recorder.logtools import export_csv
    from altar.recorder.reader import LogError

    try:
        path, source, rows = export_csv(_read(args), Path(args.csv))
    except LogError as e:
        return _fail(str(e))
    except OSError as e:
        return _fail(f"--csv {args.csv}: {e.strerror or e}")
    print(f"{path}: {rows} rows from the {'true pose' if source == 'truth' else 'estimate'}")
    return 0
