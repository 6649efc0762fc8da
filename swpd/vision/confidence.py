"""Confidence factors of a located SWP: named scales and the functions that make them.

Each factor is 1 when all is well and falls towards 0 as the evidence weakens; a detection's
confidence is their product (see :mod:`swpd.vision.swp`).
"""

from __future__ import annotations

import math

#: ``fit``: residual RMS over contrast at which a seam band fit's quality is exp(-1)
SEAM_FIT_SCALE = 0.18
#: ... and a boundary step fit's
EDGE_FIT_SCALE = 0.12


def fit_quality(rms: float, contrast: float, scale: float, noise: float = 0.0) -> float:
    """exp(-((r / contrast) / scale)^2), r the part of the residual RMS the image's own noise
    (``noise``, grey levels) does not explain: a model that fits to the noise is a good fit
    however low the contrast (the ``contrast`` factor judges that). Without it a plate barely
    darker than the table (13 DN, noise 4.8 DN: outside rendered pairs) failed as a bad fit."""
    excess = math.sqrt(max(rms * rms - noise * noise, 0.0))
    return math.exp(-((excess / max(contrast, 1e-3) / scale) ** 2))


#: ``soft_boundary``: the boundary was found only on a second-chance edge map (a gradient ramp:
#: defocus, a rounded edge, low contrast; :mod:`swpd.vision.boundary`), where the sub-pixel
#: models are less accurate (synthetic 1.5-2 px defocus: 0.5-1.2 px against <= 0.5 px crisp)
SOFT_BOUNDARY = 0.8

#: ``one_sided``: the seam end's boundary is one plate's edge only, the other plate running on
#: past it (:mod:`swpd.vision.one_sided`): the SWP rests on one edge line, with no second
#: plate's corner to check it against
ONE_SIDED_BOUNDARY = 0.75
