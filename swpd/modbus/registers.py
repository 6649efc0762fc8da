"""The holding-register map (protocols/modbus.md) and its encodings; no I/O.

Addresses are 0-based protocol addresses (what a Modbus PDU carries; "HR 0" is 40001 in
the 1-based convention some PLC tools show). Positions are signed 32-bit integers in
0.001 mm, high word first; texts are ASCII, two characters a register, high byte first,
padded with NUL. The torch orientation (HR 200-205) is three signed 32-bit integers in
0.0001 deg (the controller's own unit for Rx Ry Rz), the seam directions (HR 206-211) unit
vectors as signed 16-bit integers in 0.0001.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

# -- written by the PLC ------------------------------------------------------------------
HR_COMMAND = 0
HR_COUNTER = 1
HR_RECIPE = 2
HR_ARGUMENT = 3          # WATCH timeout (s) / LEAVE distance (mm); 0 = the configured default
PLC_WRITABLE = range(0, 4)

# -- written by swpd ---------------------------------------------------------------------
HR_TAKEN = 100
HR_STATE = 101
HR_RESULT = 102
HR_HEARTBEAT = 103
HR_CONFIDENCE = 104
HR_SWP = 110             # 110-115
HR_EWP = 116             # 116-121
HR_TCP = 122             # 122-127
HR_JOB_NUMBER = 130      # 130-131: the job id's sequence number (unsigned 32-bit)
HR_REQUEST_RECIPE = 132  # the recipe of the request in HR 100
HR_LINK = 133
HR_ROBOT = 134
HR_DAEMON = 135
HR_FAILOVERS = 136
HR_LAST_COUNTER = 140    # the last finished job: its request counter,
HR_LAST_STATE = 141      # its state (2 / 3),
HR_LAST_RESULT = 142     # its result code
HR_ERROR_TEXT = 150      # 150-189: the last refusal's code and message (80 characters)
ERROR_TEXT_REGS = 40
HR_RECIPE_NAME = 190     # 190-199: the name of the recipe in HR 132 (20 characters)
RECIPE_NAME_REGS = 10
# appended for the seam frame (protocols/modbus.md "Torch pose and seam frame")
HR_TORCH_RXYZ = 200      # 200-205: the torch pose's Rx Ry Rz at the SWP (0.0001 deg)
HR_TRAVEL = 206          # 206-208: the seam's travel direction at the SWP (unit, 0.0001)
HR_NORMAL = 209          # 209-211: the work surface normal at the SWP (unit, 0.0001)
HR_ORIENTATION = 212     # where HR 200-205 come from: Orientation below
HR_SEAM_POINTS = 213     # SEAM: the number of seam points
HR_SEAM_POOR = 214       # SEAM: how many of them are poorly determined
#: The job outputs cleared when a job is taken: HR 110-127 and HR 200-214.
OUTPUT_BLOCKS = ((HR_SWP, 18), (HR_TORCH_RXYZ, 15))
#: Registers swpd serves (the PLC may read all of them, write only PLC_WRITABLE).
BANK_SIZE = 215


class Command(enum.IntEnum):
    DETECT = 1
    GUIDE = 2
    WATCH = 3
    LEAVE = 4
    ABORT = 5
    RESET = 6
    CHECK = 7          # calibration check from the stored poses (docs/calibration.md)
    CALIBRATE = 8      # automatic calibration from the current pose
    ACCEPT = 9         # accept the calibration after a failed or due check
    SEAM = 10          # the seam in 3D and the torch pose at the SWP; no motion (protocols/plc.md)


class Orientation(enum.IntEnum):
    """HR 212: what the torch orientation in HR 200-205 is."""

    NONE = 0           # no torch pose (a refused job, WATCH, LEAVE ...): HR 200-211 are 0
    CAPTURE = 1        # the capture pose's orientation (seam.orient_torch off); no seam frame
    SEAM_FRAME = 2     # the seam frame's torch pose; HR 206-211 hold its travel and normal


class State(enum.IntEnum):
    IDLE = 0
    BUSY = 1
    DONE_OK = 2
    DONE_ERROR = 3


#: HR 102 result codes: 0 OK, 1 OK without an end position, one code per ERR code of
#: protocols/plc.md. Fixed numbers (a PLC program keeps them): new codes get new numbers.
RESULT_CODES: dict[str, int] = {
    "OK": 0, "OK_NO_EWP": 1,
    "SYNTAX": 10, "UNKNOWN": 11, "TOOLONG": 12, "BUSY": 13, "NOJOB": 14, "NOTREADY": 15,
    "NOTFOUND": 16, "DOUBT": 17, "ENVELOPE": 18, "NODATA": 19, "HELD": 20, "ALARM": 21,
    "ROBOT": 22, "CAMERA": 23, "ABORTED": 24, "TIMEOUT": 25, "SHUTDOWN": 26, "DENIED": 27,
    "FULL": 28, "IDLE": 29, "INTERNAL": 30, "RECIPE": 31, "MISPLACED": 32, "RANGE": 33,
    "NOTSTART": 34, "CALIB": 35,
}
#: An ERR code this table does not know yet (a newer swpd): still an error, never 0.
RESULT_OTHER = 99

LINKS = {"hses": 1, "eserver": 2, "serial": 3, "fake": 4}
ROBOT_STATES = {"unknown": 0, "ready": 1, "moving": 2, "held": 3, "alarm": 4, "servo_off": 5}
DAEMON_STATES = {"starting": 0, "idle": 1, "busy": 2, "stopping": 3, "stopped": 3}


def result_code(code: str) -> int:
    return RESULT_CODES.get(code, RESULT_OTHER)


def int32_words(value: int) -> list[int]:
    """A signed 32-bit value as two registers, high word first (saturated at the limits)."""
    v = max(-(2**31), min(2**31 - 1, int(value))) & 0xFFFFFFFF
    return [v >> 16, v & 0xFFFF]


def words_int32(high: int, low: int) -> int:
    v = (high & 0xFFFF) << 16 | (low & 0xFFFF)
    return v - 2**32 if v & 0x80000000 else v


def mm_words(xyz) -> list[int]:
    """Three millimetre values as six registers in 0.001 mm."""
    out: list[int] = []
    for v in xyz:
        out += int32_words(round(float(v) * 1000.0))
    return out


def words_mm(regs) -> tuple[float, float, float]:
    return tuple(words_int32(regs[i], regs[i + 1]) / 1000.0 for i in range(0, 6, 2))  # type: ignore[return-value]


def deg_words(angles) -> list[int]:
    """Three angles (deg) as six registers in 0.0001 deg."""
    out: list[int] = []
    for v in angles:
        out += int32_words(round(float(v) * 10000.0))
    return out


def words_deg(regs) -> tuple[float, float, float]:
    return tuple(words_int32(regs[i], regs[i + 1]) / 10000.0 for i in range(0, 6, 2))  # type: ignore[return-value]


def unit_words(vector) -> list[int]:
    """A unit vector's three components as signed 16-bit registers in 0.0001."""
    return [round(max(-1.0, min(1.0, float(v))) * 10000.0) & 0xFFFF for v in vector]


def words_unit(regs) -> tuple[float, float, float]:
    return tuple((v - 0x10000 if v & 0x8000 else v) / 10000.0 for v in regs[:3])  # type: ignore[return-value]


def text_words(text: str, registers: int) -> list[int]:
    """ASCII text in ``registers`` registers (non-ASCII becomes '?'; cut; NUL padded)."""
    raw = text.encode("ascii", "replace")[: registers * 2].ljust(registers * 2, b"\0")
    return [raw[i] << 8 | raw[i + 1] for i in range(0, len(raw), 2)]


def words_text(regs) -> str:
    raw = b"".join(bytes([r >> 8 & 0xFF, r & 0xFF]) for r in regs)
    return raw.split(b"\0", 1)[0].decode("ascii", "replace")


@dataclass(frozen=True)
class TakenRequest:
    """What the PLC asked for when it wrote a new request counter."""

    counter: int
    command: int
    recipe: int
    argument: int


class Bank:
    """The register values swpd serves (pymodbus reads them through the server's action)."""

    def __init__(self, size: int = BANK_SIZE):
        self.values = [0] * size

    def get(self, address: int, count: int = 1) -> list[int]:
        return self.values[address:address + count]

    def set(self, address: int, values) -> None:
        values = [int(v) & 0xFFFF for v in values]
        self.values[address:address + len(values)] = values

    def put(self, address: int, value: int) -> None:
        self.set(address, [value])

    def request(self) -> TakenRequest:
        return TakenRequest(self.values[HR_COUNTER], self.values[HR_COMMAND],
                            self.values[HR_RECIPE], self.values[HR_ARGUMENT])
