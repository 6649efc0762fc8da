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


def stepped_fit_factor(band_rms: float, band_contrast: float, edge_rms: float, edge_contrast: float,
                       noise: float) -> float:
    """The ``fit`` factor of a lap or tee end: the band fit's and the lower plate's top-edge fit's
    qualities, each counting only the residual the image noise does not explain (as a butt
    end's fit factor), their geometric mean x 1.15 clipped to 1. With the plain qualities a
    dark lap (plates at 44 DN, noise 4.7 DN, residuals 3.9-4.8 DN: the fits are at the noise)
    was refused at 0.15-0.47 while located 0.1 px off (random cell seed 1033)."""
    q_band = fit_quality(band_rms, band_contrast, SEAM_FIT_SCALE, noise)
    q_edge = fit_quality(edge_rms, edge_contrast, EDGE_FIT_SCALE, noise)
    return min(max(math.sqrt(q_band * q_edge) * 1.15, 0.0), 1.0)



#: ``agree``: distance (px) between the sub-pixel SWP and the paper's pixel-level corner midpoint
#: at which the factor is exp(-1)
AGREE_SCALE_PX = 5.0


def fine_agreement(d_fine_px: float, step_px: float = 0.0) -> float:
    """exp(-(d / AGREE_SCALE_PX)^2), d the sub-pixel SWP's distance to the paper's pixel-level
    corner midpoint less half the plates' step along the seam (``step_px``: a lap or tee end's
    jog, 0 for a butt). There the paper's two corners are the lower plate's and the step's, the
    step's displaced along the seam by the step's height, so their midpoint lies about half the
    step off the lower plate's SWP by construction (random cell seed 1029: a 4.5 px lap step,
    the SWP 0.1 px off the truth and 4.2 px off the midpoint, refused at 0.50). A lap SWP moved
    off the midpoint while the step is small (a misfitted lower edge) still counts in full.
    The expected offset is along the seam and about half the step long; its length taken off
    the distance (the triangle inequality) is the least disagreement the two results can have.
    Splitting the distance along / across the seam instead also counts the paper's corners
    straddling the crevice and the step's face (not modelled here) and refused right laps
    (seed 1033 right view: 0.14 px off, 2.3 px across the midpoint)."""
    d = max(d_fine_px - 0.5 * max(step_px, 0.0), 0.0)
    return math.exp(-((d / AGREE_SCALE_PX) ** 2))
