"""robuBOX "PURE" UDP telegrams of the RobuROC4 base (device note `roburoc4-pure-udp.md`).

Sans-IO: frozen dataclasses that `encode()` to the exact little-endian bytes of the manual, and
two decoders, `decode_server` (what a base sends) and `decode_client` (what a client sends), that
raise only `PureDecodeError`. `units` converts between true and base units (wheel factor).
"""

from altar.pure.codec import ClientTelegram, ServerTelegram, decode_client, decode_server
from altar.pure.commands import DifferentialCommand, IoCardCommand
from altar.pure.errors import PureDecodeError
from altar.pure.ids import (
    DEFAULT_REQUEST_HEADER,
    TICK_S,
    Action,
    BatteryState,
    ErrorCode,
    IoType,
    LocalizationFlag,
    ServiceId,
)
from altar.pure.layout import StatusLayout
from altar.pure.replies import (
    Ack,
    BatteryPropertiesReply,
    DescriptionReply,
    DifferentialPropertiesReply,
    DirectoryEntry,
    DirectoryReply,
    ErrorTelegram,
    IoCardPropertiesReply,
    LocalizationPropertiesReply,
    NotificationReply,
    PropertiesReply,
    Reply,
    Subscription,
    TelemeterGeometry,
    TelemeterPropertiesReply,
)
from altar.pure.requests import (
    GetProperties,
    OtherRequest,
    QueryDirectory,
    QueryIoCard,
    ReplaceLocalization,
    Request,
    Subscribe,
)
from altar.pure.status import (
    BatteryStatus,
    DifferentialStatus,
    IoCardStatus,
    LocalizationStatus,
    Status,
    TelemeterStatus,
    ticks_to_s,
)
from altar.pure.units import (
    CommandLimits,
    OdometryPose,
    command_from_true,
    rescale_odometry,
    to_base,
    to_true,
)

__all__ = [
    "DEFAULT_REQUEST_HEADER",
    "TICK_S",
    "Ack",
    "Action",
    "BatteryPropertiesReply",
    "BatteryState",
    "BatteryStatus",
    "ClientTelegram",
    "CommandLimits",
    "DescriptionReply",
    "DifferentialCommand",
    "DifferentialPropertiesReply",
    "DifferentialStatus",
    "DirectoryEntry",
    "DirectoryReply",
    "ErrorCode",
    "ErrorTelegram",
    "GetProperties",
    "IoCardCommand",
    "IoCardPropertiesReply",
    "IoCardStatus",
    "IoType",
    "LocalizationFlag",
    "LocalizationPropertiesReply",
    "LocalizationStatus",
    "NotificationReply",
    "OdometryPose",
    "OtherRequest",
    "PropertiesReply",
    "PureDecodeError",
    "QueryDirectory",
    "QueryIoCard",
    "ReplaceLocalization",
    "Reply",
    "Request",
    "ServerTelegram",
    "ServiceId",
    "Status",
    "StatusLayout",
    "Subscribe",
    "Subscription",
    "TelemeterGeometry",
    "TelemeterPropertiesReply",
    "TelemeterStatus",
    "command_from_true",
    "decode_client",
    "decode_server",
    "rescale_odometry",
    "ticks_to_s",
    "to_base",
    "to_true",
]
