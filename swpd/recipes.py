"""Part recipes: what a PLC selects per part (``DETECT 3`` / ``GUIDE 3``, Modbus HR 2).

A recipe is one YAML file in ``recipes.path`` (``config/recipes/`` by default), validated
like the config: an unknown key, a wrong type, an out-of-range value or a rule broken
(a speed above ``motion.max_speed_mm_s``, two files with one number) stops swpd with one
line naming the file and the key. Recipe 0 is the config's own motion settings (today's
behaviour) unless a file defines number 0.

What a recipe adds to a job:

* ``joint``: the joint type told to the detector (``vision.joint`` when absent);
* ``capture_pose``: ``current`` (capture where the robot is) or a base-frame pose GUIDE
  moves to before capturing (DETECT never moves: it refuses when the robot is not there);
* ``nominal_swp`` and ``tolerance_mm``: a detection farther than the tolerance from the
  nominal SWP is refused as "part misplaced" (``ERR MISPLACED``) before any move;
* ``standoff_mm``, ``fast_speed_mm_s``, ``slow_speed_mm_s``: the approach;
* ``handoff``: ``move`` (swpd moves the torch), ``write`` (the result goes into robot
  variables for the robot's own job; swpd does not move) or ``both``; with
  ``handoff.variables.seam_first_p`` also the seam's points as consecutive P variables
  (:mod:`swpd.handoff`);
* ``orient_torch``, ``work_angle_deg``, ``travel_angle_deg``: the torch pose at the SWP
  (the ``seam:`` section's keys of the same names when absent; :mod:`swpd.seamguide`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import yaml

from .config import ConfigError, build_section

#: Recipe numbers a file may use (HR 2 is a 16-bit register; 0 is the default recipe).
MAX_RECIPE = 999
#: The most seam points one recipe may hand over as P variables (handoff.variables.seam_max_points).
MAX_SEAM_P = 200
#: DETECT with a fixed capture pose: the robot must be this close to it (mm, deg).
AT_CAPTURE_POSE_MM = 1.0
AT_CAPTURE_POSE_DEG = 1.0

Joint = Literal["auto", "butt", "v-groove", "lap", "tee"]
HandoffMode = Literal["move", "write", "both"]


class RecipeError(ValueError):
    """A recipe file that cannot be used; ``str()`` is one line naming the file and key."""


@dataclass(frozen=True)
class HandoffVariables:
    """Robot variable numbers the result is written to (write / both modes)."""

    swp_p: int = field(default=10, metadata={"min": 0, "max": 999})
    approach_p: int = field(default=11, metadata={"min": 0, "max": 999})
    ewp_p: int = field(default=12, metadata={"min": 0, "max": 999})
    result_kind: Literal["B", "I"] = "B"
    result_index: int = field(default=10, metadata={"min": 0, "max": 999})
    #: The seam's points (SWP first) go into P seam_first_p, seam_first_p + 1, ...; None: not written.
    seam_first_p: int | None = field(default=None, metadata={"min": 0, "max": 999})
    #: At most this many points; a seam giving more is refused (ERR DOUBT, result variable 3).
    seam_max_points: int = field(default=20, metadata={"min": 2, "max": MAX_SEAM_P})
    #: The I variable that receives the number of seam points written.
    seam_count_i: int = field(default=11, metadata={"min": 0, "max": 999})

    @property
    def seam_p_range(self) -> range:
        """The P variables the seam may occupy (empty when it is not handed over)."""
        if self.seam_first_p is None:
            return range(0)
        return range(self.seam_first_p, self.seam_first_p + self.seam_max_points)


@dataclass(frozen=True)
class HandoffSettings:
    mode: HandoffMode = "move"
    variables: HandoffVariables = HandoffVariables()


@dataclass(frozen=True)
class Recipe:
    number: int = field(default=0, metadata={"min": 0, "max": MAX_RECIPE})
    name: str = "default"
    joint: Joint | None = None
    capture_pose: Literal["current"] | tuple[float, float, float, float, float, float] = "current"
    nominal_swp: tuple[float, float, float] | None = None
    tolerance_mm: float = field(default=10.0, metadata={"min": 0.1, "max": 500})
    standoff_mm: float | None = field(default=None, metadata={"min": 1, "max": 500})
    fast_speed_mm_s: float | None = field(default=None, metadata={"min": 0.1, "max": 2000})
    slow_speed_mm_s: float | None = field(default=None, metadata={"min": 0.1, "max": 2000})
    handoff: HandoffSettings = HandoffSettings()
    # the torch pose at the SWP; None: the seam: section's (same ranges as there)
    orient_torch: bool | None = None
    work_angle_deg: float | None = field(default=None, metadata={"min": -60, "max": 60})
    travel_angle_deg: float | None = field(default=None, metadata={"min": -45, "max": 45})
    #: The file it came from ("" for the built-in default), for messages.
    source: str = field(default="", metadata={"internal": True})

    @property
    def label(self) -> str:
        """How replies and STATUS name it: ``3:bracket-left``."""
        return f"{self.number}:{'_'.join(self.name.split()) or '-'}"

    @property
    def writes_variables(self) -> bool:
        return self.handoff.mode in ("write", "both")

    @property
    def moves(self) -> bool:
        return self.handoff.mode in ("move", "both")

    def motion_settings(self, motion):
        """The config's motion settings with this recipe's standoff and speeds."""
        changes = {k: v for k, v in (("approach_standoff_mm", self.standoff_mm),
                                     ("fast_speed_mm_s", self.fast_speed_mm_s),
                                     ("slow_speed_mm_s", self.slow_speed_mm_s)) if v is not None}
        return dataclasses.replace(motion, **changes)

    @property
    def writes_seam(self) -> bool:
        """The seam's points go into P variables (write / both with handoff.variables.seam_first_p)."""
        return self.writes_variables and self.handoff.variables.seam_first_p is not None

    def seam_settings(self, seam):
        """The config's seam settings with this recipe's torch angles and orient_torch."""
        changes = {k: v for k, v in (("orient_torch", self.orient_torch), ("work_angle_deg", self.work_angle_deg),
                                     ("travel_angle_deg", self.travel_angle_deg)) if v is not None}
        return dataclasses.replace(seam, **changes)

    def vision_settings(self, vision):
        return vision if self.joint is None else dataclasses.replace(vision, joint=self.joint)

    def misplaced(self, swp_base) -> str | None:
        """Why a detected SWP is refused as a misplaced part, or None when it is in tolerance."""
        if self.nominal_swp is None:
            return None
        off = float(np.linalg.norm(np.asarray(swp_base, float) - np.asarray(self.nominal_swp, float)))
        if off <= self.tolerance_mm:
            return None
        return (f"part misplaced: the SWP is {off:.1f} mm from recipe {self.label}'s nominal "
                f"(tolerance {self.tolerance_mm:g} mm)")


@dataclass(frozen=True)
class RecipeBook:
    """Every recipe by number; ``get`` raises RecipeError for an unknown number."""

    recipes: dict = field(default_factory=dict)
    folder: str = ""

    def get(self, number: int) -> Recipe:
        recipe = self.recipes.get(number)
        if recipe is None:
            known = ", ".join(str(n) for n in sorted(self.recipes)) or "none"
            raise RecipeError(f"no recipe {number} (recipes: {known})")
        return recipe

    @property
    def numbers(self) -> list[int]:
        return sorted(self.recipes)


def _check(recipe: Recipe, motion, where: str) -> None:
    """Rules across keys and against the config (speeds, write mode)."""
    m = recipe.motion_settings(motion)
    for name in ("fast_speed_mm_s", "slow_speed_mm_s"):
        if getattr(m, name) > m.max_speed_mm_s:
            raise RecipeError(f"{where}: {name}: expected <= motion.max_speed_mm_s ({m.max_speed_mm_s:g})")
    if m.slow_speed_mm_s > m.fast_speed_mm_s:
        raise RecipeError(f"{where}: slow_speed_mm_s: expected <= the fast speed ({m.fast_speed_mm_s:g})")
    if recipe.handoff.mode == "write" and recipe.capture_pose != "current":
        raise RecipeError(f"{where}: capture_pose: a 'write' recipe never moves the robot, so it "
                          "captures where the robot job put it: expected 'current'")
    v = recipe.handoff.variables
    if len({v.swp_p, v.approach_p, v.ewp_p}) != 3:
        raise RecipeError(f"{where}: handoff.variables: swp_p, approach_p and ewp_p must differ")
    _check_seam_variables(v, where)


def _check_seam_variables(v: HandoffVariables, where: str) -> None:
    """The seam's P block inside P000-P999, clear of the SWP / approach / EWP variables, and its
    count variable not the result variable."""
    seam = v.seam_p_range
    if not seam:
        return
    if seam.stop - 1 > 999:
        raise RecipeError(f"{where}: handoff.variables.seam_max_points: P{seam.start:03d} + {v.seam_max_points} "
                          f"points runs past P999")
    taken = [f"{name} P{n:03d}" for name, n in (("swp_p", v.swp_p), ("approach_p", v.approach_p),
                                               ("ewp_p", v.ewp_p)) if n in seam]
    if taken:
        raise RecipeError(f"{where}: handoff.variables.seam_first_p: the seam's P{seam.start:03d}-P{seam.stop - 1:03d} "
                          f"overlap {', '.join(taken)}")
    if v.result_kind == "I" and v.result_index == v.seam_count_i:
        raise RecipeError(f"{where}: handoff.variables.seam_count_i: I{v.seam_count_i:03d} is the result variable")


def parse_recipe(data, motion, source: str) -> Recipe:
    """One recipe from a parsed YAML mapping (``source`` names it in errors)."""
    if not isinstance(data, dict):
        raise RecipeError(f"{source}: expected a mapping of recipe keys")
    if "number" not in data:
        raise RecipeError(f"{source}: number: missing (the number the PLC selects it by)")
    try:
        recipe = build_section(Recipe, data, "")
    except ConfigError as exc:
        raise RecipeError(f"{source}: {exc}") from None
    recipe = dataclasses.replace(recipe, source=source)
    _check(recipe, motion, source)
    return recipe


def _read(path: Path):
    try:
        return yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise RecipeError(f"{path}: cannot read recipe file ({exc.strerror or exc})") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise RecipeError(f"{path}: invalid YAML{at}: {getattr(exc, 'problem', None) or 'invalid YAML'}") from None


def load_book(settings) -> RecipeBook:
    """Recipe 0 from the config plus every ``*.yaml`` of ``settings.recipes_path``.

    A missing folder is no error (only recipe 0 then); a bad file is (RecipeError).
    """
    folder = Path(settings.recipes_path)
    recipes: dict[int, Recipe] = {0: Recipe(source="config (motion section)")}
    if folder.is_dir():
        for path in sorted(folder.glob("*.yaml")):
            recipe = parse_recipe(_read(path), settings.motion, str(path))
            earlier = recipes.get(recipe.number)
            if earlier is not None and earlier.source.endswith(".yaml"):
                raise RecipeError(f"{path}: number: {recipe.number} is already used by {earlier.source}")
            recipes[recipe.number] = recipe
    elif folder.exists():
        raise RecipeError(f"recipes.path: {folder} is not a folder")
    return RecipeBook(recipes, str(folder))


def book_for(settings) -> RecipeBook:
    """The settings' validated book (config.load fills it), loading it when built in code."""
    return settings.recipe_book if settings.recipe_book is not None else load_book(settings)


__all__ = ["Recipe", "RecipeBook", "RecipeError", "HandoffSettings", "HandoffVariables",
           "parse_recipe", "load_book", "book_for", "MAX_RECIPE", "MAX_SEAM_P"]
