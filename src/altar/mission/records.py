"""What the scripted MCC of the acceptance test observes and records, per test."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

from altar.protocol import AimStatus, GuidanceStatus, PoseStatus, SensorId
from altar.sim.scenario import Scenario

#: Subscriptions held throughout (Hz of robot time): the journal's GPS at 10 Hz, Battery and
#: Differential (internal sensors, c.2), and Pose/Guidance/Aim for steering and figure 8.1.
SUBSCRIPTIONS: dict[SensorId, float] = {
    SensorId.GPS: 10.0,
    SensorId.BATTERY: 1.0,
    SensorId.DIFFERENTIAL: 10.0,
    SensorId.POSE: 20.0,
    SensorId.GUIDANCE: 10.0,
    SensorId.AIM: 10.0,
}


@dataclass(slots=True)
class MccView:
    """What the scripted MCC knows: the latest statuses, counted per sensor."""

    pose: PoseStatus | None = None
    guidance: GuidanceStatus | None = None
    counts: Counter[str] = field(default_factory=Counter)
    aims: list[tuple[float, float, float]] = field(default_factory=list)  # wall t, lat, lon
    first_wall: dict[str, float] = field(default_factory=dict)
    last_wall: dict[str, float] = field(default_factory=dict)

    def on_aim(self, t_wall_s: float, s: AimStatus) -> None:
        self.aims.append((t_wall_s, s.lat_deg, s.lon_deg))


@dataclass(slots=True)
class TestRecord:
    __test__ = False  # not a pytest test class, whatever its name

    name: str
    scenario: Scenario
    controller: str = ""
    waypoints_sent: list[tuple[float, float]] = field(default_factory=list)
    waypoints_read_back: list[tuple[float, float]] = field(default_factory=list)
    read_back_after_clear: int = -1
    view: MccView = field(default_factory=MccView)
    wall_s: float = 0.0
    metrics: dict[str, object] = field(default_factory=dict)
    antenna_max_xte_m: float | None = None
    antenna_steered: bool = True
    notes: list[str] = field(default_factory=list)
