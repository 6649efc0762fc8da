"""The daemon's state machine (swpd.daemon_state): the transition table, the phases, the docs."""

from __future__ import annotations

import ast
import itertools
import re
from itertools import product
from pathlib import Path

import pytest

from swpd.daemon_state import (
    TRANSITIONS,
    ApproachLeg,
    DaemonLifecycle,
    DaemonState,
    IllegalTransition,
    JobPhase,
    Phase,
    approach,
    recapture,
)
from swpd.plc import format_value

ROOT = Path(__file__).resolve().parents[2]
S = DaemonState

#: The transitions the daemon makes (docs/ARCHITECTURE.md's diagram), written out here
#: independently of the table.
EXPECTED = {
    (S.STARTING, S.IDLE), (S.STARTING, S.STOPPING),
    (S.IDLE, S.BUSY), (S.IDLE, S.STOPPING),
    (S.BUSY, S.IDLE), (S.BUSY, S.STOPPING),
    (S.STOPPING, S.STOPPING), (S.STOPPING, S.STOPPED),
}


def lifecycle_in(state: DaemonState) -> DaemonLifecycle:
    """A lifecycle brought to ``state`` through allowed transitions only."""
    path = {S.STARTING: [], S.IDLE: [S.IDLE], S.BUSY: [S.IDLE, S.BUSY], S.STOPPING: [S.STOPPING],
            S.STOPPED: [S.STOPPING, S.STOPPED]}[state]
    life = DaemonLifecycle()
    for step in path:
        life.to(step)
    assert life.state is state
    return life


@pytest.mark.parametrize("old,new", list(product(DaemonState, DaemonState)))
def test_every_pair_of_states_is_allowed_exactly_when_expected(old, new):
    life = lifecycle_in(old)
    if (old, new) in EXPECTED:
        life.to(new)
        assert life.state is new
    else:
        with pytest.raises(IllegalTransition, match=f"{old} -> {new}"):
            life.to(new)
        assert life.state is old     # a refused transition changes nothing


def test_busy_cannot_go_back_to_starting_nor_stopped_come_back():
    with pytest.raises(IllegalTransition):
        lifecycle_in(S.BUSY).to(S.STARTING)
    with pytest.raises(IllegalTransition):
        lifecycle_in(S.STOPPED).to(S.IDLE)
    with pytest.raises(IllegalTransition):
        lifecycle_in(S.IDLE).to(S.STOPPED)   # never without stopping (the links closed)


def test_a_job_ending_returns_busy_to_idle_but_leaves_a_shutdown_stopping():
    life = lifecycle_in(S.BUSY)
    life.job_ended()
    assert life.state is S.IDLE
    life = lifecycle_in(S.BUSY)
    life.to(S.STOPPING)
    life.job_ended()                     # the job a shutdown cancelled ends afterwards
    assert life.state is S.STOPPING


def test_the_table_names_every_state_and_the_states_are_their_wire_text():
    assert set(TRANSITIONS) == set(DaemonState)
    assert [s.value for s in DaemonState] == ["starting", "idle", "busy", "stopping", "stopped"]
    assert f"{S.BUSY}" == "busy" and format_value(S.IDLE) == "idle" and {"idle": 3}.get(S.IDLE) == 3


def test_phases_with_a_number_or_a_leg_print_as_before():
    assert str(recapture(1)) == "re-capture 1" and str(recapture(12)) == "re-capture 12"
    assert str(approach("fast")) == "fast approach" and str(approach(ApproachLeg.SLOW)) == "slow approach"
    assert str(JobPhase(Phase.WATCHING)) == "watching for the EWP"
    assert format_value(approach("fast")) == "fast_approach"
    assert format_value(JobPhase(Phase.WRITING_VARIABLES)) == "writing_the_robot_variables"


@pytest.mark.parametrize("bad", [
    lambda: JobPhase(Phase.RECAPTURE),                    # no attempt
    lambda: JobPhase(Phase.RECAPTURE, attempt=0),
    lambda: JobPhase(Phase.CAPTURE, attempt=2),           # an attempt on a phase without one
    lambda: JobPhase(Phase.APPROACH),                     # no leg
    lambda: JobPhase(Phase.DETECTION, leg=ApproachLeg.FAST),
    lambda: approach("medium"),
    lambda: JobPhase("sleeping"),
])
def test_a_phase_with_a_wrong_or_missing_detail_is_refused(bad):
    with pytest.raises(ValueError):
        bad()


def test_free_text_is_not_a_phase():
    assert JobPhase.of(Phase.CAPTURE) == JobPhase(Phase.CAPTURE)
    assert JobPhase.of(recapture(2)) == recapture(2)
    with pytest.raises(TypeError, match="capture"):
        JobPhase.of("capture")


def _set_phase_arguments() -> list[tuple[str, int, ast.expr]]:
    calls = []
    for path in sorted((ROOT / "swpd").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "_set_phase":
                assert len(node.args) == 1 and not node.keywords, f"{path}:{node.lineno}"
                calls.append((path.relative_to(ROOT).as_posix(), node.lineno, node.args[0]))
    return calls


def test_every_phase_the_daemon_sets_is_an_enum_member():
    """Every _set_phase call in the package passes Phase.<MEMBER> or a JobPhase maker; the
    members named exist, and every member but the job's first is set somewhere."""
    calls = _set_phase_arguments()
    assert len(calls) >= 10
    named = set()
    for where, line, arg in calls:
        if isinstance(arg, ast.Attribute) and isinstance(arg.value, ast.Name) and arg.value.id == "Phase":
            assert arg.attr in Phase.__members__, f"{where}:{line}: Phase.{arg.attr}"
            named.add(Phase[arg.attr])
        elif isinstance(arg, ast.Call) and isinstance(arg.func, ast.Name) and arg.func.id in ("recapture", "approach"):
            named.add(Phase.RECAPTURE if arg.func.id == "recapture" else Phase.APPROACH)
        else:
            pytest.fail(f"{where}:{line}: _set_phase({ast.unparse(arg)}) is not a Phase member")
    assert named == set(Phase) - {Phase.STARTING}


def _backticked(text: str) -> list[str]:
    """The `code` spans of markdown text, fenced blocks left out."""
    return re.findall(r"`([^`\n]+)`", re.sub(r"^```.*?^```", "", text, flags=re.M | re.S))


def test_protocols_plc_md_lists_the_states_and_phases_as_the_code_names_them():
    doc = (ROOT / "protocols" / "plc.md").read_text()
    state_line = next(line for line in doc.splitlines() if line.startswith("- `state`:"))
    assert set(_backticked(state_line)[1:]) == {s.value for s in DaemonState}
    after = doc.split("| `phase=` |", 1)[1].splitlines()[2:]     # the rows after the header rule
    rows = list(itertools.takewhile(lambda line: line.lstrip().startswith("|"), after))
    phases = [_backticked(row)[0] for row in rows]
    wire = {format_value(JobPhase(p)) for p in Phase if p not in (Phase.RECAPTURE, Phase.APPROACH)}
    wire |= {"re-capture_N"} | {format_value(approach(leg)) for leg in ApproachLeg}
    assert set(phases) == wire


def test_architecture_md_names_every_phase():
    doc = (ROOT / "docs" / "ARCHITECTURE.md").read_text()
    section = doc.split("## The daemon's states", 1)[1].split("\n## ", 1)[0]
    named = set(_backticked(section))
    for s in DaemonState:
        assert s.value in section
    wanted = {str(JobPhase(p)) for p in Phase if p not in (Phase.RECAPTURE, Phase.APPROACH)}
    wanted |= {"re-capture N"} | {str(approach(leg)) for leg in ApproachLeg}
    assert wanted <= named, wanted - named


def test_the_service_state_is_read_only_and_its_phases_refuse_free_text():
    from swpd.service import Service

    assert isinstance(Service.state, property) and Service.state.fset is None   # only lifecycle.to
    with pytest.raises(TypeError, match="not str"):
        Service._set_phase(object(), "capture")
