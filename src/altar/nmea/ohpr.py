"""OS5000 `$OHPR`: the field list is configurable (the compass's `X` mask), the order fixed.

Quirks (device note §7): a space, not a comma, after the name; a comma before `*`; a checksum
that leaves that comma out (see checksum.ohpr_checksum).
"""

from __future__ import annotations

from dataclasses import dataclass

from altar.nmea.errors import NmeaError
from altar.nmea.fields import decimal
from altar.nmea.sentences import Ohpr

# (mask bit, CLI names, Ohpr attributes) in the device's fixed output order [M p.15].
_BITS: tuple[tuple[int, tuple[str, ...], tuple[str, ...]], ...] = (
    (1, ("heading",), ("heading_deg",)),
    (2, ("pitch",), ("pitch_deg",)),
    (4, ("roll",), ("roll_deg",)),
    (8, ("temp",), ("temperature_c",)),
    (16, ("depth",), ("depth_ft",)),
    (32, ("mag",), ("mag_length",)),
    (64, ("mx", "my", "mz"), ("mx", "my", "mz")),
    (128, ("acc",), ("accel_length_g",)),
    (256, ("ax", "ay", "az"), ("ax_g", "ay_g", "az_g")),
    (1024, ("gx", "gy"), ("gyro_x", "gyro_y")),
)
_KNOWN_BITS = sum(bit for bit, _, _ in _BITS)
FIELD_NAMES: tuple[str, ...] = tuple(n for _, names, _ in _BITS for n in names)


@dataclass(frozen=True, slots=True)
class OhprLayout:
    """Which fields an `$OHPR` line carries, from the OS5000 `X` mask (default 65)."""

    mask: int = 65

    def __post_init__(self) -> None:
        if self.mask <= 0 or self.mask & ~_KNOWN_BITS:
            raise ValueError(
                f"OS5000 field mask {self.mask} is not a sum of the known bits "
                f"{', '.join(str(b) for b, _, _ in _BITS)}"
            )

    @staticmethod
    def from_names(names: str | list[str] | tuple[str, ...]) -> OhprLayout:
        """`heading,mx,my,mz` (any order; the device sends them in its fixed order)."""
        if isinstance(names, str):
            names = [n.strip().lower() for n in names.split(",") if n.strip()]
        wanted = set(names)
        unknown = wanted - set(FIELD_NAMES)
        if unknown:
            raise ValueError(
                f"unknown OHPR field(s) {', '.join(sorted(unknown))}; "
                f"known: {','.join(FIELD_NAMES)}"
            )
        mask = 0
        for bit, group, _ in _BITS:
            present = wanted & set(group)
            if present and present != set(group):
                raise ValueError(
                    f"OHPR fields {','.join(group)} are one mask bit ({bit}): give all of them"
                )
            if present:
                mask |= bit
        if not mask:
            raise ValueError("no OHPR fields given")
        return OhprLayout(mask)

    @property
    def attributes(self) -> tuple[str, ...]:
        """Ohpr attribute names, in the order the values appear on the line."""
        return tuple(a for bit, _, attrs in _BITS if self.mask & bit for a in attrs)

    @property
    def names(self) -> tuple[str, ...]:
        """CLI field names in line order."""
        return tuple(n for bit, names, _ in _BITS if self.mask & bit for n in names)


DEFAULT_LAYOUT = OhprLayout(65)


def parse_ohpr(body: str, layout: OhprLayout = DEFAULT_LAYOUT) -> Ohpr:
    """`body` is the text between `$` and `*`, starting `OHPR ` (checksum already verified)."""
    values = body[5:]
    if not values.endswith(","):
        raise NmeaError("OHPR: missing the comma before '*'")
    parts = values[:-1].split(",")
    attrs = layout.attributes
    if len(parts) != len(attrs):
        raise NmeaError(
            f"OHPR: {len(parts)} values, but fields {','.join(layout.names)} "
            f"(mask {layout.mask}) need {len(attrs)}"
        )
    kwargs: dict[str, float | None] = {}
    for attr, text in zip(attrs, parts, strict=True):
        value = decimal(text, f"OHPR {attr}")
        kwargs[attr] = value
    return Ohpr(**kwargs)
