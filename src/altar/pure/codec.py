"""Datagram → telegram dispatch for each side of the link (sans-IO; device note §3).

A client (driver) decodes what a server sends with `decode_server`; a server (emulator) decodes
what a client sends with `decode_client`. Both raise only `PureDecodeError`.
"""

from __future__ import annotations

import struct
from collections.abc import Callable

from altar.pure.commands import (
    COMMAND_PREFIX_SIZE,
    Command,
    DifferentialCommand,
    IoCardCommand,
)
from altar.pure.errors import PureDecodeError
from altar.pure.ids import ERROR_HEADER, STATUS_HEADER, Action, ServiceId
from altar.pure.layout import StatusLayout
from altar.pure.replies import ErrorTelegram, Reply, decode_reply
from altar.pure.requests import (
    REQUEST_PREFIX_SIZE,
    GetProperties,
    OtherRequest,
    QueryDirectory,
    QueryIoCard,
    ReplaceLocalization,
    Request,
    Subscribe,
)
from altar.pure.status import (
    STATUS_PREFIX_SIZE,
    BatteryStatus,
    DifferentialStatus,
    IoCardStatus,
    LocalizationStatus,
    Status,
    TelemeterStatus,
)
from altar.pure.wire import build

ServerTelegram = Reply | Status | ErrorTelegram
ClientTelegram = Request | Command

_DEFAULT_LAYOUT = StatusLayout()

_STATUS: dict[int, Callable[[bytes, StatusLayout], Status]] = {
    ServiceId.IOCARD: IoCardStatus.decode,
    ServiceId.TELEMETER: TelemeterStatus.decode,
    ServiceId.BATTERY: BatteryStatus.decode,
    ServiceId.LOCALIZATION: LocalizationStatus.decode,
    ServiceId.DIFFERENTIAL: DifferentialStatus.decode,
}

_COMMANDS: dict[int, Callable[[bytes, StatusLayout], Command]] = {
    ServiceId.DIFFERENTIAL: DifferentialCommand.decode,
    ServiceId.IOCARD: IoCardCommand.decode,
}


def decode_server(data: bytes, layout: StatusLayout = _DEFAULT_LAYOUT) -> ServerTelegram:
    """Decode a datagram a robuBOX sends: reply, status notification or error telegram.

    `layout` sizes the IOCard and Telemeter statuses (read it from the base's properties).
    """
    data = bytes(data)
    if not data:
        raise PureDecodeError("empty datagram")
    first = data[0]
    if first == ERROR_HEADER:
        return ErrorTelegram(data[1:])
    if first != STATUS_HEADER:
        return decode_reply(data)
    if len(data) < STATUS_PREFIX_SIZE:
        raise PureDecodeError(f"status: {len(data)} bytes, shorter than the 11-byte prefix")
    (service,) = struct.unpack_from("<H", data, 1)
    decoder = _STATUS.get(service)
    if decoder is None:
        raise PureDecodeError(f"status: no layout for service {service}")
    return decoder(data, layout)


def decode_client(data: bytes, layout: StatusLayout = _DEFAULT_LAYOUT) -> ClientTelegram:
    """Decode a datagram a client sends a robuBOX: a request or a command.

    A request with a valid prefix but an action/target pair without a layout here decodes to
    `OtherRequest`, so a server can answer it with an error code.
    """
    data = bytes(data)
    if not data:
        raise PureDecodeError("empty datagram")
    first = data[0]
    if first == STATUS_HEADER:
        if len(data) < COMMAND_PREFIX_SIZE:
            raise PureDecodeError(f"command: {len(data)} bytes, shorter than the 3-byte prefix")
        (service,) = struct.unpack_from("<H", data, 1)
        decoder = _COMMANDS.get(service)
        if decoder is None:
            raise PureDecodeError(f"command: no layout for service {service}")
        return decoder(data, layout)
    if first == ERROR_HEADER:
        raise PureDecodeError("request: header byte 0x00 is reserved for error telegrams")
    if len(data) < REQUEST_PREFIX_SIZE:
        raise PureDecodeError(f"request: {len(data)} bytes, shorter than the 4-byte prefix")
    header, action, target = struct.unpack_from("<BBH", data)
    if action == Action.GET:
        return GetProperties.decode(data)
    if action == Action.QUERY and target == ServiceId.DIRECTORY:
        return QueryDirectory.decode(data)
    if action == Action.QUERY and target == ServiceId.IOCARD:
        return QueryIoCard.decode(data)
    if action == Action.INSERT and target == ServiceId.NOTIFICATION:
        return Subscribe.decode(data)
    if action == Action.REPLACE and target == ServiceId.LOCALIZATION:
        return ReplaceLocalization.decode(data)
    payload = data[REQUEST_PREFIX_SIZE:]
    return build("OtherRequest", lambda: OtherRequest(action, target, payload, header))
