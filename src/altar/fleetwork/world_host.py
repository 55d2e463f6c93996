"""A team's world as a process of its own: one `WorldHost` per robot, one clock, one ground.

What `altar world` runs for a fleet scenario (docs/fleet.md): each robot its own World (its own
start, true vehicle and seed, as `altar fleet sim` gives it), its own MB100 and OS5000 on
pseudo-terminals (DIR/NAME/gps, DIR/NAME/compass) and its own robuBOX on a UDP port, so one
`altar robot --config NAME.toml` runs against each exactly as on hardware. What they share is the
ground: one ticker advances every world to the wall clock, and after each 10 ms step the bodies
are checked against each other from the true poses (the smallest centre-to-centre distance, and
contacts: rectangle overlaps, each pair's onset once). A robot in contact has its bumper pressed
(front or rear, by where the other body is) for as long as they touch: what a real robot's
bumper does, and its runtime stops at once.

Robot-aimed `[faults]` at byte level: `robot` stop presses the robot's front bumper for good at
at_s (the runtime's safety stop, what a failsafe trip looks like to the MCC); `gps` / `compass`
silence mutes that robot's emulator for for_s (its chain's failsafe then stops it).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path

from altar.fleet.supervisor import Supervisor
from altar.fleetwork.run import bodies_overlap
from altar.fleetwork.scenario import FleetScenario, RobotFault
from altar.sim.scenario import StartPose
from altar.sim.trajectory import Trajectory
from altar.sim.world_host import TICK_S, WorldHost
from altar.vehicle.params import ROBUROC4, VehicleParams

log = logging.getLogger(__name__)

#: The true trajectories are kept at 10 Hz (every 10th 10 ms step).
LOG_EVERY_STEPS = 10


@dataclass(frozen=True, slots=True)
class Contact:
    """Two bodies began to overlap at t_s (world seconds)."""

    t_s: float
    a: str
    b: str
    distance_m: float


def fleet_starts(fs: FleetScenario, vehicle: VehicleParams = ROBUROC4) -> list[StartPose]:
    """Each robot's start: the scenario's, else the supervisor's default (the beginning of its
    headland arc, facing along it), as `altar fleet sim` places them."""
    run = fs.base.field_run
    assert run is not None, "a fleet scenario has a [field]"
    names = [m.name for m in fs.members]
    sup = Supervisor(run.plan, names, vehicle, fs.params, None, fs.base.speed_scale)
    out = []
    for k, m in enumerate(fs.members):
        if m.start is not None:
            out.append(m.start)
        else:
            x, y = sup.default_start(k)
            out.append(StartPose(x, y, math.degrees(sup.default_heading(k))))
    return out


class FleetWorldHost:
    """Start with `await start()`, stop with `await stop()`; the team's world runs in between."""

    def __init__(
        self,
        fs: FleetScenario,
        directory: Path,
        *,
        base_port: int = 0,
        utc_at_t0_s: float | None = None,
        vehicle: VehicleParams = ROBUROC4,
    ) -> None:
        self.scenario = fs
        self.directory = Path(directory)
        self.vehicle = vehicle
        self.names = [m.name for m in fs.members]
        self.starts = fleet_starts(fs, vehicle)
        self.hosts: list[WorldHost] = []
        for k, name in enumerate(self.names):
            rsc = fs.scenario_for(k, self.starts[k])
            # Given a port, robot k's base listens on port + k; 0: each any free port.
            port = base_port + k if base_port else 0
            host = WorldHost(rsc, self.directory / name, base_port=port, utc_at_t0_s=utc_at_t0_s)
            host.log_prefix = f"{name}: "
            self.hosts.append(host)
        self.index = {n: k for k, n in enumerate(self.names)}
        self.min_separation_m = math.inf
        self.contacts: list[Contact] = []
        self._touching: set[tuple[int, int]] = set()
        self._faults_on: set[RobotFault] = set()
        #: Each robot's true trajectory at 10 Hz (segment -1 and mode 0: the world knows neither).
        self.trajectories = {n: Trajectory() for n in self.names}
        self._steps = 0
        self._ticker: asyncio.Task[None] | None = None
        self.t0_monotonic_s = 0.0

    @property
    def t_s(self) -> float:
        return self.hosts[0].world.t

    async def start(self) -> None:
        """Every robot's devices up, then one clock for all worlds."""
        self.directory.mkdir(parents=True, exist_ok=True)
        for h in self.hosts:
            await h.start(clock=False)
        self.t0_monotonic_s = time.monotonic()
        self._ticker = asyncio.create_task(self._tick(), name="fleet-world")

    async def _tick(self) -> None:
        t0 = self.t0_monotonic_s
        while True:
            self.advance(time.monotonic() - t0)
            await asyncio.sleep(TICK_S)

    def advance(self, t_s: float) -> None:
        """Step every world to t_s in lockstep, checking the bodies after each step."""
        worlds = [h.world for h in self.hosts]
        while worlds[0].t + 0.005 <= t_s:
            for h in self.hosts:
                h.advance(worlds[0].t + 0.01)
            self._faults(worlds[0].t)
            self._check_bodies(worlds[0].t)
            self._steps += 1
            if self._steps % LOG_EVERY_STEPS == 0:
                self._log(worlds[0].t)

    def _log(self, t_s: float) -> None:
        for name, h in zip(self.names, self.hosts, strict=True):
            st = h.world.state
            v, w = h.world.true_speeds()
            self.trajectories[name].append(
                t_s, st.x_m, st.y_m, st.heading_rad, v, w, st.v_left_mps, st.v_right_mps, -1, 0
            )

    def _faults(self, t_s: float) -> None:
        for f in self.scenario.faults:
            on = f.active(t_s)
            if on == (f in self._faults_on):
                continue
            (self._faults_on.add if on else self._faults_on.discard)(f)
            host = self.hosts[self.index[f.robot]]
            if f.device == "robot":
                # For good: the bumper stays pressed (a safety stop Set mode cannot clear).
                host.base.base.bumpers = (True, host.base.base.bumpers[1])
            elif f.device == "gps":
                host.gps.muted = on
            else:
                host.compass.muted = on
            log.warning(
                "fault %s: %s %s %s at %.2f s",
                "on" if on else "off",
                f.robot,
                f.device,
                f.kind,
                t_s,
            )

    def _check_bodies(self, t_s: float) -> None:
        n = len(self.hosts)
        if n < 2:
            return
        poses = [
            (h.world.state.x_m, h.world.state.y_m, h.world.state.heading_rad) for h in self.hosts
        ]
        diag = math.hypot(self.vehicle.length_m, self.vehicle.width_m)
        pressed: dict[int, list[bool]] = {}
        for i in range(n):
            xi, yi, _ = poses[i]
            for j in range(i + 1, n):
                d = math.hypot(xi - poses[j][0], yi - poses[j][1])
                self.min_separation_m = min(self.min_separation_m, d)
                pair = (i, j)
                if d < diag and bodies_overlap(poses[i], poses[j], self.vehicle):
                    if pair not in self._touching:
                        self._touching.add(pair)
                        c = Contact(t_s, self.names[i], self.names[j], d)
                        self.contacts.append(c)
                        log.warning(
                            "contact: %s and %s touch at t = %.2f s (%.2f m apart)",
                            c.a,
                            c.b,
                            t_s,
                            d,
                        )
                    for me, other in ((i, j), (j, i)):
                        x, y, hd = poses[me]
                        ox, oy, _ = poses[other]
                        ahead = math.cos(hd) * (ox - x) + math.sin(hd) * (oy - y) >= 0.0
                        pressed.setdefault(me, [False, False])[0 if ahead else 1] = True
                else:
                    self._touching.discard(pair)
        for k, host in enumerate(self.hosts):
            stuck_on = any(
                f.device == "robot" and f.robot == self.names[k] and f in self._faults_on
                for f in self.scenario.faults
            )
            want = pressed.get(k, [False, False])
            host.base.base.bumpers = (want[0] or stuck_on, want[1])

    def summary(self) -> str:
        sep = "n/a" if math.isinf(self.min_separation_m) else f"{self.min_separation_m:.2f} m"
        return (
            f"fleet of {len(self.hosts)}: min separation {sep}, contacts {len(self.contacts)} "
            f"at t = {self.t_s:.1f} s"
        )

    async def stop(self) -> None:
        if self._ticker is not None:
            self._ticker.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._ticker
            self._ticker = None
        for h in self.hosts:
            await h.stop()


__all__ = ["Contact", "FleetWorldHost", "fleet_starts"]
