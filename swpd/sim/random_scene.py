"""The ``random`` scene family: a workcell drawn from a seed (domain randomisation), exact truth.

``draw(seed, base_calib)`` draws everything that the outside images showed and the shipped
scenes do not (docs/scenes.md, "The random family"): the sensor size and focal length, the
working distance, a workpiece of any joint and size placed anywhere in the view (also near
the image corners), plates darker or brighter than the table, hairline or open gaps, tack
welds, run-on / run-off tabs or staggered plate ends, rounded / chamfered / burred edges,
defocus, fixture slots or holes, clamps, rulers, wire, a torch, scratches, rust, oil and
mill scale, a tee web as bright as the flange. ``render(cell)`` renders it; its truth is the
renderer's (exact: the dressing moves no seam end or plate corner) plus ``qualified``: the
SWP is cleanly visible in both images (see :func:`qualify`), and ``cell``, what was drawn.

Seeds: :data:`TEST_SEEDS` is the ONE fixed test range. It is never used to develop or tune
the detector; benches report it separately. Develop on :data:`DEV_SEEDS`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from ..geometry import Pose, invert_transform
from ..stereo.calibration import StereoCalibration
from . import render
from .cell import CellBox, CellDressing, EdgeProfile, LaserStripe, SurfaceMarks, TablePattern, TackWeld, Wire
from .scene import Lighting, Scene, SeamCurve, View, Workpiece, camera_pose_for_view

#: Development seeds: tune on these freely (the bench's ``--seeds dev`` starts at DEV_START).
DEV_SEEDS = range(0, 900_000)
DEV_START = 1000
#: THE test seeds: never tuned on. Reported as they come; a change made because of a test
#: seed's result makes the range worthless.
TEST_SEEDS = range(900_000, 901_000)

SENSORS = ((640, 480), (752, 480), (768, 576), (800, 600), (1024, 768), (1280, 960), (1280, 1024))
EDGE_MARGIN_PX = 10.0     # a qualified SWP lies this far inside both images
SEAM_IN_VIEW_MM = 30.0    # ... and so does the seam point this far into the plate
HIDDEN_TOL_MM = 0.5       # a sight line that meets something this much before the SWP is blocked
SEAM_CONTRAST_MM = 8.0    # the seam's contrast is measured over this much seam inside the SWP
SEAM_CONTRAST_OFFSET_PX = 2.5
#: a qualified seam is at least this many grey levels (and 2 noise sigmas) darker than the plate
MIN_SEAM_CONTRAST = 6.0
#: ... and open (no tack weld over it) for at least this many px from the SWP in both images:
#: a tack ending closer has no seam end left to see (its outline and the plate's edge merge)
SEAM_OPEN_AT_SWP_PX = 2.0


@dataclass(frozen=True)
class RandomCell:
    """One drawn cell: the scene (with its dressing), the rig, the capture pose, the knobs."""

    seed: int
    scene: Scene
    calib: StereoCalibration
    capture_pose: Pose
    knobs: dict
    tags: dict = field(default_factory=dict)   # what was drawn, by name (the bench's per-knob counts)


@dataclass(frozen=True)
class Qualification:
    qualified: bool
    reasons: tuple[str, ...]   # why not (empty when qualified)


# ---------------------------------------------------------------------------------------
# Drawing


def _pick(rng: np.random.Generator, options: dict):
    """One key of ``options`` ({name: probability})."""
    names = list(options)
    p = np.array([options[n] for n in names], float)
    return names[int(rng.choice(len(names), p=p / p.sum()))]


def draw_sensor(rng: np.random.Generator, base: StereoCalibration) -> tuple[StereoCalibration, dict]:
    """The base rig with another sensor size and focal length (same lens distortion, same
    stereo geometry and hand-eye): 640x480 to 1280x1024."""
    w, h = SENSORS[int(rng.integers(len(SENSORS)))]
    zoom = float(rng.uniform(0.85, 1.25))

    def camera_matrix(K):
        K = np.array(K, float)
        f = K[0, 0] * w / base.image_size[0] * zoom
        out = np.array([[f, 0, 0], [0, f * K[1, 1] / K[0, 0], 0], [0, 0, 1.0]])
        out[0, 2] = (w - 1) / 2 + rng.uniform(-0.01, 0.01) * w
        out[1, 2] = (h - 1) / 2 + rng.uniform(-0.01, 0.01) * h
        return out

    calib = replace(base, K1=camera_matrix(base.K1), K2=camera_matrix(base.K2), image_size=(w, h))
    return calib, {"sensor": f"{w}x{h}", "focal_px": round(float(calib.K1[0, 0]), 1)}


def draw_workpiece(rng: np.random.Generator) -> tuple[Workpiece, dict]:
    joint = _pick(rng, {"butt": 0.5, "v-groove": 0.1, "lap": 0.17, "tee": 0.23})
    size = _pick(rng, {"small": 0.35, "medium": 0.4, "large": 0.25})
    lo, hi = {"small": (50, 110), "medium": (110, 250), "large": (250, 420)}[size]
    length, width = float(rng.uniform(lo, hi)), float(rng.uniform(lo, hi))
    shape, seam = "line", SeamCurve("line", angle_deg=0.0)
    if joint in ("butt", "v-groove"):
        shape = _pick(rng, {"line": 0.6, "s-curve": 0.2, "arc": 0.2})
        if shape == "line":
            seam = SeamCurve("line", angle_deg=float(rng.uniform(-12, 12)))
        elif shape == "s-curve":
            amp = float(rng.uniform(0.04, 0.1) * width) * float(rng.choice([-1, 1]))
            seam = SeamCurve("s-curve", amplitude_mm=amp, wavelength_mm=float(rng.uniform(1.2, 3) * length),
                             phase_deg=float(rng.uniform(-60, 60)))
        else:
            radius = float(rng.uniform(2.5, 6) * length) * float(rng.choice([-1, 1]))
            seam = SeamCurve("arc", radius_mm=radius)
    hairline = joint == "butt" and rng.random() < 0.4
    gap = float(rng.uniform(0.2, 0.5)) if hairline else float(rng.uniform(0.8, 3.0))
    if joint in ("lap", "tee"):
        gap = float(rng.uniform(0.6, 1.8))
    thickness = float(rng.uniform(3, 14))
    wp = Workpiece(
        joint=joint, shape=shape, material=_pick(rng, {"steel": 0.75, "aluminium": 0.25}), seam=seam,
        length_mm=length, width_mm=width, thickness_mm=thickness, gap_mm=gap,
        groove_width_mm=gap + float(rng.uniform(4, 10)),
        upper_thickness_mm=(float(rng.uniform(3, 10)) if joint == "lap"
                            else float(rng.uniform(20, min(70, 0.5 * width)))),
        brightness_delta=float(rng.uniform(-0.08, 0.08)),
        cylinder_radius_mm=350.0, end_angle_deg=15.0, circle_radius_mm=60.0)
    tags = {"joint": joint, "shape": shape, "size": size, "gap": "hairline" if hairline else "open",
            "gap_mm": round(gap, 3)}
    return wp, tags


def draw_view_and_light(rng: np.random.Generator, joint: str) -> tuple[View, Lighting, dict]:
    stepped = joint in ("lap", "tee")
    tilt = float(rng.uniform(8, 30)) if stepped else float(rng.uniform(-25, 30))
    view = View(distance_mm=float(rng.uniform(400, 800)), tilt_deg=tilt,
                roll_deg=float(rng.uniform(-35, 35)), yaw_deg=0.0)
    az = math.radians(float(rng.uniform(-180, 180)))
    el = math.radians(float(rng.uniform(35, 80)))
    key_dir = (math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el))   # in W
    if stepped:  # the sun from the open side, so the step's face is lit, as on the shipped scenes
        key_dir = (key_dir[0], -abs(key_dir[1]), key_dir[2])
    dark = rng.random() < 0.15   # an underexposed image: everything in the low grey levels
    light = Lighting(key_direction_base=key_dir,  # in W here: draw() turns it into the base frame
                     key=float(rng.uniform(0.4, 0.8)), ambient=float(rng.uniform(0.2, 0.4)),
                     sky=float(rng.uniform(0.1, 0.3)),
                     exposure=float(rng.uniform(0.35, 0.6) if dark else rng.uniform(0.8, 1.2)))
    return view, light, {"distance_mm": round(view.distance_mm), "tilt_deg": round(tilt, 1), "dark": dark}


def draw_knobs(rng: np.random.Generator, hairline: bool) -> tuple[dict, dict]:
    defocus = rng.random() < 0.3
    knobs = {
        "noise_sigma": float(rng.uniform(0.5, 4.0)),
        "blur_sigma": float(rng.uniform(1.2, 2.5) if defocus else rng.uniform(0.3, 1.0)),
        "vignetting": float(rng.uniform(0.0, 0.35)),
        "gradient": float(rng.uniform(0.0, 0.3)),
        "gradient_angle_deg": float(rng.uniform(-180, 180)),
        "texture": float(rng.uniform(0.5, 1.6)),
        "supersample": 5 if hairline else 3,   # a 0.2 mm gap is a fifth of a pixel
    }
    return knobs, {"defocus": defocus}


def _polarity(rng: np.random.Generator) -> tuple[str, float, float]:
    """(name, table albedo, plate albedo)."""
    kind = _pick(rng, {"dark-on-bright": 0.4, "bright-on-dark": 0.4, "classic": 0.2})
    if kind == "dark-on-bright":
        return kind, float(rng.uniform(0.5, 0.8)), float(rng.uniform(0.14, 0.32))
    if kind == "bright-on-dark":
        return kind, float(rng.uniform(0.04, 0.18)), float(rng.uniform(0.42, 0.7))
    return kind, float(rng.uniform(0.2, 0.32)), float(rng.uniform(0.5, 0.62))


def _end_feature(rng: np.random.Generator, wp: Workpiece, x_end: float, outward: float, plate: float):
    """What stands at one seam end: (name, boxes, tacks). ``outward`` is +1 at x = 0, -1 at x = -L."""
    options = {"none": 0.35, "tack": 0.3}
    if wp.joint in ("butt", "v-groove"):
        options["tab"] = 0.15
    if wp.joint == "butt":
        options["stagger"] = 0.2
    kind = _pick(rng, options)
    y_end = float(wp.seam.f(x_end))
    T = wp.thickness_mm
    if kind == "tack":
        half_len, height = float(rng.uniform(2, 5)), float(rng.uniform(1.0, 2.5))
        x = x_end - outward * (float(rng.uniform(0, 6)) + half_len)
        y = float(wp.seam.f(x)) if wp.joint in ("butt", "v-groove") else wp.gap_mm / 2
        axes = (half_len, wp.gap_mm / 2 + float(rng.uniform(1.5, 4)), height)
        return kind, (), (TackWeld((x, y, -0.35 * height), axes, plate * float(rng.uniform(0.6, 1.1))),)
    if kind == "tab":
        sep, length = float(rng.uniform(0.1, 0.6)), float(rng.uniform(15, 45))
        half_w = min(float(rng.uniform(10, 30)), wp.width_mm / 2)
        top = float(rng.uniform(-1.5, 1.5))
        xs = sorted((x_end + outward * sep, x_end + outward * (sep + length)))
        box = CellBox((xs[0], y_end - half_w, -T), (xs[1], y_end + half_w, top), plate * float(rng.uniform(0.8, 1.2)),
                      workpiece=True, role="tab")
        return kind, (box,), ()
    if kind == "stagger":
        s = float(rng.uniform(0.5, 5.0))
        side = float(rng.choice([-1, 1]))
        xs = sorted((x_end, x_end + outward * s))
        half = wp.gap_mm / 2
        ys = (y_end + half, wp.width_mm / 2) if side > 0 else (-wp.width_mm / 2, y_end - half)
        albedo = plate * (1 + side * wp.brightness_delta / 2)
        box = CellBox((xs[0], ys[0], -T), (xs[1], ys[1], 0.0), albedo, workpiece=True, role="stagger")
        return kind, (box,), ()
    return kind, (), ()


def _clutter(rng: np.random.Generator, wp: Workpiece) -> tuple[tuple[CellBox, ...], tuple[Wire, ...], dict]:
    """Clamps on the plates' edges, a ruler on the table, wires: away from the seam."""
    L, W, T = wp.length_mm, wp.width_mm, wp.thickness_mm
    boxes, tags = [], {}
    n_clamps = int(rng.choice([0, 0, 1, 2]))
    for _ in range(n_clamps):
        sx, sy, sz = rng.uniform(15, 35), rng.uniform(15, 30), rng.uniform(12, 35)
        x = float(rng.uniform(-L + sx / 2, -sx / 2))
        side = float(rng.choice([-1, 1]))
        y = side * float(rng.uniform(max(W / 2 - sy / 2, 14 + sy / 2), W / 2 + sy / 2))
        boxes.append(CellBox((x - sx / 2, y - sy / 2, 0.0), (x + sx / 2, y + sy / 2, float(sz)),
                             float(rng.uniform(0.08, 0.6)), role="clamp"))
    tags["clamps"] = n_clamps
    tags["ruler"] = bool(rng.random() < 0.35)
    if tags["ruler"]:
        length, width = float(rng.uniform(150, 300)), float(rng.uniform(15, 30))
        x0 = float(rng.uniform(-L - 100, 50))
        y0 = float(rng.choice([-1, 1])) * (W / 2 + float(rng.uniform(3, 40))) - width / 2
        boxes.append(CellBox((x0, y0, -T), (x0 + length, y0 + width, -T + 1.0), float(rng.uniform(0.55, 0.85)),
                             ticks_mm=float(rng.choice([1.0, 5.0, 10.0])), role="ruler"))
    wires = []
    for _ in range(int(rng.choice([0, 0, 1, 2]))):
        r = float(rng.uniform(0.6, 2.5))
        p = np.array([rng.uniform(-L - 60, 60), rng.uniform(-W / 2 - 80, W / 2 + 80)])
        heading = float(rng.uniform(0, 2 * math.pi))
        pts = []
        for _ in range(int(rng.integers(4, 8))):
            pts.append((float(p[0]), float(p[1]), -T + r))
            heading += float(rng.uniform(-0.8, 0.8))
            p = p + rng.uniform(25, 80) * np.array([math.cos(heading), math.sin(heading)])
        wires.append(Wire(tuple(pts), r, float(rng.uniform(0.05, 0.55))))
    tags["wires"] = len(wires)
    return tuple(boxes), tuple(wires), tags


def _table_pattern(rng: np.random.Generator) -> TablePattern:
    kind = _pick(rng, {"plain": 0.45, "slots": 0.3, "holes": 0.25})
    if kind == "plain":
        return TablePattern()
    pitch = float(rng.uniform(25, 80)) if kind == "slots" else float(rng.uniform(25, 60))
    return TablePattern(kind, pitch, float(rng.uniform(6, min(20, pitch / 2))), float(rng.uniform(-90, 90)),
                        (float(rng.uniform(0, pitch)), float(rng.uniform(0, pitch))), float(rng.uniform(0.01, 0.06)))


def _laser(rng: np.random.Generator, wp: Workpiece) -> LaserStripe | None:
    """Sometimes a seam tracker's laser line across the seam, 8-60 mm inside either end."""
    if rng.random() >= 0.12:
        return None
    inside = float(rng.uniform(8, min(60, wp.length_mm / 2)))
    x = -inside if rng.random() < 0.5 else -wp.length_mm + inside
    a = math.radians(float(rng.uniform(-30, 30)))
    return LaserStripe((x, float(wp.seam.f(x)), 0.0), (math.cos(a), math.sin(a), 0.0),
                       float(rng.uniform(0.5, 1.5)), float(rng.uniform(0.8, 2.5)))


def _tee_web_gain(light: Lighting, key_w) -> float:
    """Albedo gain that makes the tee web's lit face (normal -y of W) as bright as the flange's top."""
    top = light.ambient + light.sky + light.key * max(key_w[2], 0.0)
    face = light.ambient + light.key * max(-key_w[1], 0.0)
    return top / face


def draw_dressing(rng: np.random.Generator, wp: Workpiece, light: Lighting, key_w, seed: int):
    polarity, table_albedo, plate = _polarity(rng)
    tags: dict = {"polarity": polarity}
    boxes, tacks = [], []
    for name, x_end, outward in (("end_x0", 0.0, 1.0), ("end_xL", -wp.length_mm, -1.0)):
        kind, b, t = _end_feature(rng, wp, x_end, outward, plate)
        tags[name] = kind
        boxes += b
        tacks += t
    clutter, wires, clutter_tags = _clutter(rng, wp)
    tags.update(clutter_tags)
    table = _table_pattern(rng)
    tags["table"] = table.kind
    edge_kind = _pick(rng, {"sharp": 0.4, "round": 0.25, "chamfer": 0.2, "burr": 0.15})
    sizes = {"sharp": 0.0, "round": float(rng.uniform(0.5, 2.0)),   # all drawn: the seeds' cells stay put
             "chamfer": float(rng.uniform(0.3, 1.5)), "burr": float(rng.uniform(0.3, 1.0))}
    edge = EdgeProfile(edge_kind, sizes[edge_kind])
    tags["edge"] = edge_kind
    steel = wp.material == "steel"
    marks = SurfaceMarks(
        scratches=float(rng.uniform(0.3, 1.0)) if rng.random() < 0.4 else 0.0,
        rust=float(rng.uniform(0.3, 1.0)) if steel and rng.random() < 0.25 else 0.0,
        oil=float(rng.uniform(0.3, 1.0)) if rng.random() < 0.2 else 0.0,
        mill_scale=float(rng.uniform(0.3, 1.0)) if steel and rng.random() < 0.4 else 0.0)
    tags["marks"] = [k for k, v in vars(marks).items() if v > 0]
    laser = _laser(rng, wp)
    tags["laser"] = laser is not None
    gain = 1.0
    if wp.joint == "tee" and rng.random() < 0.5:
        gain = min(_tee_web_gain(light, key_w), 0.95 / plate)
        tags["bright_web"] = True
    dressing = CellDressing(table_albedo=table_albedo, plate_albedo=plate, table=table, edge=edge, marks=marks,
                            boxes=tuple(boxes) + clutter, tacks=tuple(tacks), wires=wires, laser=laser,
                            web_albedo_gain=gain,
                            seed=seed, tags=tags)
    return dressing, tags


def _torch(rng: np.random.Generator) -> tuple[dict, ...]:
    """Sometimes a torch nozzle / wire conduit in front of the cameras (fixed in the camera frame)."""
    if rng.random() >= 0.15:
        return ()
    a = float(rng.uniform(0, 2 * math.pi))
    off = float(rng.uniform(60, 250))
    return ({"depth_mm": float(rng.uniform(150, 300)), "offset_px": [off * math.cos(a), off * math.sin(a)],
             "angle_deg": float(rng.uniform(0, 360)), "slope": float(rng.uniform(-0.3, 0.3)),
             "length_mm": 400.0, "radius_mm": float(rng.uniform(4, 12))},)


def _rotation_z_to(r: np.ndarray) -> np.ndarray:
    """The rotation that takes the z axis to the unit vector ``r``."""
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, r)
    s = float(np.linalg.norm(axis))
    if s < 1e-12:
        return np.eye(3)
    angle = math.atan2(s, float(z @ r))
    R, _ = cv2.Rodrigues(axis / s * angle)
    return R


def _swp_well_inside(truth: dict, margin: float) -> bool:
    w, h = truth["image_size"]
    for name in ("left", "right"):
        u, v = truth["swp_px"][name]
        if not (truth["swp_in_image"][name] and margin <= u <= w - 1 - margin and margin <= v <= h - 1 - margin):
            return False
    return True


def aim(rng: np.random.Generator, scene: Scene, calib: StereoCalibration) -> tuple[Pose, dict]:
    """A capture pose that puts the SWP end somewhere in the left image (often near a corner)
    and in the right one: the scene's view turned about the left camera's centre."""
    T_bc0 = camera_pose_for_view(scene)
    w, h = calib.image_size
    K, D = np.asarray(calib.K1, float), np.asarray(calib.D1, float).ravel()
    tool = invert_transform(calib.tool_from_camera)
    pose, placement = None, "centre"
    for attempt in range(40):
        placement = _pick(rng, {"corner": 0.35, "anywhere": 0.35, "centre": 0.3}) if attempt < 35 else "centre"
        if placement == "corner":
            fu, fv = rng.uniform(0.03, 0.2, 2)
            u = fu * w if rng.random() < 0.5 else (1 - fu) * w
            v = fv * h if rng.random() < 0.5 else (1 - fv) * h
        elif placement == "anywhere":
            u, v = rng.uniform(0.05, 0.95) * w, rng.uniform(0.05, 0.95) * h
        else:
            u, v = rng.uniform(0.35, 0.65) * w, rng.uniform(0.35, 0.65) * h
        ray = cv2.undistortPoints(np.array([[[u, v]]], float), K, D).reshape(2)
        r = np.array([ray[0], ray[1], 1.0])
        turn = np.eye(4)
        turn[:3, :3] = _rotation_z_to(r / np.linalg.norm(r)).T
        pose = Pose.from_matrix(T_bc0 @ turn @ tool)
        if _swp_well_inside(render.truth_for(scene, calib, pose), EDGE_MARGIN_PX + 5):
            break
    return pose, {"placement": placement}


# ---------------------------------------------------------------------------------------
# The cell, its qualification, its render


def draw(seed: int, base_calib: StereoCalibration, knobs: dict | None = None) -> RandomCell:
    """The random cell of ``seed`` on a rig derived from ``base_calib`` (which needs its hand-eye).

    ``knobs`` override the drawn realism knobs. The same seed gives the same cell.
    """
    rng = np.random.default_rng([int(seed), 16])
    calib, tags = draw_sensor(rng, base_calib)
    wp, wp_tags = draw_workpiece(rng)
    view, light_w, view_tags = draw_view_and_light(rng, wp.joint)
    rz = float(rng.uniform(-180, 180))
    a = math.radians(rz)
    kx, ky, kz = light_w.key_direction_base
    light = replace(light_w, key_direction_base=(math.cos(a) * kx - math.sin(a) * ky,
                                                 math.sin(a) * kx + math.cos(a) * ky, kz))
    dressing, cell_tags = draw_dressing(rng, wp, light_w, light_w.key_direction_base, int(seed))
    drawn_knobs, knob_tags = draw_knobs(rng, wp_tags["gap"] == "hairline")
    drawn_knobs.update(knobs or {})
    pose_base = Pose(float(rng.uniform(800, 1000)), float(rng.uniform(-150, 150)), -250.0, 0.0, 0.0, rz)
    scene = Scene(name=f"random-{int(seed)}", path="random", description="the random cell family",
                  workpiece=wp, pose_base=pose_base, view=view, lighting=light, knobs={},
                  occluder_spec=_torch(rng), dressing=dressing)
    capture_pose, aim_tags = aim(rng, scene, calib)
    tags.update(wp_tags, **view_tags, **cell_tags, **knob_tags, **aim_tags, torch=bool(scene.occluder_spec))
    return RandomCell(int(seed), scene, calib, capture_pose, drawn_knobs, tags)


def _project(calib: StereoCalibration, T_cam_w: np.ndarray, p_w, camera) -> np.ndarray:
    pc = T_cam_w[:3, :3] @ np.asarray(p_w, float) + T_cam_w[:3, 3]
    uv, _ = cv2.projectPoints(pc.reshape(1, 3), np.zeros(3), np.zeros(3), np.asarray(camera.K, float),
                              np.asarray(camera.D, float).ravel())
    return uv.reshape(2)


def _seam_in_view(cell: RandomCell, truth: dict) -> dict:
    """Whether the seam point SEAM_IN_VIEW_MM into the plate from the SWP is in each image."""
    wp = cell.scene.workpiece
    inward = -1.0 if truth["swp_end"] == "x_max" else 1.0
    x = truth["swp_workpiece_mm"][0] + inward * min(SEAM_IN_VIEW_MM, wp.length_mm / 2)
    p = np.array([x, float(wp.seam.f(x)), 0.0])
    T_lw = np.linalg.inv(np.asarray(truth["left_camera_base"], float)) @ cell.scene.base_from_workpiece
    w, h = cell.calib.image_size
    out = {}
    T_rw = cell.calib.right_from_left @ T_lw
    for name, T, cam in (("left", T_lw, cell.calib.left), ("right", T_rw, cell.calib.right)):
        u, v = _project(cell.calib, T, p, cam)
        out[name] = bool(5 <= u <= w - 6 and 5 <= v <= h - 6)
    return out


def _sample(image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    pts = np.asarray(uv, np.float32).reshape(1, -1, 2)
    return cv2.remap(image.astype(np.float32), pts[..., 0], pts[..., 1], cv2.INTER_LINEAR).ravel()


def seam_contrast(cell: RandomCell, truth: dict, image: np.ndarray, side: str) -> float:
    """Grey levels by which the seam is darker than the plate beside it, over the first
    SEAM_CONTRAST_MM of seam inside the SWP (means of a few samples, so noise averages out).

    The plate samples are SEAM_CONTRAST_OFFSET_PX beyond the band's edge, on both sides of a
    butt / V seam, on the lower plate's side of a lap or tee crevice.
    """
    wp = cell.scene.workpiece
    T_lw = np.linalg.inv(np.asarray(truth["left_camera_base"], float)) @ cell.scene.base_from_workpiece
    T = T_lw if side == "left" else cell.calib.right_from_left @ T_lw
    cam = cell.calib.left if side == "left" else cell.calib.right
    depth = float(np.linalg.norm(truth["swp_camera_mm"] if side == "left" else truth["swp_right_camera_mm"]))
    off = cell.scene.band_half_width() + SEAM_CONTRAST_OFFSET_PX * depth / float(cam.K[0, 0])
    inward = -1.0 if truth["swp_end"] == "x_max" else 1.0
    x0 = truth["swp_workpiece_mm"][0]
    xs = x0 + inward * np.linspace(1.0, min(SEAM_CONTRAST_MM, wp.length_mm / 3), 8)
    sides = (-1.0,) if wp.joint in ("lap", "tee") else (-1.0, 1.0)
    seam = [_project(cell.calib, T, [x, float(wp.seam.f(x)), 0.0], cam) for x in xs]
    plate = [_project(cell.calib, T, [x, float(wp.seam.f(x)) + sgn * off, 0.0], cam) for x in xs for sgn in sides]
    return float(np.mean(_sample(image, np.array(plate))) - np.mean(_sample(image, np.array(seam))))


def _saturated(image: np.ndarray, uv) -> bool:
    """More than 5 % of the pixels within 6 px of the SWP at 250 or more (bench_detect's rule)."""
    u, v = int(round(uv[0])), int(round(uv[1]))
    patch = image[max(v - 6, 0):v + 7, max(u - 6, 0):u + 7]
    return bool(patch.size and np.mean(patch >= 250) > 0.05)


def qualify(cell: RandomCell, truth: dict, images: dict | None = None) -> Qualification:
    """Is the SWP cleanly visible in both images? (else a detector should refuse the pair)

    Qualified when, in both images: the SWP lies EDGE_MARGIN_PX inside the image, the torch
    does not hide it, nothing (a tab, a tack weld, a clamp, a wire, the other plate) lies on
    the sight line to it or to its two corners, no tack weld covers the seam within
    SEAM_OPEN_AT_SWP_PX of it, the seam SEAM_IN_VIEW_MM into the plate is in
    the image too, and (given the ``images``) it is not in a saturated highlight and the seam
    beside it is visibly darker than the plate (:func:`seam_contrast`: MIN_SEAM_CONTRAST grey
    levels and two noise sigmas).
    """
    reasons = []
    if not _swp_well_inside(truth, EDGE_MARGIN_PX):
        reasons.append(f"the SWP is outside or within {EDGE_MARGIN_PX:g} px of an image border")
    for name, hidden in truth["swp_occluded"].items():
        if hidden:
            reasons.append(f"the torch hides the SWP in the {name} image")
    points = [truth["swp_workpiece_mm"]] + [_corner_w(cell, truth, k) for k in (0, 1)]
    for name, blocked in render.sight_blocked(cell.scene, cell.calib, cell.capture_pose, points,
                                              HIDDEN_TOL_MM).items():
        if blocked.any():
            reasons.append(f"something stands between the {name} camera and the SWP")
    reasons += _tack_at_swp(cell, truth)
    for name, seen in _seam_in_view(cell, truth).items():
        if not seen:
            reasons.append(f"the seam runs out of the {name} image within {SEAM_IN_VIEW_MM:g} mm of the SWP")
    least = max(MIN_SEAM_CONTRAST, 2 * float(cell.knobs.get("noise_sigma", 0.0)))
    for name, image in (images or {}).items():
        if _saturated(image, truth["swp_px"][name]):
            reasons.append(f"the SWP is saturated in the {name} image")
        contrast = seam_contrast(cell, truth, image, name) if not reasons else least
        if contrast < least:
            reasons.append(f"the seam is too faint at the SWP in the {name} image "
                           f"({contrast:.1f} grey levels darker than the plate, less than {least:.1f})")
    return Qualification(not reasons, tuple(reasons))


def _tack_at_swp(cell: RandomCell, truth: dict) -> list[str]:
    """Why not qualified: a tack weld covers the seam within SEAM_OPEN_AT_SWP_PX of the SWP.

    The sight-line test passes when the tack stops short of the SWP by a fraction of a mm and
    the seam contrast (a mean over the first 8 mm) when the seam beyond the tack is dark
    enough; the SWP is still hidden: the seam's end is under the tack."""
    x_swp = truth["swp_workpiece_mm"][0]
    inward = -1.0 if truth["swp_end"] == "x_max" else 1.0
    tacks = cell.scene.dressing.tacks if cell.scene.dressing is not None else ()
    # per tack on the seam's side of the SWP: the open seam between its near end and the SWP
    gaps = [max(inward * (t.centre[0] - x_swp) - t.axes[0], 0.0) for t in tacks
            if inward * (t.centre[0] - x_swp) + t.axes[0] > 0]
    if not gaps:
        return []
    open_mm = min(gaps)
    reasons = []
    views = (("left", "swp_camera_mm", cell.calib.left), ("right", "swp_right_camera_mm", cell.calib.right))
    for name, key, cam in views:
        open_px = open_mm * float(cam.K[0, 0]) / float(np.linalg.norm(truth[key]))
        if open_px < SEAM_OPEN_AT_SWP_PX:
            reasons.append(f"a tack weld covers the seam to {open_px:.1f} px from the SWP in the {name} image")
    return reasons


def _corner_w(cell: RandomCell, truth: dict, k: int) -> list[float]:
    ends = cell.scene.seam_end_points_w()
    end = ends[0] if truth["swp_end"] == "x_max" else ends[1]
    return [float(v) for v in end["corners"][k]]


def render_cell(cell: RandomCell, frame: int = 0) -> render.RenderResult:
    """Render a drawn cell; its truth gets ``family``, ``qualified``, ``unqualified_reasons``, ``cell``."""
    r = render.render_pair(cell.scene, cell.calib, cell.capture_pose, seed=cell.seed, knobs=cell.knobs, frame=frame)
    q = qualify(cell, r.truth, {"left": r.left, "right": r.right})
    r.truth.update({"family": "random", "qualified": q.qualified, "unqualified_reasons": list(q.reasons),
                    "cell": cell.tags})
    return r
