"""Recipes: the main job, C-arm frame -> path {a, delta, theta} -> follow-the-leader plan.

A recipe is a TOML file (installed ones live in :mod:`coast_vision.pipelines`, e.g.
``aorta_to_plan.toml``) with one table per stage; each table maps key for key onto that stage's
frozen settings dataclass, and an unknown key or table is an error (:class:`SettingsError`)::

    [recipe]   name, description, mechanism ("" = the packaged mechanism file; a relative path
               is relative to the recipe file)
    [ingest]   IngestSettings: which frame of the source, pixel spacing, start point, ROI
    [walls]    coast_vision.walls.WallSettings (Canny, masks, chains, RANSAC, ...)
    [path]     PathSettings: how the wall stage's {a, delta, theta} becomes a planner Path
    [plan]     coast_vision.planner.PlanSettings (rate, start displacement, strategy, roll)
    [export]   ExportSettings: motor-count columns, figures

:func:`run_recipe` runs the stages in that order and writes, into ``out_dir``: ``path.json``
(the wall stage's estimate and the planner path), ``overlay.png`` (the frame with the walls and
the planned centreline), ``plan.csv``, ``plan.json`` (the sidecar: inputs' SHA-256, recipe,
model, limits, strategy, predicted deviations, software version) and ``plan.png``. Every file is
rendered first and then all are written together (:func:`write_outputs`: each to a temporary
name, then renamed; a failure leaves none of them). Stages never print: pass ``progress`` (a
callable taking a string) to hear about them.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import io
import json
import math
import numbers
import os
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib.resources import files
from pathlib import Path as FsPath
from typing import Any

import numpy as np

from .errors import (
    CoastError,
    FrameReadError,
    NoVesselFound,
    OutputWriteError,
    PlanError,
    SettingsError,
    SpacingMissing,
)
from .io import check_output_paths, figure_metadata, png_tagged, write_outputs
from .settings import load_toml, settings_from_mapping, unknown_names

__all__ = [
    "IngestSettings",
    "PathSettings",
    "ExportSettings",
    "Recipe",
    "RecipeInfo",
    "RunResult",
    "OUTPUT_FILES",
    "list_recipes",
    "load_recipe",
    "load_settings_table",
    "run_recipe",
    "run_demo",
    "demo_inputs",
    "estimate_path",
    "estimate_summary",
    "estimate_record",
    "plan_notes",
    "OutputWriteError",
    "check_output_paths",
    "write_outputs",
    "render_plan_files",
]

OUTPUT_FILES = ("path.json", "overlay.png", "plan.csv", "plan.json", "plan.png")
TABLES = ("recipe", "ingest", "walls", "path", "plan", "export")


@dataclass(frozen=True)
class IngestSettings:
    """``[ingest]``: which frame to plan from and how to place it.

    Attributes
    ----------
    frame : int
        Index of the frame in the source (negative counts from the end).
    mm_per_px : float
        Pixel spacing; 0 means "from the source" (DICOM PixelSpacing) or the ``mm_per_px``
        argument / ``--mm-per-px``, which always wins.
    start_px : tuple of float
        ``(x, y)`` path start in pixels (y down, origin at the top-left pixel centre); empty
        means "the wall stage finds it" unless ``start_px`` / ``--start`` is given.
    roi : tuple of float
        ``(x0, y0, x1, y1)`` region of interest for the wall stage in pixels; empty = whole frame.
    """

    frame: int = 0
    mm_per_px: float = 0.0
    start_px: tuple = ()
    roi: tuple = ()

    def __post_init__(self) -> None:
        if isinstance(self.frame, bool):  # (a bool is an int: true ran frame 1)
            raise SettingsError(f"[ingest] frame must be a whole number, got {self.frame!r}")
        if not (math.isfinite(self.mm_per_px) and self.mm_per_px >= 0):
            raise SettingsError(
                f"[ingest] mm_per_px must be >= 0 (0 = from the source), got {self.mm_per_px}"
            )
        for key in ("start_px", "roi"):  # (strings were a TypeError in the stage, bools taken)
            vals = getattr(self, key)
            if any(isinstance(v, bool | np.bool_) or not isinstance(v, numbers.Real)
                   or not math.isfinite(v) for v in vals):  # (numpy numbers taken)
                raise SettingsError(
                    f"[ingest] {key} must hold finite numbers (pixels), got {list(vals)!r}")
        if len(self.start_px) not in (0, 2):
            raise SettingsError(
                f"[ingest] start_px must be [] or [x, y], got {list(self.start_px)}"
            )
        if len(self.roi) not in (0, 4):
            raise SettingsError(
                f"[ingest] roi must be [] or [x0, y0, x1, y1], got {list(self.roi)}"
            )


@dataclass(frozen=True)
class PathSettings:
    """``[path]``: from the wall stage's estimate to a planner path.

    Attributes
    ----------
    exit_straight_mm : float
        Length of a straight appended after the arc (0: the path ends where the arc ends, as the
        seed's {a, delta, theta} does).
    min_radius_mm : float
        Refuse (PlanError) an estimated radius below this; a guard against a bad wall fit.
    """

    exit_straight_mm: float = 0.0
    min_radius_mm: float = 5.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.exit_straight_mm) and self.exit_straight_mm >= 0):
            raise SettingsError(
                f"[path] exit_straight_mm must be >= 0, got {self.exit_straight_mm}"
            )
        if not (self.min_radius_mm > 0):
            raise SettingsError(f"[path] min_radius_mm must be > 0, got {self.min_radius_mm}")


@dataclass(frozen=True)
class ExportSettings:
    """``[export]``: what to write besides the plan rows.

    Attributes
    ----------
    counts : bool
        Add motor-count columns (x_t_counts, x_b_counts, x_d_counts) to plan.csv.
    """

    counts: bool = False


@dataclass(frozen=True, eq=False)
class Recipe:
    """A loaded recipe: its name, file and every stage's settings."""

    name: str
    file: str
    description: str
    mechanism: str
    ingest: IngestSettings
    walls: Any
    path: PathSettings
    plan: Any
    export: ExportSettings
    stages: tuple[str, ...] = ("ingest", "walls", "path", "plan")

    def to_dict(self) -> dict[str, Any]:
        def asdict(obj):
            return dataclasses.asdict(obj) if dataclasses.is_dataclass(obj) else dict(obj)

        return {
            "name": self.name,
            "file": self.file,
            "description": self.description,
            "mechanism": self.mechanism or "(packaged)",
            "stages": list(self.stages),
            "ingest": asdict(self.ingest),
            "walls": asdict(self.walls),
            "path": asdict(self.path),
            "plan": asdict(self.plan),
            "export": asdict(self.export),
        }


@dataclass(frozen=True)
class RecipeInfo:
    """An installed recipe (for ``coast pipelines``)."""

    name: str
    description: str
    file: str

    def to_dict(self) -> dict[str, str]:
        return dataclasses.asdict(self)


@dataclass(frozen=True, eq=False)
class RunResult:
    """What :func:`run_recipe` did.

    Attributes
    ----------
    out_dir : str
    files : dict[str, str]
        Output name (:data:`OUTPUT_FILES`) to the path written.
    estimate : PathEstimate
        The wall stage's result.
    plan : Plan
    mm_per_px : float
    timings_s : dict[str, float]
        Wall-clock time of every stage.
    """

    out_dir: str
    files: dict[str, str]
    estimate: Any
    plan: Any
    mm_per_px: float
    timings_s: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        pred = self.plan.meta.get("predicted", {})
        return {
            "out_dir": self.out_dir,
            "files": dict(self.files),
            "path": estimate_summary(self.estimate),
            "mm_per_px": self.mm_per_px,
            "plan": {
                "n_rows": self.plan.n,
                "duration_s": self.plan.duration_s,
                "strategy": self.plan.meta.get("strategy", {}).get("name"),
                "predicted_max_deviation_mm": {
                    b: v.get("max_deviation_mm") for b, v in pred.items()
                },
            },
            "timings_s": dict(self.timings_s),
        }


# --------------------------------------------------------------------------------------------
# Recipes
# --------------------------------------------------------------------------------------------


def _installed_dir():
    return files("coast_vision.pipelines")


def list_recipes() -> list[RecipeInfo]:
    """The recipes installed with the package (``coast_vision.pipelines/*.toml``), by name."""
    out = []
    for entry in sorted(_installed_dir().iterdir(), key=lambda e: e.name):
        if not entry.name.endswith(".toml"):
            continue
        try:
            data = load_toml(str(entry))
            desc = str(data.get("recipe", {}).get("description", ""))
        except SettingsError as exc:
            desc = f"(unreadable: {exc})"
        out.append(RecipeInfo(entry.name[: -len(".toml")], desc, str(entry)))
    return out


def _resolve_recipe_file(recipe: str | os.PathLike) -> FsPath:
    p = FsPath(recipe)
    if p.suffix == ".toml" or os.sep in str(recipe) or "/" in str(recipe):
        if p.is_dir():
            raise SettingsError(f"recipe file {p} is a folder; give the recipe .toml file")
        if not p.is_file():
            raise SettingsError(f"recipe file {p} does not exist")
        return p
    for info in list_recipes():
        if info.name == str(recipe):
            return FsPath(info.file)
    if p.is_file():
        return p
    names = ", ".join(i.name for i in list_recipes()) or "(none)"
    raise SettingsError(
        f"no recipe named {str(recipe)!r}; installed recipes: {names} "
        "(or give the path of a recipe .toml file)"
    )


def load_settings_table(spec: str | os.PathLike, table: str) -> dict[str, Any]:
    """One stage's settings table from a TOML file or an installed recipe (``--settings``).

    Parameters
    ----------
    spec : str or path-like
        A TOML file, or the name of an installed recipe (``"tube_phantom"``, see
        :func:`list_recipes`); resolved as :func:`load_recipe` resolves a recipe.
    table : str
        The stage's table, e.g. ``"walls"``.

    Returns
    -------
    dict
        The file's ``[table]`` table, or its top-level keys when it has no tables at all (a
        file of one stage's settings); empty for a recipe without ``[table]``. Check the keys
        with :func:`~coast_vision.settings.settings_from_mapping`.

    Raises
    ------
    SettingsError
        No such file or recipe (the message lists the installed ones), a folder, a file that
        cannot be read or is not TOML, a ``[table]`` that is not a table, or a table or key
        beside the tables of a recipe (named, with the close spelling).
    """
    try:
        file = _resolve_recipe_file(spec)
    except SettingsError:
        if FsPath(spec).is_dir():
            raise SettingsError(f"{spec} is a folder, not a settings file; give a .toml file "
                                "or an installed recipe's name") from None
        raise
    data = load_toml(file)
    if not data:  # (an empty file gave the defaults without a word)
        raise SettingsError(f"{file}: the settings file is empty; give the [{table}] keys to "
                            "change, or an installed recipe's name")
    if table not in data and not any(isinstance(v, Mapping) for v in data.values()):
        return data  # one stage's keys at the top level
    extra = sorted(set(data) - set(TABLES))
    if extra:  # a misspelt [wals] or a key beside the tables was silently left unread
        raise SettingsError(
            f"{file}: unknown table(s) or key(s) {unknown_names(extra, TABLES)}; a settings file "
            f"holds its keys in [{table}] (or at the top level, with no tables), a recipe the "
            f"tables {', '.join(TABLES)}"
        )
    if not isinstance(data.get(table, {}), Mapping):
        raise SettingsError(f"{file}: [{table}] must be a table")
    # a recipe: all of it checked, as coast run would (a misspelt [plan] key in it went unread)
    _recipe_from(file, data)
    return dict(data.get(table, {}))  # (none: a recipe that keeps the stage's defaults)


def load_recipe(recipe: str | os.PathLike) -> Recipe:
    """Load a recipe by installed name (``"aorta_to_plan"``) or file path.

    Raises
    ------
    SettingsError
        No such recipe, bad TOML, an unknown table or key, or a value of the wrong type.
    """
    file = _resolve_recipe_file(recipe)
    return _recipe_from(file, load_toml(file))


def _recipe_from(file: FsPath, data: dict[str, Any]) -> Recipe:
    """:func:`load_recipe` of the file ``file`` whose TOML is ``data``."""
    from .planner import PlanSettings
    from .walls import WallSettings

    if not data:  # (an empty file ran every stage at its defaults, under the file's name)
        raise SettingsError(f"{file}: the recipe is empty; copy an installed one (coast "
                            "pipelines lists them) and change what you need")
    unknown = sorted(set(data) - set(TABLES))
    if unknown:
        raise SettingsError(
            f"{file}: unknown table(s) {', '.join(unknown)}; valid tables are {', '.join(TABLES)}"
        )
    for t in TABLES:
        if t in data and not isinstance(data[t], Mapping):
            raise SettingsError(f"{file}: [{t}] must be a table")
    head = dict(data.get("recipe", {}))
    allowed = {"name", "description", "mechanism", "stages"}
    bad = sorted(set(head) - allowed)
    if bad:
        raise SettingsError(
            f"{file} [recipe]: unknown key(s) {', '.join(bad)}; valid keys are "
            f"{', '.join(sorted(allowed))}"
        )
    for key, kind in (("name", str), ("description", str), ("mechanism", str),
                      ("stages", list)):
        if key in head and not isinstance(head[key], kind):  # (5 became the path "5")
            raise SettingsError(
                f"{file} [recipe]: {key} must be {'text' if kind is str else 'a list'}, got "
                f"{head[key]!r}")
    stages = tuple(head.get("stages", ("ingest", "walls", "path", "plan")))
    if stages != ("ingest", "walls", "path", "plan"):
        raise SettingsError(
            f"{file} [recipe]: stages must be ['ingest', 'walls', 'path', 'plan'] "
            f"(the only job this runner knows), got {list(stages)}"
        )
    mech = str(head.get("mechanism", ""))
    if mech and not FsPath(mech).is_absolute():
        mech = str((file.parent / mech).resolve())
    if mech and not FsPath(mech).is_file():  # (the error named only the resolved path)
        raise SettingsError(
            f"{file} [recipe]: mechanism = {head['mechanism']!r}: no such file {mech} (a "
            "relative path is taken from the recipe's folder); fix the path, leave the key "
            "out for the packaged mechanism, or give --mechanism")

    def build(cls, table):
        return settings_from_mapping(cls, data.get(table), where=f"{file.name} [{table}]")

    return Recipe(
        name=str(head.get("name", file.stem)),
        file=str(file),
        description=str(head.get("description", "")),
        mechanism=mech,
        ingest=build(IngestSettings, "ingest"),
        walls=build(WallSettings, "walls"),
        path=build(PathSettings, "path"),
        plan=build(PlanSettings, "plan"),
        export=build(ExportSettings, "export"),
        stages=stages,
    )


# --------------------------------------------------------------------------------------------
# Running
# --------------------------------------------------------------------------------------------


#: The suffixes a plan figure can be written as (matplotlib, by suffix).
PLOT_SUFFIXES = (".png", ".svg", ".pdf")


def _figure_bytes(fig: Any, suffix: str) -> bytes:
    """A matplotlib figure encoded by ``suffix`` (closed after)."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fmt = (suffix.lstrip(".") or "png").lower()
    try:
        fig.savefig(buf, format=fmt, **figure_metadata(fmt))
    finally:
        plt.close(fig)
    return buf.getvalue()


def render_plan_files(
    plan: Any,
    csv_file: str | os.PathLike,
    json_file: str | os.PathLike,
    *,
    inputs: Mapping[str, Any],
    counts: bool = False,
    plot_file: str | os.PathLike | None = None,
    sims: Mapping[str, Any] | None = None,
    title: str | None = None,
) -> list[tuple[FsPath, bytes]]:
    """A plan's files, rendered but not written (for :func:`write_outputs`).

    Parameters
    ----------
    plan : Plan
    csv_file, json_file : path-like
        Where the rows and the JSON sidecar (which names the CSV and holds its SHA-256) go.
    inputs : mapping
        The sidecar's ``inputs``.
    counts : bool
        Motor-count columns in the CSV.
    plot_file : path-like, optional
        Also the plan figure (:func:`coast_vision.plots.planner.plot_plan`), by its suffix
        (:data:`PLOT_SUFFIXES`).
    sims : mapping, optional
        The figure's TipSimulations (default: both bodies).
    title : str, optional
        The figure's title.

    Returns
    -------
    list of (Path, bytes)
        CSV, JSON and (with ``plot_file``) the figure.
    """
    from .planner import _jsonable as jsonable

    csv_bytes = plan.csv_text(counts=counts).encode("utf-8")
    side = plan.sidecar(inputs=inputs, csv_file=FsPath(csv_file).name,
                        csv_sha256=hashlib.sha256(csv_bytes).hexdigest())
    out = [(FsPath(csv_file), csv_bytes),
           (FsPath(json_file), (json.dumps(jsonable(side), indent=2) + "\n").encode("utf-8"))]
    if plot_file is not None:
        from .plots.planner import plot_plan

        est = (inputs or {}).get("path_estimate") or {}
        fig = plot_plan(plan, None, sims=sims, title=title,
                        theta_lower_bound=bool(est.get("bend_cut", False)))
        out.append((FsPath(plot_file), _figure_bytes(fig, FsPath(plot_file).suffix)))
    return out


def estimate_summary(est: Any) -> dict[str, Any]:
    """The wall stage's reading as ``--json`` shows it beside a plan: a, delta, theta, turn,
    where the start came from (``start_source``), whether theta is only a lower bound
    (``bend_cut``: the plan covers the visible part of the bend) and whether the entry is a
    guess (``entry_guessed``), and those warnings in words (``warnings``)."""
    from .walls import estimate_notes

    return {**{k: getattr(est, k) for k in ("a_mm", "delta_mm", "theta_deg", "turn")},
            "start_source": est.start_source, "bend_cut": bool(est.bend_cut),
            "entry_guessed": bool(est.entry_guessed), "warnings": estimate_notes(est)}


def plan_notes(est: Any) -> list[str]:
    """What a plan built on the reading ``est`` must say about itself: that it covers only the
    part of the bend in view (``bend_cut``), or that it may run backwards (``entry_guessed``)."""
    out = []
    if est.entry_guessed:
        out.append("it starts at a guessed entry: if the wire comes in at the other end, the "
                   "plan runs the path backwards (give --start X,Y)")
    if est.bend_cut:
        out.append(f"it covers only the {est.theta_deg:.1f} deg of the bend in view (theta is a "
                   "lower bound): the vessel bends on past the edge of the view; widen --roi, "
                   "if one was given, before following it further")
    return out


def estimate_record(est: Any) -> dict[str, Any]:
    """The wall stage's reading as a plan's sidecar records it (``inputs.path_estimate``, the
    same from ``coast run`` and ``coast plan --from-image``): the whole
    :meth:`~coast_vision.walls.PathEstimate.to_dict` and the warnings in words."""
    from .walls import estimate_notes

    return {**est.to_dict(), "warnings": estimate_notes(est)}


def _sha256_or_none(p: str | os.PathLike | None) -> str | None:
    from .planner import file_sha256

    if p is None:
        return None
    q = FsPath(p)
    return file_sha256(q) if q.is_file() else None


def _start_direction(estimate: Any) -> np.ndarray:
    """Direction of travel at the path's start, in pixel axes (y down), from the estimate."""
    h = getattr(estimate, "heading_deg", None)
    if h is not None and math.isfinite(h):  # walls: direction of travel, from +x toward +y
        return np.array([math.cos(math.radians(h)), math.sin(math.radians(h))])
    start = np.asarray(estimate.start_px, float)
    tps = getattr(estimate, "tangent_px", None)
    if tps is not None and len(tps):
        d = np.asarray(tps[0], float) - start
        if np.hypot(*d) > 1.0:
            return d / np.hypot(*d)
    # a == 0: the start is the tangent point; travel is perpendicular to the radius
    c = np.asarray(estimate.center_px, float)
    r = start - c
    # screen left of travel d is n = (d_y, -d_x); the centre lies on the turn side
    d = np.array([-r[1], r[0]]) if estimate.turn == "left" else np.array([r[1], -r[0]])
    return d / np.hypot(*d)


def _count_hint(source) -> str:
    """'; it holds N frames (...)' for a message about a frame that gave nothing, or ''."""
    import warnings

    from .frames import probe

    try:
        with warnings.catch_warnings():  # the read just warned about the same files
            warnings.simplefilter("ignore")
            n = probe(source).frames
    except CoastError:
        return ""
    if not n:
        return ""
    return (f"; it holds {n} frame{'s' if n != 1 else ''}: give --frame 0 to {n - 1} (-1 the "
            "last) for another")


def estimate_path(
    source: str | os.PathLike,
    *,
    frame: int = 0,
    start_px: tuple[float, float] | None = None,
    mm_per_px: float | None = None,
    roi: tuple[float, float, float, float] | None = None,
    settings: Any = None,
    progress: Callable[[str], None] | None = None,
    timings: dict[str, float] | None = None,
    failure_overlay: str | os.PathLike | None = None,
    spacing_hint: str = "pass --mm-per-px",
    mm_per_px_source: str = "user",
) -> tuple[Any, Any]:
    """Ingest and walls stages: read frame ``frame`` of ``source`` and extract its path.

    Parameters
    ----------
    source : path-like
        Anything :func:`coast_vision.frames.read_frames` reads.
    frame : int
        Frame index.
    start_px : (x, y), optional
        Path start in pixels (y down, origin at the top-left pixel centre).
    mm_per_px : float, optional
        Pixel spacing; wins over the source's.
    roi : (x0, y0, x1, y1), optional
    settings : WallSettings, optional
    progress : callable, optional
    timings : dict, optional
        Receives "ingest" and "walls" wall-clock seconds.
    failure_overlay : path-like, optional
        When the wall stage finds no path, the frame with the reason and what the stage had
        found (:func:`coast_vision.plots.walls.render_failure`) is written here, and the
        error's message says so (or that the file could not be written).
    spacing_hint : str
        What the error of a frame without pixel spacing tells the user to do (the caller's
        ways to give it: ``coast run`` has a recipe's ``[ingest] mm_per_px`` too).
    mm_per_px_source : str
        Where a given ``mm_per_px`` came from, for the frame's ``mm_per_px_source`` (the
        progress line, path.json): ``"user"`` (``--mm-per-px``), ``"recipe"`` (its ``[ingest]
        mm_per_px``) or ``"sample truth"`` (``coast demo``).

    Returns
    -------
    (Frame, PathEstimate)

    Raises
    ------
    FrameReadError, SpacingMissing (no pixel spacing), RoiError, StartPointError, NoVesselFound
    """
    from .frames import read_frames
    from .walls import extract_path

    say = progress or (lambda _m: None)
    t0 = time.perf_counter()
    frames = read_frames(source, frames=frame, mm_per_px=mm_per_px)
    try:
        fr = next(iter(frames))
    except StopIteration:  # a folder's file that was skipped (the reader warned why)
        raise FrameReadError(f"{source}: frame {frame} gave no image (a file that cannot be "
                             f"read is skipped, with a warning that says why){_count_hint(source)}"
                             ) from None
    finally:
        close = getattr(frames, "close", None)
        if close is not None:
            close()
    if mm_per_px is not None and mm_per_px_source != fr.mm_per_px_source:
        fr = dataclasses.replace(fr, mm_per_px_source=mm_per_px_source)
    mm = fr.mm_per_px
    if mm is None:
        raise SpacingMissing(f"{source}: the frame carries no pixel spacing; {spacing_hint}")
    t1 = time.perf_counter()
    say(
        f"ingest: frame {fr.index} of {source} ({fr.width}x{fr.height}, "
        f"{mm:g} mm/px from {fr.mm_per_px_source})"
    )
    try:
        est = extract_path(fr.image, mm_per_px=mm, start_px=start_px, roi=roi, settings=settings)
    except NoVesselFound as exc:
        if failure_overlay is None:
            raise
        from .plots.walls import save_failure_overlay, zoom_box

        zoom = None
        if roi is not None:  # shown as a reading's overlay shows it: the ROI scaled up
            h, w = fr.image.shape[:2]
            x0, y0, x1, y1 = (int(round(v)) for v in roi)
            zoom = zoom_box((max(0, x0), max(0, y0), min(w, x1), min(h, y1)), fr.image.shape)
        try:  # what the stage had found, so that the user can see why
            save_failure_overlay(failure_overlay, fr.image, exc, title=_frame_title(fr),
                                 zoom_px=zoom)
            said = f"{exc}; {failure_overlay} shows what the wall stage found"
        except (OSError, ValueError) as wexc:
            said = f"{exc} (and the overlay {failure_overlay} could not be written: {wexc})"
        err = type(exc)(said)
        err.seen = exc.seen
        raise err from None
    t2 = time.perf_counter()
    say(
        f"walls: a = {est.a_mm:.2f} mm, delta = {est.delta_mm:.2f} mm, "
        f"theta {'>=' if est.bend_cut else '='} {est.theta_deg:.2f} deg, turn {est.turn}"
    )
    from .walls import estimate_notes

    for note in estimate_notes(est):
        say(f"walls: warning: {note}")
    if timings is not None:
        timings["ingest"] = t1 - t0
        timings["walls"] = t2 - t1
    return fr, est


def run_recipe(
    recipe: Recipe | str | os.PathLike,
    source: str | os.PathLike,
    out_dir: str | os.PathLike,
    *,
    start_px: tuple[float, float] | None = None,
    mm_per_px: float | None = None,
    roi: tuple[float, float, float, float] | None = None,
    frame: int | None = None,
    mechanism: str | os.PathLike | Any | None = None,
    rolled: bool | None = None,
    progress: Callable[[str], None] | None = None,
    mm_per_px_source: str = "user",
) -> RunResult:
    """Run the main job on one frame of ``source`` and write :data:`OUTPUT_FILES` to ``out_dir``.

    Parameters
    ----------
    recipe : Recipe, installed recipe name, or path of a recipe .toml
    source : path-like
        Anything :func:`coast_vision.frames.read_frames` reads (image, folder, DICOM, video).
    out_dir : path-like
        Created if missing; the five files in it are replaced atomically.
    start_px : (x, y), optional
        Path start in pixels (y down); wins over the recipe's ``[ingest] start_px``.
    mm_per_px : float, optional
        Pixel spacing; wins over the recipe and the source.
    roi : (x0, y0, x1, y1), optional
        Only analyse this rectangle (pixels); wins over the recipe's ``[ingest] roi``.
    frame : int, optional
        Frame index in ``source`` (negative counts from the end); wins over ``[ingest] frame``.
        Both are written into the recipe's settings that ``plan.json`` records.
    mechanism : path-like or Mechanism, optional
        Mechanism file (model parameters, limits, transmissions, notch side); wins over the
        recipe's ``[recipe] mechanism``; default the packaged file.
    rolled : bool, optional
        The wire was rolled 180 deg (wins over the recipe's ``[plan] rolled``).
    progress : callable, optional
        Called with one line per stage.
    mm_per_px_source : str
        Where ``mm_per_px`` came from, as path.json and the progress line say it (default
        ``"user"``; a recipe's ``[ingest] mm_per_px`` is ``"recipe"``).

    Returns
    -------
    RunResult

    Raises
    ------
    OutputWriteError
        OUT cannot be made, or one of its files cannot be written (checked before any work
        where it can be: a folder of a file's name, a parent that is a file, no permission;
        else when writing, after which none of the five files is left). Before any work too:
        OUT holds a file of one of the five names that no run wrote (a user's own plan.csv,
        which the run would replace or remove).
    CoastError
        The recipe or the mechanism (SettingsError, ParamsError: before any work, nothing
        written), or from a stage: FrameReadError (source), SettingsError (no pixel spacing),
        NoVesselFound (walls), PlanError (planner). After a NoVesselFound, OUT holds only
        overlay.png (the reason and what the wall stage found); after a later error, path.json
        and overlay.png (the walls, no plan). An earlier run's files there are removed, so
        that its plan cannot be taken for this run's.
    """
    say = progress or (lambda _m: None)
    rec = recipe if isinstance(recipe, Recipe) else load_recipe(recipe)
    # what runs is what plan.json records: the arguments (the command line's options) win
    # over the recipe's values, in the recipe recorded too (a --start, --mm-per-px or --rolled
    # that won was recorded as the recipe's value that lost)
    def floats(v):  # (numpy numbers too, as plain floats for plan.json)
        return None if v is None else tuple(float(x) for x in v)

    ingest = {k: v for k, v in (("roi", floats(roi)),
                                ("frame", None if frame is None else int(frame)),
                                ("start_px", floats(start_px)),
                                ("mm_per_px", None if mm_per_px is None else float(mm_per_px)))
              if v is not None}
    if ingest:
        rec = dataclasses.replace(rec, ingest=dataclasses.replace(rec.ingest, **ingest))
    if rolled is not None:
        rec = dataclasses.replace(rec, plan=dataclasses.replace(rec.plan, rolled=bool(rolled)))
    out = FsPath(out_dir)
    # what can be checked before any work: the output files' places and the mechanism
    check_output_paths([out / name for name in OUTPUT_FILES])
    foreign = _not_a_runs(out)
    if foreign:  # a run replaces its files, and removes them when it fails
        raise OutputWriteError(
            f"{out} holds {', '.join(foreign)}, which no coast run wrote; a run replaces (or, "
            "when it fails, removes) the files of those names: give another --out, or move "
            "them")
    mech, mech_file = _mechanism(mechanism if mechanism is not None else (rec.mechanism or None))
    made = [q for q in (out, *out.parents) if not q.exists()]  # the folders this run makes
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputWriteError(f"cannot make the folder {out}: {exc.strerror or exc}") from None
    try:
        return _run_into(rec, source, out, mm_per_px=mm_per_px,
                         mm_per_px_source=mm_per_px_source, say=say, mech=mech,
                         mech_file=mech_file)
    except BaseException:
        # a run that failed before writing anything leaves no empty folder of its own behind
        # (it writes all its files or none; the folder was one of them)
        for q in made:
            with contextlib.suppress(OSError):
                q.rmdir()  # only when empty
        raise


def _run_into(rec, source, out: FsPath, *, mm_per_px, mm_per_px_source, say, mech,
              mech_file) -> RunResult:
    """:func:`run_recipe` once its output folder exists (``rec`` holds the arguments that won
    over the recipe's values: the start, the ROI, the frame, ``rolled``)."""
    timings: dict[str, float] = {}
    if mm_per_px is None and rec.ingest.mm_per_px:
        mm_per_px, mm_per_px_source = rec.ingest.mm_per_px, "recipe"

    # ---- ingest + walls ---------------------------------------------------------------------
    # a run that fails leaves in OUT only what it made (overlay.png, and path.json when the
    # walls were read), not an earlier run's plan beside them
    try:
        frame, est = estimate_path(
            source,
            frame=rec.ingest.frame,
            start_px=tuple(rec.ingest.start_px) or None,
            mm_per_px=mm_per_px,
            mm_per_px_source=mm_per_px_source,
            roi=tuple(rec.ingest.roi) or None,
            settings=rec.walls,
            progress=say,
            timings=timings,
            failure_overlay=out / "overlay.png",
            spacing_hint="pass --mm-per-px or set [ingest] mm_per_px in the recipe",
        )
    except NoVesselFound:  # estimate_path wrote overlay.png (what the stage found)
        _remove_outputs(out, keep=("overlay.png",))
        raise
    mm = float(est.mm_per_px)
    try:
        return _plan_and_write(rec, frame, est, mm, out, timings, say, mech, mech_file)
    except OutputWriteError:  # none of this run's files was written: no earlier run's either
        _remove_outputs(out, keep=())
        raise
    except CoastError as exc:  # the walls were read, the plan not: show the walls
        _remove_outputs(out, keep=())
        _write_walls_only(frame, est, mm, out)
        err = type(exc)(f"{exc} (no plan written; the walls' path.json and overlay.png are "
                        f"in {out})")
        raise err from None


def _frame_title(frame) -> str:
    """The figures' name for a frame: its file's name and index."""
    return f"{FsPath(str(frame.source)).name} frame {frame.index}"


def _not_a_runs(out: FsPath) -> list[str]:
    """The files of :data:`OUTPUT_FILES` in ``out`` that no run wrote, by their content: a
    plan.csv with the plan's header, a plan.json that names this software, a path.json with
    the estimate's keys; of the PNG names, a file that is not a PNG at all. A user's own
    plan.csv there was removed by a run that failed (the files of an earlier run are, so that
    its plan cannot be taken for this one's) and replaced by one that did not. (A PNG is taken
    as a run's without its ``Software`` tag, :func:`~coast_vision.io.png_tagged`: a run of an
    earlier version that failed at the walls left only an untagged overlay.png, and its
    folder would be refused for it.)"""
    from .io import _PNG_SIGNATURE
    from .planner import CSV_COLUMNS

    present = [n for n in OUTPUT_FILES if (out / n).is_file()]
    csv_head = ",".join(CSV_COLUMNS[:4]) + ","

    def ours(name: str) -> bool:
        p = out / name
        try:
            if name == "plan.csv":
                with p.open(encoding="utf-8") as fh:
                    return fh.readline().startswith(csv_head)
            if name.endswith(".json"):
                d = json.loads(p.read_text(encoding="utf-8"))
                if name == "plan.json":
                    return isinstance(d, dict) and isinstance(d.get("software"), dict) \
                        and d["software"].get("name") == "coast-vision"
                return isinstance(d, dict) and {"a_mm", "delta_mm", "theta_deg", "walls"} <= set(d)
            with p.open("rb") as fh:  # a PNG (this package's say so; older ones do not)
                return fh.read(8) == _PNG_SIGNATURE
        except (OSError, ValueError):  # (UnicodeDecodeError is a ValueError)
            return False

    return [n for n in present if not ours(n)]


def _remove_outputs(out: FsPath, keep: tuple[str, ...]) -> None:
    """Remove the run files (:data:`OUTPUT_FILES`) an earlier run left in ``out``."""
    for name in OUTPUT_FILES:
        if name not in keep and not (out / name).is_dir():
            with contextlib.suppress(FileNotFoundError):
                (out / name).unlink()


def _mechanism(mechanism: str | os.PathLike | Any | None) -> tuple[Any, str | None]:
    """The Mechanism to plan with and its file (None for a Mechanism object given)."""
    from . import model

    if mechanism is None or isinstance(mechanism, str | os.PathLike):
        mech_file = str(mechanism) if mechanism is not None else str(model.default_mechanism_path())
        return model.load_mechanism(mechanism), mech_file
    return mechanism, None


def _path_json_bytes(frame, est, mm: float, planner_path: dict | None) -> bytes:
    """path.json: the wall stage's estimate, where it came from, and the planner's path."""
    return (json.dumps(_jsonable({
        **est.to_dict(), "mm_per_px": mm, "mm_per_px_source": frame.mm_per_px_source,
        "source": str(frame.source), "frame": frame.index, "planner_path": planner_path}),
        indent=2) + "\n").encode("utf-8")


def _overlay_zoom(frame, est):
    """The rectangle a run's overlay shows: with an ROI, it and a margin (as ``coast walls
    --overlay`` and the failure overlay show it), else None (the whole frame)."""
    if est.roi_px is None:
        return None
    from .plots.walls import zoom_box

    return zoom_box(est.roi_px, frame.image.shape)


def _png_bytes(image: np.ndarray) -> bytes:
    import cv2

    ok, buf = cv2.imencode(".png", image)
    if not ok:  # pragma: no cover - PNG always encodes
        raise OutputWriteError("OpenCV could not encode the overlay as PNG")
    return png_tagged(buf.tobytes())


def _write_walls_only(frame, est, mm: float, out: FsPath) -> None:
    """path.json (the estimate) and overlay.png (the walls) of a run whose plan failed."""
    from .plots.walls import render_overlay

    img = render_overlay(frame.image, est, title=_frame_title(frame),
                         zoom_px=_overlay_zoom(frame, est))
    write_outputs([(out / "path.json", _path_json_bytes(frame, est, mm, None)),
                   (out / "overlay.png", _png_bytes(img))])


def _plan_and_write(rec, frame, est, mm, out, timings, say, mech, mech_file):
    """The path, plan and write stages of :func:`run_recipe`: every file rendered first, then
    all five written (:func:`write_outputs`)."""
    from .planner import Path, Straight, plan_ftl, simulate_plan

    # ---- path --------------------------------------------------------------------------------
    t0 = time.perf_counter()
    if est.delta_mm < rec.path.min_radius_mm:
        raise PlanError(
            f"the wall stage measured a radius of {est.delta_mm:.2f} mm, below [path] "
            f"min_radius_mm = {rec.path.min_radius_mm:g} mm; check overlay.png / the ROI"
        )
    path = Path.from_estimate(est, source=f"walls on {frame.source} frame {frame.index}")
    if rec.path.exit_straight_mm > 0:
        path = Path(path.segments + (Straight(rec.path.exit_straight_mm),), source=path.source)
    timings["path"] = time.perf_counter() - t0

    # ---- plan --------------------------------------------------------------------------------
    t0 = time.perf_counter()
    plan = plan_ftl(path, mech, settings=rec.plan)  # (a rolled given: in rec.plan already)
    timings["plan"] = time.perf_counter() - t0
    say(
        f"plan: {plan.n} rows at {plan.settings.rate_hz:g} Hz, {plan.duration_s:.1f} s, "
        f"strategy {plan.meta['strategy']['name']}"
    )
    for note in [*plan_notes(est), *plan.meta.get("warnings", ())]:
        say(f"plan: warning: {note}")

    # ---- write -------------------------------------------------------------------------------
    t0 = time.perf_counter()
    files_out = {name: str(out / name) for name in OUTPUT_FILES}
    sims = {b: simulate_plan(plan, body=b) for b in ("conforming", "free")}
    overlay = _render_overlay(frame, est, plan, sims, _start_direction(est), mm)
    inputs = {
        "source": {
            "file": str(frame.source),
            "frame": frame.index,
            "sha256": _sha256_or_none(frame.source),
        },
        "recipe": {
            "name": rec.name,
            "file": rec.file,
            "sha256": _sha256_or_none(rec.file),
            "settings": rec.to_dict(),
        },
        "mechanism": {"file": mech_file, "sha256": _sha256_or_none(mech_file)},
        "start_px": list(est.start_px) if est.start_px is not None else None,
        "mm_per_px": mm,
        "mm_per_px_source": frame.mm_per_px_source,
        "path_estimate": estimate_record(est),
    }
    plan_files = render_plan_files(
        plan, files_out["plan.csv"], files_out["plan.json"], inputs=inputs,
        counts=rec.export.counts, plot_file=files_out["plan.png"], sims=sims,
        title=f"{rec.name}: {_frame_title(frame)} -> {plan.n} rows, {plan.duration_s:.1f} s")
    write_outputs([(files_out["path.json"], _path_json_bytes(frame, est, mm, path.to_dict())),
                   (files_out["overlay.png"], _png_bytes(overlay)), *plan_files])
    timings["write"] = time.perf_counter() - t0
    return RunResult(
        out_dir=str(out), files=files_out, estimate=est, plan=plan, mm_per_px=mm, timings_s=timings
    )


def _render_overlay(frame, est, plan, sims, direction, mm) -> np.ndarray:
    """The walls stage's overlay (frame, edges, walls, fits, a/delta/theta; with an ROI,
    zoomed on it as ``coast walls --overlay`` is) with the planned centreline and the
    predicted tip trajectories drawn on it."""
    from .plots.planner import draw_plan_on_frame
    from .plots.walls import render_overlay

    zoom = _overlay_zoom(frame, est)
    base = render_overlay(frame.image, est, title=_frame_title(frame), zoom_px=zoom)
    x0, y0, x1, _ = zoom if zoom is not None else (0, 0, frame.width, frame.height)
    return draw_plan_on_frame(
        base,
        plan,
        start_px=est.start_px,
        direction=direction,
        mm_per_px=mm,
        sims=sims,
        px_scale=base.shape[1] / (x1 - x0),
        origin_px=(x0, y0),
    )


def _jsonable(obj: Any) -> Any:
    from .planner import _jsonable as j

    return j(obj)


# --------------------------------------------------------------------------------------------
# Demo
# --------------------------------------------------------------------------------------------


#: Where the demo's pixel spacing comes from (path.json's ``mm_per_px_source``).
DEMO_SPACING_SOURCE = "sample truth"


def demo_inputs() -> tuple[FsPath, tuple[float, float], float]:
    """The bundled sample of the seed's path: (frame, start_px, mm_per_px) from its truth JSON.

    Raises
    ------
    FrameReadError
        The sample is missing from the installation.
    """
    from .sample_images import sample_path

    png = sample_path("carm", "seed_path.png")
    js = sample_path("carm", "seed_path.json")
    if not png.is_file() or not js.is_file():
        raise FrameReadError(
            f"the bundled sample {png} (and its .json) is missing; reinstall coast-vision "
            "(pip install .) from a complete source tree"
        )
    truth = json.loads(js.read_text(encoding="utf-8"))
    try:
        start = tuple(float(v) for v in truth["start_px"])
        mm = float(truth["mm_per_px"])
    except (KeyError, TypeError, ValueError) as exc:
        raise FrameReadError(f"{js}: needs start_px [x, y] and mm_per_px ({exc})") from exc
    return png, (start[0], start[1]), mm


def run_demo(
    out_dir: str | os.PathLike = "demo_out", *, progress: Callable[[str], None] | None = None
) -> RunResult:
    """Run ``aorta_to_plan`` on the bundled sample of the seed's path (start and mm/px from its
    truth JSON) and write the five output files to ``out_dir``."""
    png, start, mm = demo_inputs()
    return run_recipe(
        "aorta_to_plan", png, out_dir, start_px=start, mm_per_px=mm, progress=progress,
        mm_per_px_source=DEMO_SPACING_SOURCE,
    )
