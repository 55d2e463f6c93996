"""The counts that size IOCard and Telemeter telegrams, as a base reports them in its properties."""

from __future__ import annotations

from dataclasses import dataclass

from altar.pure.wire import check_range

_MAX_COUNT = 4096  # far above any robuBOX; keeps a garbage count from sizing a huge telegram


@dataclass(frozen=True, slots=True)
class StatusLayout:
    """I/O and telemeter counts. Defaults are the RobuROC4's (9 AI, 0 AO, 22 DI, 8 DO, 2 sonars)."""

    n_ai: int = 9
    n_ao: int = 0
    n_di: int = 22
    n_do: int = 8
    n_telemeters: int = 2

    def __post_init__(self) -> None:
        for name in ("n_ai", "n_ao", "n_di", "n_do", "n_telemeters"):
            check_range("StatusLayout", name, getattr(self, name), 0, _MAX_COUNT)
