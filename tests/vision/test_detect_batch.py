"""``swpd detect --batch``: many items in one run, one JSON line per item, in order."""

import json

import cv2
import numpy as np
import pytest

from swpd.cli import main
from vision_synth import butt_joint

BIG = dict(size=(768, 576), swp=(420.3, 290.6), length=260, plate_width=110)


@pytest.fixture(scope="module")
def images(tmp_path_factory):
    d = tmp_path_factory.mktemp("batch")
    good, truth = butt_joint(**BIG)
    cv2.imwrite(str(d / "good.png"), good)
    cv2.imwrite(str(d / "blank.png"), np.full((576, 768), 90, np.uint8))
    (d / "junk.png").write_bytes(b"not an image")
    pair = d / "pair"
    pair.mkdir()
    cv2.imwrite(str(pair / "left.png"), good)
    cv2.imwrite(str(pair / "right.png"), good)
    return d, truth


def _lines(capsys, *argv):
    code = main(["detect", *map(str, argv)])
    out, err = capsys.readouterr()
    return code, [json.loads(line) for line in out.splitlines()], err


def test_list_file_one_line_per_item_in_order(images, capsys):
    d, truth = images
    lst = d / "items.txt"
    lst.write_text("# left [right]\ngood.png\n\nblank.png   # an empty table\njunk.png\npair/left.png pair/right.png\n")
    code, lines, _ = _lines(capsys, "--batch", lst)
    assert [ln["exit"] for ln in lines] == [0, 3, 2, 0]
    assert code == 2  # the worst item's: bad input
    names = ("good.png", "blank.png", "junk.png", "pair/left.png")
    assert [ln["item"]["left"] for ln in lines] == [str(d / n) for n in names]
    assert np.linalg.norm(np.subtract(lines[0]["left"]["swp_px"], truth["swp"])) < 0.15
    assert "blank" in lines[1]["error"] and lines[1]["left"]["swp_px"] is None
    assert "not an image file" in lines[2]["error"]
    assert lines[3]["right"] is not None and lines[3]["item"]["right"] == str(d / "pair" / "right.png")


def test_folder_items_and_exit_3_without_bad_input(images, capsys, tmp_path):
    d, _ = images
    folder = tmp_path / "f"
    folder.mkdir()
    for name in ("good.png", "blank.png"):
        (folder / name).write_bytes((d / name).read_bytes())
    (folder / "p").mkdir()
    for side in ("left", "right"):
        (folder / "p" / f"{side}.png").write_bytes((d / "pair" / f"{side}.png").read_bytes())
    (folder / "notes.txt").write_text("not an item")
    code, lines, _ = _lines(capsys, "--batch", folder)
    got = [(ln["item"]["left"].split("/")[-1], ln["exit"]) for ln in lines]
    assert got == [("blank.png", 3), ("good.png", 0), ("left.png", 0)]
    assert code == 3


def test_stdin_list(images, capsys, monkeypatch):
    import io

    d, _ = images
    monkeypatch.setattr("sys.stdin", io.StringIO(f"{d / 'good.png'}\n"))
    code, lines, _ = _lines(capsys, "--batch", "-")
    assert code == 0 and len(lines) == 1 and lines[0]["exit"] == 0


@pytest.mark.parametrize("content, words", [
    ("a.png b.png c.png\n", "line 1"),
    ("# nothing\n\n", "no items"),
])
def test_bad_list_exit_2_one_line(tmp_path, capsys, content, words):
    lst = tmp_path / "l.txt"
    lst.write_text(content)
    code, lines, err = _lines(capsys, "--batch", lst)
    assert code == 2 and lines == [] and words in err and len(err.strip().splitlines()) == 1


def test_batch_with_image_argument_is_usage_error(images, capsys):
    d, _ = images
    code, lines, err = _lines(capsys, d / "good.png", "--batch", d / "items.txt")
    assert code == 2 and lines == [] and "--batch" in err


def test_missing_list_exit_2(tmp_path, capsys):
    code, lines, err = _lines(capsys, "--batch", tmp_path / "nope.txt")
    assert code == 2 and "cannot read" in err


def test_folder_named_as_an_image_says_so(images, capsys):
    d, _ = images
    lst = d / "folder_item.txt"
    lst.write_text("pair\n")
    code, lines, _ = _lines(capsys, "--batch", lst)
    assert code == 2 and lines[0]["exit"] == 2
    assert "a folder, not an image file" in lines[0]["error"]
