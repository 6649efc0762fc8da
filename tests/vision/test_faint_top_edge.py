"""A plate's top edge too faint to measure a step against (:mod:`swpd.vision.faint_edge`).

Outside rendered pairs: one plate nearly as bright as the table, its top edge a 16-21 grey step
against 86-107 on the other side, its line pulled 1.5-1.8 px along the seam by the plate's
texture; the view was refused as a lap's step. The clear side's line is used for both corners,
and such a view counts only when the pair's other image sees both edges meeting at the seam.
"""

from types import SimpleNamespace

import pytest

from swpd.vision import faint_edge
from swpd.vision.swp import ImageDetection


def _res(c0_neg, contrast_neg, c0_pos, contrast_pos):
    return {-1: (c0_neg, 0.5, SimpleNamespace(contrast=contrast_neg)),
            1: (c0_pos, 0.5, SimpleNamespace(contrast=contrast_pos))}


def test_the_faint_side_is_named_only_when_its_line_steps():
    assert faint_edge.faint_side(_res(-1.26, 15.9, 0.54, 107.4), 1.2) == -1  # outside case_009 left
    assert faint_edge.faint_side(_res(2.3, 86.5, 0.82, 20.9), 1.2) == 1  # case_021 left
    assert faint_edge.faint_side(_res(-1.26, 15.9, -0.5, 107.4), 1.2) is None  # no step: nothing to mend
    # a step between two clear edges (a lap's, a stagger) stays a step
    assert faint_edge.faint_side(_res(-0.96, 49.5, 1.05, 45.7), 1.2) is None
    one = _res(0.0, 20.0, 3.0, 100.0)
    one[1] = one[-1]  # one side fitted only
    assert faint_edge.faint_side(one, 1.2) is None


def _det(**kw):
    d = ImageDetection(ok=kw.pop("ok", True), confidence=kw.pop("confidence", 0.9))
    d.factors = kw.pop("factors")
    for k, v in kw.items():
        setattr(d, k, v)
    return d


FAINT = {"fit": 1.0, "boundary": 0.7, "faint_edge": faint_edge.FAINT_EDGE_ONE_VIEW, "band": 1.0, "agree": 0.96}


def test_a_faint_view_alone_is_not_confident():
    conf = 1.0
    for v in FAINT.values():
        conf *= v
    assert conf < 0.5  # min_confidence: a single image (swpd detect IMG) refuses it


@pytest.mark.parametrize("other_factors, other_kw, lifted", [
    ({"fit": 1.0, "boundary": 1.0, "band": 1.0}, {}, True),  # both edges clear, no step
    ({"fit": 1.0, "boundary": 0.95, "band": 1.0}, {}, True),
    ({"fit": 1.0, "boundary": 0.7, "band": 1.0}, {}, False),  # one side only: no evidence
    ({"fit": 1.0, "boundary": 1.0, "band": 0.05}, {"ok": False}, False),  # a step there
    ({"fit": 1.0, "boundary": 1.0, "band": 1.0}, {"joint": "lap"}, False),  # found as a lap
    (dict(FAINT), {"ok": False}, False),  # faint there too: neither view measured the step
    ({"fit": 1.0, "boundary": 1.0, "band": 1.0}, {"ok": False}, False),  # refused for another reason
])
def test_the_other_view_confirms_a_faint_view_only_with_both_edges_meeting(other_factors, other_kw, lifted):
    this = _det(ok=False, confidence=0.3, factors=dict(FAINT), reason="faint")
    other = _det(factors=other_factors, **other_kw)
    faint_edge.confirm_by_other_view(this, other, 0.5)
    assert this.ok is lifted
    assert (this.factors["faint_edge"] == 1.0) is lifted
    if lifted:
        assert this.confidence == pytest.approx(0.7 * 0.96)
