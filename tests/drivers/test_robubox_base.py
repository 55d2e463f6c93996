"""The emulated robuBOX as a state machine (no sockets): replies, statuses, watchdog, units."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import pytest

from altar.pure import (
    Ack,
    BatteryState,
    BatteryStatus,
    DescriptionReply,
    DifferentialCommand,
    DifferentialPropertiesReply,
    DifferentialStatus,
    DirectoryReply,
    ErrorCode,
    GetProperties,
    IoCardStatus,
    LocalizationStatus,
    NotificationReply,
    QueryDirectory,
    QueryIoCard,
    ReplaceLocalization,
    Subscribe,
    decode_server,
)
from altar.sim.robubox_base import BaseConfig, RobuboxBase, StandaloneVehicle
from altar.vehicle import ROBUROC4

A = ("127.0.0.1", 40001)
B = ("127.0.0.1", 40002)


def make(**config: object) -> RobuboxBase:
    return RobuboxBase(StandaloneVehicle(), BaseConfig(**config))  # type: ignore[arg-type]


def ask(base: RobuboxBase, data: bytes, now: float = 0.0, addr: tuple[str, int] = A) -> object:
    out = base.handle(data, addr, now)
    assert len(out) == 1
    assert out[0][1] == addr  # replies go to the request's source
    return decode_server(out[0][0])


def run(base: RobuboxBase, t0: float, t1: float, dt: float = 0.01) -> list[tuple[bytes, object]]:
    out = []
    n = round((t1 - t0) / dt)
    for i in range(1, n + 1):
        out += base.tick(t0 + i * dt)
    return out


def test_get_every_service_with_the_documented_sizes_and_echoed_header() -> None:
    base = make()
    sizes = {0: 5 + 4 * 7, 1: 5, 2: 21, 3: 9 + 28 * 2, 4: 14, 5: 33, 6: 57}
    for service, size in sizes.items():
        out = base.handle(GetProperties(service, header=0x7E).encode(), A, 0.0)
        assert len(out[0][0]) == size
        assert out[0][0][0] == 0x7E
    directory = ask(base, GetProperties(0).encode())
    assert isinstance(directory, DirectoryReply)
    assert [e.service for e in directory.entries] == [0, 1, 2, 3, 4, 5, 6]
    diff = ask(base, GetProperties(6).encode())
    assert isinstance(diff, DifferentialPropertiesReply)
    assert (diff.max_linear_mps, diff.min_linear_mps) == (2.0, -2.0)
    assert (diff.max_angular_radps, diff.min_angular_radps) == (5.0, -5.0)
    assert diff.max_linear_accel_mps2 == pytest.approx(1.63)
    assert diff.min_linear_accel_mps2 == pytest.approx(-2.10)
    assert diff.width_m == pytest.approx(0.685)
    assert ask(base, GetProperties(9).encode()) == Ack(0, 9, ErrorCode.NO_SUCH_TARGET)


def test_descriptions() -> None:
    base = make()
    assert ask(base, QueryDirectory(6).encode()) == DescriptionReply(0, "Differential")
    assert ask(base, QueryIoCard(2, 8).encode()) == DescriptionReply(2, "Gamepad A")
    assert ask(base, QueryIoCard(0, 2).encode()) == DescriptionReply(2, "Battery voltage")
    assert ask(base, QueryDirectory(7).encode()) == Ack(1, 0, ErrorCode.INVALID_DATA)


def test_subscriptions_send_periodic_status_to_each_subscriber_with_tick_timestamps() -> None:
    base = make()
    assert ask(base, Subscribe(6, 5).encode(), addr=A) == Ack(4, 1)
    assert ask(base, Subscribe(4, 200, header=2).encode(), addr=B) == Ack(4, 1, header=2)
    listing = ask(base, GetProperties(1).encode(), addr=A)
    assert isinstance(listing, NotificationReply)
    assert [(s.service, s.period_cycles) for s in listing.subscriptions] == [(6, 5)]
    out = run(base, 0.0, 1.0)
    to_a = [decode_server(d) for d, addr in out if addr == A]
    to_b = [decode_server(d) for d, addr in out if addr == B]
    assert len(to_a) == 21  # the first at once, then every 50 ms for 1 s
    assert all(isinstance(m, DifferentialStatus) for m in to_a)
    stamps = [m.timestamp_ticks for m in to_a]  # type: ignore[attr-defined]
    assert stamps[:3] == [1, 5, 10]  # 10 ms ticks since power-on
    assert all(b - a == 5 for a, b in itertools.pairwise(stamps[1:]))
    assert len(to_b) == 1  # the first status comes at once, the next after 2 s
    assert isinstance(to_b[0], BatteryStatus)
    # Subscribing again changes the period; period 0 cancels (this emulator's reading).
    ask(base, Subscribe(6, 10).encode(), 1.0)
    assert len([1 for _, addr in run(base, 1.0, 2.0) if addr == A]) == 1 + 10
    ask(base, Subscribe(6, 0).encode(), 2.0)
    assert [1 for _, addr in run(base, 2.0, 3.0) if addr == A] == []


def test_subscribing_the_directory_is_refused() -> None:
    base = make()
    reply = ask(base, Subscribe(0, 5).encode())
    assert isinstance(reply, Ack)
    assert not reply.ok
    assert ask(base, Subscribe(42, 5).encode()) == Ack(4, 1, ErrorCode.NO_SUCH_TARGET)


def test_speeds_are_base_units_and_the_wheels_see_true_units() -> None:
    base = make()
    base.handle(DifferentialCommand(0.5, 0.0).encode(), A, 0.0)
    for i in range(1, 201):  # keep commanding at 10 Hz for 2 s
        if i % 10 == 0:
            base.handle(DifferentialCommand(0.5, 0.0).encode(), A, i * 0.01)
        base.tick(i * 0.01)
    model = base.model
    assert isinstance(model, StandaloneVehicle)
    v_true, _ = model.state.speeds(ROBUROC4.half_track_m)
    assert v_true == pytest.approx(0.5 * 1.3)
    assert base.target == (0.5, 0.0)
    assert base.current[0] == pytest.approx(0.5)
    # Odometry under-reads by the wheel factor: base x = true x ÷ 1.3.
    assert base.odometry_pose[0] == pytest.approx(model.state.x_m / 1.3, rel=1e-6)


def test_acceleration_is_the_base_limit_in_base_units() -> None:
    base = make()
    base.handle(DifferentialCommand(2.0, 0.0).encode(), A, 0.0)
    base.tick(0.5)
    # 2.12 m/s² true = 1.63 m/s² base (§15)
    assert base.current[0] == pytest.approx(2.12 * 0.5 / 1.3, abs=0.02)


def test_commands_beyond_the_limits_are_clipped() -> None:
    base = make()
    base.handle(DifferentialCommand(9.0, -9.0).encode(), A, 0.0)
    assert base.target == (2.0, -5.0)


@pytest.mark.parametrize("watchdog_s", [1.0, 0.3])
def test_watchdog_stops_the_wheels_after_command_silence(watchdog_s: float) -> None:
    base = make(watchdog_s=watchdog_s)
    base.handle(DifferentialCommand(1.0, 0.0).encode(), A, 0.0)
    run(base, 0.0, watchdog_s - 0.01)
    assert base.target == (1.0, 0.0)
    assert base.counters.watchdog_stops == 0
    run(base, watchdog_s - 0.01, watchdog_s + 0.02)
    assert base.target == (0.0, 0.0)
    assert base.counters.watchdog_stops == 1
    run(base, watchdog_s + 0.02, watchdog_s + 2.0)
    assert base.current == (0.0, 0.0)


def test_gamepad_priority_ignores_udp_but_keeps_status_flowing() -> None:
    base = make()
    assert not base.gamepad_held  # off at start: UDP commands act
    ask(base, Subscribe(2, 5).encode())
    base.set_gamepad(True, 0.3, 0.0)
    base.handle(DifferentialCommand(1.0, 1.0).encode(), A, 0.0)
    out = run(base, 0.0, 2.0)
    assert base.target == (0.3, 0.0)  # the gamepad drives; no watchdog stop meanwhile
    assert base.counters.ignored_commands == 1
    io = decode_server(out[-1][0])
    assert isinstance(io, IoCardStatus)
    assert io.digital_inputs[8]  # button A
    base.set_gamepad(False)
    assert base.target == (0.0, 0.0)  # released: wait for the application's next command
    base.handle(DifferentialCommand(1.0, 0.0).encode(), A, 2.0)
    assert base.target == (1.0, 0.0)


def test_battery_drains_slowly_and_turns_critical() -> None:
    base = make(battery_start_pct=21.0, battery_drain_pct_per_s=0.01)
    ask(base, Subscribe(4, 200).encode())
    first = decode_server(base.tick(0.0)[0][0])
    assert first == BatteryStatus(0, BatteryState.OK, 21)
    run(base, 0.0, 150.0, dt=0.5)
    assert base.battery_pct == pytest.approx(19.5)
    last = decode_server(base.tick(150.0 + 2.0)[0][0])
    assert isinstance(last, BatteryStatus)
    assert last.state == BatteryState.CRITICAL
    assert last.remaining_pct == 19


def test_replace_localization_sets_the_odometry_pose() -> None:
    base = make()
    assert base.handle(ReplaceLocalization(3.0, -1.0, 4.0).encode(), A, 0.0) == []
    ask(base, Subscribe(5, 5).encode())
    msg = decode_server(base.tick(0.01)[0][0])
    assert isinstance(msg, LocalizationStatus)
    assert (msg.x_m, msg.y_m) == (3.0, -1.0)
    assert msg.heading_rad == pytest.approx(4.0 - 2 * math.pi)


def test_malformed_datagrams_are_counted_and_answered_only_when_the_prefix_reads() -> None:
    base = make()
    assert base.handle(b"", A, 0.0) == []
    assert base.handle(b"\xff\x06\x00\x01", A, 0.0) == []  # truncated command: silence
    assert ask(base, b"\x05\x00\x06\x00\x99") == Ack(0, 6, ErrorCode.INVALID_LENGTH, header=5)
    assert ask(base, b"\x05\x07\x06\x00") == Ack(7, 6, ErrorCode.UNKNOWN_ACTION, header=5)
    assert ask(base, b"\x05\x01\x06\x00") == Ack(1, 6, ErrorCode.ACTION_NOT_SUPPORTED, header=5)
    assert base.counters.malformed == 3


@dataclass
class _FakeOdometry:
    v_left_base_mps: float
    v_right_base_mps: float


class _FakeWorld:
    """The World API slice a base needs, as the lead's World offers it."""

    def __init__(self) -> None:
        self.t = 0.0
        self.commands: list[tuple[float, float]] = []
        self.advanced_to: list[float] = []

    def set_command(self, v_mps: float, omega_radps: float) -> None:
        self.commands.append((v_mps, omega_radps))

    def advance(self, t_end: float) -> None:
        self.advanced_to.append(t_end)
        self.t = t_end

    def odometry(self) -> _FakeOdometry:
        return _FakeOdometry(0.2, 0.4)


def test_a_world_plugs_in_through_the_api_and_receives_true_units() -> None:
    world = _FakeWorld()
    base = RobuboxBase(world, BaseConfig(wheel_factor=1.25), advance_model=False)
    base.handle(DifferentialCommand(0.8, 0.4).encode(), A, 0.0)
    assert world.commands[-1] == pytest.approx((1.0, 0.5))
    world.t = 0.1
    base.tick(0.1)
    assert world.advanced_to == []  # the runtime advances the shared world, not the base
    v, w = base.current
    assert v == pytest.approx(0.3)
    assert w == pytest.approx(0.2 / (2 * ROBUROC4.half_track_m))


def test_the_lead_world_satisfies_the_model_api() -> None:
    from altar.sim.scenario import parse_scenario
    from altar.sim.world import World

    world = World(
        parse_scenario({"waypoints": [[0, 0], [10, 0]], "vehicle": {"wheel_factor": 1.3}})
    )
    base = RobuboxBase(world)
    for i in range(1, 101):
        if i % 10 == 0:
            base.handle(DifferentialCommand(1.0, 0.0).encode(), A, i * 0.01)
        base.tick(i * 0.01)
    assert world.t == pytest.approx(1.0)
    v_true, _ = world.true_speeds()
    assert v_true > 1.0  # base 1.0 m/s = true 1.3 m/s, still accelerating at 2.12 m/s²
    assert base.current[0] == pytest.approx(v_true / 1.3, rel=1e-6)


def test_the_emulator_can_forget_the_subscriptions_of_a_silent_client() -> None:
    from altar.pure import DifferentialCommand

    base = make(forget_silent_after_s=2.0)
    ask(base, Subscribe(6, 5).encode(), 0.0, addr=A)
    ask(base, Subscribe(6, 5).encode(), 0.0, addr=B)
    for k in range(1, 40):  # B keeps commanding, A is dead
        base.handle(DifferentialCommand(0.0, 0.0).encode(), B, k * 0.1)
        base.tick(k * 0.1)
    assert base.subscriptions(A) == {} and base.subscriptions(B) == {6: 5}
    assert base.forgotten_clients == 1
    kept = make()  # by default, as the manual reads: kept for ever
    ask(kept, Subscribe(6, 5).encode(), 0.0, addr=A)
    run(kept, 0.0, 10.0, 0.1)
    assert kept.subscriptions(A) == {6: 5}
