"""asyncio UDP client for the High-Speed Ethernet Server: the ``hses`` Controller backend.

Transport rules (see protocols/hses.md, "swpd's client"):

- One request in flight (an asyncio lock); each request gets the next id 1..255 and only a
  reply carrying that id and the request's service is taken; anything else — late replies
  to requests given up on, second copies, malformed datagrams — is counted and dropped.
- Every wait is bounded by ``timeout_s``. Reads and idempotent state settings (status,
  position, alarms, variables, servo on/off, hold on/off, alarm reset, variable writes:
  doing them twice leaves the controller as doing them once) are re-sent up to ``retries``
  times, with the same id, so a late reply to the first copy still answers.
- Fast path (``fast_wait_s``, config ``controller.hses_fast_wait_s``, 0 = off, the
  default): right after sending, the client waits up to ``fast_wait_s`` on the socket itself
  for the reply, blocking the event loop that long; after three misses (or replies slower
  than half the budget) in a row it rests for 100 requests. Off unless measured worth it on
  the deployed link (bench/bench_hses.py prints both).
- A move is sent exactly once (never retried) with an id of its own. If its reply does not
  come within ``timeout_s`` the call raises ``MoveOutcomeUnknown`` at once: what the move
  did is decided by ``swpd.robot.transaction`` (protocols/motion-faults.md), not here. The
  id of a move whose reply was lost is not given to another request for ``move_window_s``
  (a late reply to it cannot answer a later request), and a late reply to it that says
  "accepted" (the controller took a late copy) is reported to the ``watch_late_moves``
  callbacks, which hold the robot.
- The arm configuration (the 0x75 reply's form, extended form and tool: which joint solution
  reaching the pose the arm is in) of the last position read is sent in 0x8A moves, read again
  when older than ARM_FRESH_S, as the Ethernet Server and serial links do (``hostctrl``): a
  straight move naming another form asks the controller for another joint solution of the
  target, never what an approach onto a seam means.
"""

from __future__ import annotations

import asyncio
import errno
import select
import socket
import time

from ..geometry import Pose
from ..log import get_logger
from . import hses as h
from .base import (
    ARM_FRESH_S,
    Alarm,
    Controller,
    ControllerTimeout,
    LinkDown,
    LinkInfo,
    MoveOutcomeUnknown,
    RobotPosition,
    RobotStatus,
)

log = get_logger("swpd.robot.hses")

#: At most this many request ids are kept out of use for lost moves (of 255).
MAX_LOST_MOVE_IDS = 64


def _refused(exc: Exception | None) -> bool:
    """ICMP port unreachable on a connected UDP socket: nothing listens at the controller."""
    return isinstance(exc, ConnectionRefusedError) or getattr(exc, "errno", None) == errno.ECONNREFUSED


class _Endpoint(asyncio.DatagramProtocol):
    def __init__(self, owner: "HsesController"):
        self.owner = owner
        self.transport: asyncio.DatagramTransport | None = None

    def connection_made(self, transport) -> None:
        self.transport = transport

    def datagram_received(self, data: bytes, addr) -> None:
        self.owner._on_datagram(data)

    def error_received(self, exc: Exception) -> None:
        self.owner._on_error(exc)

    def connection_lost(self, exc) -> None:
        self.owner._on_lost()


class HsesController(Controller):
    """The ``Controller`` interface over HSES (UDP, default port 10040)."""

    name = "hses"

    def __init__(self, host: str, port: int = 10040, timeout_s: float = 0.5, retries: int = 3,
                 fast_wait_s: float = 0.0, move_window_s: float = 10.0):
        if timeout_s <= 0:
            raise ValueError("timeout_s must be positive")
        if retries < 0:
            raise ValueError("retries must be >= 0")
        self.host = host
        self.port = int(port)
        self.timeout_s = float(timeout_s)
        self.retries = int(retries)
        self.move_window_s = float(move_window_s)
        # ids of moves whose reply was lost -> when they may be used again (see the module rule)
        self._lost_move_ids: dict[int, float] = {}
        self._late_move_callbacks: list = []
        # A reply that comes back within fast_wait_s (a controller on the same switch, the
        # fake on loopback) is picked up by a short blocking wait on the socket instead of a
        # trip through the event loop. The loop is never blocked longer than fast_wait_s.
        self.fast_wait_s = max(0.0, float(fast_wait_s))
        self._fast_misses = 0
        self._fast_rest = 0
        self._sock: socket.socket | None = None
        self._poller = None  # an epoll on the socket alone, for the fast path
        self._exchange = h.ClientExchange()
        self._lock = asyncio.Lock()
        self._endpoint: _Endpoint | None = None
        self._waiter: asyncio.Future | None = None
        self._last_error: Exception | None = None
        self.stats = {"sent": 0, "resent": 0, "timeouts": 0, "dropped": 0, "moves_lost": 0,
                      "late_move_replies": 0, "fast": 0}
        #: The last Cartesian position record read (its form, extended form, tool) and when.
        self.arm: h.PositionData | None = None
        self.arm_read_at = float("-inf")

    # ------------------------------------------------------------------ link
    async def connect(self) -> None:
        if self._endpoint is not None and self._endpoint.transport is not None:
            return
        loop = asyncio.get_running_loop()
        sock = None
        try:
            infos = await loop.getaddrinfo(self.host, self.port, type=socket.SOCK_DGRAM)
            family, _, _, _, addr = infos[0]
            sock = socket.socket(family, socket.SOCK_DGRAM)
            sock.setblocking(False)
            sock.connect(addr)  # connected: only the controller's datagrams reach us
            _, endpoint = await loop.create_datagram_endpoint(lambda: _Endpoint(self), sock=sock)
        except (OSError, ValueError, IndexError) as exc:
            if sock is not None:
                sock.close()
            raise LinkDown(f"HSES {self.host}:{self.port}: cannot open UDP socket: {exc}") from None
        self._endpoint = endpoint
        self._sock = sock
        if self.fast_wait_s > 0 and hasattr(select, "epoll"):
            self._poller = select.epoll(1)
            self._poller.register(sock.fileno(), select.EPOLLIN)

    async def close(self) -> None:
        ep, self._endpoint = self._endpoint, None
        self._sock = None
        if self._poller is not None:
            self._poller.close()
            self._poller = None
        if ep is not None and ep.transport is not None:
            ep.transport.close()
        if self._waiter is not None and not self._waiter.done():
            self._waiter.set_exception(LinkDown("HSES link closed"))

    def _on_datagram(self, data: bytes) -> None:
        for event in self._exchange.receive_data(data):
            if isinstance(event, h.ReplyReceived):
                w = self._waiter
                if w is not None and not w.done():
                    w.set_result(event.reply)
            else:
                self.stats["dropped"] += 1
                self._check_late_move_reply(data)

    def watch_late_moves(self, callback) -> None:
        self._late_move_callbacks.append(callback)

    def _check_late_move_reply(self, data: bytes) -> None:
        """A reply to a move whose reply was lost: the controller took a copy of it late."""
        rid = h.peek_request_id(data)
        if rid not in self._lost_move_ids or time.monotonic() >= self._lost_move_ids[rid]:
            return
        try:
            rep = h.decode_reply(data)
        except h.HsesFormatError:
            return
        if rep.service != h.SET_ALL:
            return
        self.stats["late_move_replies"] += 1
        log.warning("late reply to a lost move", request_id=rid, status=rep.status,
                    added_status=f"0x{rep.added_status:04X}")
        if rep.ok:
            for callback in self._late_move_callbacks:
                callback(self.name)

    def _skip_lost_move_ids(self) -> None:
        """Advance the next request id past the ids of lost moves still in their window."""
        lost = self._lost_move_ids
        if not lost:
            return
        now = time.monotonic()
        for rid in [r for r, until in lost.items() if until <= now]:
            del lost[rid]
        ex = self._exchange
        for _ in range(len(lost)):
            if ex.next_id not in lost:
                return
            ex.next_id = ex.next_id % 255 + 1

    def _on_error(self, exc: Exception) -> None:
        self._last_error = exc  # e.g. ICMP port unreachable: nothing listens there
        w = self._waiter
        if _refused(exc) and w is not None and not w.done():
            w.set_result(None)  # this attempt has failed; no point waiting out the timeout

    def _on_lost(self) -> None:
        self._endpoint = None
        self._sock = None
        if self._poller is not None:
            self._poller.close()
            self._poller = None

    def _fast_receive(self) -> h.Reply | None:
        """Wait up to fast_wait_s for the reply on the socket itself (see __init__)."""
        if self._fast_rest > 0:
            self._fast_rest -= 1
            return None
        sock, poller = self._sock, self._poller
        if sock is None or poller is None:
            return None
        exchange = self._exchange
        left = self.fast_wait_s
        deadline = time.monotonic() + left
        while True:
            try:
                if not poller.poll(left):
                    break
                data = sock.recv(2048)
            except BlockingIOError:
                data = None
            except OSError as exc:
                self._on_error(exc)
                break
            if data is not None:
                rep = exchange.accept(data)
                if rep is not None:
                    self.stats["fast"] += 1
                    # a reply slower than half the budget counts against the fast path:
                    # on a link that slow the event loop should not be held at all
                    slow = deadline - time.monotonic() < 0.5 * self.fast_wait_s
                    self._fast_misses = self._fast_misses + 1 if slow else 0
                    if self._fast_misses >= 3:
                        self._fast_misses, self._fast_rest = 0, 100
                    return rep
                self.stats["dropped"] += 1
            left = deadline - time.monotonic()
            if left <= 0:
                break
        self._fast_misses += 1
        if self._fast_misses >= 3:
            self._fast_misses, self._fast_rest = 0, 100
        return None

    def link_info(self) -> LinkInfo:
        return LinkInfo(transport="hses", primary=f"hses {self.host}:{self.port}")

    # ------------------------------------------------------------------ exchange
    async def _wait(self) -> h.Reply | None:
        """The reply through the event loop, or None after timeout_s."""
        loop = asyncio.get_running_loop()
        fut = self._waiter = loop.create_future()
        timer = loop.call_later(self.timeout_s, lambda: fut.done() or fut.set_result(None))
        try:
            return await fut
        finally:
            timer.cancel()
            self._waiter = None

    def _send(self, frame: bytes) -> None:
        ep = self._endpoint
        transport = None if ep is None else ep.transport
        if transport is None or transport.is_closing():
            raise LinkDown(f"HSES {self.host}:{self.port}: link closed")
        if self._sock is not None and not transport.get_write_buffer_size():
            try:  # straight to the socket: nothing queued in the transport to overtake
                self._sock.send(frame)
                return
            except (BlockingIOError, InterruptedError):
                pass
            except OSError as exc:
                self._on_error(exc)
                return
        transport.sendto(frame)

    async def _request(self, req: h.Request, *, retry: bool, move: bool = False) -> h.Reply:
        """Send ``req``; return its reply (status checked) or raise. ``retry``: may re-send;
        ``move``: an unanswered (or cancelled) send keeps its id out of use (module rule)."""
        if self._sock is None:
            await self.connect()
        async with self._lock:
            self._skip_lost_move_ids()
            frame = self._exchange.start(req)
            rid, answered = self._exchange.pending_id, False
            try:
                for attempt in range(1 + (self.retries if retry else 0)):
                    self._last_error = None
                    self._send(frame)
                    self.stats["sent" if attempt == 0 else "resent"] += 1
                    rep = self._fast_receive() if self.fast_wait_s > 0 else None
                    if rep is None and not _refused(self._last_error):
                        rep = await self._wait()
                    if rep is not None:
                        answered = True
                        if rep.status:
                            raise h.HsesRefused(req.command, rep.status, rep.added_status)
                        return rep
                    self.stats["timeouts"] += 1
            finally:
                self._exchange.abandon()
                if move and not answered and self.stats["sent"] and len(self._lost_move_ids) < MAX_LOST_MOVE_IDS:
                    self._lost_move_ids[rid] = time.monotonic() + self.move_window_s
        if _refused(self._last_error):
            raise LinkDown(f"HSES {self.host}:{self.port}: nothing answers (port unreachable)")
        tries = 1 + (self.retries if retry else 0)
        raise ControllerTimeout(
            f"HSES {self.host}:{self.port}: no reply to command 0x{req.command:02X} "
            f"within {self.timeout_s:g} s ({tries} attempt{'s' if tries > 1 else ''})")

    async def _read(self, req: h.Request) -> bytes:
        return (await self._request(req, retry=True)).data

    # ------------------------------------------------------------------ reads
    async def read_status(self) -> RobotStatus:
        return h.decode_status((await self._request(h.status_request(), retry=True)).data)

    async def _read_position_data(self, instance: int = h.POSITION_CARTESIAN_R1) -> h.PositionData:
        pd = h.PositionData.decode(await self._read(h.position_request(instance)))
        if instance == h.POSITION_CARTESIAN_R1 and pd.cartesian:
            self.arm, self.arm_read_at = pd, time.monotonic()
        return pd

    async def _arm_for_move(self) -> h.PositionData:
        """The position record whose configuration a move carries: the one just read. Older than
        ARM_FRESH_S (or never read on this link, e.g. right after a failover) it is read again:
        the robot's own program may have changed the form meanwhile."""
        if self.arm is None or time.monotonic() - self.arm_read_at > ARM_FRESH_S:
            pd = await self._read_position_data()
            if not pd.cartesian:
                raise h.HsesFormatError(f"position reply has data type {pd.data_type}, not Cartesian")
        return self.arm

    async def read_position(self) -> Pose:
        pd = await self._read_position_data()
        if not pd.cartesian:
            raise h.HsesFormatError(f"position reply has data type {pd.data_type}, not Cartesian")
        return pd.to_pose()

    async def read_pulse_position(self) -> tuple[int, ...]:
        return (await self._read_position_data(h.POSITION_PULSE_R1)).axes

    async def read_alarms(self) -> list[Alarm]:
        alarms = []
        for slot in range(1, 5):
            ad = h.AlarmData.decode(await self._read(h.alarm_request(slot)))
            if ad.empty:
                break
            alarms.append(ad.to_alarm())
        return alarms

    async def read_alarm_history(self, number: int = 1) -> Alarm | None:
        ad = h.AlarmData.decode(await self._read(h.alarm_history_request(number)))
        return None if ad.empty else ad.to_alarm()

    async def read_variable(self, kind: str, index: int):
        """B, I, D, R -> number; P -> Pose (base frame)."""
        data = await self._read(h.variable_read_request(kind, index))
        if kind == "P":
            return h.PositionData.decode(data).to_pose()
        return h.decode_variable(kind, data)

    async def write_variable(self, kind: str, index: int, value) -> None:
        await self._request(h.variable_write_request(kind, index, value), retry=True)

    async def read_robot_position(self) -> RobotPosition:
        pd = await self._read_position_data()
        if not pd.cartesian:
            raise h.HsesFormatError(f"position reply has data type {pd.data_type}, not Cartesian")
        return RobotPosition(pd.to_pose(), form=pd.form, tool=pd.tool, user_frame=pd.user_frame)

    async def write_position_variable(self, index: int, position: RobotPosition) -> None:
        """0x7F Set_Attribute_All: a base-frame record with the figure and tool numbers."""
        pd = h.PositionData(h.FRAME_BASE, position.form, position.tool, position.user_frame, 0,
                            h.pose_to_units(position.pose) + (0, 0))
        await self.write_variable("P", index, pd)

    async def read_system_info(self, instance: int = 11) -> h.SystemInfo:
        return h.SystemInfo.decode(await self._read(h.system_info_request(instance)))

    # ------------------------------------------------------------------ state settings
    async def servo(self, on: bool) -> None:
        await self._request(h.switch_request(h.SERVO, on), retry=True)

    async def hold(self, on: bool) -> None:
        await self._request(h.switch_request(h.HOLD, on), retry=True)

    async def reset_alarm(self) -> None:
        await self._request(h.reset_request(cancel_error=False), retry=True)
        await self._request(h.reset_request(cancel_error=True), retry=True)

    # ------------------------------------------------------------------ moves
    async def move_increment(self, delta: Pose, speed_mm_s: float) -> None:
        arm = await self._arm_for_move()
        mv = h.CartesianMove.from_pose(delta, speed_mm_s, form=arm.form, extended_form=arm.extended_form,
                                       tool=arm.tool)
        await self._move(h.move_cartesian_request(h.STRAIGHT_INCREMENT, mv))

    async def move_absolute(self, target: Pose, speed_mm_s: float) -> None:
        arm = await self._arm_for_move()
        mv = h.CartesianMove.from_pose(target, speed_mm_s, form=arm.form, extended_form=arm.extended_form,
                                       tool=arm.tool)
        await self._move(h.move_cartesian_request(h.STRAIGHT_ABSOLUTE, mv))

    async def _move(self, req: h.Request) -> None:
        """Send a move once; MoveOutcomeUnknown when it left and no reply came (module rule)."""
        sent_before = self.stats["sent"]
        try:
            await self._request(req, retry=False, move=True)
            return
        except ControllerTimeout as exc:
            why = str(exc)
        except LinkDown as exc:
            if self.stats["sent"] == sent_before:
                raise  # the move never left: nothing to resolve
            # "port unreachable" after sending may be about an earlier datagram: the move
            # itself may have arrived
            why = f"{exc} while the move was sent"
        self.stats["moves_lost"] += 1
        log.warning("hses move reply lost", command=f"0x{req.command:02X}", reason=why)
        raise MoveOutcomeUnknown(f"HSES {self.host}:{self.port}: move 0x{req.command:02X} sent, "
                                 f"no reply ({why})")
