"""The job archive seen from the daemon: what a GUIDE and a refused DETECT leave behind, and
that a disk that cannot be written fails no job. Ground truth: the renderer's truth.json."""

from __future__ import annotations

import asyncio
import json
import os
import subprocess
from pathlib import Path

import aiohttp
import cv2
import numpy as np
import pytest
import structlog

from observed_cell import ObservedCell, cell_settings, rendered, xyz
from swpd.config import Settings, replace
from swpd.plc import parse_reply
from swpd.assembly import Assembly
from swpd.service import Service
from swpd.sim.render import render_pair


def _load_entry(folder: Path) -> dict:
    return json.loads((folder / "record.json").read_text())


def _entries(root: Path) -> list[Path]:
    return sorted((root / "jobs").iterdir())


@pytest.mark.slow
async def test_a_guide_in_the_fake_cell_leaves_a_complete_entry(tmp_path):
    """The whole cell (fake controller, virtual rig rendering from the robot's pose)."""
    settings = replace(Settings(), plc__port=0, modbus__port=0, http__enabled=False, controller__transport="fake",
                       sim__serial=False, archive__dir=str(tmp_path), motion__fast_speed_mm_s=600.0,
                       motion__slow_speed_mm_s=100.0, motion__max_speed_mm_s=1000.0)
    assembly = Assembly(settings)
    await assembly.build()
    service = Service(settings, assembly.controller, assembly.camera, assembly.calib)
    await service.start()
    try:
        model = assembly.cell.model
        capture_pose = model.pose()
        truth = render_pair(assembly.cell.scene, assembly.calib, capture_pose).truth
        reader, writer = await asyncio.open_connection(*service.plc.address)
        writer.write(b"GUIDE\r\n")
        await writer.drain()
        reply = parse_reply((await asyncio.wait_for(reader.readline(), 60)).decode())
        writer.close()
        assert reply.ok, reply.line()
        for _ in range(500):
            if service.journal.archive.records() and service.journal.archive.records()[0].stored:
                break
            await asyncio.sleep(0.02)
        final_tcp = model.pose()
    finally:
        await service.shutdown("test end")
        await assembly.close()

    [folder] = _entries(tmp_path)
    record = _load_entry(folder)
    assert record["job"] == reply.get("job") and record["command"] == "GUIDE" and record["result"] == "OK"
    assert record["reply"] == reply.line()
    # its SWP is the reply's (3 decimals on the wire) and the scene's true SWP
    assert np.allclose(record["swp_base_mm"], xyz(reply.get("swp")), atol=1e-3)
    assert np.linalg.norm(np.subtract(record["swp_base_mm"], truth["swp_base_mm"])) < 1.0
    assert np.allclose(record["capture_pose"], capture_pose.as_list(), atol=1e-3)
    assert np.allclose(record["moves"]["reached"][:3], xyz(reply.get("at")), atol=1e-3)
    assert np.allclose(record["final_tcp"], final_tcp.as_list(), atol=1e-3)
    assert record["calibration_digest"].startswith("sha256:") and record["config_digest"].startswith("sha256:")
    [capture] = record["captures"]
    for side in ("left", "right"):
        det = capture["detection"][side]
        assert np.linalg.norm(np.subtract(det["swp_px"], truth["swp_px"][side])) < 1.0
        assert det["ok"] and set(det["factors"]) >= {"corners", "contrast"}
        raw = cv2.imread(str(folder / capture["images"][side]), cv2.IMREAD_UNCHANGED)
        drawn = cv2.imread(str(folder / capture["images"][side + "_annotated"]), cv2.IMREAD_COLOR)
        assert raw.shape == (576, 768) and raw.dtype == np.uint8
        assert drawn.shape == (576, 768, 3)
        # the band at the bottom says OK in green (BGR 60, 160, 40)
        band = drawn[-6:, :, :].reshape(-1, 3).mean(axis=0)
        assert band[1] > 120 and band[2] < 110, band


async def test_a_refused_detect_keeps_the_images_with_the_reason_drawn(tmp_path):
    async with ObservedCell(cell_settings(tmp_path), scene="occluded-s-curve-steel") as cell:
        reply = await cell.ask("DETECT")
        assert not reply.ok and reply.code in ("NOTFOUND", "DOUBT"), reply.line()
        [record] = await cell.archived(1)
        assert cell.model.moves_accepted == 0
    data = _load_entry(tmp_path / "jobs" / record.entry)
    assert data["result"] == reply.code and data["error"]["message"] in reply.line()
    assert data["outcome"] == "refused"
    [capture] = data["captures"]
    assert capture["refusal"] and capture["refusal"] in reply.message
    drawn = cv2.imread(str(tmp_path / "jobs" / record.entry / capture["images"]["left_annotated"]))
    band = drawn[-6:, :, :].reshape(-1, 3).mean(axis=0)
    assert band[2] > 150 and band[1] < 80, band          # red band: refused
    # the truth says the SWP is hidden in the left image: the record's left detection says so too
    if rendered("occluded-s-curve-steel").truth["swp_occluded"]["left"] and reply.code == "NOTFOUND":
        assert "left" in reply.message or not capture["detection"]["left"]["ok"]


def _make_unwritable(folder: Path) -> str:
    """Make ``folder`` unwritable even for root (chattr +i); returns how, or skips."""
    folder.chmod(0o555)
    if not os.access(folder, os.W_OK):
        return "chmod"
    done = subprocess.run(["chattr", "+i", str(folder)], capture_output=True)
    probe = folder / "probe"
    try:
        probe.touch()
    except OSError:
        return "chattr"
    probe.unlink()
    pytest.skip(f"cannot make a folder read-only here (chattr: {done.stderr.decode().strip() or 'no effect'})")


async def test_a_read_only_archive_fails_no_job_and_is_logged_once(tmp_path):
    root = tmp_path / "archive"
    (root / "jobs").mkdir(parents=True)
    how = _make_unwritable(root / "jobs")
    try:
        with structlog.testing.capture_logs() as logs:
            async with ObservedCell(cell_settings(root)) as cell:
                first = await cell.ask("DETECT")
                second = await cell.ask("DETECT")
                archive = cell.service.journal.archive
                for _ in range(200):
                    if archive.failures >= 2:
                        break
                    await asyncio.sleep(0.02)
                records = archive.records()
                async with aiohttp.ClientSession() as http:
                    async with http.get(cell.url + "/api/status") as r:
                        shown = (await r.json())["archive"]
    finally:
        if how == "chattr":
            subprocess.run(["chattr", "-i", str(root / "jobs")], check=True)
        (root / "jobs").chmod(0o755)
    assert first.ok and second.ok, (first.line(), second.line())
    assert archive.failures >= 2
    errors = [e for e in logs if e.get("event", "").startswith("archive cannot be written")]
    assert len(errors) == 1, errors
    # the page still lists both jobs (from memory), marked as not stored
    assert [r.job for r in records] == [second.get("job"), first.get("job")]
    assert not any(r.stored for r in records)
    assert list((root / "jobs").iterdir()) == []
    assert shown["enabled"] and shown["fault"] and str(root / "jobs") in shown["fault"]   # the page says so


async def test_every_re_capture_of_a_guide_is_archived(tmp_path):
    """The stand-in camera returns the occluded pair from every pose: each re-capture is refused too."""
    settings = cell_settings(tmp_path, motion__recapture_attempts=2)
    async with ObservedCell(settings, scene="occluded-s-curve-steel") as cell:
        start = cell.model.pose()
        reply = await cell.ask("GUIDE")
        [record] = await cell.archived(1)
        recaptures = cell.service.journal.metrics.registry.get_sample_value("swpd_recaptures_total")
    assert not reply.ok and "from 3 capture poses" in reply.message, reply.line()
    data = _load_entry(tmp_path / "jobs" / record.entry)
    assert [c["label"] for c in data["captures"]] == ["first", "re-capture 1", "re-capture 2"]
    assert all(c["refusal"] for c in data["captures"])
    poses = [c["pose"] for c in data["captures"]]
    assert len({tuple(p) for p in poses}) == 3                     # three different capture poses
    assert np.allclose(data["final_tcp"], start.as_list(), atol=0.05)   # back where GUIDE started
    files = {p.name for p in (tmp_path / "jobs" / record.entry).iterdir()}
    assert {f"c{k}-{side}{kind}" for k in range(3) for side in ("left", "right")
            for kind in (".png", "-annotated.jpg")} <= files
    assert recaptures == 2
