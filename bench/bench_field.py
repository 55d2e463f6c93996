"""Field work: planning speed on real and synthetic parcels, and driving a field per controller.

Planning: `plan_field` with `--angle auto` at 0.75 m (the issue's case: a 20 ha field must plan in
≤ 2 s on this machine), min / median / max wall time over repeats, each run cold; the baseline is
the same field planned at the angle auto chose, interleaved with it (ratio of the minima = what
the angle search costs).
Driving: the 80 m × 24 m strip with a 1.5 m implement under seed-route-field's
disturbances, every controller: coverage, overlap, body outside, crop trodden, field time against
the planner's estimate (ratio = simulated / estimated). Then the real parcels (and the L) driven
whole by the default law under the same disturbances at the widths the targets cover (about
17 minutes on 2 cores): coverage ≥ 99.5 %, body outside ≤ 0.01 m², overlap ≤ 2 pp.
"""

from __future__ import annotations

import re
import statistics
import time
from pathlib import Path

from altar.field.boundary import to_local
from altar.field.plan import PlanRequest, plan_field
from altar.field.turns import turn_needs
from altar.fieldwork.files import read_field
from altar.vehicle.params import ROBUROC4
from bench.table import print_table

DATA = Path(__file__).resolve().parent.parent / "tests" / "field" / "data"
FIELDS = [
    ("rect_20ha.geojson", None),
    ("us_iowa_two_cells.geojson", 1),
    ("us_iowa_two_cells.geojson", 2),
    ("ee_field_130.wkt", None),
    ("l_shape.geojson", None),
]
WIDTH_M = 0.75
REPEATS = 3
CONTROLLERS = ("default", "helmsman", "pure_pursuit", "stanley", "rpp")


def _time(fn: object) -> float:
    from altar.field import headland

    headland._SAMPLES.clear()  # every run starts cold
    headland._CUTS.clear()
    t0 = time.perf_counter()
    fn()  # type: ignore[operator]
    return time.perf_counter() - t0


def planning() -> None:
    turn_needs(ROBUROC4)  # the vehicle's turn needs are computed once per process
    rows = []
    for name, part in FIELDS:
        local = to_local(read_field(DATA / name), part)
        plan = plan_field(local.polygon, PlanRequest(WIDTH_M), ROBUROC4)
        auto: list[float] = []
        fixed: list[float] = []
        for _ in range(REPEATS):  # interleaved, so load from other work hits both alike
            auto.append(
                _time(lambda p=local.polygon: plan_field(p, PlanRequest(WIDTH_M), ROBUROC4))
            )
            fixed.append(
                _time(
                    lambda p=local.polygon, a=plan.angle_deg: plan_field(
                        p, PlanRequest(WIDTH_M, angle_deg=a), ROBUROC4
                    )
                )
            )
        label = name if part is None else f"{name} part {part}"
        rows.append(
            (
                label,
                local.area_m2 / 1e4,
                len(plan.rows),
                len(plan.waypoints),
                plan.pattern,
                plan.headland_passes,
                min(auto),
                statistics.median(auto),
                max(auto),
                min(auto) / min(fixed),
            )
        )
    print_table(
        f"field planning at {WIDTH_M} m, --angle auto ({REPEATS} repeats; target ≤ 2 s at 20 ha)",
        (
            "field",
            "ha",
            "rows",
            "waypoints",
            "pattern",
            "passes",
            "min s",
            "median s",
            "max s",
            "ratio to fixed angle",
        ),
        rows,
    )


def plan_coverage() -> None:
    """The plan's own coverage: its strips swept along its polyline, each sample on the segment
    simulation.md's membership gives it (a vehicle leaves a segment its change distance before a
    corner) — the ceiling a perfectly tracking vehicle reaches; at the widths the targets cover
    (an implement at least as wide as the body)."""
    from altar.field.coverage import planned_cover

    rows = []
    for width in (1.0, 1.5, 3.0, 12.0):
        for name, part in FIELDS:
            if name == "rect_20ha.geojson":
                continue  # square corners only: nothing oblique to show
            local = to_local(read_field(DATA / name), part)
            plan = plan_field(local.polygon, PlanRequest(width), ROBUROC4)
            covered = planned_cover(plan).area
            label = name if part is None else f"{name} part {part}"
            field_m2 = plan.field.area
            rows.append(
                (
                    label,
                    width,
                    plan.pattern,
                    plan.headland_passes,
                    100.0 * covered / field_m2,
                    field_m2 - covered,
                )
            )
    print_table(
        "the plan's own coverage (a perfectly tracking vehicle)",
        ("field", "width m", "pattern", "passes", "coverage %", "skipped m²"),
        rows,
    )


#: The figures of a driven field, after the row's labels.
DRIVE_COLUMNS = (
    "coverage %",
    "overlap pp",
    "outside m²",
    "trodden m²",
    "field time s",
    "planned s",
    "ratio sim/plan",
)


def _drive(path: Path, controller: str) -> tuple[float, ...]:
    """One scenario with [field] driven by one law: the DRIVE_COLUMNS figures."""
    from altar.fieldwork.simfield import field_report
    from altar.sim.metrics import score
    from altar.sim.run import simulate
    from altar.sim.scenario import load_scenario

    sc = load_scenario(path)
    res = simulate(sc, controller, record_aims=False)
    scoring = score(res.trajectory, sc.waypoints, sc.duration_limit_s)
    f, _ = field_report(sc.field_run, res.trajectory, scoring)
    sim_t = f["work_time_s"] + f["turn_time_s"]
    est_t = f["planned"]["work_time_s"] + f["planned"]["turn_time_s"]
    return (
        100.0 * f["coverage_ratio"],
        f["overlap_pp"],
        f["outside_m2"],
        f["crop_trodden_m2"],
        sim_t,
        est_t,
        sim_t / est_t,
    )


def driving() -> None:
    rows = [(ctl, *_drive(DATA / "strip-field.toml", ctl)) for ctl in CONTROLLERS]
    print_table(
        "driving the 80 m x 24 m strip, 1.5 m implement, seed-route-field disturbances",
        ("controller", *DRIVE_COLUMNS),
        rows,
    )


#: (field, part, width m) driven whole by the default law.
PARCEL_RUNS = [
    ("ee_field_130.wkt", None, 1.0),
    ("ee_field_130.wkt", None, 1.5),
    ("ee_field_130.wkt", None, 3.0),
    ("l_shape.geojson", None, 1.0),
    ("l_shape.geojson", None, 1.5),
    ("l_shape.geojson", None, 3.0),
    ("us_iowa_two_cells.geojson", 1, 12.0),
    ("us_iowa_two_cells.geojson", 2, 12.0),
]


def driving_parcels() -> None:
    import tempfile

    # The strip's scenario (its disturbances) with the parcel's [field].
    template = (DATA / "strip-field.toml").read_text()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, part, width in PARCEL_RUNS:
            field = f'file = "{DATA / name}"\nwidth_m = {width}\nangle_deg = "auto"\n'
            if part is not None:
                field += f"part = {part}\n"
            text = re.sub(r"(?ms)^\[field\]\n.*?(?=^\[)", f"[field]\n{field}\n", template)
            text = re.sub(r"(?m)^duration_limit_s = .*$", "duration_limit_s = 40000", text)
            path = Path(tmp) / "parcel.toml"
            path.write_text(text)
            label = name if part is None else f"{name} part {part}"
            rows.append((label, width, *_drive(path, "default")))
            print(f"  {label} at {width:g} m driven", flush=True)
    print_table(
        "the parcels driven whole, default law, seed-route-field disturbances",
        ("field", "width m", *DRIVE_COLUMNS),
        rows,
    )


def main() -> None:
    planning()
    print()
    plan_coverage()
    print()
    driving()
    print()
    driving_parcels()


if __name__ == "__main__":
    main()
