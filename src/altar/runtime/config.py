"""robot.toml: the real robot's configuration, parsed strictly (unknown keys are errors).

See docs/robot.example.toml for every key with its meaning and default.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from altar.control.failsafe import FailsafeParams
from altar.estimation.select import ESTIMATORS
from altar.field.fence import DEFAULT_GEOFENCE_MARGIN_M
from altar.fieldwork.fence import load_geofence
from altar.mavlink.config import MavlinkConfig, parse_url
from altar.rtk.ntrip_config import NtripConfig
from altar.runtime.controller_node import ControllerConfig
from altar.runtime.planner_node import PlannerConfig
from altar.runtime.runtime import RuntimeConfig
from altar.vehicle.params import ROBUROC4, VehicleParams


class ConfigError(ValueError):
    """A bad robot configuration: names the file, the key and the problem."""


@dataclass(frozen=True, slots=True)
class SerialDeviceConfig:
    port: str
    baudrate: int
    rate_hz: int = 20
    listen_only: bool = False


@dataclass(frozen=True, slots=True)
class RobotConfig:
    runtime: RuntimeConfig
    gps: SerialDeviceConfig
    mb100_port: str
    compass: SerialDeviceConfig
    base_host: str
    base_port: int
    tls_dir: Path | None = None
    extra: dict[str, Any] = field(default_factory=dict)


_SCHEMA: dict[str, set[str]] = {
    "mission": {
        "origin",
        "max_waypoint_distance_m",
        "geofence",
        "geofence_margin_m",
        "geofence_part",
    },
    "controller": {
        "name",
        "estimator",
        "speed_scale",
        "require_rtk_fixed",
        "rtk_loss",
        "position_bridge_s",
        "heading_timeout_s",
        "max_xte_abort_m",
        "battery_low_pct",
        "battery_low_hold",
    },
    "gps": {"port", "baudrate", "mb100_port", "rate_hz", "listen_only"},
    "compass": {"port", "baudrate", "rate_hz", "listen_only"},
    "base": {"host", "port", "wheel_factor"},
    "vehicle": {"antenna_m"},
    "calibration": {"file"},
    # The robot's state directory (relative to this file; read by the launcher, see
    # altar.cli.robot_cmd.state_directory): robots whose files share a folder need their own.
    "state": {"dir"},
    "server": {"listen", "tls", "allow_clients", "insecure", "link_timeout_s", "link_loss"},
    "mavlink": {"urls", "sysid", "signing_key_file", "state_dir"},
    "ntrip": {
        "host",
        "port",
        "mountpoint",
        "user",
        "password_file",
        "password_env",
        "gga_interval_s",
        "correction_timeout_s",
    },
}


def _get(
    table: Mapping[str, Any], key: str, kind: type | tuple[type, ...], default: Any, where: str
) -> Any:
    if key not in table:
        return default
    value = table[key]
    if isinstance(value, bool) and kind is not bool:
        raise ConfigError(f"{where}.{key}: expected {kind}, got {value!r}")
    if not isinstance(value, kind):
        raise ConfigError(f"{where}.{key}: expected {kind}, got {value!r}")
    return value


def parse_robot_config(data: Mapping[str, Any], source: str, base_dir: Path) -> RobotConfig:
    def fail(key: str, problem: str) -> ConfigError:
        return ConfigError(f"{source}: {key}: {problem}")

    for section, value in data.items():
        if section not in _SCHEMA:
            raise fail(section, f"unknown section (known: {', '.join(sorted(_SCHEMA))})")
        if not isinstance(value, Mapping):
            raise fail(section, "must be a table")
        for key in value:
            if key not in _SCHEMA[section]:
                raise fail(
                    f"{section}.{key}",
                    f"unknown key (known: {', '.join(sorted(_SCHEMA[section]))})",
                )
    t = {s: data.get(s, {}) for s in _SCHEMA}
    try:
        m = t["mission"]
        origin = None
        if "origin" in m:
            o = m["origin"]
            if not isinstance(o, Mapping) or set(o) != {"lat", "lon"}:
                raise fail("mission.origin", "must be { lat = …, lon = … }")
            origin = (float(o["lat"]), float(o["lon"]))
        fence_value = _get(m, "geofence", (list, str), [], source + ": mission")
        holes: tuple[tuple[tuple[float, float], ...], ...] = ()
        if isinstance(fence_value, str):
            # A field file (relative to this file): its boundary with a margin, holes keep-out.
            fence_file = load_geofence(
                base_dir / fence_value,
                float(
                    _get(
                        m,
                        "geofence_margin_m",
                        (int, float),
                        DEFAULT_GEOFENCE_MARGIN_M,
                        source + ": mission",
                    )
                ),
                _get(m, "geofence_part", int, None, source + ": mission"),
            )
            fence, holes = fence_file.exterior, fence_file.holes
            if origin is None:
                origin = fence[0]  # the fence needs the mission frame from the start
        else:
            for key in ("geofence_margin_m", "geofence_part"):
                if key in m:
                    raise fail(f"mission.{key}", "applies to a geofence field file only")
            fence = tuple((float(p[0]), float(p[1])) for p in fence_value)
        planner = PlannerConfig(
            origin=origin,
            max_waypoint_distance_m=float(
                _get(m, "max_waypoint_distance_m", (int, float), 2000.0, source + ": mission")
            ),
            geofence=fence,
            geofence_holes=holes,
        )
        c = t["controller"]
        where = source + ": controller"
        failsafe = FailsafeParams(
            position_bridge_s=float(_get(c, "position_bridge_s", (int, float), 2.0, where)),
            heading_timeout_s=float(_get(c, "heading_timeout_s", (int, float), 0.5, where)),
            require_rtk_fixed=bool(_get(c, "require_rtk_fixed", bool, True, where)),
            rtk_loss=str(_get(c, "rtk_loss", str, "stop", where)),
            max_xte_abort_m=float(_get(c, "max_xte_abort_m", (int, float), 1.0, where)) or None,
        )
        speed_scale = float(_get(c, "speed_scale", (int, float), 1.0, where))
        if not 0 < speed_scale <= 1:
            raise fail("controller.speed_scale", f"{speed_scale} is not in (0, 1]")
        b = t["base"]
        wheel_factor = float(
            _get(b, "wheel_factor", (int, float), ROBUROC4.wheel_factor, source + ": base")
        )
        vehicle = VehicleParams(wheel_factor=wheel_factor)
        # No default: a robot told nothing would take the antenna for the centre, and every fix
        # would be off by the lever arm (tens of centimetres in turns) without a word.
        if "antenna_m" not in t["vehicle"]:
            raise fail(
                "vehicle.antenna_m",
                "is required: the GPS antenna from the centre of the vehicle, "
                "[x forward, y left] metres (tape-measured)",
            )
        antenna = _get(t["vehicle"], "antenna_m", list, None, source + ": vehicle")
        if (
            len(antenna) != 2
            or not all(isinstance(a, int | float) and not isinstance(a, bool) for a in antenna)
            or not all(math.isfinite(float(a)) for a in antenna)
        ):
            raise fail("vehicle.antenna_m", f"must be [x forward, y left] metres, got {antenna!r}")
        estimator = _get(c, "estimator", str, None, where)
        if estimator is not None and estimator not in ESTIMATORS:
            raise fail(
                "controller.estimator",
                f"{estimator!r} is not one of {', '.join(ESTIMATORS)}",
            )
        # None: the launcher puts it in the robot's state directory (DIR/calibration.toml).
        cal = _get(t["calibration"], "file", str, None, source + ": calibration")
        listen = str(_get(t["server"], "listen", str, "127.0.0.1:7310", source + ": server"))
        host, _, port = listen.rpartition(":")
        if not host or not port.isdigit():
            raise fail("server.listen", f"{listen!r} is not HOST:PORT")
        sv = t["server"]
        tls = _get(sv, "tls", str, None, source + ": server")
        allow = _get(sv, "allow_clients", list, None, source + ": server")
        control = ControllerConfig(
            battery_low_pct=int(_get(c, "battery_low_pct", int, 20, where)),
            battery_low_hold=bool(_get(c, "battery_low_hold", bool, False, where)),
        )
        runtime = RuntimeConfig(
            planner=planner,
            control=control,
            controller=str(_get(c, "name", str, "default", where)),
            estimator=estimator,
            speed_scale=speed_scale,
            failsafe=failsafe,
            vehicle=vehicle,
            antenna_m=(float(antenna[0]), float(antenna[1])),
            calibration_path=(base_dir / cal) if cal else None,
            listen_host=host,
            listen_port=int(port),
            tls_dir=(base_dir / tls) if tls else None,
            allowed_clients=frozenset(str(a) for a in allow) if allow else None,
            insecure=bool(_get(sv, "insecure", bool, False, source + ": server")),
            link_timeout_s=float(
                _get(sv, "link_timeout_s", (int, float), 5.0, source + ": server")
            ),
            link_loss=str(_get(sv, "link_loss", str, "hold", source + ": server")),
            mavlink=_mavlink(t["mavlink"], source, base_dir),
            ntrip=_ntrip(t["ntrip"], source, base_dir),
            correction_timeout_s=float(
                _get(t["ntrip"], "correction_timeout_s", (int, float), 10.0, source + ": ntrip")
            ),
        )
        g, k = t["gps"], t["compass"]
        if "port" not in g or "port" not in k:
            raise fail("gps.port" if "port" not in g else "compass.port", "is required")
        gps = SerialDeviceConfig(
            str(g["port"]),
            int(_get(g, "baudrate", int, 115200, source + ": gps")),
            int(_get(g, "rate_hz", int, 20, source + ": gps")),
            bool(_get(g, "listen_only", bool, False, source + ": gps")),
        )
        compass = SerialDeviceConfig(
            str(k["port"]),
            int(_get(k, "baudrate", int, 19200, source + ": compass")),
            int(_get(k, "rate_hz", int, 20, source + ": compass")),
            bool(_get(k, "listen_only", bool, False, source + ": compass")),
        )
        return RobotConfig(
            runtime=runtime,
            gps=gps,
            mb100_port=str(_get(g, "mb100_port", str, "A", source + ": gps")),
            compass=compass,
            base_host=str(_get(b, "host", str, "192.168.0.2", source + ": base")),
            base_port=int(_get(b, "port", int, 60000, source + ": base")),
        )
    except ConfigError:
        raise
    except (ValueError, TypeError) as e:
        raise ConfigError(f"{source}: {e}") from None


def _mavlink(m: Mapping[str, Any], source: str, base_dir: Path) -> MavlinkConfig | None:
    """[mavlink]: urls (pymavlink-style), sysid, signing_key_file, state_dir (default: the
    configuration's folder, where the signing timestamp is kept)."""
    if not m:
        return None
    where = source + ": mavlink"
    urls = []
    for u in _get(m, "urls", list, [], where):
        try:
            urls.append(parse_url(str(u)))
        except ValueError as e:
            raise ConfigError(f"{source}: mavlink.urls: {e}") from None
    key = _get(m, "signing_key_file", str, None, where)
    state = _get(m, "state_dir", str, ".", where)
    try:
        return MavlinkConfig(
            urls=tuple(urls),
            sysid=int(_get(m, "sysid", int, 1, where)),
            signing_key_file=(base_dir / key) if key else None,
            state_dir=base_dir / state,
        )
    except ValueError as e:
        raise ConfigError(f"{source}: mavlink: {e}") from None


def _ntrip(n: Mapping[str, Any], source: str, base_dir: Path) -> NtripConfig | None:
    """[ntrip]: host, port, mountpoint, user, password_file or password_env, gga_interval_s."""
    if not n:
        return None
    where = source + ": ntrip"
    for key in ("host", "mountpoint"):
        if key not in n:
            raise ConfigError(f"{source}: ntrip.{key}: is required")
    pw_file = _get(n, "password_file", str, None, where)
    try:
        return NtripConfig(
            host=str(_get(n, "host", str, "", where)),
            mountpoint=str(_get(n, "mountpoint", str, "", where)),
            port=int(_get(n, "port", int, 2101, where)),
            user=str(_get(n, "user", str, "", where)),
            password_file=(base_dir / pw_file) if pw_file else None,
            password_env=_get(n, "password_env", str, None, where),
            gga_interval_s=float(_get(n, "gga_interval_s", (int, float), 10.0, where)),
        )
    except ValueError as e:
        raise ConfigError(f"{source}: {e}") from None


def load_robot_config(path: str | Path) -> RobotConfig:
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as e:
        raise ConfigError(f"{p}: cannot read: {e.strerror or e}") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{p}: not valid TOML: {e}") from None
    return parse_robot_config(data, str(p), p.parent)
