"""Soak: many guided jobs in the fake cell under a hostile network, counting what matters.

The daemon's service (real PLC socket, real HSES client and fallback, real move
transactions) drives the fake robot. HSES goes through a UDP proxy that drops, duplicates,
delays and corrupts datagrams (``--loss`` etc.); the Ethernet Server is the fallback.
Meanwhile: ABORTs at random moments, link kills (the proxy stops forwarding for a while,
both ways), a PLC client pinging every 20 ms. Each cycle is GUIDE then LEAVE; a failed or
aborted job is followed by RESET (repeated while a lost move's window is open).

Ground truth is the robot model: every move it accepts is attributed to the move
transaction in progress. A transaction with two accepted moves, or a lost one (job failed
held) whose move ran after all, is a double / unexpected move. Must be 0.

Run: .venv/bin/python bench/bench_soak.py            (200 GUIDEs, a few minutes)
     .venv/bin/python bench/bench_soak.py --jobs 20  (shorter)
"""

from __future__ import annotations

import argparse
import asyncio
import collections
import random
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from swpd import motion
from swpd.camera import StereoCamera, StereoFrame
from swpd.config import Settings, replace
from swpd.geometry import Pose
from swpd.log import configure as configure_logging
from swpd.plc import parse_reply
from swpd.robot import transaction
from swpd.robot.factory import make_controller
from swpd.pipeline import Detection
from swpd.service import Service
from swpd.sim.fake import FakeCell
from swpd.sim.faults import Faults
from swpd.sim.udp_proxy import Delivery, UdpFaultProxy, random_rule
from swpd.stereo.calibration import load as load_calibration
from swpd.systemd import Notifier

ROOT = Path(__file__).resolve().parents[1]
HOME = Pose(700.0, 50.0, 500.0, 180.0, 0.0, 0.0)
SWP = np.array([760.0, -30.0, 420.0])


class StillCamera(StereoCamera):
    async def grab(self):
        img = np.zeros((48, 64), np.uint8)
        return StereoFrame(img, img, 0.0, 0.0)


class TruthPipeline:
    """The true SWP, sure: this bench is about the robot links, not the images."""

    def run(self, left, right, capture_pose):
        return Detection(capture_pose, SWP.copy(), None, np.zeros(3), 0.95, 0.2, 0.3, None,
                         timings_ms={"detection": 0.1}, uncertainty_mm=0.4)


@dataclass
class MoveLedger:
    """Moves the robot model accepted, per move transaction (the ground truth for doubles)."""

    sends: int = 0
    accepted: collections.Counter = field(default_factory=collections.Counter)
    lost: dict = field(default_factory=dict)   # transaction -> when it failed held
    labels: dict = field(default_factory=dict)
    targets: dict = field(default_factory=lambda: collections.defaultdict(list))

    def double_ids(self) -> list[int]:
        twice = [i for i, n in self.accepted.items() if n > 1]
        # a lost move may have started before the hold stopped it; one that started after
        # its transaction had failed held is a move nobody asked for
        ran_after_lost = [i for i, t in self.lost.items() if any(at > t for at, _ in self.targets[i])]
        return sorted(set(twice + ran_after_lost))

    def doubles(self) -> int:
        return len(self.double_ids())


@dataclass
class Tally:
    replies: collections.Counter = field(default_factory=collections.Counter)
    examples: dict = field(default_factory=dict)   # the first message of each failure kind
    holds_confirmed: int = 0
    holds_unconfirmed: int = 0
    aborts: int = 0
    link_kills: int = 0
    resets_refused: int = 0
    ping_ms: list = field(default_factory=list)


def instrument(cell: FakeCell, ledger: MoveLedger, tally: Tally) -> None:
    """Count every accepted move against the transaction in progress, and every hold."""
    model = cell.model
    move_linear = model.move_linear

    def counted_move(target, speed):
        move_linear(target, speed)              # raises when refused: not counted
        ledger.accepted[ledger.sends] += 1
        ledger.targets[ledger.sends].append((round(time.monotonic(), 3), [round(v, 2) for v in target.xyz]))

    model.move_linear = counted_move
    send = transaction.MoveTransactions.send

    async def counted_send(self, label, *args, **kwargs):
        ledger.sends += 1
        mine = ledger.sends
        ledger.labels[mine] = (label, round(time.monotonic(), 3))
        try:
            return await send(self, label, *args, **kwargs)
        except transaction.MoveLost:
            ledger.lost[mine] = time.monotonic()
            raise

    transaction.MoveTransactions.send = counted_send
    hold = transaction.hold_everywhere

    async def counted_hold(*args, **kwargs):
        report = await hold(*args, **kwargs)
        if report.confirmed:
            tally.holds_confirmed += 1
        else:
            tally.holds_unconfirmed += 1
        return report

    transaction.hold_everywhere = counted_hold
    motion.hold_everywhere = counted_hold


async def ask(conn, line: str, timeout: float = 120.0):
    r, w = conn
    w.write(line.encode() + b"\r\n")
    await w.drain()
    return parse_reply((await asyncio.wait_for(r.readline(), timeout)).decode())


async def pinger(address, tally: Tally, stop: asyncio.Event) -> None:
    conn = await asyncio.open_connection(*address)
    while not stop.is_set():
        t0 = time.perf_counter()
        rep = await ask(conn, "PING", 10.0)
        assert rep.ok
        tally.ping_ms.append((time.perf_counter() - t0) * 1000)
        await asyncio.sleep(0.02)
    conn[1].close()


class Killer:
    """Link kills: the proxy stops forwarding both ways for ``seconds``."""

    def __init__(self, proxy: UdpFaultProxy, rule):
        self.proxy, self.rule, self.dead_until = proxy, rule, 0.0
        proxy.rule = self.route

    def route(self, d):
        if time.monotonic() < self.dead_until:
            return []
        return self.rule(d)

    def kill(self, seconds: float) -> None:
        self.dead_until = time.monotonic() + seconds


async def reset_until_ok(conn, tally: Tally) -> None:
    for _ in range(100):
        rep = await ask(conn, "RESET")
        if rep.ok:
            return
        tally.resets_refused += 1
        await asyncio.sleep(0.3)
    raise RuntimeError(f"RESET never succeeded: {rep.line()}")


async def one_cycle(conn, abort_conn, killer: Killer, rng: random.Random, tally: Tally, args) -> None:
    for command in ("GUIDE", "LEAVE 60"):
        job = asyncio.ensure_future(ask(conn, command))
        if rng.random() < args.abort:
            await asyncio.sleep(rng.uniform(0.0, 1.0))
            tally.aborts += 1
            rep = await ask(abort_conn, "ABORT")
            tally.replies[f"ABORT {'OK' if rep.ok else rep.code}"] += 1
        if rng.random() < args.kill:
            await asyncio.sleep(rng.uniform(0.0, 0.5))
            tally.link_kills += 1
            killer.kill(rng.uniform(0.5, 2.0))
        rep = await job
        name = command.split()[0]
        kind = f"{name} {'OK' if rep.ok else rep.code}"
        tally.replies[kind] += 1
        if not rep.ok:
            tally.examples.setdefault(kind, rep.message)
        if not rep.ok:
            await reset_until_ok(conn, tally)
            return


async def soak(args) -> None:
    configure_logging("json", args.log_level)
    calib = load_calibration(ROOT / "config" / "calibration.example.yaml")
    cell = FakeCell(home=HOME)
    await cell.start()
    faults = Faults(drop=args.loss, duplicate=args.duplicate, delay=args.delay,
                    delay_s=args.delay_s, seed=args.seed)
    proxy = UdpFaultProxy(cell.addresses["hses"])
    await proxy.start()
    corrupting = random_rule(Faults(seed=args.seed, directions=("out",)), corrupt=args.corrupt,
                             seed=args.seed)
    lossy = random_rule(faults)

    def rule(d):  # loss, duplicates, delays both ways; corruption of replies only
        return [Delivery(x.delay_s, corrupting(d)[0].data) for x in lossy(d)] if d.direction == "out" else lossy(d)

    killer = Killer(proxy, rule)
    s = replace(Settings(), plc__port=0, modbus__port=0, http__port=0, controller__timeout_s=0.05,
                controller__retries=4, controller__fallback=("eserver",), controller__probe_primary_s=1.0,
                controller__move_window_s=args.window, motion__fast_speed_mm_s=250.0,
                motion__slow_speed_mm_s=80.0, motion__max_speed_mm_s=250.0)
    ctl = make_controller(s.controller, overrides={
        "addresses": {"hses": list(proxy.address), "es": cell.addresses["es"]}, "serial_device": None})
    ledger, tally = MoveLedger(), Tally()
    instrument(cell, ledger, tally)
    svc = Service(s, ctl, StillCamera(), calib=calib, pipeline=TruthPipeline(), notifier=Notifier({}))
    await svc.start()
    stop = asyncio.Event()
    ping = asyncio.ensure_future(pinger(svc.plc.address, tally, stop))
    rng = random.Random(args.seed)
    t0 = time.monotonic()
    try:
        conn = await asyncio.open_connection(*svc.plc.address)
        abort_conn = await asyncio.open_connection(*svc.plc.address)
        for _ in range(args.jobs):
            await one_cycle(conn, abort_conn, killer, rng, tally, args)
        stop.set()
        await ping
    finally:
        stop.set()
        await svc.shutdown("bench end")
        await proxy.close()
        await cell.close()
    elapsed = time.monotonic() - t0
    report(args, tally, ledger, faults, proxy, ctl, elapsed, cell)


def report(args, tally: Tally, ledger: MoveLedger, faults, proxy, ctl, elapsed, cell) -> None:
    guides = sum(n for k, n in tally.replies.items() if k.startswith("GUIDE"))
    leaves = sum(n for k, n in tally.replies.items() if k.startswith("LEAVE"))
    ping = sorted(tally.ping_ms)
    print(f"soak: {args.jobs} cycles in {elapsed:.1f} s; HSES via proxy: loss {args.loss:.0%}, "
          f"duplicates {args.duplicate:.0%}, delays {args.delay:.0%} x {args.delay_s * 1000:.0f} ms, "
          f"corrupt {args.corrupt:.0%}; move window {args.window:g} s; seed {args.seed}")
    print(f"jobs run: {guides + leaves} (GUIDE {guides}, LEAVE {leaves})")
    print("replies: " + ", ".join(f"{k}={n}" for k, n in sorted(tally.replies.items())))
    for kind, message in sorted(tally.examples.items()):
        print(f"  first {kind}: {message[:220]}")
    print(f"moves sent (transactions): {ledger.sends}; accepted by the robot: "
          f"{sum(ledger.accepted.values())}; lost and held: {len(ledger.lost)}")
    print(f"double moves: {ledger.doubles()}")
    for i in ledger.double_ids()[:5]:
        print(f"  transaction {i} {ledger.labels.get(i)}: lost={i in ledger.lost} accepted {ledger.targets[i]}")
    print(f"holds confirmed: {tally.holds_confirmed}; holds not confirmed: {tally.holds_unconfirmed}; "
          f"ABORTs sent: {tally.aborts}; link kills: {tally.link_kills}; "
          f"RESETs refused (window open): {tally.resets_refused}")
    print(f"PING latency ms: median {ping[len(ping) // 2]:.2f}, p99 {ping[int(0.99 * (len(ping) - 1))]:.2f}, "
          f"worst {ping[-1]:.2f} ({len(ping)} pings)")
    info = ctl.link_info()
    print(f"network: proxy dropped {proxy.counts.dropped}, faults {faults.counts}; "
          f"failovers {info.failovers}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--jobs", type=int, default=200, help="GUIDE+LEAVE cycles (default 200)")
    p.add_argument("--loss", type=float, default=0.2)
    p.add_argument("--duplicate", type=float, default=0.05)
    p.add_argument("--delay", type=float, default=0.1)
    p.add_argument("--delay-s", type=float, default=0.08)
    p.add_argument("--corrupt", type=float, default=0.01)
    p.add_argument("--abort", type=float, default=0.1, help="share of jobs ABORTed at a random moment")
    p.add_argument("--kill", type=float, default=0.05, help="share of jobs during which HSES dies for 0.5-2 s")
    p.add_argument("--window", type=float, default=1.0, help="controller.move_window_s")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--log-level", default="error")
    asyncio.run(soak(p.parse_args()))


if __name__ == "__main__":
    main()
