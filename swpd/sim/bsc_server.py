"""The fake controller's RS-232C data transmission on a pseudo-terminal.

``serve_serial(model)`` opens a pty pair, keeps the master side and runs the controller end
of :class:`swpd.robot.bsc.Link` on it; ``.address`` is the slave's path (give it to
``SerialController`` or to any serial terminal), and with ``link_path`` a symlink there
points to it (``swpd sim --serial-link PATH``). Commands arrive with header 01,000
(``"<CMD> <data>\\r"``) and are answered with 90,000 (status / error code) or 90,001 (data).

``faults`` injects line noise for tests: an object with ``to_host(data) -> bytes`` and / or
``from_host(data) -> bytes`` (see :class:`NoisyLine`); ``silent = True`` makes the
controller stop answering (a cut cable).
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import random
import tty
from pathlib import Path

from ..log import get_logger
from ..robot import bsc
from .hostctrl import UNSUPPORTED, execute
from .robot import RobotModel

log = get_logger("swpd.sim.bsc")


class NoisyLine:
    """Deterministic line noise: flips one bit of a byte with probability ``flip``, drops a
    byte with probability ``drop``; at most ``max_faults`` faults in all (None: no limit).

    ``parity=True`` models the controller's 8E1 line: the receiving UART detects the flipped
    bit and the byte is read as NUL (a pty has no parity bit, so this is done here)."""

    def __init__(self, flip: float = 0.0, drop: float = 0.0, seed: int = 0,
                 max_faults: int | None = None, directions: tuple[str, ...] = ("to_host", "from_host"),
                 parity: bool = False):
        self.flip, self.drop = flip, drop
        self.parity = parity
        self.rng = random.Random(seed)
        self.max_faults = max_faults
        self.directions = directions
        self.faults = 0
        self.log: list[tuple[str, str, int]] = []

    def _apply(self, direction: str, data: bytes) -> bytes:
        if direction not in self.directions:
            return data
        out = bytearray()
        for b in data:
            budget = self.max_faults is None or self.faults < self.max_faults
            r = self.rng.random()
            if budget and r < self.drop:
                self.faults += 1
                self.log.append((direction, "drop", b))
                continue
            if budget and r < self.drop + self.flip:
                self.faults += 1
                self.log.append((direction, "flip", b))
                b = 0 if self.parity else b ^ (1 << self.rng.randrange(8))
            out.append(b)
        return bytes(out)

    def to_host(self, data: bytes) -> bytes:
        return self._apply("to_host", data)

    def from_host(self, data: bytes) -> bytes:
        return self._apply("from_host", data)


class SerialServer:
    def __init__(self, model: RobotModel, timers: bsc.BscTimers = bsc.BscTimers(), faults=None):
        self.model = model
        self.link = bsc.Link(timers, name="controller", priority=False)
        self._pending: tuple[str, str] | None = None  # the answer waiting for the host's EOT
        self.faults = faults
        self.silent = False
        self.address: str = ""
        self.link_path: Path | None = None
        self.commands_served = 0
        self.failures: list[bsc.LinkFailed] = []
        self._master = self._slave = -1
        self._timer: asyncio.TimerHandle | None = None
        self._out = bytearray()
        self._loop: asyncio.AbstractEventLoop | None = None

    async def start(self, link_path: str | None = None) -> None:
        self._loop = asyncio.get_running_loop()
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)  # no echo, no line editing before a client sets its own mode
        os.set_blocking(self._master, False)
        self.address = os.ttyname(self._slave)
        if link_path:
            p = Path(link_path)
            if p.is_symlink() or p.exists():
                if not p.is_symlink():
                    raise FileExistsError(f"{p} exists and is not a symlink; not replacing it")
                p.unlink()
            p.symlink_to(self.address)
            self.link_path = p
        self._loop.add_reader(self._master, self._readable)

    async def close(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
        if self._loop is not None and self._master >= 0:
            self._loop.remove_reader(self._master)
            self._loop.remove_writer(self._master)
        for fd in (self._master, self._slave):
            if fd >= 0:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._master = self._slave = -1
        if self.link_path is not None and self.link_path.is_symlink():
            with contextlib.suppress(OSError):
                self.link_path.unlink()

    # ------------------------------------------------------------------ I/O
    def _readable(self) -> None:
        try:
            data = os.read(self._master, 4096)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            return
        if not data or self.silent:
            return
        if self.faults is not None and hasattr(self.faults, "from_host"):
            data = self.faults.from_host(data)
        self._run(self.link.receive_data(data))

    def _write(self, data: bytes) -> None:
        if self.faults is not None and hasattr(self.faults, "to_host"):
            data = self.faults.to_host(data)
        self._out += data
        self._flush()

    def _flush(self) -> None:
        while self._out:
            try:
                n = os.write(self._master, bytes(self._out))
            except (BlockingIOError, InterruptedError):
                self._loop.add_writer(self._master, self._flush)
                return
            except OSError:
                self._out.clear()
                return
            del self._out[:n]
        with contextlib.suppress(Exception):
            self._loop.remove_writer(self._master)

    def _on_timer(self) -> None:
        self._timer = None
        self._run(self.link.timeout())

    def _run(self, actions: list) -> None:
        for a in actions:
            if isinstance(a, bsc.Send):
                self._write(a.data)
            elif isinstance(a, bsc.StartTimer):
                if self._timer is not None:
                    self._timer.cancel()
                self._timer = self._loop.call_later(a.seconds, self._on_timer)
            elif isinstance(a, bsc.StopTimer):
                if self._timer is not None:
                    self._timer.cancel()
                    self._timer = None
            elif isinstance(a, bsc.MessageReceived):
                self._pending = self._reply(a)
            elif isinstance(a, bsc.LinkFailed):
                self.failures.append(a)
                log.debug("serial link failure", reason=str(a))
        if self._pending is not None and self.link.state == "idle":
            header, answer = self._pending
            self._pending = None
            self._run(self.link.send_message(header, answer))

    def _reply(self, msg: bsc.MessageReceived) -> tuple[str, str]:
        """Execute the command now; the answer goes out once the host's EOT ended its message."""
        text = msg.text[:-1] if msg.text.endswith("\r") else msg.text
        if msg.header != bsc.HEADER_COMMAND:
            header, answer = bsc.HEADER_STATUS, UNSUPPORTED
        else:
            command, _, data = text.partition(" ")
            reply = execute(self.model, command.strip().upper(), data)
            header = bsc.HEADER_DATA if reply.is_data else bsc.HEADER_STATUS
            answer = reply.text
        self.commands_served += 1
        return header, answer + "\r"


async def serve_serial(model: RobotModel, link_path: str | None = None, *,
                       timers: bsc.BscTimers = bsc.BscTimers(), faults=None) -> SerialServer:
    """Start the serial fake on a new pty; ``.address`` is the slave path, ``await .close()``."""
    server = SerialServer(model, timers=timers, faults=faults)
    await server.start(link_path)
    return server
