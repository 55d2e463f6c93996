"""The true trajectory: one row per simulation step, and its CSV form (simulation.md)."""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path

COLUMNS = ("t", "x", "y", "heading", "v", "omega", "v_left", "v_right", "segment", "mode")
#: With a scenario's [field], the log gains a last column: the sample is working (0/1), from the
#: plan's geometry (fieldwork/simfield.py), never from the controller. Readers take both headers.
FIELD_COLUMNS = (*COLUMNS, "working")


@dataclass(slots=True)
class Trajectory:
    """Columns of the log, appended row by row (true values; segment/mode for information)."""

    t: list[float] = field(default_factory=list)
    x: list[float] = field(default_factory=list)
    y: list[float] = field(default_factory=list)
    heading: list[float] = field(default_factory=list)
    v: list[float] = field(default_factory=list)
    omega: list[float] = field(default_factory=list)
    v_left: list[float] = field(default_factory=list)
    v_right: list[float] = field(default_factory=list)
    segment: list[int] = field(default_factory=list)
    mode: list[int] = field(default_factory=list)
    #: The `working` column, present only for field scenarios (None: not written).
    working: list[int] | None = None

    def append(
        self,
        t: float,
        x: float,
        y: float,
        heading: float,
        v: float,
        omega: float,
        v_left: float,
        v_right: float,
        segment: int,
        mode: int,
    ) -> None:
        self.t.append(t)
        self.x.append(x)
        self.y.append(y)
        self.heading.append(heading)
        self.v.append(v)
        self.omega.append(omega)
        self.v_left.append(v_left)
        self.v_right.append(v_right)
        self.segment.append(segment)
        self.mode.append(mode)

    def __len__(self) -> int:
        return len(self.t)

    def write_csv(self, path: str | Path) -> None:
        with open(path, "w", newline="", encoding="ascii") as f:
            self.write_to(f)

    def write_to(self, f: io.TextIOBase | io.StringIO) -> None:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(COLUMNS if self.working is None else FIELD_COLUMNS)
        extra = [] if self.working is None else [self.working]
        # repr() keeps every float exact, so the log recomputes to the same metrics.
        w.writerows(
            zip(
                self.t,
                self.x,
                self.y,
                self.heading,
                self.v,
                self.omega,
                self.v_left,
                self.v_right,
                self.segment,
                self.mode,
                *extra,
                strict=True,
            )
        )

    @staticmethod
    def read_csv(path: str | Path) -> Trajectory:
        """Read a log written by `write_csv` (or by `altar robot --log`)."""
        tr = Trajectory()
        try:
            with open(path, newline="", encoding="ascii") as f:
                reader = csv.reader(f)
                header = next(reader, None)
                if header is None or tuple(header) not in (COLUMNS, FIELD_COLUMNS):
                    raise ValueError(
                        f"{path}: header must be {','.join(COLUMNS)}[,working], got {header!r}"
                    )
                width = len(header)
                if width == len(FIELD_COLUMNS):
                    tr.working = []
                for n, row in enumerate(reader, start=2):
                    if len(row) != width:
                        raise ValueError(f"{path}:{n}: expected {width} cells, got {len(row)}")
                    try:
                        t, x, y, h, v, w, vl, vr = (float(c) for c in row[:8])
                        tr.append(t, x, y, h, v, w, vl, vr, int(row[8]), int(row[9]))
                        if tr.working is not None:
                            tr.working.append(int(row[10]))
                    except ValueError:
                        raise ValueError(f"{path}:{n}: a cell is not numeric: {row!r}") from None
        except UnicodeDecodeError:  # a binary file (a recording, say): name it
            raise ValueError(f"{path}: not a trajectory CSV (not ASCII text)") from None
        return tr
