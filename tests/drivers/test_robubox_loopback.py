"""Driver ⇄ emulator over loopback UDP (ephemeral ports): start-up, the manual's bytes on the
wire, a driven square read back from odometry, feedback loss, shutdown, fuzzing both sides."""

from __future__ import annotations

import asyncio
import itertools
import math
import random
import socket
from collections.abc import Awaitable, Callable
from typing import Any

import pytest

from altar.drivers.robubox import (
    BaseEvent,
    BatterySample,
    DifferentialSample,
    FeedbackLost,
    FeedbackRestored,
    LocalizationSample,
    RobuboxConfig,
    RobuboxDriver,
    RobuboxError,
)
from altar.pure import IoCardStatus, ReplaceLocalization, decode_client
from altar.sim.robubox_base import BaseConfig, StandaloneVehicle
from altar.sim.robubox_emulator import EmulatorConfig, RobuboxEmulator

K = 1.3


class ScaledClock:
    """Seconds since first use, `scale` times faster than the event loop's clock."""

    def __init__(self, scale: float = 1.0, offset: float = 0.0) -> None:
        self.scale, self.offset = scale, offset
        self._t0: float | None = None

    def __call__(self) -> float:
        now = asyncio.get_running_loop().time()
        if self._t0 is None:
            self._t0 = now
        return self.offset + self.scale * (now - self._t0)


async def wait_until(cond: Callable[[], bool], timeout_s: float = 3.0) -> None:
    """Poll `cond` every 5 ms of wall time; fail after `timeout_s`."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    while not cond():
        if loop.time() > deadline:
            raise AssertionError(f"condition not met within {timeout_s} s")
        await asyncio.sleep(0.005)


Body = Callable[[RobuboxEmulator, RobuboxDriver, list[BaseEvent]], Awaitable[None]]


def run_pair(body: Body, scale: float = 1.0, offset: float = 0.0, **driver_cfg: Any) -> None:
    """Start an emulator on 127.0.0.1:0 and a driver pointed at it; run `body`; tear down."""

    async def main() -> None:
        clock = ScaledClock(scale, offset)
        emu = RobuboxEmulator(EmulatorConfig(port=0), clock=lambda: clock() - offset)
        await emu.start()
        host, port = emu.address
        cfg = RobuboxConfig(host=host, port=port, local_host="127.0.0.1", **driver_cfg)
        driver = RobuboxDriver(cfg, clock=clock)
        events: list[BaseEvent] = []
        driver.add_listener(events.append)
        try:
            await asyncio.wait_for(driver.start(), 5.0)
            await asyncio.wait_for(body(emu, driver, events), 30.0)
        finally:
            await driver.stop()
            await asyncio.sleep(0.05)
            await emu.stop()

    asyncio.run(main())


def test_start_reads_the_base_and_subscribes_the_statuses() -> None:
    async def body(emu: RobuboxEmulator, d: RobuboxDriver, events: list[BaseEvent]) -> None:
        info = d.info
        assert info is not None
        assert info.services == (0, 1, 2, 3, 4, 5, 6)
        # Battery, Localization, Differential, and the IOCard for the bumpers (issue 9).
        assert info.subscriptions == {2: 5, 4: 200, 5: 5, 6: 5}
        assert emu.base.subscriptions(d.local_address) == {2: 5, 4: 200, 5: 5, 6: 5}
        assert (info.limits.max_linear_mps, info.limits.max_angular_radps) == (2.0, 5.0)
        assert info.max_linear_true_mps == pytest.approx(2.6)  # the model's 2 m/s × 1.3
        assert info.max_angular_true_radps == pytest.approx(6.5)
        assert info.battery.nominal_voltage_v == 48.0
        await wait_until(lambda: sum(isinstance(e, DifferentialSample) for e in events) >= 6)
        await wait_until(lambda: d.battery is not None)
        assert d.feedback_ok
        diff = [e for e in events if isinstance(e, DifferentialSample)]
        assert all(e.t_s >= 1000.0 for e in diff)  # stamped with the injected clock
        ticks = [e.raw.timestamp_ticks for e in diff]
        assert ticks == sorted(ticks)
        from altar.drivers.robubox import IoCardSample

        assert all(
            isinstance(e, DifferentialSample | LocalizationSample | BatterySample | IoCardSample)
            for e in events
        )
        assert d.battery is not None
        assert d.battery.remaining_pct == 100
        assert not d.battery.critical

    run_pair(body, offset=1000.0)


def test_datagrams_captured_from_the_driver_match_the_manual_byte_for_byte() -> None:
    captured: list[bytes] = []

    async def body(emu: RobuboxEmulator, d: RobuboxDriver, events: list[BaseEvent]) -> None:
        startup = list(captured)
        assert startup[0] == bytes.fromhex("01 00 00 00")  # GET Directory
        assert bytes.fromhex("01 00 06 00") in startup  # GET Differential, §5's example
        # §13(a): 01 04 01 00 06 00 05, and the same layout for Localization and Battery (2 s)
        assert bytes.fromhex("01 04 01 00 06 00 05") in startup
        assert bytes.fromhex("01 04 01 00 05 00 05") in startup
        assert bytes.fromhex("01 04 01 00 04 00 C8") in startup
        assert bytes.fromhex("01 00 01 00") in startup  # GET Notification, to check
        # §13(b): v = 0.5, ω = 0.2 in base units, i.e. true 0.65 m/s and 0.26 rad/s.
        d.set_command(0.65, 0.26)
        wire = bytes.fromhex("FF 06 00 00 00 00 3F CD CC 4C 3E")
        await wait_until(lambda: wire in captured)
        assert emu.base.target == pytest.approx((0.5, 0.2))

    async def main() -> None:
        emu = RobuboxEmulator(EmulatorConfig(port=0))
        emu.tap = lambda data, addr: captured.append(data)
        await emu.start()
        host, port = emu.address
        d = RobuboxDriver(RobuboxConfig(host=host, port=port, local_host="127.0.0.1"))
        try:
            await d.start()
            await body(emu, d, [])
        finally:
            await d.stop()
            await emu.stop()
        assert captured[-1] == bytes.fromhex("FF 06 00 00 00 00 00 00 00 00 00")  # stop: zero

    asyncio.run(main())


def _wrap(a: float) -> float:
    return math.remainder(a, 2 * math.pi)


class SteppedClock:
    """Robot time that moves only when the test steps it, in whole 10 ms base cycles."""

    def __init__(self) -> None:
        self.cycles = 0

    def __call__(self) -> float:
        return self.cycles * 0.01

    def step(self, cycles: int) -> None:
        self.cycles += cycles


def test_drive_a_square_and_read_the_odometry_back() -> None:
    """Closed on the robot clock, not on wall-clock sleeps: each control step sets a command,
    waits until the base holds it, moves the shared clock one status period, and waits until
    the driver has read the statuses of that instant. A loaded machine only makes it slower."""
    period = 5  # cycles: the statuses' 50 ms

    async def main() -> None:
        clock = SteppedClock()
        emu = RobuboxEmulator(EmulatorConfig(port=0), clock=clock)
        await emu.start()
        host, port = emu.address
        d = RobuboxDriver(RobuboxConfig(host=host, port=port, local_host="127.0.0.1"), clock=clock)
        try:
            await asyncio.wait_for(d.start(), 10.0)
            await body(emu, d, clock)
        finally:
            await d.stop()
            await emu.stop()

    async def body(emu: RobuboxEmulator, d: RobuboxDriver, clock: SteppedClock) -> None:
        model = emu.model
        assert isinstance(model, StandaloneVehicle)

        def fresh() -> bool:
            loc, diff = d.localization, d.differential
            t = clock() - 0.005
            return (
                loc is not None and diff is not None and min(loc.base_time_s, diff.base_time_s) >= t
            )

        await wait_until(fresh, 10.0)

        async def command(v: float, w: float) -> None:
            sent_v, sent_w = d.set_command(v, w)
            target = pytest.approx((sent_v / K, sent_w / K), abs=1e-6)  # float32 on the wire
            await wait_until(lambda: emu.base.target == target, 10.0)

        async def step() -> None:
            clock.step(period)
            await wait_until(fresh, 10.0)

        def pose() -> tuple[float, float, float]:
            loc = d.localization
            assert loc is not None
            return loc.x_m, loc.y_m, loc.heading_rad

        async def settle() -> None:
            await command(0.0, 0.0)
            for _ in range(100):
                await step()
                if abs(model.state.v_left_mps) + abs(model.state.v_right_mps) < 1e-9:
                    break
            else:
                raise AssertionError("the wheels never stopped")
            await step()  # a Localization status of the vehicle at rest

        async def leg(length_m: float) -> None:
            x0, y0, _ = pose()
            for _ in range(2000):
                x, y, _ = pose()
                remaining = length_m - math.hypot(x - x0, y - y0)
                if remaining < 0.01:
                    break
                await command(min(1.0, max(0.1, 1.5 * remaining)), 0.0)
                await step()
            await settle()

        async def turn(angle_rad: float) -> None:
            target = _wrap(pose()[2] + angle_rad)
            for _ in range(2000):
                err = _wrap(target - pose()[2])
                if abs(err) < 0.01:
                    break
                await command(0.0, math.copysign(min(1.5, max(0.15, 2.0 * abs(err))), err))
                await step()
            await settle()

        await leg(1.0)
        # Straight leg: the base's raw odometry under-reads by the wheel factor.
        loc = d.localization
        assert loc is not None
        assert loc.raw.x_m == pytest.approx(model.state.x_m / K, rel=1e-3)
        assert loc.raw.x_m == pytest.approx(emu.base.odometry_pose[0])
        assert loc.x_m == pytest.approx(model.state.x_m, abs=0.005)
        for i in range(4):
            await turn(math.pi / 2)
            if i < 3:
                await leg(1.0)
        truth = model.state
        x, y, th = pose()
        # Odometry rescaled by the driver matches the true pose (no slip, no noise here).
        assert x == pytest.approx(truth.x_m, abs=0.02)
        assert y == pytest.approx(truth.y_m, abs=0.02)
        assert _wrap(th - truth.heading_rad) == pytest.approx(0.0, abs=0.01)
        # ... and it is a closed 1 m square: back near the start, facing the start heading.
        assert math.hypot(truth.x_m, truth.y_m) < 0.1
        assert abs(_wrap(truth.heading_rad)) < 0.05
        assert emu.base.counters.watchdog_stops == 0
        assert d.stats.feedback_losses == 0

    asyncio.run(main())


def test_feedback_loss_when_the_emulator_pauses_and_its_return() -> None:
    async def body(emu: RobuboxEmulator, d: RobuboxDriver, events: list[BaseEvent]) -> None:
        d.set_command(0.5, 0.0)
        await wait_until(lambda: emu.base.target[0] > 0.0)
        emu.pause()
        await wait_until(lambda: any(isinstance(e, FeedbackLost) for e in events))
        lost = next(e for e in events if isinstance(e, FeedbackLost))
        assert lost.silent_s > 0.5
        assert not d.feedback_ok
        assert d.stats.feedback_losses == 1
        # The commands are lost too, so the base's own watchdog stops the wheels.
        await wait_until(lambda: emu.base.counters.watchdog_stops == 1)
        assert emu.base.target == (0.0, 0.0)
        emu.resume()
        await wait_until(lambda: any(isinstance(e, FeedbackRestored) for e in events))
        assert d.feedback_ok
        # The re-sent command takes effect again.
        await wait_until(lambda: emu.base.target[0] == pytest.approx(0.5 / K))
        assert d.stats.feedback_losses == 1

    run_pair(body, scale=2.0)


def test_a_rebooted_base_is_read_again_and_drives_as_commanded() -> None:
    async def body(emu: RobuboxEmulator, d: RobuboxDriver, events: list[BaseEvent]) -> None:
        d.set_command(0.65, 0.0)
        await wait_until(lambda: emu.base.target == pytest.approx((0.5, 0.0)))
        emu.power_off()
        await wait_until(lambda: any(isinstance(e, FeedbackLost) for e in events))
        emu.power_on()  # a fresh base: no subscriptions, odometry and clock at zero
        assert emu.base.subscriptions(d.local_address) == {}
        await wait_until(lambda: any(isinstance(e, FeedbackRestored) for e in events))
        assert d.stats.rehandshakes_ok >= 1
        assert emu.base.subscriptions(d.local_address) == {2: 5, 4: 200, 5: 5, 6: 5}
        # The command in force reaches the new base (re-sent), and its clock restarted.
        await wait_until(lambda: emu.base.target == pytest.approx((0.5, 0.0)))
        assert emu.boots == 1
        diff = d.differential
        assert diff is not None and diff.base_time_s < 1.0

    run_pair(body, scale=2.0)


def test_link_impairments_lose_duplicate_and_reorder_datagrams() -> None:
    from altar.sim.robubox_emulator import LinkImpairment

    async def body(emu: RobuboxEmulator, d: RobuboxDriver, events: list[BaseEvent]) -> None:
        emu.from_base.impairment = LinkImpairment(loss_pct=30.0, duplicate_pct=30.0)
        emu.to_base.impairment = LinkImpairment(reorder_pct=50.0)
        n0 = d.stats.statuses
        await wait_until(lambda: d.stats.statuses > n0 + 40)
        n = emu.from_base.counters
        assert n.lost > 0 and n.duplicated > 0
        assert emu.to_base.counters.reordered > 0
        emu.from_base.impairment = LinkImpairment(delay_s=0.2)
        before = len(events)
        await wait_until(lambda: emu.from_base.counters.delayed > 10)
        await wait_until(lambda: len(events) > before + 5)
        assert d.feedback_ok  # 0.2 s late is within the 0.5 s feedback timeout

    run_pair(body)


def test_command_is_re_sent_so_the_watchdog_never_fires_while_driving() -> None:
    """On a stepped robot clock: set once, then silence from the caller for 1.65 s; each step
    past the 0.1 s period must bring the re-sent command (a condition, not a sleep)."""

    async def main() -> None:
        clock = SteppedClock()
        emu = RobuboxEmulator(EmulatorConfig(port=0), clock=clock)
        stamps: list[float] = []
        emu.tap = lambda data, addr: (
            stamps.append(emu.now()) if data[:3] == b"\xff\x06\x00" else None
        )
        await emu.start()
        host, port = emu.address
        d = RobuboxDriver(RobuboxConfig(host=host, port=port, local_host="127.0.0.1"), clock=clock)
        try:
            await asyncio.wait_for(d.start(), 10.0)
            d.set_command(1.0, 0.0)
            await wait_until(lambda: emu.base.target == pytest.approx((1.0 / K, 0.0)), 10.0)
            for _ in range(15):
                n = len(stamps)
                clock.step(11)  # just past the driver's 0.1 s command period
                await wait_until(lambda n=n: len(stamps) > n, 10.0)  # type: ignore[misc]
            assert emu.base.counters.watchdog_stops == 0
            assert emu.base.target == pytest.approx((1.0 / K, 0.0))
            gaps = [b - a for a, b in itertools.pairwise(stamps[-15:])]
            assert len(gaps) == 14
            assert max(gaps) <= 0.5  # the bound; the driver's period is 0.1 s
        finally:
            await d.stop()
            await emu.stop()

    asyncio.run(main())


def test_limits_clamp_and_shutdown_stops_the_base() -> None:
    async def main() -> None:
        emu = RobuboxEmulator(EmulatorConfig(port=0))
        await emu.start()
        host, port = emu.address
        d = RobuboxDriver(RobuboxConfig(host=host, port=port, local_host="127.0.0.1"))
        async with d:
            sent = d.set_command(10.0, -20.0)
            assert sent == pytest.approx((2.6, -6.5))  # the reported 2 m/s, 5 rad/s × 1.3
            await wait_until(lambda: emu.base.target == pytest.approx((2.0, -5.0)))
            with pytest.raises(ValueError, match="finite"):
                d.set_command(math.nan, 0.0)
        await wait_until(lambda: emu.base.target == (0.0, 0.0))
        assert emu.base.counters.watchdog_stops == 0  # stopped by the zero command
        await emu.stop()
        with pytest.raises(RuntimeError, match="before start"):
            d.set_command(0.1, 0.0)

    asyncio.run(main())


def test_gamepad_priority_holds_off_udp_commands() -> None:
    async def body(emu: RobuboxEmulator, d: RobuboxDriver, events: list[BaseEvent]) -> None:
        emu.base.set_gamepad(True)
        d.set_command(1.0, 0.0)
        n = len(events)
        await asyncio.sleep(0.3)
        assert emu.base.target == (0.0, 0.0)
        assert emu.base.counters.ignored_commands >= 1
        assert len(events) > n  # statuses keep flowing
        emu.base.set_gamepad(False)
        # Released: the driver's re-sent command takes over within one re-send period.
        await wait_until(lambda: emu.base.target == pytest.approx((1.0 / K, 0.0)), 1.0)

    run_pair(body)


def test_fuzzed_datagrams_to_both_sides_are_counted_and_ignored() -> None:
    rng = random.Random(5)

    def noise() -> bytes:
        n = rng.randrange(0, 64)
        first = rng.choice([0x00, 0x01, 0x02, 0xFF, rng.randrange(256)])
        return bytes([first]) + rng.randbytes(n)

    async def body(emu: RobuboxEmulator, d: RobuboxDriver, events: list[BaseEvent]) -> None:
        # To the emulator, from a stranger's socket.
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            s.setblocking(False)
            for _ in range(300):
                s.sendto(noise(), emu.address)
            # ... and from that stranger to the driver: foreign, ignored.
            for _ in range(20):
                s.sendto(b"\xff\x06\x00" + bytes(24), d.local_address)
            await wait_until(lambda: emu.base.counters.malformed > 50)
            await wait_until(lambda: d.stats.foreign >= 20)
        # To the driver, from the base's own address: malformed and unexpected alike.
        for _ in range(300):
            emu.send_raw(noise(), d.local_address)
        emu.send_raw(IoCardStatus(1, (0.0,) * 9, (False,) * 22).encode(), d.local_address)
        await wait_until(lambda: d.stats.malformed > 50 and d.stats.unexpected >= 1)
        # Both sides still work.
        n = sum(isinstance(e, DifferentialSample) for e in events)
        await wait_until(lambda: sum(isinstance(e, DifferentialSample) for e in events) > n + 3)
        assert d.feedback_ok
        d.set_command(0.65, 0.0)
        await wait_until(lambda: emu.base.target == pytest.approx((0.5, 0.0)))
        assert all(not isinstance(e, FeedbackLost) for e in events)

    run_pair(body)


def test_replace_localization_re_anchors_the_odometry() -> None:
    async def body(emu: RobuboxEmulator, d: RobuboxDriver, events: list[BaseEvent]) -> None:
        await wait_until(lambda: d.localization is not None)
        d.replace_localization(2.0, -1.0, 0.5)  # base frame and units
        await wait_until(lambda: emu.base.odometry_pose == (2.0, -1.0, 0.5))
        await wait_until(lambda: d.localization is not None and d.localization.raw.x_m == 2.0)
        loc = d.localization
        assert loc is not None
        assert (loc.x_m, loc.y_m, loc.heading_rad) == pytest.approx((2.0 * K, -1.0 * K, 0.5))
        assert loc.valid
        # Another client replaces the pose: the jump is re-anchored, not taken for motion.
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.sendto(ReplaceLocalization(-5.0, 4.0, -1.0).encode(), emu.address)
            await wait_until(lambda: d.localization is not None and d.localization.raw.x_m == -5.0)
        loc = d.localization
        assert (loc.x_m, loc.y_m, loc.heading_rad) == pytest.approx((-5.0 * K, 4.0 * K, -1.0))

    run_pair(body)


def test_a_silent_base_raises_a_clear_error() -> None:
    async def main() -> None:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sink:
            sink.bind(("127.0.0.1", 0))
            port = sink.getsockname()[1]
            cfg = RobuboxConfig(
                host="127.0.0.1",
                port=port,
                local_host="127.0.0.1",
                request_timeout_s=0.05,
                request_attempts=2,
            )
            d = RobuboxDriver(cfg)
            with pytest.raises(RobuboxError, match=r"did not answer 01 00 00 00 after 2"):
                await d.start()
            # Both attempts reached the "base", byte for byte.
            sink.setblocking(False)
            got = [sink.recv(64), sink.recv(64)]
            assert got == [bytes.fromhex("01 00 00 00")] * 2

    asyncio.run(main())


def test_the_driver_uses_the_base_s_reported_limits() -> None:
    from altar.pure import DifferentialPropertiesReply

    props = DifferentialPropertiesReply(0, 0, 0, 0, 1.0, -0.5, 2.0, -2.0, 1, -1, 1, -1, 0.685)

    async def main() -> None:
        emu = RobuboxEmulator(EmulatorConfig(port=0, base=BaseConfig(differential=props)))
        await emu.start()
        host, port = emu.address
        async with RobuboxDriver(
            RobuboxConfig(host=host, port=port, local_host="127.0.0.1", wheel_factor=1.0)
        ) as d:
            assert d.set_command(5.0, 5.0) == (1.0, 2.0)
            assert d.set_command(-5.0, -5.0) == (-0.5, -2.0)
            assert d.info is not None
            assert d.info.max_linear_true_mps == 0.5  # the smaller of the two directions
        await emu.stop()

    asyncio.run(main())


def test_config_is_validated() -> None:
    with pytest.raises(ValueError, match="command_period_s"):
        RobuboxConfig(command_period_s=0.6)
    with pytest.raises(ValueError, match="multiple of 10 ms"):
        RobuboxConfig(differential_period_s=0.055)
    with pytest.raises(ValueError, match="battery_period_s"):
        RobuboxConfig(battery_period_s=3.0)
    with pytest.raises(ValueError, match="feedback_timeout_s"):
        RobuboxConfig(feedback_timeout_s=0.05)
    assert decode_client(b"\x01\x00\x00\x00") is not None


def test_bumpers_and_gamepad_button_arrive_as_iocard_samples() -> None:
    from altar.drivers.robubox import IoCardSample

    async def body(emu: RobuboxEmulator, d: RobuboxDriver, events: list[BaseEvent]) -> None:
        await wait_until(lambda: any(isinstance(e, IoCardSample) for e in events))
        assert d.iocard is not None and not d.iocard.front_bumper
        emu.base.bumpers = (True, False)
        await wait_until(lambda: d.iocard is not None and d.iocard.front_bumper)
        emu.base.set_gamepad(True)
        await wait_until(lambda: d.iocard is not None and d.iocard.gamepad_a)
        assert not d.iocard.rear_bumper

    run_pair(body)
