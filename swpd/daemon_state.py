"""The daemon's state machine: its states, a job's phases, and the one place the state changes.

h11's ``_state.py`` is the model: a table of the allowed transitions, and one object that is
the only thing allowed to change the state and refuses a transition the table does not list
(:class:`IllegalTransition`, a bug in the daemon, never a PLC's fault).

The values are the wire text: STATUS ``state=`` / ``phase=``, PING ``state=``, the web
page, the journal and the systemd ``STATUS=`` line print them as they are (a phase's spaces
become ``_`` in a reply, as every reply value's do). protocols/plc.md and
docs/ARCHITECTURE.md list them; tests/daemon/test_daemon_state.py keeps the lists equal.

::

    starting ──▶ idle ◀──▶ busy
        │          │         │
        └──────────┴────┬────┘
                        ▼
                    stopping ──▶ stopped
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum


class DaemonState(StrEnum):
    """What :attr:`swpd.service.Service.state` is; the value is the STATUS / PING text."""

    STARTING = "starting"   # start(): vision kernels, cameras, controller, PLC socket
    IDLE = "idle"           # ready; a job command starts a job
    BUSY = "busy"           # one job runs; another job command gets ERR BUSY
    STOPPING = "stopping"   # SIGTERM: stop listening, end the job safely, close everything
    STOPPED = "stopped"     # everything closed


#: Every allowed transition; anything else raises :class:`IllegalTransition`.
TRANSITIONS: dict[DaemonState, frozenset[DaemonState]] = {
    DaemonState.STARTING: frozenset({DaemonState.IDLE, DaemonState.STOPPING}),
    DaemonState.IDLE: frozenset({DaemonState.BUSY, DaemonState.STOPPING}),
    DaemonState.BUSY: frozenset({DaemonState.IDLE, DaemonState.STOPPING}),
    # A second shutdown (run_daemon's clean-up after a first one raised) goes on from there.
    DaemonState.STOPPING: frozenset({DaemonState.STOPPING, DaemonState.STOPPED}),
    DaemonState.STOPPED: frozenset(),
}


class IllegalTransition(RuntimeError):
    """A state change the table does not allow: a bug in the daemon."""


class DaemonLifecycle:
    """Holds the daemon's state; :meth:`to` is the only way to change it."""

    def __init__(self) -> None:
        self._state = DaemonState.STARTING

    @property
    def state(self) -> DaemonState:
        return self._state

    def to(self, new: DaemonState) -> None:
        """Change the state, or raise IllegalTransition when the table does not allow it."""
        new = DaemonState(new)
        if new not in TRANSITIONS[self._state]:
            raise IllegalTransition(f"daemon state {self._state} -> {new} is not allowed")
        self._state = new

    def job_ended(self) -> None:
        """A job is over: busy goes back to idle; stopping (a shutdown ended it) stays."""
        if self._state is DaemonState.BUSY:
            self.to(DaemonState.IDLE)


class Phase(StrEnum):
    """A running job's phase; the value is the STATUS ``phase=`` text (before ``_`` for spaces)."""

    STARTING = "starting"                          # the job task was created
    TO_CAPTURE_POSE = "to the capture pose"        # GUIDE: the recipe's fixed capture pose
    CAPTURE = "capture"                            # pose read, pair grabbed, pose read again
    DETECTION = "detection"                        # vision -> stereo -> hand-eye (worker thread)
    RECAPTURE = "re-capture"                       # GUIDE: to extra capture pose N (JobPhase.attempt)
    WRITING_VARIABLES = "writing the robot variables"  # recipe handoff: the result for the robot job
    APPROACH = "approach"                          # GUIDE: the fast or slow leg (JobPhase.leg)
    SEAM = "seam"                                  # SEAM: the seam measured in 3D
    WATCHING = "watching for the EWP"              # WATCH
    LEAVING = "leaving"                            # LEAVE
    CALIBRATION_CHECK = "calibration check"        # CHECK
    AUTO_CALIBRATION = "automatic calibration"     # CALIBRATE


class ApproachLeg(StrEnum):
    """The two legs of GUIDE's approach (swpd.motion.guide's ``on_phase`` names them)."""

    FAST = "fast"
    SLOW = "slow"


@dataclass(frozen=True)
class JobPhase:
    """A phase with what it carries: the re-capture's number, the approach's leg.

    ``str()`` is the wire text: ``re-capture 2``, ``fast approach``, else the phase's value.
    """

    phase: Phase
    attempt: int | None = None        # RECAPTURE only: 1, 2, ...
    leg: ApproachLeg | None = None    # APPROACH only

    def __post_init__(self) -> None:
        phase = Phase(self.phase)
        object.__setattr__(self, "phase", phase)
        if (phase is Phase.RECAPTURE) != (self.attempt is not None):
            raise ValueError(f"phase {phase}: a re-capture (and only one) carries an attempt number")
        if self.attempt is not None and (not isinstance(self.attempt, int) or self.attempt < 1):
            raise ValueError(f"re-capture attempt {self.attempt!r} is not a positive whole number")
        if (phase is Phase.APPROACH) != (self.leg is not None):
            raise ValueError(f"phase {phase}: an approach (and only one) carries its leg")
        if self.leg is not None:
            object.__setattr__(self, "leg", ApproachLeg(self.leg))

    def __str__(self) -> str:
        if self.phase is Phase.RECAPTURE:
            return f"{self.phase.value} {self.attempt}"
        if self.phase is Phase.APPROACH:
            return f"{self.leg.value} {self.phase.value}"
        return self.phase.value

    @classmethod
    def of(cls, phase: Phase | JobPhase) -> JobPhase:
        """A plain phase as a JobPhase; refuses free text (every phase is a :class:`Phase`)."""
        if isinstance(phase, JobPhase):
            return phase
        if not isinstance(phase, Phase):
            raise TypeError(f"a job phase is a Phase or a JobPhase, not {type(phase).__name__} {phase!r}")
        return cls(phase)


def recapture(attempt: int) -> JobPhase:
    return JobPhase(Phase.RECAPTURE, attempt=attempt)


def approach(leg: str) -> JobPhase:
    return JobPhase(Phase.APPROACH, leg=ApproachLeg(leg))


__all__ = ["DaemonState", "TRANSITIONS", "IllegalTransition", "DaemonLifecycle", "Phase", "ApproachLeg",
           "JobPhase", "recapture", "approach"]
