"""`altar calibrate iron`: hard/soft-iron calibration fitted from a recorded turn (6.3.1)."""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from altar.cli.argtypes import output_file, positive_float
from altar.estimation.calibration import (
    CalibrationError,
    CompassCalibration,
    dump_calibration,
    fit_iron,
    parse_calibration,
)
from altar.nmea import NmeaDecoder, Ohpr, OhprLayout


def register(sub: Any) -> None:
    p = sub.add_parser("calibrate", help="compass calibration from recorded data")
    csub = p.add_subparsers(dest="calibrate_command", metavar="WHAT", required=True)
    iron = csub.add_parser(
        "iron",
        help="fit hard and soft iron (least-squares ellipse) from a recorded turn",
        description=(
            "Reads the OS5000's $OHPR lines of a slow full turn (a raw capture of the compass "
            "port), fits the ellipse of the raw (Mx, My) onto a circle, and writes hard_iron and "
            "soft_iron into the calibration file (created if missing). The heading offset is "
            "kept, but it was found with the old iron calibration: run calibration mode (3) "
            "again afterwards."
        ),
    )
    iron.add_argument("capture", help="file with the compass's raw output during the turn")
    iron.add_argument(
        "--calibration",
        type=output_file,
        default="calibration.toml",
        metavar="FILE",
        help="calibration file to update (default calibration.toml)",
    )
    iron.add_argument(
        "--ohpr-fields",
        default="heading,mx,my,mz",
        help="fields the OS5000 was told to send (default heading,mx,my,mz)",
    )
    iron.add_argument(
        "--radius",
        type=positive_float,
        default=100.0,
        help="radius of the calibrated circle, sensor units (6.3.1 uses 100)",
    )
    iron.set_defaults(func=_iron)


def _iron(args: argparse.Namespace) -> int:
    prog = "altar calibrate iron"
    try:
        layout = OhprLayout.from_names(args.ohpr_fields)
        data = Path(args.capture).read_bytes()
    except ValueError as e:
        print(f"{prog}: --ohpr-fields: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"{prog}: cannot read {args.capture}: {e.strerror or e}", file=sys.stderr)
        return 2
    decoder = NmeaDecoder(layout)
    points = [
        (ev.mx, ev.my)
        for ev in [*decoder.feed(data), *decoder.flush()]
        if isinstance(ev, Ohpr) and ev.mx is not None and ev.my is not None
    ]
    path = Path(args.calibration)
    try:
        fit = fit_iron(points, args.radius)
        old = parse_calibration(path.read_text(encoding="utf-8")) if path.exists() else None
    except (CalibrationError, OSError) as e:
        print(f"{prog}: {e}", file=sys.stderr)
        return 1
    base = old if old is not None else CompassCalibration()
    cal = replace(
        base,
        iron=fit.iron,
        source=f"ellipse fit of {Path(args.capture).name} ({fit.used} readings)",
        created=datetime.now(UTC),
    )
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(dump_calibration(cal), encoding="utf-8")
    tmp.replace(path)
    (hx, hy), ((a, b), (c, d)) = fit.iron.hard_iron, fit.iron.soft_iron
    print(
        f"{path}: hard iron ({hx:.2f}, {hy:.2f}), soft iron [[{a:.4f}, {b:.4f}], [{c:.4f}, "
        f"{d:.4f}]] from {fit.used} readings covering {fit.coverage_deg:.0f}°, residual "
        f"{fit.rms_residual:.2f}; run calibration mode (3) again for the heading offset"
    )
    return 0
