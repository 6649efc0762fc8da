"""Start-up costs: import times, and the daemon's first start (numba compiling) against later ones.

Run: ``python -m bench startup [--repeats N]``. Every figure is measured in a fresh Python
process, the best of ``--repeats`` (wall time, the machine is shared):

- a process that imports the CLI (what ``swpd trigger`` pays) or the daemon's modules (numpy,
  OpenCV, numba, the vision kernels' definitions), against one that imports nothing: the
  whole process, start to exit, timed from outside;
- the sub-pixel kernels' warm-up (``stepfit.warm_up``) with an empty numba cache (they are
  compiled: the first start after an install) and with the cache that run left (loaded);
- ``swpd run``'s time to ready (READY=1) on the embedded default config (the fake cell,
  the virtual rig), with a cold and with a warm numba cache.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass

PROBE_IMPORT = "import {module}"
PROBE_WARM_UP = ("from swpd.vision import stepfit; import time; t = time.perf_counter(); "
                 "stepfit.warm_up(); print(time.perf_counter() - t)")
# Process start to READY=1 (the on_ready hook is called where the daemon notifies systemd).
PROBE_READY = """
import asyncio, time
t0 = time.perf_counter()
from swpd import config
from swpd.log import configure
from swpd.service import run_daemon
settings = config.replace(config.load(), plc__port=0, modbus__port=0, http__port=0, logging__level="error")
configure("json", "error")
stop = asyncio.Event()
def ready(service, assembly):
    print(time.perf_counter() - t0)
    stop.set()
raise SystemExit(asyncio.run(run_daemon(settings, env={}, stop=stop, on_ready=ready)))
"""


@dataclass
class Figure:
    """One start-up figure: the best and the worst of the repeats, seconds."""

    what: str
    best_s: float
    worst_s: float


def _probe(code: str, env: dict[str, str], outside: bool) -> float:
    """Seconds: the process's own figure (its last stdout line), or its wall time from here."""
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600)
    wall = time.perf_counter() - t0
    if out.returncode != 0:
        raise SystemExit(f"bench startup: probe failed: {out.stderr.strip()[-400:]}")
    return wall if outside else float(out.stdout.strip().splitlines()[-1])


def _figure(what: str, code: str, repeats: int, env_for_run, outside: bool = False) -> Figure:
    times = [_probe(code, env_for_run(i), outside) for i in range(repeats)]
    return Figure(what, min(times), max(times))


def measure(repeats: int) -> list[Figure]:
    base = dict(os.environ)
    warm_cache = tempfile.mkdtemp(prefix="swpd-numba-warm-")
    cold_dirs: list[str] = []

    def warm(_i: int) -> dict[str, str]:
        return {**base, "NUMBA_CACHE_DIR": warm_cache}

    def cold(_i: int) -> dict[str, str]:
        cold_dirs.append(tempfile.mkdtemp(prefix="swpd-numba-cold-"))
        return {**base, "NUMBA_CACHE_DIR": cold_dirs[-1]}

    try:
        figures = [
            _figure("process importing nothing", "pass", repeats, warm, outside=True),
            _figure("process importing swpd.cli", PROBE_IMPORT.format(module="swpd.cli"), repeats, warm, True),
            _figure("process importing swpd.service", PROBE_IMPORT.format(module="swpd.service"), repeats, warm,
                    True),
            _figure("kernel warm-up, empty numba cache (compile)", PROBE_WARM_UP, repeats, cold),
        ]
        _probe(PROBE_WARM_UP, warm(0), outside=False)  # fill the warm cache once
        figures.append(_figure("kernel warm-up, warm numba cache (load)", PROBE_WARM_UP, repeats, warm))
        figures.append(_figure("swpd run to READY, empty numba cache", PROBE_READY, repeats, cold))
        figures.append(_figure("swpd run to READY, warm numba cache", PROBE_READY, repeats, warm))
    finally:
        for folder in [warm_cache, *cold_dirs]:
            shutil.rmtree(folder, ignore_errors=True)
    return figures


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3, help="fresh processes per figure (default 3)")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        print("bench startup: --repeats must be >= 1", file=sys.stderr)
        return 2
    figures = measure(args.repeats)
    print(f"start-up, fresh process each, best and worst of {args.repeats} (s)")
    print(f"| {'what':<45} | {'best':>7} | {'worst':>7} |")
    for f in figures:
        print(f"| {f.what:<45} | {f.best_s:7.3f} | {f.worst_s:7.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
