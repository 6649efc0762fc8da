"""Shared fixtures of the bench tests: bench/ holds scripts, not a package the tests import."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def load_bench_script():
    """A function that imports bench/NAME.py as the module NAME (registered in sys.modules:
    the scripts' dataclasses look their module up there)."""
    def load(name: str):
        spec = importlib.util.spec_from_file_location(name, ROOT / "bench" / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
        return module
    return load
