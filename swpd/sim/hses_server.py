"""The fake controller's High-Speed Ethernet Server (UDP) on top of the robot model.

``HsesResponder(model).handle(frame)`` is the sans-I/O part: one request frame in, one reply
frame (or None = stay silent) out. ``serve_hses`` wraps it in an asyncio datagram endpoint.

Towards third-party clients it behaves as the manual and protocols/README.md describe: replies
from the socket that received the request, echoes the request id whatever it is (0 too),
keeps replies <= 512 bytes, and gives every error reply an added-status size of 1 and an
added-status word. Silence is kept only for datagrams that are not HSES requests at all
(shorter than 32 bytes, not "YERC", a reply frame, or a service code >= 0x80 whose reply
service byte cannot exist) — answering those could start a
reply loop with another server.
"""

from __future__ import annotations

import asyncio
import struct

from ..log import get_logger
from ..robot import hses as h
from .faults import Faults
from .variables import PositionRecord
from .robot import (
    PULSE_SCALE,
    RobotModel,
    RobotRefusal,
    pose_to_pulses,
    pulses_to_pose,
)

log = get_logger("swpd.sim.hses")

#: Added status for a 0x8A move naming another form (the manual's "type setting error") or tool
#: ("tool number setting error") than the arm is in: the fake refuses such a move.
ARM_FORM_MISMATCH = 0xB00C
ARM_TOOL_MISMATCH = 0xB00D

SYSTEM_INFO = {
    11: h.SystemInfo("YAS4.10.00A-00", "SWPD-SIM-ARC", "1.0"),
    101: h.SystemInfo("YAS4.10.00A-00", "ARC WELDING", "1.0"),
}


class _Error(Exception):
    def __init__(self, status: int, added: int):
        self.status = status
        self.added = added


def _need(cond: bool, status: int, added: int) -> None:
    if not cond:
        raise _Error(status, added)


def _u32(data: bytes) -> int:
    _need(len(data) == 4, h.STATUS_SEE_ADDED, 0xB003)
    return struct.unpack("<I", data)[0]


class HsesResponder:
    """Request frame -> reply frame against one :class:`RobotModel`."""

    def __init__(self, model: RobotModel):
        self.model = model
        self.handled = 0
        self.malformed = 0
        self.decoder = h.RequestDecoder()

    def handle(self, frame: bytes) -> bytes | None:
        [event] = self.decoder.receive_data(frame)   # one datagram, one event
        if isinstance(event, h.NotARequest):
            self.malformed += 1
            return None
        if isinstance(event, h.BadRequest):
            self.malformed += 1
            return h.encode_reply(h.Reply(event.service, h.STATUS_SEE_ADDED, event.added_status,
                                          request_id=event.request_id))
        req = event.request
        rid = req.request_id
        self.handled += 1
        try:
            if req.division != h.DIVISION_ROBOT:
                raise _Error(h.STATUS_SEE_ADDED, 0xE4A3)  # the file division is not served here
            data = self._dispatch(req)
        except _Error as err:
            return h.encode_reply(h.Reply(req.service, err.status, err.added, request_id=rid))
        except RobotRefusal as ref:
            return h.encode_reply(h.Reply(req.service, h.STATUS_SEE_ADDED, ref.code, request_id=rid))
        return h.encode_reply(h.Reply(req.service, data=data, request_id=rid))

    # ------------------------------------------------------------------ dispatch
    def _dispatch(self, req: h.Request) -> bytes:
        handler = self._HANDLERS.get(req.command)
        if handler is None:
            raise _Error(h.STATUS_UNDEFINED_COMMAND, 0xA000)
        return handler(self, req)

    @staticmethod
    def _read_only(req: h.Request, n_elements: int) -> int:
        """Checks a read's service/attribute; returns the attribute (0 = all)."""
        if req.service == h.GET_ALL:
            _need(req.attribute == 0, h.STATUS_SEE_ADDED, 0xA002)
        elif req.service == h.GET_SINGLE:
            _need(1 <= req.attribute <= n_elements, h.STATUS_BAD_ELEMENT, 0xA002)
        else:
            raise _Error(h.STATUS_SEE_ADDED, 0x1010)
        _need(not req.data, h.STATUS_SEE_ADDED, 0xB003)
        return 0 if req.service == h.GET_ALL else req.attribute

    def _status(self, req: h.Request) -> bytes:
        _need(req.instance == 1, h.STATUS_NO_INSTANCE, 0xA001)
        attr = self._read_only(req, 2)
        data = h.StatusData.from_status(self.model.status()).encode()
        return data if attr == 0 else data[(attr - 1) * 4: attr * 4]

    def _alarm_element(self, req: h.Request, alarm) -> bytes:
        attr = self._read_only(req, 5)
        data = (h.AlarmData() if alarm is None else h.AlarmData.from_alarm(alarm)).encode()
        spans = {1: (0, 4), 2: (4, 8), 3: (8, 12), 4: (12, 28), 5: (28, 60)}
        if attr == 0:
            return data
        lo, hi = spans[attr]
        return data[lo:hi]

    def _alarm(self, req: h.Request) -> bytes:
        _need(1 <= req.instance <= 4, h.STATUS_NO_INSTANCE, 0xA001)
        active = self.model.alarms()
        alarm = active[req.instance - 1] if req.instance <= len(active) else None
        return self._alarm_element(req, alarm)

    def _alarm_history(self, req: h.Request) -> bytes:
        n = req.instance
        _need(any(base + 1 <= n <= base + 100 for base in (0, 1000, 2000, 3000, 4000)),
              h.STATUS_NO_INSTANCE, 0xA001)
        history = self.model.alarm_history() if n <= 100 else []  # the model raises major alarms
        alarm = history[n - 1] if n <= len(history) else None
        return self._alarm_element(req, alarm)

    def _position(self, req: h.Request) -> bytes:
        _need(req.instance in (h.POSITION_PULSE_R1, h.POSITION_CARTESIAN_R1),
              h.STATUS_NO_INSTANCE, 0xA001)
        attr = self._read_only(req, 13)
        pose = self.model.pose()
        if req.instance == h.POSITION_CARTESIAN_R1:
            data = h.PositionData.from_pose(pose, h.FRAME_BASE, tool=self.model.tool_number,
                                            form=self.model.arm_form).encode()
        else:
            data = h.PositionData(h.FRAME_PULSE, 0, 0, 0, 0, pose_to_pulses(pose) + (0, 0)).encode()
        return data if attr == 0 else data[(attr - 1) * 4: attr * 4]

    def _set_single_u32(self, req: h.Request) -> int:
        _need(req.service == h.SET_SINGLE, h.STATUS_SEE_ADDED, 0x1010)
        _need(req.attribute == 1, h.STATUS_SEE_ADDED, 0xA002)
        return _u32(req.data)

    def _reset(self, req: h.Request) -> bytes:
        _need(req.instance in (h.RESET_ALARM, h.CANCEL_ERROR), h.STATUS_NO_INSTANCE, 0xA001)
        value = self._set_single_u32(req)
        _need(value == 1, h.STATUS_SEE_ADDED, 0xB004)
        if req.instance == h.RESET_ALARM:
            self.model.reset()
        else:
            self.model.cancel()
        return b""

    def _hold_servo(self, req: h.Request) -> bytes:
        _need(req.instance in (h.HOLD, h.SERVO, h.HLOCK), h.STATUS_NO_INSTANCE, 0xA001)
        value = self._set_single_u32(req)
        _need(value in (h.ON, h.OFF), h.STATUS_SEE_ADDED, 0xB004)
        on = value == h.ON
        if req.instance == h.HOLD:
            self.model.hold(on)
        elif req.instance == h.SERVO:
            self.model.servo(on)
        else:
            self.model.hlock = on
        return b""

    def _scalar_variable(self, req: h.Request) -> bytes:
        kind = h.VARIABLE_BY_COMMAND[req.command]
        _, fmt, size = h.VARIABLES[kind]
        vars_ = self.model.variables
        _need(0 <= req.instance < vars_.count, h.STATUS_NO_INSTANCE, 0xA001)
        if req.service in (h.GET_ALL, h.GET_SINGLE):
            self._read_only(req, 1)
            return struct.pack(fmt, vars_.get(kind, req.instance))
        _need(req.service in (h.SET_ALL, h.SET_SINGLE), h.STATUS_SEE_ADDED, 0x1010)
        _need(req.attribute == (0 if req.service == h.SET_ALL else 1), h.STATUS_SEE_ADDED, 0xA002)
        # clients send B and I in a 4-byte slot as often as in their own width: take the low bytes
        _need(len(req.data) in (size, 4), h.STATUS_SEE_ADDED, 0xB003)
        value = struct.unpack_from(fmt, req.data)[0]
        if kind == "R":
            _need(value == value and abs(value) != float("inf"), h.STATUS_SEE_ADDED, 0xB004)
        vars_.set(kind, req.instance, value)
        return b""

    def _p_variable(self, req: h.Request) -> bytes:
        vars_ = self.model.variables
        _need(0 <= req.instance < vars_.count, h.STATUS_NO_INSTANCE, 0xA001)
        if req.service in (h.GET_ALL, h.GET_SINGLE):
            attr = self._read_only(req, 13)
            rec = vars_.get_record(req.instance)   # every field as written
            data = h.PositionData(rec.data_type, rec.form, rec.tool, rec.user_frame,
                                  rec.extended_form, rec.axes).encode()
            return data if attr == 0 else data[(attr - 1) * 4: attr * 4]
        _need(req.service == h.SET_ALL, h.STATUS_SEE_ADDED, 0x1010)
        _need(req.attribute == 0, h.STATUS_SEE_ADDED, 0xA002)
        _need(len(req.data) == 52, h.STATUS_SEE_ADDED, 0xB003)
        pd = h.PositionData.decode(req.data)
        if pd.data_type == h.FRAME_PULSE:
            pose = pulses_to_pose(pd.axes)
        else:
            _need(pd.data_type in (h.FRAME_BASE, h.FRAME_ROBOT), h.STATUS_SEE_ADDED, 0xB00C)
            pose = pd.to_pose()
        vars_.set_record(req.instance, PositionRecord(pd.data_type, pd.form, pd.tool, pd.user_frame,
                                                      pd.extended_form, pd.axes), pose)
        return b""

    def _system_info(self, req: h.Request) -> bytes:
        info = SYSTEM_INFO.get(req.instance)
        _need(info is not None, h.STATUS_NO_INSTANCE, 0xA001)
        attr = self._read_only(req, 3)
        data = info.encode()
        spans = {1: (0, 24), 2: (24, 40), 3: (40, 48)}
        return data if attr == 0 else data[spans[attr][0]: spans[attr][1]]

    def _speed_mm_s(self, speed_class: int, speed: int) -> float:
        _need(speed > 0, h.STATUS_SEE_ADDED, 0xB009)
        if speed_class == h.SPEED_V:
            return speed / 10.0
        if speed_class == h.SPEED_VR:  # 0.1 deg/s: the model times rotations in deg as mm
            return speed / 10.0
        if speed_class == h.SPEED_LINK_PERCENT:  # 0.01 % of the model's top speed
            _need(speed <= 10000, h.STATUS_SEE_ADDED, 0xB009)
            return self.model.max_speed_mm_s * speed / 10000.0
        raise _Error(h.STATUS_SEE_ADDED, 0xB009)

    def _move_checks(self, req: h.Request, robot_group: int, station_group: int) -> None:
        _need(req.service == h.SET_ALL, h.STATUS_SEE_ADDED, 0x1010)
        _need(req.attribute == 1, h.STATUS_SEE_ADDED, 0xA002)
        _need(robot_group == 1 and station_group == 0, h.STATUS_SEE_ADDED, 0xB008)

    def _move_cartesian(self, req: h.Request) -> bytes:
        _need(req.instance in (h.LINK_ABSOLUTE, h.STRAIGHT_ABSOLUTE, h.STRAIGHT_INCREMENT),
              h.STATUS_NO_INSTANCE, 0xA001)
        _need(len(req.data) == 104, h.STATUS_SEE_ADDED, 0xB003)
        mv = h.CartesianMove.decode(req.data)
        self._move_checks(req, mv.robot_group, mv.station_group)
        # the model has one frame: base and robot coincide (no travelling base axis)
        _need(mv.coordinate in (h.FRAME_BASE, h.FRAME_ROBOT), h.STATUS_SEE_ADDED, 0xB00B)
        _need(0 <= mv.tool <= 63, h.STATUS_SEE_ADDED, 0xB00D)
        # A straight move naming another arm configuration than the arm is in cannot be run as
        # one (the fake's choice, as its Ethernet Server refuses it: protocols/hses.md)
        _need(mv.form == self.model.arm_form, h.STATUS_SEE_ADDED, ARM_FORM_MISMATCH)
        _need(mv.tool == self.model.tool_number, h.STATUS_SEE_ADDED, ARM_TOOL_MISMATCH)
        speed = self._speed_mm_s(mv.speed_class, mv.speed)
        if req.instance == h.STRAIGHT_INCREMENT:
            self.model.move_increment(mv.pose(), speed)
        else:  # link absolute runs as a straight line too: the model has no joint space
            self.model.move_linear(mv.pose(), speed)
        return b""

    def _move_pulse(self, req: h.Request) -> bytes:
        _need(req.instance in (h.LINK_ABSOLUTE, h.STRAIGHT_ABSOLUTE), h.STATUS_NO_INSTANCE, 0xA001)
        _need(len(req.data) == 88, h.STATUS_SEE_ADDED, 0xB003)
        mv = h.PulseMove.decode(req.data)
        self._move_checks(req, mv.robot_group, mv.station_group)
        speed = self._speed_mm_s(mv.speed_class, mv.speed)
        self.model.move_linear(pulses_to_pose(mv.axes[: len(PULSE_SCALE)]), speed)
        return b""

    _HANDLERS = {
        h.CMD_STATUS: _status,
        h.CMD_ALARM: _alarm,
        h.CMD_ALARM_HISTORY: _alarm_history,
        h.CMD_POSITION: _position,
        h.CMD_RESET: _reset,
        h.CMD_HOLD_SERVO: _hold_servo,
        h.CMD_B_VAR: _scalar_variable,
        h.CMD_I_VAR: _scalar_variable,
        h.CMD_D_VAR: _scalar_variable,
        h.CMD_R_VAR: _scalar_variable,
        h.CMD_P_VAR: _p_variable,
        h.CMD_SYSTEM_INFO: _system_info,
        h.CMD_MOVE_CARTESIAN: _move_cartesian,
        h.CMD_MOVE_PULSE: _move_pulse,
    }


class _Protocol(asyncio.DatagramProtocol):
    def __init__(self, responder: HsesResponder, faults: Faults | None):
        self.responder = responder
        self.faults = faults
        self.transport: asyncio.DatagramTransport | None = None

    def connection_made(self, transport) -> None:
        self.transport = transport

    def _later(self, delay: float, fn, *args) -> None:
        if delay > 0:
            asyncio.get_running_loop().call_later(delay, fn, *args)
        else:
            fn(*args)

    def _send(self, frame: bytes, addr) -> None:
        if self.transport is not None and not self.transport.is_closing():
            self.transport.sendto(frame, addr)

    def _handle(self, data: bytes, addr) -> None:
        try:
            reply = self.responder.handle(data)
        except Exception as exc:  # nothing a client sends may stop the server
            log.error("hses request failed inside the fake controller", error=str(exc))
            return
        if reply is None:
            return
        plan = [0.0] if self.faults is None else self.faults.plan("out")
        for delay in plan:
            self._later(delay, self._send, reply, addr)

    def datagram_received(self, data: bytes, addr) -> None:
        plan = [0.0] if self.faults is None else self.faults.plan("in")
        for delay in plan:
            self._later(delay, self._handle, data, addr)

    def error_received(self, exc) -> None:  # ICMP unreachable from a vanished client
        log.debug("hses socket error", error=str(exc))


class HsesServer:
    def __init__(self, transport, protocol: _Protocol):
        self._transport = transport
        self.protocol = protocol
        self.address = transport.get_extra_info("sockname")[:2]

    @property
    def responder(self) -> HsesResponder:
        return self.protocol.responder

    async def close(self) -> None:
        self._transport.close()
        await asyncio.sleep(0)


async def serve_hses(model: RobotModel, host: str = "127.0.0.1", port: int = 0,
                     faults: Faults | None = None) -> HsesServer:
    """Serve HSES for ``model`` on UDP ``host:port`` (0 = ephemeral); returns the server."""
    loop = asyncio.get_running_loop()
    protocol = _Protocol(HsesResponder(model), faults)
    transport, _ = await loop.create_datagram_endpoint(lambda: protocol, local_addr=(host, port))
    server = HsesServer(transport, protocol)
    log.info("hses fake controller listening", host=server.address[0], port=server.address[1])
    return server
