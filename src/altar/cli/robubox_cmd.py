"""`altar robubox-emulator`: an emulated RobuROC4 robuBOX (PURE protocol) on loopback UDP."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import logging
import sys
from typing import Any

from altar.cli.argtypes import listen_port, non_negative_float, positive_float, positive_int
from altar.runtime.signals import stop_on_signals
from altar.sim.robubox_base import BaseConfig, StandaloneVehicle, VehicleModel
from altar.sim.robubox_emulator import DEFAULT_HOST, DEFAULT_PORT, EmulatorConfig, RobuboxEmulator
from altar.vehicle import ROBUROC4

_DESCRIPTION = """\
Serve an emulated robuBOX: it answers GET (directory, notification, IOCard, telemeter, battery,
localization, differential), QUERY (directory, IOCard names), INSERT subscriptions with periodic
status to the subscriber's address, Differential commands and Localization replace, exactly as
the device note roburoc4-pure-udp.md describes. The wheels follow the RobuROC4 model (constant
accelerations, wheel saturation, the base's input limits); speeds and odometry are reported in
base units (true / wheel factor). The gamepad-priority switch is off, so UDP commands act; the
wheels stop when commands cease for longer than the watchdog."""


def register(sub: Any) -> None:
    p = sub.add_parser(
        "robubox-emulator",
        help="emulate the RobuROC4's robuBOX (PURE over UDP) on loopback",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--host", default=DEFAULT_HOST, help="address to bind (default %(default)s)")
    p.add_argument(
        "--port",
        type=listen_port,
        default=DEFAULT_PORT,
        help="UDP port (default %(default)s; 0 = any)",
    )
    p.add_argument(
        "--watchdog-ms",
        type=positive_int,
        default=1000,
        help="stop the wheels after this many ms without a command, a multiple of 10 "
        "(udpserver.cfg's Watchdog x 10; default %(default)s)",
    )
    p.add_argument(
        "--wheel-factor",
        type=positive_float,
        default=None,
        help="true speed = base speed x this (default: the scenario's, else "
        f"{ROBUROC4.wheel_factor})",
    )
    p.add_argument(
        "--scenario",
        metavar="FILE",
        help="back the base with the simulated World of this scenario file (start pose, "
        "odometry noise, yaw slip, wheel factor) instead of the noise-free vehicle model",
    )
    p.add_argument(
        "--gamepad",
        action="store_true",
        help="start with gamepad [A] held: UDP commands are ignored, statuses keep flowing",
    )
    p.add_argument(
        "--duration",
        type=non_negative_float,
        default=0.0,
        help="exit after this many seconds (0 = run until Ctrl-C)",
    )
    p.add_argument("-v", "--verbose", action="store_true", help="log at debug level")
    p.set_defaults(func=_run)


def _model(args: argparse.Namespace) -> tuple[VehicleModel, float]:
    if args.scenario:
        # Imported here: the World pulls in the scenario machinery only when asked for.
        from altar.sim.scenario import load_scenario
        from altar.sim.world import World

        scenario = load_scenario(args.scenario)
        factor = args.wheel_factor or scenario.vehicle.wheel_factor
        return World(scenario), factor
    factor = args.wheel_factor or ROBUROC4.wheel_factor
    return StandaloneVehicle(ROBUROC4, wheel_factor=factor), factor


def _run(args: argparse.Namespace) -> int:
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(levelname)s %(name)s: %(message)s",
        stream=sys.stderr,
    )
    if args.watchdog_ms <= 0 or args.watchdog_ms % 10:
        print(
            f"altar robubox-emulator: --watchdog-ms must be a positive multiple of 10, got "
            f"{args.watchdog_ms}",
            file=sys.stderr,
        )
        return 2
    try:
        model, factor = _model(args)
        config = EmulatorConfig(
            host=args.host,
            port=args.port,
            base=BaseConfig(wheel_factor=factor, watchdog_s=args.watchdog_ms / 1000.0),
        )
    except (ValueError, OSError) as e:
        print(f"altar robubox-emulator: {e}", file=sys.stderr)
        return 2
    try:
        return asyncio.run(_serve(config, model, args.gamepad, args.duration))
    except OSError as e:
        print(
            f"altar robubox-emulator: cannot serve on {args.host}:{args.port}: {e}", file=sys.stderr
        )
        return 1


async def _serve(
    config: EmulatorConfig, model: VehicleModel, gamepad: bool, duration: float
) -> int:
    emulator = RobuboxEmulator(config, model)
    await emulator.start()
    if gamepad:
        emulator.base.set_gamepad(True)
    host, port = emulator.address
    print(f"robubox emulator listening on {host}:{port}", file=sys.stderr, flush=True)
    stop = stop_on_signals(off_main_thread_ok=True)
    try:
        if duration > 0:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(stop.wait(), duration)
        else:
            await stop.wait()
    finally:
        await emulator.stop()
        c = emulator.base.counters
        print(
            f"robubox emulator stopped: {c.requests} requests, {c.commands} commands, "
            f"{c.statuses_sent} statuses, {c.malformed} malformed, {c.watchdog_stops} watchdog "
            "stops",
            file=sys.stderr,
        )
    return 0
