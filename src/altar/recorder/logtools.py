"""`altar log info / plot / export`: what a recording holds, its figures, its trajectory CSV."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from altar.recorder import schemas as ch
from altar.recorder.codec import to_float
from altar.recorder.reader import LogError, RunLog
from altar.recorder.replay import chain_inputs
from altar.sim.trajectory import Trajectory


def trajectory_source(log: RunLog) -> str:
    """ "truth" (a simulation's true pose) or "estimate" (the robot's belief, on hardware)."""
    return "truth" if any(m.topic == ch.TRUTH.topic for m in log.messages) else "estimate"


def duration_s(log: RunLog) -> float:
    if not log.messages:
        return 0.0
    times = [m.log_time_ns for m in log.messages]
    return (max(times) - min(times)) / 1e9


def info(log: RunLog) -> dict[str, Any]:
    """Topics (count, schema), duration, configuration, attachments, the export's source."""
    counts = log.counts
    schemas = log.schema_names
    chain = log.meta("altar.chain")
    run = log.meta("altar.run")
    return {
        "files": [str(p) for p in log.paths],
        "truncated": log.truncated,
        "duration_s": duration_s(log),
        "messages": len(log.messages),
        "topics": {t: {"count": counts[t], "schema": schemas[t]} for t in sorted(counts)},
        "run": run,
        "controller": chain.get("controller"),
        "estimator": chain.get("estimator"),
        "metadata": sorted(log.metadata),
        "attachments": sorted(log.attachments),
        "trajectory_source": trajectory_source(log),
    }


def trajectory(log: RunLog) -> Trajectory:
    """The simulation contract's trajectory: from `/truth/pose` when recorded (simulation),
    else from the estimate (`/estimator/state`, wheel speeds from v and ω, the configured half
    track) with segment and mode from the commands."""
    tr = Trajectory()
    truth = truth_rows(log)
    if truth:
        for r in truth:
            t, x, y, h, v, w, vl, vr = (float(c) for c in r[:8])
            tr.append(t, x, y, h, v, w, vl, vr, int(r[8]), int(r[9]))
        return tr
    vehicle = log.meta("altar.chain").get("vehicle") or {}
    c = float(vehicle.get("half_track_m", 0.34))
    commands = list(log.topic(ch.COMMAND.topic))
    for i, e in enumerate(estimates(log, positioned=False)):
        if not _positioned(e):
            continue
        cmd = commands[i] if i < len(commands) else {"segment": -1, "mode": 2}
        v, w = to_float(e["v_mps"]), to_float(e["omega_radps"])
        tr.append(
            to_float(e["t_s"]),
            to_float(e["x_m"]),
            to_float(e["y_m"]),
            to_float(e["heading_rad"]),
            v,
            w,
            v - w * c,
            v + w * c,
            int(cmd["segment"]),
            int(cmd["mode"]),
        )
    return tr


def truth_rows(log: RunLog) -> list[list[float]]:
    """The simulated world's true trajectory rows (recorder.TRUTH_COLUMNS), in order."""
    return [row for m in log.topic(ch.TRUTH.topic) for row in m["rows"]]


def _positioned(e: dict[str, Any]) -> bool:
    age = e["position_age_s"]  # null: no position yet (display channels write inf as null)
    return age is not None and math.isfinite(float(age))


def estimates(log: RunLog, *, positioned: bool = True) -> list[dict[str, Any]]:
    out = [m["estimate"] for m in log.topic(ch.ESTIMATE.topic)]
    return [e for e in out if _positioned(e)] if positioned else out


def export_path(out: Path, source: str) -> Path:
    """The CSV's name says when it is the estimate, not the truth: run.csv → run.estimate.csv."""
    if source == "estimate" and "estimate" not in out.name:
        return out.with_name(f"{out.stem}.estimate{out.suffix or '.csv'}")
    return out


def export_csv(log: RunLog, out: Path) -> tuple[Path, str, int]:
    source = trajectory_source(log)
    tr = trajectory(log)
    if not tr.t:
        raise LogError(f"{log.paths[0]}: no {source} poses to export")
    path = export_path(out, source)
    tr.write_csv(path)
    return path, source, len(tr.t)


def route_of(log: RunLog) -> list[tuple[float, float]]:
    """The last route the chain was given (local m)."""
    wps: list[tuple[float, float]] = []
    for r in chain_inputs(log):
        if r["kind"] == "route" and r["waypoints"]:
            wps = [(to_float(x), to_float(y)) for x, y in r["waypoints"]]
    return wps


def plot(log: RunLog, out_dir: Path) -> list[Path]:
    """path.png, xte.png, speed.png, innovations.png, failsafes.png into out_dir."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    est = estimates(log)
    cmds = list(log.topic(ch.COMMAND.topic))
    diags = [{"t": c["t"], **c["diagnostics"]} for c in cmds]
    truth = [{"t": r[0], "x_m": r[1], "y_m": r[2], "v": r[4]} for r in truth_rows(log)]
    inputs = chain_inputs(log)
    events = list(log.topic(ch.EVENT.topic))
    name = log.paths[0].name
    written: list[Path] = []

    def save(fig: Any, file: str) -> None:
        fig.tight_layout()
        path = out_dir / file
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)

    fixes = [r["m"] for r in inputs if r["kind"] == "position"]
    fig, ax = plt.subplots(figsize=(7, 7))
    route = route_of(log)
    if route:
        ax.plot([p[0] for p in route], [p[1] for p in route], "k--", lw=1, label="route")
        ax.plot([p[0] for p in route], [p[1] for p in route], "ks", ms=5)
    if truth:
        ax.plot(
            [to_float(r["x_m"]) for r in truth],
            [to_float(r["y_m"]) for r in truth],
            "g-",
            lw=1.2,
            label="true centre",
        )
    ax.plot(
        [to_float(e["x_m"]) for e in est],
        [to_float(e["y_m"]) for e in est],
        "b-",
        lw=1,
        label="estimated centre",
    )
    ax.plot(
        [to_float(f["x_m"]) for f in fixes],
        [to_float(f["y_m"]) for f in fixes],
        "r.",
        ms=2,
        label="GPS fixes (antenna)",
    )
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(f"{name}: path")
    save(fig, "path.png")

    fig, ax = plt.subplots(figsize=(9, 4))
    ax.plot(
        [to_float(d["t"]) for d in diags],
        [to_float(d["cross_track_m"]) * 1000 for d in diags],
        "b-",
        lw=1,
    )
    ax.axhline(55, color="r", ls=":", lw=1)
    ax.axhline(-55, color="r", ls=":", lw=1)
    ax.set_xlabel("robot time [s]")
    ax.set_ylabel("cross-track error [mm]")
    ax.grid(True, alpha=0.3)
    ax.set_title(f"{name}: cross-track error (controller's view)")
    save(fig, "xte.png")

    fig, ax = plt.subplots(figsize=(9, 4))
    ax.plot(
        [to_float(c["t"]) for c in cmds],
        [to_float(c["v_mps"]) for c in cmds],
        "r-",
        lw=1,
        label="command v",
    )
    ax.plot(
        [to_float(e["t_s"]) for e in est],
        [to_float(e["v_mps"]) for e in est],
        "b-",
        lw=1,
        label="estimated v",
    )
    if truth:
        ax.plot(
            [to_float(r["t"]) for r in truth],
            [to_float(r["v"]) for r in truth],
            "g-",
            lw=0.8,
            label="true v",
        )
    ax.set_xlabel("robot time [s]")
    ax.set_ylabel("speed [m/s]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(f"{name}: speed")
    save(fig, "speed.png")

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    params = log.meta("altar.chain").get("estimator_params") or {}
    arm = params.get("antenna_m") or (0.0, 0.0)
    pos_t, pos_r, head_t, head_r = _residuals(inputs, est, (float(arm[0]), float(arm[1])))
    a1.plot(pos_t, [r * 1000 for r in pos_r], "b.", ms=2)
    a1.set_ylabel("|GPS fix − antenna| [mm]")
    a1.grid(True, alpha=0.3)
    a1.set_title(f"{name}: innovations (measurement − prediction from the last estimate)")
    a2.plot(head_t, [math.degrees(r) for r in head_r], "m.", ms=2)
    a2.set_ylabel("compass − (heading + bias) [°]")
    a2.set_xlabel("robot time [s]")
    a2.grid(True, alpha=0.3)
    save(fig, "innovations.png")

    fig, ax = plt.subplots(figsize=(9, 3))
    ax.plot(
        [to_float(c["t"]) for c in cmds],
        [int(c["mode"]) for c in cmds],
        "k-",
        lw=1,
        drawstyle="steps-post",
        label="mode",
    )
    marks = [e for e in events if e["kind"] in ("failsafe", "alert", "system_error")]
    for e in marks:
        ax.axvline(to_float(e["t"]), color="r", lw=1, alpha=0.6)
        ax.annotate(e["text"], (to_float(e["t"]), 2.5), rotation=90, fontsize=7, va="bottom")
    ax.set_yticks([1, 2, 3], ["auto", "manual", "calib."])
    ax.set_ylim(0.5, 3.9)
    ax.set_xlabel("robot time [s]")
    ax.set_title(f"{name}: modes and failsafes ({len(marks)} events)")
    save(fig, "failsafes.png")
    return written


def _residuals(
    inputs: list[dict[str, Any]], est: list[dict[str, Any]], antenna_m: tuple[float, float]
) -> tuple[list[float], list[float], list[float], list[float]]:
    """Each GPS fix and compass reading against the last estimate before its arrival: the fix
    against the antenna's predicted place (the lever arm in use, else the configured one, turned
    by the heading; the GPS latency shows as an along-track offset while moving), the compass
    against heading + the learnt compass bias."""
    pos_t: list[float] = []
    pos_r: list[float] = []
    head_t: list[float] = []
    head_r: list[float] = []
    ax, ay = antenna_m
    i = 0
    last: dict[str, Any] | None = None
    for r in inputs:
        if r["kind"] not in ("position", "heading") or r["t"] is None:
            continue
        t = to_float(r["t"])
        while i < len(est) and to_float(est[i]["t_s"]) <= t:
            last = est[i]
            i += 1
        if last is None:
            continue
        m = r["m"]
        h = to_float(last["heading_rad"])
        if r["kind"] == "position":
            arm = last.get("antenna_m")  # the lever arm in use (learnt), when the estimate has it
            if arm:
                ax, ay = float(arm[0]), float(arm[1])
            px = to_float(last["x_m"]) + ax * math.cos(h) - ay * math.sin(h)
            py = to_float(last["y_m"]) + ax * math.sin(h) + ay * math.cos(h)
            pos_t.append(t)
            pos_r.append(math.hypot(to_float(m["x_m"]) - px, to_float(m["y_m"]) - py))
        else:
            bias = last.get("compass_bias_rad") or 0.0
            d = to_float(m["heading_rad"]) - (h + float(bias))
            head_t.append(t)
            head_r.append(math.atan2(math.sin(d), math.cos(d)))
    return pos_t, pos_r, head_t, head_r
