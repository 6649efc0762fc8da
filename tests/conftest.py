"""Shared pytest fixtures."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from swpd.config import HttpSettings, ModbusSettings, PlcSettings

ROOT = Path(__file__).resolve().parent.parent

#: The production defaults of the daemon's listening ports (config/swpd.yaml says the same).
PRODUCTION_PORTS = (PlcSettings().port, ModbusSettings().port, HttpSettings().port)


@pytest.fixture
def repo_root() -> Path:
    return ROOT


@pytest.fixture(scope="session", autouse=True)
def production_ports_held():
    """Every test daemon listens on port 0 and reads the bound address, so parallel runs do
    not collide. The session holds the production ports on loopback, so a test that forgets
    fails on every run (the daemon cannot listen), not only when another run is going on.
    A port already taken (another run, a daemon) is just as taken: nothing to hold."""
    held = []
    for port in PRODUCTION_PORTS:
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            sock.bind(("127.0.0.1", port))
            sock.listen(1)
        except OSError:
            sock.close()
            continue
        held.append(sock)
    yield
    for sock in held:
        sock.close()
