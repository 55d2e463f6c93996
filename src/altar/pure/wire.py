"""Little-endian field checks and packing shared by every telegram (device note §2)."""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from altar.pure.errors import PureDecodeError

T = TypeVar("T")

#: Largest finite IEEE-754 binary32 value.
F32_MAX = 3.4028234663852886e38

_UINT_BITS = {"u8": 8, "u16": 16, "u32": 32, "u64": 64}


def check_uint(owner: str, name: str, value: int, kind: str) -> None:
    """Raise ValueError unless `value` is an int that fits the unsigned wire type `kind`."""
    bits = _UINT_BITS[kind]
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < (1 << bits):
        raise ValueError(f"{owner}.{name} must be a {kind} (0..{(1 << bits) - 1}), got {value!r}")


def check_range(owner: str, name: str, value: int, lo: int, hi: int) -> None:
    """Raise ValueError unless lo <= value <= hi (an int)."""
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ValueError(f"{owner}.{name} must be an int in {lo}..{hi}, got {value!r}")


def check_f32(owner: str, name: str, value: float) -> None:
    """Raise ValueError unless `value` is finite and representable as a binary32."""
    if not isinstance(value, (int, float)) or not math.isfinite(value) or abs(value) > F32_MAX:
        raise ValueError(f"{owner}.{name} must be a finite float32, got {value!r}")


def check_f64(owner: str, name: str, value: float) -> None:
    """Raise ValueError unless `value` is a finite float."""
    if not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{owner}.{name} must be a finite float, got {value!r}")


def check_f32s(owner: str, name: str, values: Sequence[float]) -> None:
    for i, v in enumerate(values):
        check_f32(owner, f"{name}[{i}]", v)


def expect_len(what: str, data: bytes, size: int) -> None:
    """Raise PureDecodeError unless the datagram is exactly `size` bytes."""
    if len(data) != size:
        raise PureDecodeError(f"{what}: expected {size} bytes, got {len(data)}: {data[:16].hex()}")


def unpack(what: str, fmt: str, data: bytes, offset: int = 0) -> tuple[Any, ...]:
    """struct.unpack_from with the library error turned into PureDecodeError."""
    try:
        return struct.unpack_from(fmt, data, offset)
    except struct.error as e:
        raise PureDecodeError(f"{what}: {e}") from e


def build(what: str, factory: Callable[[], T]) -> T:
    """Construct a telegram from decoded fields; a validation failure becomes PureDecodeError."""
    try:
        return factory()
    except ValueError as e:
        raise PureDecodeError(f"{what}: {e}") from e


def pack_bits(bits: Sequence[bool]) -> bytes:
    """Bit k of byte j is element 8j+k (device note §8, inferred); floor((n-1)/8)+1 bytes."""
    out = bytearray((len(bits) + 7) // 8)
    for i, b in enumerate(bits):
        if b:
            out[i >> 3] |= 1 << (i & 7)
    return bytes(out)


def unpack_bits(data: bytes, n: int) -> tuple[bool, ...]:
    """Inverse of pack_bits; padding bits beyond n are ignored."""
    return tuple(bool(data[i >> 3] >> (i & 7) & 1) for i in range(n))


def bit_bytes(n: int) -> int:
    """Bytes that carry n packed bits: floor((n-1)/8)+1, and 0 for none."""
    return (n + 7) // 8
