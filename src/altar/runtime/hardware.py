"""`altar robot --config robot.toml`: the runtime on the real RobuROC4, MB100 and OS5000."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import logging
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from altar.drivers.compass_os5000 import Os5000Config, Os5000Driver
from altar.drivers.gps_mb100 import Mb100Config, Mb100Driver
from altar.drivers.robubox import RobuboxConfig, RobuboxDriver, RobuboxError
from altar.estimation.calibration import CalibrationError
from altar.runtime.clock import WallClock
from altar.runtime.config import ConfigError, RobotConfig, load_robot_config
from altar.runtime.device_nodes import GpsNode, MagnetometerNode, RobuRoc4Node
from altar.runtime.health_log import HealthLog
from altar.runtime.runtime import Runtime, default_estimator
from altar.runtime.signals import stop_on_signals
from altar.tls import TlsError

if TYPE_CHECKING:
    from altar.recorder.robot import RecordOptions, RobotRecorder

log = logging.getLogger(__name__)
#: The chain's health lines: shown at the default (warning) level too, as the operator needs them.
health_log = logging.getLogger("altar.robot.health")

FIRST_SAMPLES_TIMEOUT_S = 30.0


def run_hardware(args: argparse.Namespace, record: RecordOptions | None = None) -> int:
    if health_log.level == logging.NOTSET:
        health_log.setLevel(logging.INFO)
    try:
        config = load_robot_config(args.config)
    except ConfigError as e:
        print(f"altar robot: {e}", file=sys.stderr)
        return 2
    runtime_config = config.runtime
    if args.controller:
        runtime_config = replace(runtime_config, controller=args.controller)
    if args.listen is not None:  # an explicit --listen wins over robot.toml, even the default
        runtime_config = replace(
            runtime_config, listen_host=args.listen[0], listen_port=args.listen[1]
        )
    if getattr(args, "tls", None):  # --tls DIR (and --allow-client) win over [server] tls too
        allow = getattr(args, "allow_client", None)
        runtime_config = replace(
            runtime_config,
            tls_dir=Path(args.tls),
            allowed_clients=frozenset(allow) if allow else runtime_config.allowed_clients,
        )
    try:
        from altar.cli.robot_cmd import geofence_options, mavlink_options, ntrip_options

        runtime_config = replace(
            runtime_config,
            mavlink=mavlink_options(args, runtime_config.mavlink),
            ntrip=ntrip_options(args, runtime_config.ntrip),
            planner=geofence_options(args, runtime_config.planner),
        )
    except ValueError as e:
        print(f"altar robot: {e}", file=sys.stderr)
        return 2
    try:
        from altar.cli.robot_cmd import calibration_file, state_directory

        state = state_directory(args)
        runtime_config = replace(
            runtime_config,
            state_dir=state,
            calibration_path=calibration_file(args, runtime_config.calibration_path),
        )
    except ValueError as e:
        print(f"altar robot: {e}", file=sys.stderr)
        return 2
    config = replace(config, runtime=runtime_config)
    try:
        return asyncio.run(_run(config, record))
    except (CalibrationError, ValueError, TlsError) as e:
        print(f"altar robot: {e}", file=sys.stderr)
        return 2


#: Seconds between looks at the chain's health (what changed goes to the log).
HEALTH_LOG_PERIOD_S = 1.0


async def _log_health(runtime: Runtime, clock: WallClock) -> None:
    """Once the clock offset settles, then on change: system clock vs GPS time, latency,
    lever arm, learnt scales; a suspect configuration (0x0A) at once, as a warning."""
    report = HealthLog()
    while True:
        system_minus_robot = time.time() - clock.now()
        for line in report.update(runtime.controller.health, system_minus_robot):
            health_log.log(logging.WARNING if line.warning else logging.INFO, "%s", line.text)
        await asyncio.sleep(HEALTH_LOG_PERIOD_S)


async def _run(config: RobotConfig, record: RecordOptions | None = None) -> int:
    clock = WallClock()
    runtime = Runtime(config.runtime, clock, estimator_factory=default_estimator)
    runtime.check_listen_policy()  # before touching any device
    recorder: RobotRecorder | None = None
    if record is not None:
        from altar.recorder.robot import open_robot_recorder

        recorder = open_robot_recorder(runtime, record)
        if recorder.sinks_paths:
            print(f"altar robot: recording into {recorder.sinks_paths[0]}", flush=True)
    topics = runtime.topics
    gps = Mb100Driver(
        Mb100Config(
            path=config.gps.port,
            baudrate=config.gps.baudrate,
            port=config.mb100_port,
            rate_hz=config.gps.rate_hz,
            listen_only=config.gps.listen_only,
        ),
        clock.now,
    )
    runtime.rtcm.write = gps.send  # RTCM corrections (NTRIP, GPS_RTCM_DATA) to the receiver
    compass = Os5000Driver(
        Os5000Config(
            path=config.compass.port,
            baudrate=config.compass.baudrate,
            rate_hz=config.compass.rate_hz,
            listen_only=config.compass.listen_only,
        ),
        clock.now,
    )
    base = RobuboxDriver(
        RobuboxConfig(
            host=config.base_host,
            port=config.base_port,
            wheel_factor=config.runtime.vehicle.wheel_factor,
        ),
        clock=clock.now,
    )
    if recorder is not None:
        recorder.tap_gps(gps)
        recorder.tap_compass(compass)
        recorder.tap_base(base)
    # The sentence's UTC goes to the chain as GPS time: the system clock is never trusted.
    GpsNode(topics, gps)
    MagnetometerNode(topics, compass, lambda: runtime.controller.calibration)
    RobuRoc4Node(topics, base)
    loop = asyncio.get_running_loop()
    stop = stop_on_signals()
    task = asyncio.create_task(runtime.run(), name="runtime")
    health = asyncio.create_task(_log_health(runtime, clock), name="health-log")
    try:
        await gps.start()
        await compass.start()
        try:
            await base.start()
        except RobuboxError as e:
            print(f"altar robot: the vehicle base does not answer: {e}", file=sys.stderr)
            return 1
        deadline = loop.time() + FIRST_SAMPLES_TIMEOUT_S
        while not (topics.gps_position.count and topics.heading.count and topics.velocity.count):
            if loop.time() > deadline or stop.is_set():
                missing = [
                    n
                    for n, tp in (
                        ("GPS", topics.gps_position),
                        ("compass", topics.heading),
                        ("base", topics.velocity),
                    )
                    if not tp.count
                ]
                print(f"altar robot: no samples from {', '.join(missing)}", file=sys.stderr)
                return 1
            await asyncio.sleep(0.05)
        server = await runtime.start_server()
        if recorder is not None:
            recorder.tap_server()
        print(
            f"altar robot: MCC port open on {config.runtime.listen_host}:{server.port}",
            flush=True,
        )
        if runtime.mavlink is not None:
            where = ", ".join(f"{k}:{h}:{p}" for k, h, p in runtime.mavlink.addresses)
            print(f"altar robot: MAVLink on {where}", flush=True)
        await stop.wait()
        return 0
    finally:
        # Stop the vehicle first, then the drivers.
        runtime.controller.abort()
        runtime.request_stop()
        health.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await task
        with contextlib.suppress(asyncio.CancelledError):
            await health
        if runtime.server is not None:
            await runtime.server.close()
        await runtime.close_mavlink()
        await base.stop()
        await gps.stop()
        await compass.stop()
        if recorder is not None:
            recorder.close()
        c = runtime.controller
        log.log(
            logging.WARNING if c.overruns else logging.INFO,
            "controller: %d cycles, %d overruns",
            c.cycles,
            c.overruns,
        )
