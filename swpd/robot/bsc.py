"""RS-232C data transmission (the BSC-like link of the Yaskawa controllers): sans-I/O.

``Link`` is one end of the half-duplex link, host or controller alike: bytes in
(:meth:`Link.receive_data`, the dialect of swpd.codec), timer expiries in
(:meth:`Link.timeout`), and a list of actions and events out, each a swpd.codec ``Event`` —
``Send`` (write these bytes), ``StartTimer`` / ``StopTimer`` (arm or cancel the one timer;
when it expires call ``timeout()``), ``MessageReceived``, ``MessageSent``, ``LinkFailed``.
No I/O and no clock, so every state is reachable from a test.

The layout and the rules (protocols/bsc.md; sources: DX100 "Data Transmission Function"
157449-1CD 2.4, NX100 data transmission manual 2.5 and 5.4, protocols/README.md):

- control characters SOH 01, STX 02, ETX 03, EOT 04, ENQ 05, NAK 15, ETB 17, DLE 10,
  ACK0 = DLE '0' (10 30), ACK1 = DLE '1' (10 31);
- a block is ``SOH header STX text ETX|ETB BCC`` (the first block of a message; the header
  is "nn,nnn", header number and subcode) or ``STX text ETX|ETB BCC`` (the next blocks);
  at most 256 text characters per block, ETB ends every block but the last;
- BCC = the 16-bit sum of every byte after SOH (after STX without a header) up to and
  including ETX/ETB, sent low byte first;
- the sender opens with ENQ, the receiver answers ACK0; blocks are acknowledged ACK1,
  ACK0, ACK1 ... alternately; EOT ends the message; NAK asks for the block again;
- timers and retries (transmission parameters RS034-RS037, with the manual's initial values):
  Timer A 3.0 s (sequence monitoring: no or invalid response), Timer B 20.0 s (text
  reception: the end of a block that started), Retry 1 = 10 resendings of a sequence
  character (ENQ) on an invalid or missing response, Retry 2 = 3 resendings of a text on NAK.

Choices the manual leaves open (protocols/bsc.md explains them):

- a sender that gets no response, an invalid one, or the previous ACK asks again with ENQ;
  the receiver answers an ENQ with its last response, so the sender learns whether the block
  arrived without ever resending a block the receiver accepted — except when the answer to
  its ENQ is the previous ACK (the block was not received), then it resends the block;
- a receiver that gets ENQ in the middle of a block (bytes were lost, the sender gave up
  waiting) answers NAK, so the block is resent at once instead of after Timer B;
- a receiver that gets the block it accepted last once more (its ACK was lost) answers the
  same ACK again and keeps one copy;
- a message is delivered as soon as its last block is acknowledged (the sender learns of it
  from that ACK); the receiver then waits for EOT for longer than the sender can go on
  asking (``Link.final_wait_s``), answering ENQs with that ACK, so a late ENQ is never taken
  for a new message and the same message is never delivered twice;
- contention: the host has priority; a controller that receives ENQ while it is sending
  drops its own message and receives; a sender whose ENQ is answered with ACK1 (the peer
  still waits for the EOT of the previous message) sends EOT and ENQ again.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ..codec import Event

SOH, STX, ETX, EOT, ENQ, NAK, ETB, DLE = 0x01, 0x02, 0x03, 0x04, 0x05, 0x15, 0x17, 0x10
CR = 0x0D
ACK0 = bytes([DLE, 0x30])
ACK1 = bytes([DLE, 0x31])
ACKS = (ACK0, ACK1)
MAX_TEXT = 256
HEADER_RE = re.compile(r"\d\d,\d\d\d")

#: Headers swpd uses: robot commands (host -> controller) and the controller's answers.
HEADER_COMMAND = "01,000"
HEADER_STATUS = "90,000"
HEADER_DATA = "90,001"


@dataclass(frozen=True)
class BscTimers:
    """Transmission parameters; defaults are the manual's initial values (RS034-RS037)."""

    timer_a: float = 3.0    # RS034: 30 x 0.1 s, sequence monitoring
    timer_b: float = 20.0   # RS035: 200 x 0.1 s, text reception monitoring
    retry_enq: int = 10     # RS036 Retry 1: resendings of a sequence character
    retry_nak: int = 3      # RS037 Retry 2: resendings of a text after NAK

    def __post_init__(self) -> None:
        if self.timer_a <= 0 or self.timer_b <= 0:
            raise ValueError("timer_a and timer_b must be positive")
        if self.retry_enq < 0 or self.retry_nak < 0:
            raise ValueError("retry counts must be >= 0")

    def worst_case_send_s(self) -> float:
        """An upper bound on one message's send phase (for the I/O layer's own deadline)."""
        return self.timer_a * (self.retry_enq + 1) * (self.retry_nak + 2) + self.timer_b


# ------------------------------------------------------------------ actions and events
@dataclass(frozen=True)
class Send(Event):
    data: bytes


@dataclass(frozen=True)
class StartTimer(Event):
    seconds: float
    name: str  # "A" or "B"


@dataclass(frozen=True)
class StopTimer(Event):
    pass


@dataclass(frozen=True)
class MessageReceived(Event):
    header: str
    text: str


@dataclass(frozen=True)
class MessageSent(Event):
    pass


@dataclass(frozen=True)
class LinkFailed(Event):
    """The transfer failed; ``code``/``subcode`` are the controller's alarm numbers (NX100
    manual 5.4: 4112 sending error, 4113 receiving error, 4115 transmission system block)."""

    code: int
    subcode: int
    reason: str

    def __str__(self) -> str:
        return f"serial link: {self.reason} (alarm {self.code}-{self.subcode})"


class BscFrameError(ValueError):
    """A block whose layout is wrong (one line)."""


# ------------------------------------------------------------------ framing
def bcc(data: bytes) -> bytes:
    """16-bit sum of ``data``, low byte first."""
    return (sum(data) & 0xFFFF).to_bytes(2, "little")


def encode_blocks(header: str, text: str) -> list[bytes]:
    """The blocks of one message: header on the first, ETB on all but the last."""
    if not HEADER_RE.fullmatch(header):
        raise BscFrameError(f"header must be 'nn,nnn', got {header!r}")
    raw = text.encode("latin-1")
    if any(b < 0x20 and b != CR for b in raw):
        raise BscFrameError("text must not contain control characters other than CR")
    chunks = [raw[i:i + MAX_TEXT] for i in range(0, len(raw), MAX_TEXT)] or [b""]
    blocks = []
    for i, chunk in enumerate(chunks):
        end = ETX if i == len(chunks) - 1 else ETB
        if i == 0:
            body = header.encode("ascii") + bytes([STX]) + chunk + bytes([end])
            blocks.append(bytes([SOH]) + body + bcc(body))
        else:
            body = chunk + bytes([end])
            blocks.append(bytes([STX]) + body + bcc(body))
    return blocks


def decode_block(raw: bytes) -> tuple[str | None, str, bool]:
    """(header or None, text, final) of one complete block; BscFrameError when malformed."""
    if len(raw) < 4 or raw[0] not in (SOH, STX):
        raise BscFrameError("a block starts with SOH or STX")
    body, check = raw[1:-2], raw[-2:]
    if bcc(body) != check:
        raise BscFrameError(f"BCC mismatch: got {check.hex()}, computed {bcc(body).hex()}")
    if body[-1] not in (ETX, ETB):
        raise BscFrameError("a block ends with ETX or ETB before the BCC")
    header = None
    if raw[0] == SOH:
        i = body.find(bytes([STX]))
        if i < 0:
            raise BscFrameError("no STX after the header")
        header = body[:i].decode("latin-1")
        text = body[i + 1:-1]
    else:
        text = body[:-1]
    return header, text.decode("latin-1"), body[-1] == ETX


# ------------------------------------------------------------------ the link
class Link:
    """One end of the link. See the module docstring for the protocol and the choices.

    ``priority``: which end wins when both start a message at once (BSC contention). The
    host has priority; the controller yields: an ENQ that reaches it while it is sending
    ends its own message (``LinkFailed`` 4115-9) and it answers the ENQ as a receiver.
    """

    def __init__(self, timers: BscTimers = BscTimers(), name: str = "link", priority: bool = True):
        self.timers = timers
        self.name = name
        self.priority = priority
        self.state = "idle"
        self._reset()

    @property
    def final_wait_s(self) -> float:
        """How long a receiver that acknowledged the last block waits for EOT: longer than
        the sender can go on asking with ENQ, so it never takes a late ENQ for a new
        message (which would let the same message be sent, and executed, twice)."""
        return self.timers.timer_a * (self.timers.retry_enq + 2)

    # -- bookkeeping
    def _reset(self) -> None:
        # sender
        self._blocks: list[bytes] = []
        self._k = 0                 # index of the block awaiting its ACK
        self._enq_resends = 0
        self._block_resends = 0
        self._inquiry = False       # an ENQ asking "what was your last answer?" is out
        self._dle = False           # a DLE was read, its digit is next
        # receiver
        self._last_resp = b""
        self._expect = 1            # the ACK number to answer the next good block with
        self._parts: list[str] = []
        self._header: str | None = None
        self._last_block = b""
        self._blk = bytearray()
        self._phase = ""            # "head", "text", "bcc"
        self._corrupt = False
        self._bcc_end = 0
        self._final_seen = False

    def _idle(self, *events) -> list:
        self.state = "idle"
        self._reset()
        return [StopTimer(), *events]

    def reset(self) -> list:
        """Forget any unfinished transfer (the I/O layer's own deadline passed)."""
        return self._idle()

    def _timer_a(self) -> StartTimer:
        return StartTimer(self.timers.timer_a, "A")

    def _timer_eot(self) -> StartTimer:
        return StartTimer(self.final_wait_s, "EOT")

    # -- API
    def send_message(self, header: str, text: str) -> list:
        """Start sending one message (only when idle)."""
        if self.state != "idle":
            raise RuntimeError(f"{self.name}: send_message while {self.state}")
        blocks = encode_blocks(header, text)
        self._reset()
        self._blocks = blocks
        self.state = "send_enq"
        return [Send(bytes([ENQ])), self._timer_a()]

    def receive_data(self, data: bytes) -> list[Event]:
        """The actions and events for the bytes just read, in order (swpd.codec's dialect)."""
        out: list[Event] = []
        for b in data:
            out += self._byte(b)
        return out

    receive = receive_data   # the name it had before the codecs shared one dialect

    def timeout(self) -> list:
        """The armed timer expired."""
        s = self.state
        if s == "send_enq":
            return self._resend_enq("no answer to ENQ", 2)
        if s == "send_block":
            return self._inquire("no answer to a block", 2)
        if s == "recv_wait":
            return self._idle(LinkFailed(4113, 1, "receiving timeup (Timer A): no block"))
        if s == "recv_block":
            return self._idle(LinkFailed(4113, 2, "receiving timeup (Timer B): block never ended"))
        if s == "recv_final":
            return self._idle()  # the EOT was lost; the message was delivered already
        return []

    # -- sender helpers
    def _resend_enq(self, why: str, sub: int) -> list:
        if self._enq_resends >= self.timers.retry_enq:
            return self._idle(Send(bytes([EOT])),
                              LinkFailed(4112, sub, f"{why}: ENQ resent {self._enq_resends} times"))
        self._enq_resends += 1
        return [Send(bytes([ENQ])), self._timer_a()]

    def _inquire(self, why: str, sub: int) -> list:
        if self._enq_resends >= self.timers.retry_enq:
            return self._idle(Send(bytes([EOT])),
                              LinkFailed(4112, sub, f"{why}: asked {self._enq_resends} times"))
        self._enq_resends += 1
        self._inquiry = True
        return [Send(bytes([ENQ])), self._timer_a()]

    def _send_block(self) -> list:
        return [Send(self._blocks[self._k]), self._timer_a()]

    def _sender_response(self, resp: object) -> list:
        """One complete response (ACK0, ACK1, NAK, EOT, ENQ or 'bad') while sending."""
        if resp == "EOT":
            return self._idle(LinkFailed(4115, 1, "EOT received while waiting for ACK"))
        if resp == "ENQ":
            if self.priority:
                return []  # the peer's ENQ crossed ours; it yields when ours arrives
            out = self._idle(LinkFailed(4115, 9, "the peer started a message: ours is dropped"))
            return out + self._byte(ENQ)
        if self.state == "send_enq":
            if resp == ACK0:
                self.state = "send_block"
                self._k = 0
                self._enq_resends = 0
                self._block_resends = 0
                return self._send_block()
            if resp == ACK1:
                # the peer still waits for the EOT of our previous message (it was lost):
                # end that one, then ask again
                if self._enq_resends >= self.timers.retry_enq:
                    return self._idle(Send(bytes([EOT])), LinkFailed(4112, 3, "peer answers ENQ with ACK1"))
                self._enq_resends += 1
                return [Send(bytes([EOT, ENQ])), self._timer_a()]
            return self._resend_enq("invalid answer to ENQ", 2)
        # send_block: waiting for ACK((k+1) % 2)
        inquiry, self._inquiry = self._inquiry, False
        expected = ACKS[(self._k + 1) % 2]
        if resp == expected:
            self._k += 1
            self._enq_resends = 0
            self._block_resends = 0
            if self._k == len(self._blocks):
                return self._idle(Send(bytes([EOT])), MessageSent())
            return self._send_block()
        if resp == "NAK" or (resp == ACKS[self._k % 2] and inquiry):
            # NAK, or the previous ACK in answer to our ENQ: the block did not arrive
            if self._block_resends >= self.timers.retry_nak:
                return self._idle(Send(bytes([EOT])), LinkFailed(
                    4112, 1, f"block refused {self._block_resends + 1} times (NAK retry over)"))
            self._block_resends += 1
            return self._send_block()
        if resp in ACKS:
            return self._inquire("alternating response error", 3)
        return self._inquire("invalid response", 3)

    # -- receiver helpers
    def _respond(self, data: bytes) -> list:
        self._last_resp = data
        return [Send(data)]

    def _abort_recv(self, sub: int, reason: str) -> list:
        return self._idle(Send(bytes([EOT])), LinkFailed(4113, sub, reason))

    def _block_done(self) -> list:
        raw = bytes(self._blk)
        self._blk.clear()
        final_before = self.state_final
        self.state = "recv_final" if final_before else "recv_wait"
        wait = self._timer_eot() if final_before else self._timer_a()
        corrupt = self._corrupt
        self._corrupt = False
        try:
            header, text, final = decode_block(raw)
        except BscFrameError:
            corrupt = True
        if corrupt:
            return self._respond(bytes([NAK])) + [wait]
        if raw == self._last_block:
            # the sender missed our ACK and sent the accepted block again: ACK it again
            return self._respond(self._last_resp) + [wait]
        if final_before:
            return self._abort_recv(7, "a block after the last block")  # 4115-4 in the manual
        first = not self._parts and self._header is None
        if first:
            if header is None:
                return self._abort_recv(3, "short heading: first block without a header")
            if len(header) < 6:
                return self._abort_recv(3, f"short heading {header!r}")
            if len(header) > 6:
                return self._abort_recv(4, f"long heading {header!r}")
            if not HEADER_RE.fullmatch(header):
                return self._abort_recv(5, f"illegal header number {header!r}")
            self._header = header
        elif header is not None:
            return self._abort_recv(5, "a header on a continuation block")
        if len(text) > MAX_TEXT:
            return self._abort_recv(6, f"text of {len(text)} characters (more than {MAX_TEXT})")
        self._parts.append(text)
        self._last_block = raw
        ack = ACKS[self._expect]
        self._expect ^= 1
        if not final:
            return self._respond(ack) + [self._timer_a()]
        # The last block is in: deliver now (the sender learns of it from this ACK), then
        # wait for the EOT that ends the reception, answering ENQs with this ACK again.
        self.state = "recv_final"
        return self._respond(ack) + [self._timer_eot(),
                                     MessageReceived(self._header or "", "".join(self._parts))]

    @property
    def state_final(self) -> bool:
        return self.state == "recv_final" or (self.state == "recv_block" and self._final_seen)

    # -- the byte machine
    def _byte(self, b: int) -> list:
        s = self.state
        if s in ("send_enq", "send_block"):
            if self._dle:
                self._dle = False
                if b == 0x30:
                    return self._sender_response(ACK0)
                if b == 0x31:
                    return self._sender_response(ACK1)
                return self._sender_response("bad")
            if b == DLE:
                self._dle = True
                return []
            return self._sender_response({NAK: "NAK", EOT: "EOT", ENQ: "ENQ"}.get(b, "bad"))
        if s == "idle":
            if b == ENQ:
                self._reset()
                self.state = "recv_wait"
                return self._respond(ACK0) + [self._timer_a()]
            return []  # line noise between messages
        if s in ("recv_wait", "recv_final"):
            final = s == "recv_final"
            if b in (SOH, STX):
                self._final_seen = final
                self.state = "recv_block"
                self._blk = bytearray([b])
                self._phase = "head" if b == SOH else "text"
                self._corrupt = False
                return [StartTimer(self.timers.timer_b, "B")]
            if b == ENQ:
                return self._respond(self._last_resp or ACK0) + [self._timer_eot() if final else self._timer_a()]
            if b == EOT:
                if final:
                    return self._idle()
                return self._idle(LinkFailed(4115, 3, "EOT received before the last block"))
            return []  # noise: ignored, the timer still runs
        if s == "recv_block":
            blk = self._blk
            if self._phase == "bcc":
                blk.append(b)
                if len(blk) >= self._bcc_end:
                    return self._block_done()
                return []
            if b == ENQ:
                # the sender gave up waiting: this block lost bytes; ask for it again
                self._blk.clear()
                if self._final_seen:
                    self.state = "recv_final"
                    return self._respond(self._last_resp) + [self._timer_eot()]
                self.state = "recv_wait"
                return self._respond(bytes([NAK])) + [self._timer_a()]
            blk.append(b)
            if self._phase == "head":
                if b == STX:
                    self._phase = "text"
                elif b < 0x20 or len(blk) > 16:
                    self._corrupt = True
                    if b in (ETX, ETB):
                        self._phase = "bcc"
                        self._bcc_end = len(blk) + 2
                return []
            if b in (ETX, ETB):
                self._phase = "bcc"
                self._bcc_end = len(blk) + 2
            elif b < 0x20 and b != CR:
                self._corrupt = True
            elif len(blk) > MAX_TEXT + 16:
                self._corrupt = True
                del blk[16:-1]  # keep memory bounded; the block will be NAKed anyway
            return []
        return []
