"""The one Controller interface every backend implements (HSES, Ethernet Server, serial, fake).

Backends are chosen by configuration (``controller.transport``), never by ``if testing``
branches. Every call is bounded by the backend's timeout. Reads may be retried by the
backend; moves never are: a move whose reply was lost raises :class:`MoveOutcomeUnknown`,
and only the move transactions (``swpd.robot.transaction``, protocols/motion-faults.md)
decide what it did. Whatever a backend fails with is a :class:`ControllerError`.
"""

from __future__ import annotations

import abc
from collections.abc import Callable
from dataclasses import dataclass, field

from ..geometry import Pose


class ControllerError(Exception):
    """Base class of every controller failure; ``str()`` is a message for the operator."""


class ControllerTimeout(ControllerError):
    """No (valid) reply within the timeout and retries."""


class LinkDown(ControllerError):
    """The link cannot be used at all (connection refused, port missing, closed)."""


class ControllerRefused(ControllerError):
    """The controller answered and refused the request (status / added status / error code)."""

    def __init__(self, message: str, status: int = 0, added_status: int = 0):
        super().__init__(message)
        self.status = status
        self.added_status = added_status


class MoveOutcomeUnknown(ControllerError):
    """A move request was sent but its reply was lost: it may or may not be executing."""


@dataclass(frozen=True)
class RobotStatus:
    """The two status words of HSES 0x72 (and RSTATS), decoded."""

    step: bool = False
    one_cycle: bool = False
    auto: bool = False
    running: bool = False
    teach: bool = False
    play: bool = False
    remote: bool = False
    hold_pendant: bool = False
    hold_external: bool = False
    hold_command: bool = False
    alarm: bool = False
    error: bool = False
    servo_on: bool = False

    @property
    def held(self) -> bool:
        return self.hold_pendant or self.hold_external or self.hold_command

    def to_words(self) -> tuple[int, int]:
        w1 = (
            self.step << 0 | self.one_cycle << 1 | self.auto << 2 | self.running << 3
            | self.teach << 5 | self.play << 6 | self.remote << 7
        )
        w2 = (
            self.hold_pendant << 1 | self.hold_external << 2 | self.hold_command << 3
            | self.alarm << 4 | self.error << 5 | self.servo_on << 6
        )
        return int(w1), int(w2)

    @classmethod
    def from_words(cls, w1: int, w2: int) -> "RobotStatus":
        b = lambda w, n: bool(w >> n & 1)  # noqa: E731
        return cls(
            step=b(w1, 0), one_cycle=b(w1, 1), auto=b(w1, 2), running=b(w1, 3),
            teach=b(w1, 5), play=b(w1, 6), remote=b(w1, 7),
            hold_pendant=b(w2, 1), hold_external=b(w2, 2), hold_command=b(w2, 3),
            alarm=b(w2, 4), error=b(w2, 5), servo_on=b(w2, 6),
        )


@dataclass(frozen=True)
class Alarm:
    code: int
    text: str = ""
    data: int = 0
    kind: int = 0
    time: str = ""

#: How long (s) the arm configuration (form, tool) read with a position is sent with moves
#: without reading it again: the robot's own program may change it meanwhile. Every link that
#: carries the configuration in its moves (HSES, Ethernet Server, serial) keeps this rule.
ARM_FRESH_S = 1.0


@dataclass(frozen=True)
class RobotPosition:
    """A base-frame TCP pose with what a P variable keeps besides it: the figure (arm
    configuration bits) and the tool and user frame numbers it was taken with."""

    pose: Pose
    form: int = 0
    tool: int = 0
    user_frame: int = 0


@dataclass
class LinkInfo:
    """What the PLC STATUS reply and the logs say about the link in use."""

    transport: str
    primary: str
    failovers: int = 0
    notes: list[str] = field(default_factory=list)


class Controller(abc.ABC):
    """Asynchronous access to one robot controller. All positions are base-frame TCP poses."""

    #: transport name: "hses", "eserver", "serial", "fake", or "fallback(...)"
    name: str = "abstract"

    async def connect(self) -> None:  # noqa: B027 - optional for connectionless links
        """Open the link (no-op for connectionless links); LinkDown when impossible."""

    async def close(self) -> None:  # noqa: B027
        """Release the link; never raises."""

    @abc.abstractmethod
    async def read_status(self) -> RobotStatus: ...

    @abc.abstractmethod
    async def read_position(self) -> Pose:
        """Current TCP pose in the robot base frame."""

    @abc.abstractmethod
    async def read_alarms(self) -> list[Alarm]: ...

    @abc.abstractmethod
    async def servo(self, on: bool) -> None: ...

    @abc.abstractmethod
    async def hold(self, on: bool) -> None: ...

    @abc.abstractmethod
    async def reset_alarm(self) -> None:
        """Alarm reset (and error cancel)."""

    @abc.abstractmethod
    async def move_increment(self, delta: Pose, speed_mm_s: float) -> None:
        """Straight incremental move of the TCP by ``delta`` (base frame) at ``speed_mm_s``.

        Returns once the controller accepted the move (the motion then runs; poll the
        status ``running`` bit or the position). Never re-sent on a lost reply: raises
        MoveOutcomeUnknown instead."""

    @abc.abstractmethod
    async def move_absolute(self, target: Pose, speed_mm_s: float) -> None:
        """Straight move of the TCP to ``target`` (base frame) at ``speed_mm_s``."""

    def link_info(self) -> LinkInfo:
        return LinkInfo(transport=self.name, primary=self.name)

    # -- robot variables (the handoff to the robot's own job); optional per backend ----

    async def read_robot_position(self) -> RobotPosition:
        """The TCP pose with its figure and tool (backends that cannot tell report 0, 0)."""
        return RobotPosition(await self.read_position())

    async def write_variable(self, kind: str, index: int, value) -> None:
        """Write B / I / D / R variable ``index`` (kind a letter)."""
        raise ControllerRefused(f"{self.name}: writing robot variables is not supported")

    async def write_position_variable(self, index: int, position: RobotPosition) -> None:
        """Write P``index`` as a base-frame position with ``position``'s figure and tool."""
        raise ControllerRefused(f"{self.name}: writing robot position variables is not supported")

    def hold_links(self) -> list["Controller"]:
        """Every link a hold can be sent on (a fallback controller: all of its links)."""
        return [self]

    def watch_late_moves(self, callback: Callable[[str], None]) -> None:  # noqa: B027 - optional
        """Call ``callback(link name)`` when the controller is seen accepting a copy of a move
        whose reply was lost, after the fact (only links that can tell, HSES, do)."""
