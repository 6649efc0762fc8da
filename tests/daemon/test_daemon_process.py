"""`swpd run` as a process, as systemd runs it: notify socket, JSON logs on stderr, the
default HSES link to the in-process fake cell, SIGTERM in the middle of a GUIDE."""

from __future__ import annotations

import json
import os
import queue
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SWPD = Path(sys.executable).parent / "swpd"


DEADLINE_S = 90.0


class Daemon:
    def __init__(self, tmp_path: Path, extra: str = ""):
        self.cfg = tmp_path / "swpd.yaml"
        self.cfg.write_text(
            f"calibration:\n  path: {ROOT / 'config' / 'calibration.example.yaml'}\n"
            "plc:\n  port: 0\n"
            "modbus:\n  port: 0\n"
            "http:\n  port: 0\n"
            "logging:\n  format: json\n  level: info\n"
            # slow enough that a SIGTERM surely lands during the fast move
            "motion:\n  fast_speed_mm_s: 40.0\n  slow_speed_mm_s: 10.0\n" + extra
        )
        self.notify_path = str(tmp_path / "notify")
        self.notify = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.notify.bind(self.notify_path)
        self.notify.settimeout(DEADLINE_S)
        env = dict(os.environ, NOTIFY_SOCKET=self.notify_path, WATCHDOG_USEC="2000000")
        self.proc = subprocess.Popen([str(SWPD), "run", "--config", str(self.cfg)], env=env,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        env["WATCHDOG_PID"] = str(self.proc.pid)
        self.lines: queue.Queue = queue.Queue()
        self.log: list[str] = []
        self.notes: list[str] = []
        threading.Thread(target=self._drain, daemon=True).start()
        threading.Thread(target=self._drain_notify, daemon=True).start()

    def _drain(self):
        for line in self.proc.stderr:
            self.log.append(line)
            self.lines.put(line)

    def wait_event(self, event: str) -> dict:
        end = time.monotonic() + DEADLINE_S
        while time.monotonic() < end:
            try:
                line = self.lines.get(timeout=1.0)
            except queue.Empty:
                assert self.proc.poll() is None, f"swpd exited early: {''.join(self.log)[-2000:]}"
                continue
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                pytest.fail(f"stderr line is not JSON: {line!r}")
            if rec.get("event") == event:
                return rec
        pytest.fail(f"no {event!r} log line in {DEADLINE_S} s: {''.join(self.log)[-2000:]}")

    def _drain_notify(self):
        """Read the notifications as systemd does (an unread socket holds only a few)."""
        while True:
            try:
                self.notes.append(self.notify.recv(4096).decode())
            except OSError:
                return

    def notifications(self) -> list[str]:
        time.sleep(0.2)
        return list(self.notes)

    def close(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)
        self.notify.close()


def send(sock: socket.socket, line: str) -> None:
    sock.sendall(line.encode() + b"\r\n")


def recv_line(f) -> str:
    line = f.readline()
    assert line, "connection closed without a reply"
    return line.rstrip("\r\n")


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_signal_mid_guide_holds_the_robot_and_exits_cleanly(tmp_path, sig):
    """SIGTERM, and SIGHUP the same way (it used to kill the daemon with the robot running)."""
    d = Daemon(tmp_path)
    try:
        ready = d.wait_event("ready")
        host, port = ready["plc"].rsplit(":", 1)
        assert ready["link"] != "fake"                      # a real wire protocol to the fake cell
        job = socket.create_connection((host, int(port)), timeout=DEADLINE_S)
        other = socket.create_connection((host, int(port)), timeout=DEADLINE_S)
        jf, of = job.makefile("r", newline="\r\n"), other.makefile("r", newline="\r\n")
        send(job, "GUIDE")
        end = time.monotonic() + DEADLINE_S
        while True:                                         # until the fast move is under way
            send(other, "STATUS")
            status = recv_line(of)
            if "phase=fast_approach" in status and "robot=moving" in status:
                break
            assert "last=" in status and ":GUIDE:" not in status, status   # GUIDE must not have failed
            assert time.monotonic() < end, status
            time.sleep(0.1)
        d.proc.send_signal(sig)
        reply = recv_line(jf)
        assert reply.startswith("ERR SHUTDOWN GUIDE") and "robot held (hses" in reply, reply
        assert f"daemon stopping on {sig.name}" in reply, reply
        assert d.proc.wait(DEADLINE_S) == 0
        job.close()
        other.close()
        time.sleep(0.2)
        log = [json.loads(line) for line in d.log]
        held = [r for r in log if r.get("event") == "robot held"]
        assert held and held[0].get("job"), held                 # the hold, bound to the job id
        job_id = held[0]["job"]
        assert {r["event"] for r in log if r.get("job") == job_id} >= {"job start", "detected", "move"}
        assert log[-1]["event"] == "stopped"
        notes = d.notifications()
        assert any(n.startswith("READY=1") for n in notes)
        assert any(n.startswith("STOPPING=1") for n in notes)
        assert notes.index(next(n for n in notes if n.startswith("READY=1"))) < \
            notes.index(next(n for n in notes if n.startswith("STOPPING=1")))
    finally:
        d.close()
