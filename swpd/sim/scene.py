"""Welding scenes: workpieces on a table, described by YAML files under ``config/scenes/``.

A scene is plates (or a cylindrical plate section) resting on a table, a seam of a given
joint type and shape, a material, a light, and the realism knobs of the renderer. The
workpiece frame W has z up (out of the top surface), x along the seam towards the end the
default view puts on the right of the left image, and its origin at that end of the seam
centre line on the top edge of the plate boundary (for the cylinder, on the top edge of its
end wall; for a closed seam, the rightmost point of the circle). The file gives W's pose in
the robot base frame, so moving the robot changes what the cameras see.

Everything here is pure: parsing, validation (``SceneError``, one line naming the file and
the key) and the seam geometry (signed distance to the seam centre line, the truth points).
The file format is documented in ``docs/scenes.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..geometry import Pose, invert_transform, make_transform

SCENES_DIR = Path(__file__).resolve().parents[2] / "config" / "scenes"

JOINTS = ("butt", "v-groove", "lap", "tee")
SHAPES = ("line", "s-curve", "arc", "circle", "spatial-arc")
MATERIALS = ("steel", "aluminium")


class SceneError(ValueError):
    """A scene that cannot be used; ``str()`` is one line."""


# ---------------------------------------------------------------------------------------
# Seam centre lines (planar, in W's (x, y); the spatial arc's in unrolled (s, y))


@dataclass(frozen=True)
class SeamCurve:
    """The seam centre line y = f(x) through the origin, with a first-order signed distance."""

    shape: str
    angle_deg: float = 0.0       # line: direction in the plane (and the spatial arc's helix angle)
    amplitude_mm: float = 0.0    # s-curve
    wavelength_mm: float = 1.0   # s-curve
    phase_deg: float = 0.0       # s-curve
    radius_mm: float = 0.0       # arc (signed: > 0 bends towards +y), circle

    def f(self, x):
        x = np.asarray(x, dtype=float)
        if self.shape in ("line", "spatial-arc"):
            return x * math.tan(math.radians(self.angle_deg))
        if self.shape == "s-curve":
            k, ph = 2 * math.pi / self.wavelength_mm, math.radians(self.phase_deg)
            return self.amplitude_mm * (np.sin(k * x + ph) - math.sin(ph))
        if self.shape == "arc":
            r = self.radius_mm
            return r - np.sign(r) * np.sqrt(np.maximum(r * r - x * x, 0.0))
        raise ValueError(f"no y = f(x) for a {self.shape} seam")

    def df(self, x):
        x = np.asarray(x, dtype=float)
        if self.shape in ("line", "spatial-arc"):
            return np.full_like(x, math.tan(math.radians(self.angle_deg)))
        if self.shape == "s-curve":
            k, ph = 2 * math.pi / self.wavelength_mm, math.radians(self.phase_deg)
            return self.amplitude_mm * k * np.cos(k * x + ph)
        if self.shape == "arc":
            r = self.radius_mm
            return np.sign(r) * x / np.sqrt(np.maximum(r * r - x * x, 1e-9))
        raise ValueError(f"no y = f(x) for a {self.shape} seam")

    def signed_distance(self, x, y):
        """Distance from (x, y) to the centre line, > 0 on the +y side (vectorised).

        Exact for a line, an arc and a circle; first order ``(y - f) / sqrt(1 + f'^2)`` for
        the S-curve (exact on the line itself, so the band is centred on it).
        """
        if self.shape in ("line", "spatial-arc"):
            a = math.radians(self.angle_deg)
            return y * math.cos(a) - x * math.sin(a)
        if self.shape == "s-curve":
            k, ph = 2 * math.pi / self.wavelength_mm, math.radians(self.phase_deg)
            arg = k * x + ph
            f = self.amplitude_mm * (np.sin(arg) - math.sin(ph))
            fp = self.amplitude_mm * k * np.cos(arg)
            return (y - f) / np.sqrt(1 + fp * fp)
        if self.shape == "arc":
            r = self.radius_mm
            return math.copysign(1.0, r) * (abs(r) - np.hypot(x, y - r))
        if self.shape == "circle":  # centre (-R, 0): the origin is the rightmost point
            return np.hypot(x + self.radius_mm, y) - self.radius_mm
        raise ValueError(self.shape)

    def half_width_along_x_boundary(self, x: float, half_gap: float) -> float:
        """Half the band's extent along y where it crosses the boundary line x = const."""
        fp = float(self.df(x))
        return half_gap * math.sqrt(1 + fp * fp)


# ---------------------------------------------------------------------------------------
# The scene


@dataclass(frozen=True)
class Workpiece:
    joint: str
    shape: str
    material: str
    seam: SeamCurve
    length_mm: float          # along x (the cylinder: arc length of the plate along s)
    width_mm: float           # along y
    thickness_mm: float
    gap_mm: float             # I-gap / root gap / crevice width
    groove_width_mm: float    # V-groove: width at the top
    upper_thickness_mm: float  # lap: upper plate; tee: height of the web
    brightness_delta: float   # plate-to-plate brightness difference (fraction, <= ~0.07)
    cylinder_radius_mm: float  # spatial arc
    end_angle_deg: float      # spatial arc: angle of the SWP end from the cylinder's apex
    circle_radius_mm: float   # closed circle


@dataclass(frozen=True)
class View:
    """How ``default_capture_pose`` looks at the SWP."""

    distance_mm: float = 660.0
    tilt_deg: float = 15.0     # optical axis from the surface normal, towards +y of W
    roll_deg: float = 6.0      # image rotation about the optical axis
    yaw_deg: float = 0.0       # turns the view about the surface normal


@dataclass(frozen=True)
class Lighting:
    key_direction_base: tuple[float, float, float] = (-0.35, 0.3, 0.88)  # towards the light
    key: float = 0.62
    ambient: float = 0.32
    sky: float = 0.2           # extra ambient on surfaces facing up
    exposure: float = 1.0
    highlight: dict | None = None  # a point light fixed in the world for a specular patch


@dataclass(frozen=True)
class Occluder:
    """Torch and wire parts as capsules fixed in the LEFT camera frame (mm)."""

    capsules: tuple[tuple[np.ndarray, np.ndarray, float], ...]  # (a, b, radius)


@dataclass(frozen=True)
class Scene:
    name: str
    path: str
    description: str
    workpiece: Workpiece
    pose_base: Pose            # W in the robot base frame
    view: View
    lighting: Lighting
    knobs: dict[str, Any]
    occluder_spec: tuple[dict, ...] = field(default=())
    dressing: Any = None       # a swpd.sim.cell.CellDressing (the random family's), or None

    # -- frames -------------------------------------------------------------------------
    @property
    def base_from_workpiece(self) -> np.ndarray:
        return self.pose_base.matrix()

    @property
    def workpiece_from_base(self) -> np.ndarray:
        return invert_transform(self.pose_base.matrix())

    @property
    def closed(self) -> bool:
        return self.workpiece.shape == "circle"

    # -- seam geometry in W -----------------------------------------------------------
    def cylinder_axis_w(self) -> tuple[np.ndarray, float, float]:
        """Spatial arc: axis point (on the axis, y = 0), radius, SWP-end angle (rad)."""
        wp = self.workpiece
        R, phi1 = wp.cylinder_radius_mm, math.radians(wp.end_angle_deg)
        # W's origin is the SWP-end top edge point at angle phi1 from the apex.
        centre = -np.array([R * math.sin(phi1), 0.0, R * math.cos(phi1)])
        return centre, R, phi1

    def cylinder_point(self, phi, y, r=None) -> np.ndarray:
        centre, R, _ = self.cylinder_axis_w()
        r = R if r is None else r
        phi = np.asarray(phi, float)
        y = np.asarray(y, float)
        return np.stack([centre[0] + r * np.sin(phi), y + 0 * phi, centre[2] + r * np.cos(phi)], axis=-1)

    def seam_end_points_w(self) -> list[dict]:
        """The two seam ends on the boundary: point and the two edge corners (W, mm).

        ``[x_max end, x_min end]``; the renderer names the SWP the one with the bigger x in
        the left image (paper 2.2). Empty for a closed seam.
        """
        wp = self.workpiece
        if self.closed:
            return []
        half = self.band_half_width()
        ends = []
        if wp.shape == "spatial-arc":
            _, R, phi1 = self.cylinder_axis_w()
            phi0 = phi1 - wp.length_mm / R
            for tag, phi in (("x_max", phi1), ("x_min", phi0)):
                s = (phi - phi1) * R
                y = float(wp.seam.f(s))
                dy = wp.seam.half_width_along_x_boundary(s, half)
                ends.append({"end": tag, "point": self.cylinder_point(phi, y),
                             "corners": [self.cylinder_point(phi, y + dy), self.cylinder_point(phi, y - dy)]})
            return ends
        for tag, x in (("x_max", 0.0), ("x_min", -wp.length_mm)):
            y = float(wp.seam.f(x))
            dy = wp.seam.half_width_along_x_boundary(x, half)
            ends.append({"end": tag, "point": np.array([x, y, 0.0]),
                         "corners": [np.array([x, y + dy, 0.0]), np.array([x, y - dy, 0.0])]})
        return ends

    def band_half_width(self) -> float:
        """Half width of the seam's dark band (or groove) at the top surface, mm."""
        wp = self.workpiece
        return wp.groove_width_mm / 2 if wp.joint == "v-groove" else wp.gap_mm / 2

    def closed_seam_points_w(self, n: int = 7200) -> np.ndarray:
        R = self.workpiece.circle_radius_mm
        a = np.linspace(0, 2 * math.pi, n, endpoint=False)
        return np.stack([-R + R * np.cos(a), R * np.sin(a), np.zeros(n)], axis=1)

    def swp_frame_w(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Default-view frame at the SWP: point, surface normal, in-plane x direction (W)."""
        if self.workpiece.shape == "spatial-arc":
            _, _, phi1 = self.cylinder_axis_w()
            n = np.array([math.sin(phi1), 0.0, math.cos(phi1)])
            t = np.array([math.cos(phi1), 0.0, -math.sin(phi1)])
            return np.zeros(3), n, t
        return np.zeros(3), np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])

    def highlight_position_base(self) -> np.ndarray | None:
        """The highlight light's position in the base frame, or None.

        Placed where the mirror reflection of the SWP comes from as seen from the default
        view of the *scene file's* workpiece pose (``lighting.highlight``), then fixed in the
        world: the SWP is washed out from the default capture pose, and another capture pose
        or a moved workpiece moves the highlight away from it.
        """
        h = self.lighting.highlight
        if h is None:
            return None
        return np.asarray(h["position_base"], float)

    def default_capture_pose(self, calib, view: "View | None" = None) -> Pose:
        """Method form of the module's :func:`default_capture_pose` (both are the contract)."""
        return default_capture_pose(self, calib, view)

    def occluder(self, calib) -> Occluder | None:
        """The occluder capsules in the left camera frame.

        Each capsule in the file is placed relative to the line of sight to the SWP from the
        *default* capture pose (a fixed place in the camera frame, so a different capture pose
        moves the workpiece in the image, not the torch).
        """
        if not self.occluder_spec:
            return None
        T_bc = default_capture_pose(self, calib).matrix() @ calib.tool_from_camera
        swp_c = (invert_transform(T_bc) @ self.base_from_workpiece @ np.array([0, 0, 0, 1.0]))[:3]
        capsules = []
        for spec in self.occluder_spec:
            depth = spec["depth_mm"]
            centre = swp_c / swp_c[2] * depth
            fx = float(calib.K1[0, 0])
            # Offsets in px of the left image at that depth -> mm in the camera frame.
            centre = centre + np.array([spec["offset_px"][0], spec["offset_px"][1], 0.0]) * depth / fx
            a = math.radians(spec["angle_deg"])
            direction = np.array([math.cos(a), math.sin(a), spec.get("slope", 0.0)])
            direction /= np.linalg.norm(direction)
            half = spec["length_mm"] / 2
            capsules.append((centre - half * direction, centre + half * direction, spec["radius_mm"]))
        return Occluder(tuple(capsules))


# ---------------------------------------------------------------------------------------
# Default capture pose


def camera_pose_for_view(scene: Scene, view: View | None = None) -> np.ndarray:
    """4x4 base <- left camera looking at the SWP as ``view`` says."""
    view = view or scene.view
    p, n, t = scene.swp_frame_w()
    b = np.cross(n, t)
    # Yaw turns the in-plane direction about the normal.
    yaw = math.radians(view.yaw_deg)
    t, b = math.cos(yaw) * t + math.sin(yaw) * b, -math.sin(yaw) * t + math.cos(yaw) * b
    tilt = math.radians(view.tilt_deg)
    z = -n * math.cos(tilt) + b * math.sin(tilt)
    x = t - (t @ z) * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    roll = math.radians(view.roll_deg)
    x, y = math.cos(roll) * x + math.sin(roll) * y, -math.sin(roll) * x + math.cos(roll) * y
    R_wc = np.stack([x, y, z], axis=1)
    T_wc = make_transform(R_wc, p - view.distance_mm * z)
    return scene.base_from_workpiece @ T_wc


def default_capture_pose(scene: Scene, calib, view: View | None = None) -> Pose:
    """A TCP pose from which the left optical axis meets the SWP at ``view.distance_mm``.

    Needs the calibration's hand-eye (``tool_from_camera``): TCP = camera pose composed
    with camera <- tool.
    """
    T_bc = camera_pose_for_view(scene, view)
    return Pose.from_matrix(T_bc @ invert_transform(calib.tool_from_camera))


# ---------------------------------------------------------------------------------------
# Loading


def resolve_scene_path(name_or_path: str | Path) -> Path:
    text = str(name_or_path)
    p = Path(text).expanduser()
    if p.suffix in (".yaml", ".yml") or "/" in text or p.exists():
        return p
    return SCENES_DIR / f"{text}.yaml"


def available_scenes() -> list[str]:
    return sorted(p.stem for p in SCENES_DIR.glob("*.yaml"))


class _Reader:
    """Typed access to a mapping with one-line errors naming the file and key path."""

    def __init__(self, data: Any, where: str, path: str = ""):
        if not isinstance(data, dict):
            raise SceneError(f"{where}: {path or 'top level'} must be a mapping")
        self.data, self.where, self.path = data, where, path
        self.used: set[str] = set()

    def _name(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def has(self, key: str) -> bool:
        return key in self.data

    def sub(self, key: str, required: bool = False) -> "_Reader":
        self.used.add(key)
        if key not in self.data or self.data[key] is None:
            if required:
                raise SceneError(f"{self.where}: missing key {self._name(key)}")
            return _Reader({}, self.where, self._name(key))
        return _Reader(self.data[key], self.where, self._name(key))

    def raw(self, key: str, default=None):
        self.used.add(key)
        return self.data.get(key, default)

    def number(self, key: str, default=None, lo=None, hi=None, required=False) -> float:
        self.used.add(key)
        if key not in self.data:
            if required or default is None:
                raise SceneError(f"{self.where}: missing key {self._name(key)}")
            return float(default)
        v = self.data[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise SceneError(f"{self.where}: {self._name(key)} must be a finite number, got {v!r}")
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            raise SceneError(f"{self.where}: {self._name(key)} = {v} is outside [{lo}, {hi}]")
        return float(v)

    def choice(self, key: str, options, default=None) -> str:
        self.used.add(key)
        v = self.data.get(key, default)
        if v is None:
            raise SceneError(f"{self.where}: missing key {self._name(key)}")
        if v not in options:
            raise SceneError(f"{self.where}: {self._name(key)} must be one of {', '.join(options)}, got {v!r}")
        return v

    def vector(self, key: str, n: int, default=None) -> list[float]:
        self.used.add(key)
        v = self.data.get(key, default)
        if v is None:
            raise SceneError(f"{self.where}: missing key {self._name(key)}")
        if (not isinstance(v, (list, tuple)) or len(v) != n
                or not all(isinstance(e, (int, float)) and not isinstance(e, bool) and math.isfinite(e) for e in v)):
            raise SceneError(f"{self.where}: {self._name(key)} must be a list of {n} numbers, got {v!r}")
        return [float(e) for e in v]

    def check_unknown(self) -> None:
        extra = sorted(set(self.data) - self.used)
        if extra:
            raise SceneError(f"{self.where}: unknown key {self._name(extra[0])}")


#: Image-space and shading knobs, with defaults and allowed ranges (docs/scenes.md).
KNOB_DEFAULTS: dict[str, float] = {
    "noise_sigma": 1.5,        # grey levels, Gaussian sensor noise
    "blur_sigma": 0.6,         # px, Gaussian point-spread function
    "vignetting": 0.18,        # relative fall-off at the image corners
    "gradient": 0.08,          # illumination ramp across the image (relative)
    "gradient_angle_deg": 30.0,
    "texture": 1.0,            # brushed-texture / mill-scale strength (0 = flat plates)
    "supersample": 3,          # samples per pixel along each axis (on edge pixels)
    "specular": 1.0,           # strength of the world-fixed highlight light, if the scene has one
    "occluder": 1.0,           # 0 hides the scene's occluder
}
KNOB_RANGES: dict[str, tuple[float, float]] = {
    "noise_sigma": (0, 30), "blur_sigma": (0, 5), "vignetting": (0, 0.8), "gradient": (0, 0.8),
    "gradient_angle_deg": (-360, 360), "texture": (0, 3), "supersample": (1, 6),
    "specular": (0, 5), "occluder": (0, 1),
}


def check_knobs(knobs: dict, where: str = "knobs") -> dict:
    out = {}
    for key, value in knobs.items():
        if key not in KNOB_DEFAULTS:
            raise SceneError(f"{where}: unknown knob {key!r} (known: {', '.join(KNOB_DEFAULTS)})")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise SceneError(f"{where}: knob {key} must be a finite number, got {value!r}")
        lo, hi = KNOB_RANGES[key]
        if not lo <= value <= hi:
            raise SceneError(f"{where}: knob {key} = {value} is outside [{lo}, {hi}]")
        out[key] = int(value) if key == "supersample" else float(value)
    return out


def parse_scene(data: Any, where: str, name: str | None = None) -> Scene:
    top = _Reader(data, where)
    sname = str(top.raw("name", name or Path(where).stem))
    description = str(top.raw("description", ""))
    w = top.sub("workpiece", required=True)
    joint = w.choice("joint", JOINTS)
    material = w.choice("material", MATERIALS, "steel")
    pose = Pose(*w.vector("pose", 6))
    if any(abs(v) > 1500 for v in (pose.x, pose.y, pose.z)):
        raise SceneError(f"{where}: workpiece.pose puts the workpiece beyond 1500 mm of the base origin")
    s = w.sub("seam", required=True)
    shape = s.choice("shape", SHAPES)
    seam = SeamCurve(
        shape=shape,
        angle_deg=s.number("angle_deg", 0.0, -30, 30),
        amplitude_mm=s.number("amplitude_mm", 0.0, -60, 60),
        wavelength_mm=s.number("wavelength_mm", 200.0, 20, 5000),
        phase_deg=s.number("phase_deg", 0.0, -360, 360),
        radius_mm=s.number("radius_mm", 0.0, -5000, 5000),
    )
    s.check_unknown()
    if shape == "arc" and abs(seam.radius_mm) < 50:
        raise SceneError(f"{where}: workpiece.seam.radius_mm must be at least 50 mm for an arc")
    if shape == "s-curve" and seam.amplitude_mm == 0:
        raise SceneError(f"{where}: workpiece.seam.amplitude_mm must be non-zero for an s-curve")
    if shape == "circle" and joint != "butt":
        raise SceneError(f"{where}: a circle seam is a butt joint (a disc set into a plate)")
    if shape == "spatial-arc" and joint != "butt":
        raise SceneError(f"{where}: a spatial-arc seam is a butt joint on a cylindrical plate")
    if joint in ("lap", "tee") and shape != "line":
        raise SceneError(f"{where}: lap and tee joints take a line seam")
    if joint in ("lap", "tee") and seam.angle_deg != 0:
        # the upper plate (web) is a box along the workpiece's x axis: a seam at an angle would
        # slide the crevice under it (rotate workpiece.pose instead)
        raise SceneError(f"{where}: lap and tee joints take a seam along the workpiece's x axis "
                         f"(workpiece.seam.angle_deg 0, not {seam.angle_deg:g}); rotate workpiece.pose instead")
    wp = Workpiece(
        joint=joint, shape=shape, material=material, seam=seam,
        length_mm=w.number("length_mm", 300.0, 40, 1500),
        width_mm=w.number("width_mm", 240.0, 40, 1500),
        thickness_mm=w.number("thickness_mm", 8.0, 1, 60),
        gap_mm=w.number("gap_mm", 2.0, 0.5, 10),
        groove_width_mm=w.number("groove_width_mm", 8.0, 2, 40),
        upper_thickness_mm=w.number("upper_thickness_mm", 6.0, 1, 200),
        brightness_delta=w.number("brightness_delta", 0.04, -0.1, 0.1),
        cylinder_radius_mm=w.number("cylinder_radius_mm", 350.0, 80, 5000),
        end_angle_deg=w.number("end_angle_deg", 15.0, -60, 60),
        circle_radius_mm=w.number("circle_radius_mm", 60.0, 10, 400),
    )
    w.check_unknown()
    if shape == "circle":
        wp = replace(wp, seam=replace(seam, radius_mm=wp.circle_radius_mm))
    if joint == "v-groove" and wp.groove_width_mm <= wp.gap_mm:
        raise SceneError(f"{where}: workpiece.groove_width_mm must exceed gap_mm")
    if shape == "s-curve" and abs(seam.amplitude_mm) > wp.width_mm / 3:
        raise SceneError(f"{where}: workpiece.seam.amplitude_mm must stay within a third of width_mm")
    if shape == "arc" and wp.length_mm >= abs(seam.radius_mm):
        raise SceneError(f"{where}: workpiece.length_mm must be shorter than the arc radius")
    if shape in ("line", "s-curve", "arc", "spatial-arc"):
        xs = np.linspace(-wp.length_mm, 0.0, 401)
        reach = float(np.max(np.abs(seam.f(xs))))
        if reach + max(wp.gap_mm, wp.groove_width_mm) / 2 > wp.width_mm / 2 - 10:
            raise SceneError(f"{where}: the seam leaves the plate (it reaches {reach:.0f} mm from the "
                             f"centre line; width_mm/2 is {wp.width_mm / 2:.0f})")
    if shape == "spatial-arc" and wp.length_mm / wp.cylinder_radius_mm > math.radians(120):
        raise SceneError(f"{where}: the cylindrical plate spans more than 120 deg")
    if shape == "circle" and 2 * wp.circle_radius_mm + 40 > min(wp.length_mm, wp.width_mm):
        raise SceneError(f"{where}: the plate must be 40 mm larger than the circle's diameter")
    v = top.sub("view")
    view = View(
        distance_mm=v.number("distance_mm", 660.0, 200, 1500),
        tilt_deg=v.number("tilt_deg", 15.0, -60, 60),
        roll_deg=v.number("roll_deg", 6.0, -180, 180),
        yaw_deg=v.number("yaw_deg", 0.0, -180, 180),
    )
    v.check_unknown()
    li = top.sub("lighting")
    key_dir = li.vector("key_direction_base", 3, [-0.35, 0.3, 0.88])
    if np.linalg.norm(key_dir) < 1e-6:
        raise SceneError(f"{where}: lighting.key_direction_base must be non-zero")
    highlight = None
    if li.has("highlight"):
        h = li.sub("highlight")
        highlight = {
            "at": h.choice("at", ("swp",), "swp"),
            "distance_mm": h.number("distance_mm", 900.0, 100, 5000),
            "offset_mm": h.vector("offset_mm", 3, [0.0, 0.0, 0.0]),
            "strength": h.number("strength", 2.5, 0, 20),
            "shininess": h.number("shininess", 120.0, 1, 5000),
        }
        h.check_unknown()
    lighting = Lighting(
        key_direction_base=tuple(np.asarray(key_dir) / np.linalg.norm(key_dir)),
        key=li.number("key", 0.62, 0, 3), ambient=li.number("ambient", 0.32, 0, 3),
        sky=li.number("sky", 0.2, 0, 3), exposure=li.number("exposure", 1.0, 0.05, 10),
        highlight=highlight,
    )
    li.check_unknown()
    raw_knobs = top.raw("knobs", {}) or {}
    if not isinstance(raw_knobs, dict):
        raise SceneError(f"{where}: knobs must be a mapping")
    knobs = check_knobs(raw_knobs, f"{where}: knobs")
    occ = top.raw("occluder")
    occluder_spec: list[dict] = []
    if occ is not None:
        if not isinstance(occ, list) or not occ:
            raise SceneError(f"{where}: occluder must be a non-empty list of capsules")
        for i, item in enumerate(occ):
            r = _Reader(item, where, f"occluder[{i}]")
            occluder_spec.append({
                "depth_mm": r.number("depth_mm", None, 30, 600, required=True),
                "offset_px": r.vector("offset_px", 2, [0.0, 0.0]),
                "angle_deg": r.number("angle_deg", 90.0, -360, 360),
                "slope": r.number("slope", 0.0, -5, 5),
                "length_mm": r.number("length_mm", 200.0, 1, 2000),
                "radius_mm": r.number("radius_mm", None, 0.2, 60, required=True),
            })
            r.check_unknown()
    top.check_unknown()
    sc = Scene(name=sname, path=where, description=description, workpiece=wp, pose_base=pose,
               view=view, lighting=lighting, knobs=knobs, occluder_spec=tuple(occluder_spec))
    if highlight is not None:
        highlight["position_base"] = tuple(float(v) for v in _highlight_from_default_view(sc, highlight))
    return sc


def _highlight_from_default_view(sc: Scene, h: dict) -> np.ndarray:
    """Base-frame point on the mirror direction of the default view's ray to the SWP."""
    T_bc = camera_pose_for_view(sc)
    cam_w = (sc.workpiece_from_base @ T_bc)[:3, 3]
    p, n, _ = sc.swp_frame_w()
    v = cam_w - p
    v /= np.linalg.norm(v)
    r = 2 * (v @ n) * n - v
    pw = p + h["distance_mm"] * r + np.asarray(h["offset_mm"], float)
    T = sc.base_from_workpiece
    return T[:3, :3] @ pw + T[:3, 3]


def load_configured_scene(settings) -> Scene:
    """``settings.sim.scene``: a scene name, or a file path resolved against the config file's
    folder (as every path in the config); SceneError (one line)."""
    scene_ref = settings.sim.scene
    if "/" in scene_ref or scene_ref.endswith((".yaml", ".yml", ".json")):
        scene_ref = str(settings.resolve(scene_ref))
    return load_scene(scene_ref)


def load_scene(name_or_path: str | Path) -> Scene:
    """A scene by name (``config/scenes/NAME.yaml``) or file path; SceneError (one line)."""
    path = resolve_scene_path(name_or_path)
    where = str(path)
    if not path.is_file():
        known = ", ".join(available_scenes())
        raise SceneError(f"{where}: scene file not found (scenes: {known})")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(f"{where}: cannot read ({exc.__class__.__name__})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}" if mark is not None else ""
        raise SceneError(f"{where}: not valid YAML{at}") from None
    if data is None:
        raise SceneError(f"{where}: empty scene file")
    return parse_scene(data, where, name=path.stem)
