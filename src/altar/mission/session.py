"""The mission-control session core: one sans-IO state machine for every ground station.

It holds the rules the ALTAR protocol server and the MAVLink endpoint share, so a robot commanded
over both follows one rule set:

- control: the first client whose commanding request is *accepted* holds control; the others are
  refused commanding requests until it is released (anyone may Abort: the shells never ask);
- link loss: wall seconds since Mission Control was last heard (the controller, or, once it has
  left, any live client), and the timeout after which control is released;
- arming: MAVLink motion needs an armed vehicle; an ALTAR Set mode arms implicitly;
- subscription due times, in ticks of the robot clock (statuses and MAVLink streams alike);
- the restart notice: after a restart from kept state, system error 0x09 is due to every new
  client and every `RESTART_NOTICE_PERIOD_S` wall seconds to all, until a commanding request is
  accepted.

Nothing here reads a clock: every call is given the wall time or the tick it happens at. A client
is any hashable key — an ALTAR connection, or a MAVLink ground station (sysid, compid, link).
"""

from __future__ import annotations

import math
from collections.abc import Hashable
from dataclasses import dataclass, field

#: Wall seconds between repeats of the restart notice (system error 0x09).
RESTART_NOTICE_PERIOD_S = 1.0


@dataclass(slots=True)
class Subscription:
    """A periodic stream: due every `period_ticks`, aligned on the client's origin tick."""

    period_ticks: int
    next_due: int
    first: bool = True


@dataclass(slots=True)
class _Client:
    origin_tick: int
    last_heard_wall_s: float
    subs: dict[Hashable, Subscription] = field(default_factory=dict)


class MissionSession:
    """The control rule, link loss, arming and subscription schedules of one robot."""

    def __init__(self, link_timeout_s: float = 5.0) -> None:
        if not (link_timeout_s > 0 and math.isfinite(link_timeout_s)):
            raise ValueError(f"link_timeout_s {link_timeout_s!r} must be > 0 s and finite")
        self.link_timeout_s = link_timeout_s
        self._clients: dict[Hashable, _Client] = {}
        self._controller: Hashable | None = None
        self._departed_controller_wall_s: float | None = None
        self._last_heard_any_wall_s: float | None = None
        self.armed = False
        #: A restart notice is pending (0x09), and when it was last sent to all (wall s).
        self.restart_pending = False
        self._restart_sent_wall_s: float | None = None

    # --- clients --------------------------------------------------------------------------
    def join(self, client: Hashable, tick: int, wall_s: float) -> None:
        """A client appeared (connected, or first heard); its streams align on the next tick."""
        if client not in self._clients:
            self._clients[client] = _Client(tick + 1, wall_s)

    def leave(self, client: Hashable) -> None:
        """A client is gone. A controller that leaves is as lost as a silent one: the link-loss
        count goes on from its last packet until another client takes control."""
        state = self._clients.pop(client, None)
        if state is not None and self._controller == client:
            self._controller = None
            self._departed_controller_wall_s = state.last_heard_wall_s

    def heard(self, client: Hashable, wall_s: float) -> None:
        """Bytes (ALTAR) or a heartbeat (MAVLink) arrived from the client."""
        state = self._clients.get(client)
        if state is not None:
            state.last_heard_wall_s = wall_s
        if self._last_heard_any_wall_s is None or wall_s > self._last_heard_any_wall_s:
            self._last_heard_any_wall_s = wall_s

    def knows(self, client: Hashable) -> bool:
        return client in self._clients

    def clients(self) -> list[Hashable]:
        return list(self._clients)

    def last_heard_wall_s(self, client: Hashable) -> float | None:
        state = self._clients.get(client)
        return None if state is None else state.last_heard_wall_s

    def silent_clients(self, wall_s: float, timeout_s: float) -> list[Hashable]:
        """Clients not heard for more than `timeout_s` (a connectionless shell forgets them)."""
        return [c for c, s in self._clients.items() if wall_s - s.last_heard_wall_s > timeout_s]

    # --- control --------------------------------------------------------------------------
    @property
    def controller(self) -> Hashable | None:
        return self._controller

    def holds_control(self, client: Hashable) -> bool:
        return self._controller is not None and self._controller == client

    def may_command(self, client: Hashable) -> bool:
        """False when another client holds control (the request is refused)."""
        return self._controller is None or self._controller == client

    def commanded(self, client: Hashable, accepted: bool) -> None:
        """A commanding request was answered: control is taken by the first *accepted* one (a
        rejected one changes nothing)."""
        if accepted:
            # Someone took charge of the restarted robot: the notice has been read.
            self.restart_pending = False
        if accepted and self._controller is None and client in self._clients:
            self._controller = client
            self._departed_controller_wall_s = None

    def controller_silent_s(self, wall_s: float) -> float | None:
        """Wall seconds since Mission Control was last heard: the client holding control; after
        it left (and until another takes control), any client. None: no client has control."""
        if self._controller is not None:
            return wall_s - self._clients[self._controller].last_heard_wall_s
        if self._departed_controller_wall_s is not None:
            last = self._departed_controller_wall_s
            if self._last_heard_any_wall_s is not None:
                last = max(last, self._last_heard_any_wall_s)
            return wall_s - last
        return None

    def release_control(self) -> None:
        """Free control for the next commanding client (a lost MCC no longer holds it)."""
        self._controller = None
        self._departed_controller_wall_s = None

    def check_link(self, wall_s: float) -> float | None:
        """The link-loss watchdog: when Mission Control has been silent for more than
        `link_timeout_s`, release control and return how long it was silent; else None."""
        silent = self.controller_silent_s(wall_s)
        if silent is None or silent <= self.link_timeout_s:
            return None
        self.release_control()
        return silent

    # --- the restart notice -----------------------------------------------------------------
    def announce_restart(self) -> None:
        """The runtime came up from kept state: 0x09 is due now and until a command is accepted."""
        self.restart_pending = True
        self._restart_sent_wall_s = None

    def restart_notice_due(self, wall_s: float) -> bool:
        """True when 0x09 is to be sent to every client now (then every period); a new client
        gets it on connecting, whatever this says."""
        if not self.restart_pending:
            return False
        last = self._restart_sent_wall_s
        if last is not None and wall_s - last < RESTART_NOTICE_PERIOD_S:
            return False
        self._restart_sent_wall_s = wall_s
        return True

    # --- arming ---------------------------------------------------------------------------
    def arm(self) -> None:
        self.armed = True

    def disarm(self) -> None:
        self.armed = False

    # --- subscriptions --------------------------------------------------------------------
    def subscribe(self, client: Hashable, key: Hashable, period_ticks: int, tick: int) -> None:
        """(Re)start a stream: first due at the next tick, then on the client's period grid."""
        if period_ticks < 1:
            raise ValueError(f"period_ticks {period_ticks!r} must be ≥ 1")
        state = self._clients.get(client)
        if state is not None:
            state.subs[key] = Subscription(period_ticks, tick + 1)

    def cancel(self, client: Hashable, key: Hashable) -> None:
        state = self._clients.get(client)
        if state is not None:
            state.subs.pop(key, None)

    def cancel_all(self, client: Hashable) -> None:
        state = self._clients.get(client)
        if state is not None:
            state.subs.clear()

    def subscriptions(self, client: Hashable) -> dict[Hashable, int]:
        """Stream → period (ticks) of a client."""
        state = self._clients.get(client)
        return {} if state is None else {k: s.period_ticks for k, s in state.subs.items()}

    def due(self, client: Hashable, tick: int, max_burst: int = 1) -> list[tuple[Hashable, int]]:
        """The streams due at `tick`, each with how many samples it owes: 1, or after a stall up
        to `max_burst` (N ticks of a scaled clock can pass within one wall tick); the first
        sample is always one."""
        state = self._clients.get(client)
        if state is None or not state.subs:
            return []
        out: list[tuple[Hashable, int]] = []
        origin = state.origin_tick
        for key, sub in state.subs.items():
            if tick < sub.next_due:
                continue
            p = sub.period_ticks
            if sub.first:
                n = 1
                sub.first = False
            else:
                n = min((tick - sub.next_due) // p + 1, max(1, max_burst))
            sub.next_due = origin + ((tick - origin) // p + 1) * p
            out.append((key, n))
        return out


class DeadMan:
    """The manual-driving dead-man: a drive command holds for `timeout_s` wall seconds; after
    that the vehicle is to be stopped. Fed by every shell's drive commands (ALTAR Set
    differential, MAVLink MANUAL_CONTROL) through the robot's controller."""

    def __init__(self, timeout_s: float) -> None:
        if not (timeout_s > 0 and math.isfinite(timeout_s)):
            raise ValueError(f"dead-man timeout {timeout_s!r} must be > 0 s")
        self.timeout_s = timeout_s
        self._last_wall_s: float | None = None

    def feed(self, wall_s: float) -> None:
        self._last_wall_s = wall_s

    def clear(self) -> None:
        self._last_wall_s = None

    @property
    def armed(self) -> bool:
        """A drive command is holding (not yet expired or cleared)."""
        return self._last_wall_s is not None

    def expired(self, wall_s: float) -> bool:
        """True once when the last command is older than the timeout (then cleared)."""
        if self._last_wall_s is None or wall_s - self._last_wall_s <= self.timeout_s:
            return False
        self._last_wall_s = None
        return True
