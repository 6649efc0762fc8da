"""The one dialect of swpd's sans-I/O codecs (h11's model): bytes in, a list of events out.

Every codec that reads a byte stream or datagrams — the PLC line protocol
(:class:`swpd.plc.LineDecoder`), the Ethernet Server client and server
(:class:`swpd.robot.eserver.ClientProtocol`, :class:`~swpd.robot.eserver.ServerProtocol`),
the RS-232C link (:class:`swpd.robot.bsc.Link`) and HSES, client and server
(:class:`swpd.robot.hses.ClientExchange`, :class:`~swpd.robot.hses.RequestDecoder`) —
has ``receive_data(data: bytes) -> list[Event]``: it does no I/O and keeps no clock, and
what it found (a line, an answer, a reply, a malformed frame, and for the link the actions
it asks of its I/O layer: bytes to send, a timer) comes back as :class:`Event` instances,
in order. The I/O layers (``*_client.py``, ``plc.PlcServer``, ``sim/*_server.py``) only
move bytes and act on events. ``swpd.robot.hostctrl`` is not among them: it formats and
parses the text of the host-control commands that the Ethernet Server and the serial link
carry, and never sees a byte stream.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable


class Event:
    """The base of every codec event (each a frozen dataclass naming what happened)."""

    __slots__ = ()


@runtime_checkable
class Codec(Protocol):
    """What every codec offers; the I/O layer feeds it what arrived, in order."""

    def receive_data(self, data: bytes) -> list[Event]:
        ...  # pragma: no cover - a protocol


__all__ = ["Event", "Codec"]
