"""Follow-the-leader (FTL) planning: a path {straights, arcs} to a timed X_t / X_b / X_d plan.

The COAST guidewire has three axes (seed, section II): ``X_t`` the tendon stroke, ``X_b`` the
bending-segment length (how far the internal tube is retracted behind the tip) and ``X_d`` the
guidewire displacement (how much wire the spool has fed). This module turns a :class:`Path` into
a :class:`Plan` of rows ``t_s, x_t_mm, x_b_mm, x_d_mm, kappa_target_per_m, phase`` that respect
every axis limit of the mechanism file, and predicts where the tip goes (:func:`simulate_plan`).

Frames and signs
----------------
A path lives in its own millimetre frame: it starts at the origin heading along +x, and +y is to
the *left* of the direction of travel (a left turn is counter-clockwise, signed curvature > 0).
"left" / "right" are screen turns seen along the direction of travel, as in :mod:`walls`. To
draw the path on a frame (pixels ``(x, y)``, y down, origin at the top-left pixel centre), a
point ``(x, y)`` maps to ``start_px + (x * d + y * n) / mm_per_px`` where ``d`` is the unit
direction of travel on screen and ``n = (d_y, -d_x)`` is its left side on screen
(:func:`path_to_pixels`).

The wire bends only toward its notch side (mechanism file, ``[orientation] notch_side``). An arc
turning the other way raises :class:`~coast_vision.errors.PlanError` telling the user to roll the
wire 180 deg about its axis and plan with ``rolled=True`` (CLI ``--rolled``), which flips the
notch side for the whole plan. COAST has no roll axis, so one plan cannot contain bends both ways.

Follow-the-leader kinematics
----------------------------
``s`` is the arc length of the target tip position along the path, ``s = X_d - X_d0`` with
``X_d0`` the displacement at which the tip sits at the path's start (``x_d_start_mm``)::

      straight a                       arc, radius delta (kappa = 1/delta)
    o=====================o- - - - -.
    start             arc start      ` .   <- bending segment: length X_b = s_arc,
     X_b = 0, X_t = 0 (slack)              `.   curvature 1/delta,
                                             \\  X_t = tendon_stroke(1/delta, X_b, X_d)
                                              o tip (s = a + s_arc)
    ======= non-bending segment (internal tube inside): rigid, straight in free space

* ``straight``: X_d advances, ``X_b = 0`` and ``X_t = 0``. X_t = 0 is the slack value; with the
  packaged model (kappa_pc = 0) it equals ``tendon_stroke(0, 0, X_d) = 0``. A pre-curved tip
  (kappa_pc > 0) is not straightened: a tendon cannot push.
* ``tension``: at an arc's start, X_b and X_d hold while X_t goes to
  ``tendon_stroke(1/delta, 0, X_d)``. The elastic (tendon-stretch) term of the model does not
  depend on X_b, so the stroke is not zero even for a zero-length bending segment.
* ``arc``: X_d and X_b advance together (``X_b = s_arc``, so the internal tube's end stays at the
  arc's start) and every row has ``X_t = tendon_stroke(1/delta, X_b, X_d)`` evaluated at that
  row's X_b and X_d: the spool friction changes as the wire unwinds.
* ``arc_hold`` (strategy ``"hold"``, the default): an arc longer than the longest bending segment
  (``min(limits.x_b.max_mm, notched_length_mm)``, 75 mm; the seed's path has 112.7 mm of arc)
  keeps X_b at that limit and the curvature at 1/delta while X_d advances. In a vessel (the
  "conforming" body) the tip stays on the centreline; in free space the rigid part pushes along
  the insertion axis and the tip leaves the path. The plan's meta reports both predictions.
  Strategy ``"track_free"`` instead keeps the *free-space* tip on the centreline as far as
  free-space kinematics allow (phase ``arc_track``): X_b stays at its limit ``L_b`` and, for each
  arc length past it, the curvature ``k`` and X_d solve ``(1 - cos(k L_b)) / k = y_P`` and
  ``X_d - X_d0 - L_b + sin(k L_b) / k = x_P`` for the centreline point ``P`` (arc frame); the tip
  heading then lags the path's (reported), the curvature target exceeds 1/delta, and in a
  vessel the tip would be pushed off (reported). It needs the long arc to be the path's first
  arc and last segment (the seed's {a, delta, theta}) and a centreline within the segment's
  lateral reach ``(1 - cos 2.331) L_b / 2.331`` (54 mm for 75 mm). Strategy ``"error"`` raises
  PlanError instead.
* ``straighten`` / ``release``: on leaving an arc for a straight (or another arc) X_d holds while
  X_b shortens to 0 at the same curvature (the tip stays put in a vessel), then X_t returns to
  slack (or to the next arc's tension). A path built from {a, delta, theta} ends where the arc
  ends, with the tip bent.

Timing
------
Each phase is one move ``u -> (X_t(u), X_b(u), X_d(u))`` from rest to rest along a progress
variable ``u`` (mm of arc, or a 0..1 fraction for point-to-point moves). ``u(t)`` is a
trapezoidal profile whose speed and acceleration are the largest that keep every axis within its
``v_max`` and ``a_max`` (``|X'| u'' + |X''| u'^2 <= a_max``), so the slowest axis sets the move's
time; durations are rounded up to whole rows of ``1 / rate_hz`` so that every phase boundary is
a row. Rows are then checked by finite differences; a move that exceeds a limit is slowed and
re-timed. Ranges (``min_mm``..``max_mm`` of every axis) are never clipped: a row out of range
raises PlanError naming the axis, the arc length and time, and by how much.

Forward kinematics (:func:`simulate_plan`)
-----------------------------------------
The curvature of the bending segment comes from the commanded X_t through
``model.curvature(X_t, X_b, X_d)``, so the plan and the model are checked against each other.
``body="free"``: the wire behind the bending segment is straight along the insertion axis (the
path's start heading), ``tip = (X_d - X_d0 - X_b, 0) + arc(X_b, kappa)``. ``body="conforming"``:
the wire behind the bending segment lies on the path's centreline up to arc length
``X_d - X_d0 - X_b``, and the bending segment leaves it tangentially. Deviation is the distance
from the tip to the nearest point of the path; heading error is the tip heading minus the path
heading there.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import hashlib
import io
import json
import math
import numbers
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path as FsPath
from typing import Any, ClassVar

import numpy as np

from .errors import PlanError, SettingsError, StartPointError
from .io import write_json_atomic, write_text_atomic
from .settings import loads_toml, settings_from_mapping, unknown_names

__all__ = [
    "Straight",
    "Arc",
    "Path",
    "PlanSettings",
    "Plan",
    "TipSimulation",
    "STRATEGIES",
    "PHASES",
    "CSV_COLUMNS",
    "COUNT_COLUMNS",
    "plan_ftl",
    "simulate_plan",
    "load_path",
    "file_sha256",
    "path_to_pixels",
]

AXES = ("x_t", "x_b", "x_d")
STRATEGIES = ("hold", "track_free", "error")
PHASES = ("straight", "tension", "arc", "arc_hold", "arc_track", "straighten", "release")
CSV_COLUMNS = ("t_s", "x_t_mm", "x_b_mm", "x_d_mm", "kappa_target_per_m", "phase")
COUNT_COLUMNS = ("x_t_counts", "x_b_counts", "x_d_counts")

STRATEGY_TEXT = {
    "hold": (
        "arc longer than the longest bending segment: X_b held at its limit and the curvature at "
        "1/delta while X_d advances (the tip stays on the centreline when the wire conforms to "
        "the vessel; in free space it leaves the path, see predicted.free)"
    ),
    "track_free": (
        "arc longer than the longest bending segment: X_b held at its limit while the curvature "
        "(above 1/delta) and X_d are chosen so that the free-space tip stays on the centreline "
        "(its heading lags, see predicted.free.max_heading_error_deg; in a vessel the tip is "
        "pushed off, see predicted.conforming); only for a path whose last segment is its first "
        "arc, as the seed's {a, delta, theta}"
    ),
    "error": "an arc longer than the longest bending segment raises PlanError",
}

#: largest PlanSettings.max_step_mm
_MAX_STEP_MM = 10.0

#: u = k L_b at which the lateral reach (1 - cos u) / k of a bending segment of length L_b peaks
_U_REACH_MAX = 2.3311223704144226


# --------------------------------------------------------------------------------------------
# Paths
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Straight:
    """A straight segment of ``length_mm`` (>= 0)."""

    length_mm: float
    kind: ClassVar[str] = "straight"

    def __post_init__(self) -> None:
        if not (_is_number(self.length_mm) and self.length_mm >= 0):
            raise PlanError(
                f"a straight segment needs length_mm >= 0 (a finite number), got {self.length_mm!r}"
            )

    @property
    def curvature_per_mm(self) -> float:
        """Signed curvature (0)."""
        return 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"type": "straight", "length_mm": float(self.length_mm)}


@dataclass(frozen=True)
class Arc:
    """A circular arc of ``radius_mm`` turning ``angle_deg`` to the ``turn`` side.

    ``turn`` is "left" or "right" as seen on screen along the direction of travel.
    """

    radius_mm: float
    angle_deg: float
    turn: str
    kind: ClassVar[str] = "arc"

    def __post_init__(self) -> None:
        if not (_is_number(self.radius_mm) and self.radius_mm > 0):
            raise PlanError(
                f"an arc needs radius_mm > 0 (a finite number), got {self.radius_mm!r}"
            )
        if not (_is_number(self.angle_deg) and 0 < self.angle_deg < 360):
            raise PlanError(
                f"an arc needs 0 < angle_deg < 360 (a finite number), got {self.angle_deg!r}"
            )
        if self.turn not in ("left", "right"):
            raise PlanError(f"an arc's turn must be 'left' or 'right', got {self.turn!r}")

    @property
    def length_mm(self) -> float:
        """Arc length in mm."""
        return self.radius_mm * math.radians(self.angle_deg)

    @property
    def kappa_per_m(self) -> float:
        """Unsigned curvature 1/radius in 1/m."""
        return 1000.0 / self.radius_mm

    @property
    def curvature_per_mm(self) -> float:
        """Signed curvature in 1/mm in the path frame (left > 0)."""
        return (1.0 if self.turn == "left" else -1.0) / self.radius_mm

    def to_dict(self) -> dict[str, Any]:
        return {
            "type": "arc",
            "radius_mm": float(self.radius_mm),
            "angle_deg": float(self.angle_deg),
            "turn": self.turn,
            "length_mm": float(self.length_mm),
        }


Segment = Straight | Arc


def _is_number(value: Any) -> bool:
    """Whether ``value`` is a finite real number (not a bool, a text or None: those were a
    TypeError, and a NaN straight was planned as no straight)."""
    return (isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)
            and math.isfinite(value))


def _arc_end(x, y, h, k, length):
    """Pose after a constant-curvature piece (signed curvature ``k``, 1/mm) of ``length`` mm."""
    half = 0.5 * k * length
    chord = length * np.sinc(half / np.pi)  # = 2 sin(half) / k, stable as k -> 0
    return x + chord * np.cos(h + half), y + chord * np.sin(h + half), h + 2.0 * half


@dataclass(frozen=True)
class Path:
    """A planar path: segments in order, starting at the origin heading along +x (mm frame).

    Build one with :meth:`from_params` ({a, delta, theta, turn}), :meth:`from_estimate` (a walls
    ``PathEstimate``), :meth:`from_mapping` or :func:`load_path` (a TOML or JSON path file).
    """

    segments: tuple[Segment, ...]
    source: str = ""

    def __post_init__(self) -> None:
        segs = tuple(self.segments)
        if not segs:
            raise PlanError("a path needs at least one segment")
        for s in segs:
            if not isinstance(s, Straight | Arc):
                raise PlanError(f"a path segment must be Straight or Arc, got {type(s).__name__}")
        object.__setattr__(self, "segments", segs)
        if self.length_mm <= 0:
            raise PlanError("a path must have a positive length")

    # ---- constructors -----------------------------------------------------------------------
    @classmethod
    def from_params(
        cls, a_mm: float, delta_mm: float, theta_deg: float, turn: str, *, source: str = ""
    ) -> Path:
        """The seed's path: a straight of ``a_mm`` then an arc of radius ``delta_mm`` turning
        ``theta_deg`` to ``turn``. The path ends where the arc ends."""
        segs: list[Segment] = []
        if not (_is_number(a_mm) and a_mm >= 0):  # a NaN once dropped the straight
            raise PlanError(f"a_mm: a (straight length) must be a finite number >= 0 mm, "
                            f"got {a_mm!r}")
        if not (_is_number(delta_mm) and delta_mm > 0):
            raise PlanError(f"delta_mm: delta (arc radius) must be a finite number > 0 mm, "
                            f"got {delta_mm!r}")
        if not (_is_number(theta_deg) and 0 < theta_deg < 360):
            raise PlanError(f"theta_deg: theta (arc angle) must be a finite number in (0, 360) "
                            f"deg, got {theta_deg!r}")
        if turn not in ("left", "right"):
            raise PlanError(f"turn must be 'left' or 'right', got {turn!r}")
        if a_mm > 0:
            segs.append(Straight(float(a_mm)))
        segs.append(Arc(float(delta_mm), float(theta_deg), str(turn)))
        return cls(tuple(segs), source=source)

    @classmethod
    def from_estimate(cls, estimate: Any, *, source: str = "walls") -> Path:
        """From a :class:`coast_vision.walls.PathEstimate` (its a_mm, delta_mm, theta_deg, turn)."""
        return cls.from_params(
            estimate.a_mm, estimate.delta_mm, estimate.theta_deg, estimate.turn, source=source
        )

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], *, where: str = "path") -> Path:
        """From a mapping: ``{"segments": [{"type": "straight", "length_mm": ..}, {"type": "arc",
        "radius_mm": .., "angle_deg": .., "turn": ..}, ...]}`` (TOML: ``[[segment]]`` tables), or
        ``{a_mm, delta_mm, theta_deg, turn}`` (e.g. the path.json that ``coast walls --json`` or
        ``coast run`` writes: of ``coast run``'s, its ``planner_path``, the path it planned; the
        other keys those write are accepted and not read, as are
        ``length_mm``, ``frame`` and ``source`` beside ``segments``, which :meth:`to_dict`
        writes).

        Raises
        ------
        SettingsError
            Unknown keys (with the known key each is close to), a missing key, a value that is
            not a finite number (a text, NaN, inf; the message names the key), or a segment of
            unknown type.
        PlanError
            A segment with impossible geometry (radius <= 0, ...).
        """
        if not isinstance(data, Mapping):
            raise SettingsError(f"{where}: expected a table/object, got {type(data).__name__}")
        seg_list = data.get("segments", data.get("segment"))
        if seg_list is None:
            _check_top_keys(data, _PARAMS_KEYS | _ESTIMATE_KEYS, where)
            planned = data.get("planner_path")
            if isinstance(planned, Mapping) and "segments" in planned:
                # coast run's path.json: the path it planned (a recipe's [path] may add an
                # exit straight, which a, delta and theta alone left out)
                return cls.from_mapping(planned, where=f"{where} planner_path")
            need = ("a_mm", "delta_mm", "theta_deg", "turn")
            missing = [k for k in need if k not in data]
            if missing:
                raise SettingsError(
                    f"{where}: no 'segments' list and missing {', '.join(missing)}; give either "
                    "[[segment]] tables or a_mm, delta_mm, theta_deg and turn"
                )
            return cls.from_params(
                _number(data, "a_mm", where),
                _number(data, "delta_mm", where),
                _number(data, "theta_deg", where),
                str(data["turn"]),
                source=where,
            )
        _check_top_keys(data, _SEGMENTS_KEYS, where)
        if not isinstance(seg_list, list | tuple) or not seg_list:
            raise SettingsError(f"{where}: 'segments' must be a non-empty list")
        segs: list[Segment] = []
        for i, item in enumerate(seg_list, 1):
            if not isinstance(item, Mapping):
                raise SettingsError(f"{where}: segment {i} must be a table, got {item!r}")
            kind = item.get("type")
            keys = set(item) - {"type"}
            at = f"{where}: segment {i} ({kind})"
            try:
                if kind == "straight":
                    allowed = {"length_mm"}
                    _check_keys(keys, allowed, at)
                    segs.append(Straight(_number(item, "length_mm", at)))
                elif kind == "arc":
                    allowed = {"radius_mm", "angle_deg", "turn", "length_mm"}
                    _check_keys(keys, allowed, at)
                    arc = Arc(_number(item, "radius_mm", at), _number(item, "angle_deg", at),
                              str(item["turn"]))
                    if "length_mm" in item and not math.isclose(
                        _number(item, "length_mm", at), arc.length_mm, rel_tol=1e-6, abs_tol=1e-6
                    ):
                        raise SettingsError(
                            f"{where}: segment {i} (arc) has length_mm = {item['length_mm']} but "
                            f"radius_mm * angle = {arc.length_mm:.6g} mm; drop length_mm or fix it"
                        )
                    segs.append(arc)
                else:
                    raise SettingsError(
                        f"{where}: segment {i} has type {kind!r}; use 'straight' or 'arc'"
                    )
            except KeyError as exc:
                raise SettingsError(f"{where}: segment {i} ({kind}) is missing {exc}") from exc
            except (TypeError, ValueError) as exc:
                raise SettingsError(f"{where}: segment {i} has a bad value: {exc}") from exc
            except PlanError as exc:
                raise PlanError(f"{where}: segment {i}: {exc}") from exc
        return cls(tuple(segs), source=where)

    # ---- geometry ---------------------------------------------------------------------------
    @property
    def length_mm(self) -> float:
        """Total arc length in mm."""
        return float(sum(s.length_mm for s in self.segments))

    @property
    def arcs(self) -> tuple[Arc, ...]:
        return tuple(s for s in self.segments if isinstance(s, Arc))

    def _starts(self) -> list[tuple[float, float, float, float]]:
        """(s0, x0, y0, h0) at the start of every segment."""
        out = []
        s, x, y, h = 0.0, 0.0, 0.0, 0.0
        for seg in self.segments:
            out.append((s, x, y, h))
            x, y, h = (float(v) for v in _arc_end(x, y, h, seg.curvature_per_mm, seg.length_mm))
            s += seg.length_mm
        out.append((s, x, y, h))
        return out

    def sample(self, s_mm: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pose at arc length ``s_mm`` (vectorised): ``(x_mm, y_mm, heading_rad)``.

        Outside ``[0, length_mm]`` the path is extended straight along its end headings.
        """
        s = np.asarray(s_mm, dtype=float)
        x = np.zeros_like(s)
        y = np.zeros_like(s)
        h = np.zeros_like(s)
        starts = self._starts()
        # before the start: straight back along +x
        m = s < 0
        x[m], y[m], h[m] = s[m], 0.0, 0.0
        for seg, (s0, x0, y0, h0) in zip(self.segments, starts[:-1], strict=True):
            m = (s >= s0) & (s <= s0 + seg.length_mm)
            if m.any():
                x[m], y[m], h[m] = _arc_end(x0, y0, h0, seg.curvature_per_mm, s[m] - s0)
        s_end, xe, ye, he = starts[-1]
        m = s > s_end
        if m.any():
            x[m], y[m], h[m] = _arc_end(xe, ye, he, 0.0, s[m] - s_end)
        return x, y, h

    def nearest(self, x_mm: Any, y_mm: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nearest point of the path to points ``(x_mm, y_mm)`` (vectorised).

        Returns
        -------
        distance_mm, s_mm, heading_rad : ndarray
            Distance to the path, arc length and path heading at the nearest point.
        """
        px = np.asarray(x_mm, dtype=float)
        py = np.asarray(y_mm, dtype=float)
        best_d = np.full(px.shape, np.inf)
        best_s = np.zeros(px.shape)
        for seg, (s0, x0, y0, h0) in zip(self.segments, self._starts()[:-1], strict=True):
            L = seg.length_mm
            if isinstance(seg, Straight):
                t = np.clip((px - x0) * math.cos(h0) + (py - y0) * math.sin(h0), 0.0, L)
                cand = [t]
            else:
                k = seg.curvature_per_mm
                r = 1.0 / abs(k)
                sgn = 1.0 if k > 0 else -1.0
                cx, cy = x0 - sgn * r * math.sin(h0), y0 + sgn * r * math.cos(h0)
                r0x, r0y = x0 - cx, y0 - cy
                vx, vy = px - cx, py - cy
                # the point's angle about the centre from the arc's start, in the turn's sense,
                # in [0, 2 pi); an arc of more than a full turn passes it once a turn. (Taken in
                # (-pi, pi] and clipped to the arc, a point past 180 deg along it snapped to
                # the arc's start: a tip on a 200 deg path read 17 mm off it)
                ang = np.mod(np.arctan2(r0x * vy - r0y * vx, r0x * vx + r0y * vy) * sgn,
                             2.0 * math.pi)
                phi = L / r
                cand = [np.zeros_like(px), np.full(px.shape, L)]
                cand += [np.clip(ang + 2.0 * math.pi * turn, 0.0, phi) * r
                         for turn in range(int(phi // (2.0 * math.pi)) + 1)]
            for t in cand:
                qx, qy, _ = _arc_end(x0, y0, h0, seg.curvature_per_mm, t)
                d = np.hypot(px - qx, py - qy)
                better = d < best_d
                best_d = np.where(better, d, best_d)
                best_s = np.where(better, s0 + t, best_s)
        _, _, hh = self.sample(best_s)
        return best_d, best_s, hh

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "segments": [s.to_dict() for s in self.segments],
            "length_mm": self.length_mm,
            "frame": "mm; start at origin heading +x; +y to the left of travel",
        }
        if self.source:
            out["source"] = self.source
        return out


def _number(data: Mapping[str, Any], key: str, where: str) -> float:
    """``data[key]`` as a finite float (a number, or a text that reads as one, as before).

    Raises
    ------
    KeyError
        ``key`` is missing.
    SettingsError
        A text that is not a number, a bool, a list, or NaN / inf, naming ``key`` and ``where``
        (a NaN straight length was planned as no straight; ``"forty"`` was a traceback).
    """
    value = data[key]
    v = value
    if isinstance(value, str):
        with contextlib.suppress(ValueError):
            v = float(value)
    if not _is_number(v):
        raise SettingsError(f"{where}: {key} must be a finite number, got {value!r}")
    return float(v)


#: top-level keys of a segments path file: what Path.to_dict writes (a plan's sidecar "path")
_SEGMENTS_KEYS = frozenset({"segments", "segment", "length_mm", "frame", "source"})
#: top-level keys of an {a, delta, theta} path file
_PARAMS_KEYS = frozenset({"a_mm", "delta_mm", "theta_deg", "turn"})
#: the other keys of the path files coast writes, read by nothing here: walls.PathEstimate.to_dict
#: (coast walls --json), the frame's source, index and spacing source (walls --json and coast run's
#: path.json, pipeline._path_json_bytes) and the planner's path (path.json)
_ESTIMATE_KEYS = frozenset({
    "start_px", "mm_per_px", "a_std_mm", "delta_std_mm", "theta_std_deg", "walls",
    "start_source", "tangent_px", "center_px", "heading_deg", "width_mm", "exit_seen",
    "entry_guessed", "blur_sigma_px", "roi_px", "vessel_fraction", "bend_cut", "downsample",
    "source", "frame", "mm_per_px_source", "planner_path",
})


def _check_top_keys(data: Mapping[str, Any], allowed: frozenset, where: str) -> None:
    """Refuse top-level keys of a path file that nothing reads (a typo such as ``theta_rad``
    was ignored), each with the known key it is close to.

    Raises
    ------
    SettingsError
        Naming the unknown keys, the close spellings and the form's keys.
    """
    unknown = sorted(str(k) for k in data if k not in allowed)
    if unknown:
        raise SettingsError(
            f"{where}: unknown key(s) {unknown_names(unknown, sorted(allowed))}; a path file "
            "gives either segments (TOML: [[segment]] tables) or a_mm, delta_mm, theta_deg and "
            "turn (beside the other keys coast walls --json and coast run write), not both"
        )


def _check_keys(keys: set, allowed: set, where: str) -> None:
    unknown = sorted(keys - allowed)
    if unknown:
        raise SettingsError(
            f"{where}: unknown key(s) {', '.join(unknown)}; "
            f"valid keys are {', '.join(sorted(allowed))}"
        )


def load_path(file: str | os.PathLike) -> Path:
    """Read a path file (``.toml`` or ``.json``); see :meth:`Path.from_mapping` for the format.

    Raises
    ------
    SettingsError
        Missing or unreadable file, not UTF-8 text (a frame given as a path file), bad syntax,
        unknown keys, a value that is not a finite number.
    """
    p = FsPath(file)
    try:  # read here first: a frame given as a path file is said so, for either form
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        raise SettingsError(f"{p}: no such path file") from exc
    except UnicodeDecodeError as exc:
        raise SettingsError(
            f"{p}: not a text file (UTF-8); a path file is .toml with [[segment]] tables or "
            ".json (for a frame, use --from-image)") from exc
    except OSError as exc:
        raise SettingsError(f"{p}: cannot read the path file ({exc.strerror or exc})") from exc
    if p.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise SettingsError(f"{p}: not valid JSON ({exc})") from exc
    else:
        data = loads_toml(text, where=str(p))
    return Path.from_mapping(data, where=str(p))


def path_to_pixels(
    x_mm: Any, y_mm: Any, *, start_px: Sequence[float], direction: Sequence[float], mm_per_px: float
) -> np.ndarray:
    """Map path-frame points (mm) to image pixels ``(x, y)`` (y down, origin at the top-left
    pixel centre).

    Parameters
    ----------
    x_mm, y_mm : array_like
        Points in the path frame, of one shape.
    start_px : (x, y)
        The path's start on the frame, in pixels.
    direction : (dx, dy)
        The direction of travel at the start, in pixel axes (any nonzero length).
    mm_per_px : float
        Pixel spacing, > 0.

    Returns
    -------
    ndarray
        Pixels, shape ``x_mm.shape + (2,)``.

    Raises
    ------
    StartPointError
        ``start_px`` is not two finite numbers.
    SettingsError
        ``direction`` is not two finite numbers or is zero, ``mm_per_px`` is not a finite
        number > 0 (a negative spacing mirrored the path, 0 gave inf), or ``x_mm`` and ``y_mm``
        differ in shape or hold a NaN / inf (each was a NaN result or a numpy error).
    """
    start = _finite_pair(start_px, "start_px", StartPointError)
    d = _finite_pair(direction, "direction", SettingsError)
    norm = float(np.hypot(d[0], d[1]))
    if not (norm > 0 and math.isfinite(norm)):
        raise SettingsError(
            f"direction must be a nonzero (dx, dy) in pixels, got {tuple(d.tolist())}; give the "
            "direction of travel at the path's start, e.g. (1, 0) for to the right"
        )
    if not _is_number(mm_per_px) or mm_per_px <= 0:
        raise SettingsError(f"mm_per_px must be a finite number > 0, got {mm_per_px!r}")
    d = d / norm
    n = np.array([d[1], -d[0]])  # left of travel on screen (y down)
    x = np.asarray(x_mm, float)
    y = np.asarray(y_mm, float)
    if x.shape != y.shape:
        raise SettingsError(f"x_mm and y_mm must have one shape, got {x.shape} and {y.shape}")
    if not (np.isfinite(x).all() and np.isfinite(y).all()):
        bad = np.flatnonzero(~(np.isfinite(x) & np.isfinite(y)))
        raise SettingsError(
            f"x_mm, y_mm must be finite; point {int(bad[0])} (of {x.size}) is "
            f"({float(x.flat[bad[0]])!r}, {float(y.flat[bad[0]])!r})"
        )
    pts = np.stack([x, y], axis=-1)
    return start + (pts[..., :1] * d + pts[..., 1:] * n) / float(mm_per_px)


def _finite_pair(value: Any, name: str, error: type[Exception]) -> np.ndarray:
    """``value`` as a float array of two finite numbers, else ``error`` naming ``name``."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        arr = np.array([])
    if arr.shape != (2,) or not np.isfinite(arr).all():
        raise error(f"{name} must be two finite numbers (x, y) in pixels, got {value!r}")
    return arr


# --------------------------------------------------------------------------------------------
# Settings and results
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PlanSettings:
    """Settings of :func:`plan_ftl` (the ``[plan]`` table of a recipe).

    Attributes
    ----------
    rate_hz : float
        Rows per second of the emitted plan.
    x_d_start_mm : float
        Guidewire displacement X_d at which the tip sits at the path's start.
    strategy : {"hold", "track_free", "error"}
        What to do with an arc longer than the longest bending segment (see module docs).
    rolled : bool
        The wire has been rolled 180 deg: it bends toward the side opposite the mechanism file's
        notch_side.
    max_step_mm : float
        Arc-length step used to estimate the derivatives of a curved move (timing only).
    """

    rate_hz: float = 20.0
    x_d_start_mm: float = 0.0
    strategy: str = "hold"
    rolled: bool = False
    max_step_mm: float = 0.25

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_hz) and 0 < self.rate_hz <= 10000):
            raise SettingsError(f"rate_hz must be in (0, 10000], got {self.rate_hz!r}")
        if self.strategy not in STRATEGIES:
            raise SettingsError(
                f"strategy must be one of {', '.join(STRATEGIES)}, got {self.strategy!r}"
            )
        if not math.isfinite(self.x_d_start_mm):
            raise SettingsError("x_d_start_mm must be finite")
        if not (0 < self.max_step_mm <= _MAX_STEP_MM):
            raise SettingsError(
                f"max_step_mm must be in (0, {_MAX_STEP_MM:g}], got {self.max_step_mm!r}"
            )
        if not isinstance(self.rolled, bool | np.bool_):
            # ("yes", "false" and 1 were taken by truth value: "false" planned a rolled wire)
            raise SettingsError(f"rolled must be True or False, got {self.rolled!r}")


@dataclass(frozen=True, eq=False)
class TipSimulation:
    """Tip trajectory of a plan under one body model (path frame, mm; see module docs)."""

    body: str
    t_s: np.ndarray
    tip_x_mm: np.ndarray
    tip_y_mm: np.ndarray
    tip_heading_deg: np.ndarray
    kappa_per_m: np.ndarray
    deviation_mm: np.ndarray
    heading_error_deg: np.ndarray
    phase: np.ndarray

    @property
    def max_deviation_mm(self) -> float:
        return float(np.max(self.deviation_mm))

    @property
    def rms_deviation_mm(self) -> float:
        return float(np.sqrt(np.mean(self.deviation_mm**2)))

    @property
    def max_heading_error_deg(self) -> float:
        return float(np.max(np.abs(self.heading_error_deg)))

    @property
    def final_deviation_mm(self) -> float:
        return float(self.deviation_mm[-1])

    def to_dict(self) -> dict[str, Any]:
        per_phase = {}
        for ph in PHASES:
            m = self.phase == ph
            if m.any():
                per_phase[ph] = {
                    "max_deviation_mm": float(self.deviation_mm[m].max()),
                    "max_heading_error_deg": float(np.abs(self.heading_error_deg[m]).max()),
                }
        return {
            "body": self.body,
            "max_deviation_mm": self.max_deviation_mm,
            "rms_deviation_mm": self.rms_deviation_mm,
            "max_heading_error_deg": self.max_heading_error_deg,
            "final_deviation_mm": self.final_deviation_mm,
            "final_heading_error_deg": float(self.heading_error_deg[-1]),
            "final_tip_mm": [float(self.tip_x_mm[-1]), float(self.tip_y_mm[-1])],
            "per_phase": per_phase,
        }


@dataclass(frozen=True, eq=False)
class Plan:
    """A timed FTL plan: one row per command at ``settings.rate_hz``.

    Attributes
    ----------
    t_s, x_t_mm, x_b_mm, x_d_mm, kappa_target_per_m : ndarray
        Row values; ``t_s`` strictly increasing from 0.
    phase : ndarray of str
        One of :data:`PHASES` per row.
    path : Path
    mechanism : coast_vision.model.Mechanism
    settings : PlanSettings
    meta : dict
        ``warnings`` (what the model does not vouch for), ``strategy``, ``bend_side``,
        ``x_t_on_straights``, ``predicted`` (deviations under both body models) and ``moves``
        (phase, times, target curvature). The limits' usage is :meth:`limit_usage` (the
        sidecar's ``summary``).
    """

    t_s: np.ndarray
    x_t_mm: np.ndarray
    x_b_mm: np.ndarray
    x_d_mm: np.ndarray
    kappa_target_per_m: np.ndarray
    phase: np.ndarray
    path: Path
    mechanism: Any
    settings: PlanSettings
    meta: dict = field(default_factory=dict)
    s_mm: np.ndarray | None = None

    @property
    def n(self) -> int:
        return int(self.t_s.size)

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    def __repr__(self) -> str:
        return (
            f"Plan({self.n} rows, {self.duration_s:.2f} s at {self.settings.rate_hz:g} Hz, "
            f"x_t max {float(self.x_t_mm.max()):.3f} mm, "
            f"x_b max {float(self.x_b_mm.max()):.1f} mm, "
            f"x_d {float(self.x_d_mm[0]):.1f}->{float(self.x_d_mm[-1]):.1f} mm, "
            f"strategy {self.settings.strategy})"
        )

    @property
    def s_target_mm(self) -> np.ndarray:
        """Arc length of the target tip position for each row (``X_d - x_d_start_mm`` except
        in an ``arc_track`` phase)."""
        if self.s_mm is not None:
            return self.s_mm
        return self.x_d_mm - self.settings.x_d_start_mm

    def axis(self, name: str) -> np.ndarray:
        return {"x_t": self.x_t_mm, "x_b": self.x_b_mm, "x_d": self.x_d_mm}[name]

    def limit_usage(self) -> dict[str, dict[str, float]]:
        """Range, peak speed and peak acceleration of every axis (finite differences of rows)."""
        return _limit_usage(
            self.t_s, [self.axis(a) for a in AXES], self.mechanism, self.settings.rate_hz
        )

    def counts(self) -> dict[str, np.ndarray]:
        """Motor counts of every axis (rounded), from the mechanism's transmissions."""
        out = {}
        for a in AXES:
            cpm = float(self.mechanism.transmission[a].counts_per_mm)
            out[a] = np.rint(self.axis(a) * cpm).astype(np.int64)
        return out

    def csv_text(self, *, counts: bool = False) -> str:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        header = list(CSV_COLUMNS) + (list(COUNT_COLUMNS) if counts else [])
        w.writerow(header)
        cnt = self.counts() if counts else None
        for i in range(self.n):
            row = [
                f"{self.t_s[i]:.6f}",
                f"{self.x_t_mm[i]:.6f}",
                f"{self.x_b_mm[i]:.6f}",
                f"{self.x_d_mm[i]:.6f}",
                f"{self.kappa_target_per_m[i]:.6f}",
                str(self.phase[i]),
            ]
            if cnt is not None:
                row += [str(int(cnt[a][i])) for a in AXES]
            w.writerow(row)
        return buf.getvalue()

    def to_csv(self, dest: str | os.PathLike, *, counts: bool = False) -> None:
        """Write the rows as CSV atomically (header :data:`CSV_COLUMNS` [+ COUNT_COLUMNS])."""
        write_text_atomic(dest, self.csv_text(counts=counts))

    def sidecar(
        self,
        *,
        inputs: Mapping[str, Any] | None = None,
        csv_file: str | None = None,
        csv_sha256: str | None = None,
    ) -> dict[str, Any]:
        """The JSON sidecar: path, model params, limits, strategy, predictions, version, inputs."""
        from . import __version__

        mech = self.mechanism
        out: dict[str, Any] = {
            "format": "coast-vision follow-the-leader plan",
            "software": {"name": "coast-vision", "version": __version__},
            "inputs": dict(inputs or {}),
            "csv": {"file": csv_file, "sha256": csv_sha256, "columns": list(CSV_COLUMNS)},
            "path": self.path.to_dict(),
            "settings": dataclasses.asdict(self.settings),
            "model_params": _params_dict(mech.params),
            "limits": {a: _limits_dict(mech.limits[a]) for a in AXES},
            "transmission": {
                a: {"counts_per_mm": float(mech.transmission[a].counts_per_mm)} for a in AXES
            },
            "notch_side": mech.notch_side,
            "summary": self.summary(),
        }
        out.update({k: v for k, v in self.meta.items() if k not in out})
        return out

    def to_json(
        self,
        dest: str | os.PathLike,
        *,
        inputs: Mapping[str, Any] | None = None,
        csv_file: str | os.PathLike | None = None,
    ) -> None:
        """Write the JSON sidecar atomically (``csv_file``: the CSV it describes, hashed)."""
        sha = file_sha256(csv_file) if csv_file is not None and FsPath(csv_file).exists() else None
        name = FsPath(csv_file).name if csv_file is not None else None
        write_json_atomic(
            dest, _jsonable(self.sidecar(inputs=inputs, csv_file=name, csv_sha256=sha))
        )

    def summary(self) -> dict[str, Any]:
        return {
            "n_rows": self.n,
            "duration_s": self.duration_s,
            "rate_hz": self.settings.rate_hz,
            "path_length_mm": self.path.length_mm,
            "limit_usage": self.limit_usage(),
        }

    def to_dict(self) -> dict[str, Any]:
        """Summary for ``--json`` (no rows): path, strategy, predictions, limit usage."""
        return _jsonable(
            {
                "path": self.path.to_dict(),
                "summary": self.summary(),
                **{k: v for k, v in self.meta.items() if k != "moves"},
            }
        )


def _params_dict(params: Any) -> dict[str, Any]:
    if hasattr(params, "to_dict"):
        return dict(params.to_dict())
    return dataclasses.asdict(params)


def _limits_dict(lim: Any) -> dict[str, float]:
    return {
        "min_mm": float(lim.min_mm),
        "max_mm": float(lim.max_mm),
        "v_max_mm_per_s": float(lim.v_max_mm_per_s),
        "a_max_mm_per_s2": float(lim.a_max_mm_per_s2),
    }


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return _jsonable(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def file_sha256(file: str | os.PathLike) -> str:
    """SHA-256 of a file's bytes (hex)."""
    h = hashlib.sha256()
    with open(file, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


# --------------------------------------------------------------------------------------------
# Planning
# --------------------------------------------------------------------------------------------


@dataclass
class _Move:
    """One rest-to-rest move along a progress variable u in [0, length]."""

    phase: str
    length: float  # of u
    func: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]
    kappa_target_per_m: float
    segment: int  # index of the path segment (1-based in messages)
    kappa_func: Callable[[np.ndarray], np.ndarray] | None = None  # per-row target, if it varies
    s_func: Callable[[np.ndarray], np.ndarray] | None = None  # target arc length, if not X_d-X_d0
    scale: float = 1.0  # slow-down factor from the limit check
    # filled by timing
    n_steps: int = 0
    v_u: float = 0.0
    a_u: float = 0.0


def _linear(p0: Sequence[float], p1: Sequence[float]):
    p0 = np.asarray(p0, float)
    p1 = np.asarray(p1, float)

    def f(u):
        u = np.asarray(u, float)
        return tuple(p0[i] + u * (p1[i] - p0[i]) for i in range(3))

    return f


def _resolve_mechanism(mechanism: Any):
    from . import model

    if mechanism is None:
        return model.load_mechanism()
    if hasattr(mechanism, "limits") and hasattr(mechanism, "params"):
        return mechanism
    if dataclasses.is_dataclass(mechanism):  # ModelParams: packaged limits with these params
        return dataclasses.replace(model.load_mechanism(), params=mechanism)
    raise TypeError(f"expected a Mechanism or ModelParams, got {type(mechanism).__name__}")


def _notch_sign(mech: Any, rolled: bool) -> tuple[str, float]:
    side = mech.notch_side
    if rolled:
        side = "right" if side == "left" else "left"
    return side, (1.0 if side == "left" else -1.0)


def plan_ftl(
    path: Path, mechanism: Any = None, *, settings: PlanSettings | None = None, **overrides: Any
) -> Plan:
    """Plan follow-the-leader motion along ``path`` (see the module docs for the kinematics).

    Parameters
    ----------
    path : Path
    mechanism : coast_vision.model.Mechanism or ModelParams, optional
        Model parameters, axis limits, transmissions and notch side. ``None``: the packaged
        mechanism file. A bare ``ModelParams`` uses the packaged limits.
    settings : PlanSettings, optional
    **overrides
        Fields of :class:`PlanSettings` (e.g. ``rate_hz=50``, ``strategy="error"``).

    Returns
    -------
    Plan
        Rows at ``rate_hz``; ``plan.meta["predicted"]`` holds the deviations that
        :func:`simulate_plan` predicts under the "free" and "conforming" body models, and
        ``plan.meta["warnings"]`` what the plan does that the model does not vouch for (an
        X_d past the wire wound on the spool).

    Raises
    ------
    PlanError
        An arc turning away from the notch side (roll the wire), an arc tighter than the notch
        hard stop (says the smallest radius), ``x_d_start_mm`` below x_d's range, an arc longer
        than the longest bending segment with ``strategy="error"``, or any axis leaving its
        range (names the axis, the arc length and time, and by how much). Nothing is ever
        clipped.
    SettingsError
        A plan too big to make, found before any row is: more than :data:`MAX_PLAN_ROWS` rows
        (names rate_hz and a rate that fits), or a ``max_step_mm`` that would sample the moves
        at more than :data:`MAX_TIMING_SAMPLES` points (names a step that fits).
    """
    from . import model

    settings = settings or PlanSettings()
    if overrides:
        try:
            settings = dataclasses.replace(settings, **overrides)
        except TypeError as exc:
            raise SettingsError(f"bad plan setting: {exc}") from exc
    mech = _resolve_mechanism(mechanism)
    params = mech.params
    side, _ = _notch_sign(mech, settings.rolled)
    lim_b = mech.limits["x_b"]
    xb_max = float(min(lim_b.max_mm, params.notched_length_mm))
    lim_d = mech.limits["x_d"]
    low = max(float(lim_d.min_mm), 0.0)  # the model's X_d starts at 0
    if settings.x_d_start_mm < low - 1e-9:  # X_d never decreases: the start is its least
        raise PlanError(
            f"x_d_start_mm = {settings.x_d_start_mm:g} mm is below x_d's min {low:g} mm ("
            f"{'[limits.x_d] min_mm' if low == lim_d.min_mm else 'the model: X_d starts at 0'}); "
            f"the tip's start must be at a displacement the mechanism reaches: use x_d_start_mm "
            f">= {low:g}"
        )
    kappa_max = float(model.section_properties(params).kappa_max_per_m)

    # ---- direction check ---------------------------------------------------------------------
    turns = {a.turn for a in path.arcs}
    if len(turns) > 1:
        raise PlanError(
            "the path bends both left and right, but the wire bends only toward its notch side "
            f"({side}) and COAST cannot roll it during a plan; split the path into one plan per "
            "direction and roll the wire 180 deg between them"
        )
    for i, seg in enumerate(path.segments, 1):
        if isinstance(seg, Arc) and seg.turn != side:
            how = (
                "plan unrolled (rolled = false, --not-rolled)" if settings.rolled
                else "plan with --rolled (rolled = true)"
            )
            raise PlanError(
                f"segment {i} turns {seg.turn} but the wire bends only toward its notch side, "
                f"{side} (mechanism file [orientation] notch_side = {mech.notch_side!r}"
                f"{', rolled' if settings.rolled else ''}); roll the wire 180 deg about its axis "
                f"so the notches face {seg.turn}, then {how}"
            )

    def stroke(kappa, xb, xd):
        return np.asarray(model.tendon_stroke(kappa, xb, xd, params), dtype=float)

    # ---- moves -------------------------------------------------------------------------------
    moves: list[_Move] = []
    xd = float(settings.x_d_start_mm)
    xt = 0.0
    xb = 0.0
    cur_kappa = 0.0  # curvature target currently held (1/m)
    segs = path.segments
    for i, seg in enumerate(segs):
        idx = i + 1
        if isinstance(seg, Straight):
            if xb > 0 or xt != 0.0:  # leave an arc: straighten, then release
                if xb > 0:
                    moves.append(_straighten(cur_kappa, xb, xd, stroke, idx))
                    xb = 0.0
                    xt = float(stroke(cur_kappa, 0.0, xd))
                if xt != 0.0:
                    moves.append(
                        _Move("release", 1.0, _linear((xt, 0, xd), (0.0, 0, xd)), 0.0, idx)
                    )
                    xt = 0.0
                cur_kappa = 0.0
            if seg.length_mm > 0:
                moves.append(
                    _Move(
                        "straight", 1.0, _linear((0, 0, xd), (0, 0, xd + seg.length_mm)), 0.0, idx
                    )
                )
                xd += seg.length_mm
            continue
        # arc
        k = seg.kappa_per_m
        L = seg.length_mm
        if k > kappa_max:
            r_min = _round_up(1000.0 / kappa_max, 3)
            raise PlanError(
                f"segment {idx} (arc) has radius {seg.radius_mm:g} mm, a curvature of {k:.4g} 1/m "
                f"past the notch hard stop {kappa_max:.4g} 1/m: the wire bends to a radius of no "
                f"less than {r_min:g} mm (1/kappa_max); use a path whose arcs have a larger radius"
            )
        if L > xb_max and settings.strategy == "error":
            s_arc0 = xd - settings.x_d_start_mm
            raise PlanError(
                f"x_b would go above its max {xb_max:g} mm: segment {idx} (arc) is {L:.1f} mm "
                f"long, so X_b would pass {xb_max:g} mm at path arc length {s_arc0 + xb_max:.1f} "
                f"mm and reach {L:.1f} mm at arc length {s_arc0 + L:.1f} mm, {L - xb_max:.1f} mm "
                "beyond its max (strategy 'error'); use strategy 'hold' (X_b held at its limit) "
                "or a path whose arcs are no longer than the notched section"
            )
        if xb > 0:  # arc after arc: straighten the previous bend first
            moves.append(_straighten(cur_kappa, xb, xd, stroke, idx))
            xb = 0.0
            xt = float(stroke(cur_kappa, 0.0, xd))
        xt1 = float(stroke(k, 0.0, xd))
        if xt1 != xt:
            moves.append(_Move("tension", 1.0, _linear((xt, 0, xd), (xt1, 0, xd)), k, idx))
            xt = xt1
        cur_kappa = k
        grow = min(L, xb_max)
        xd0 = xd

        def f_arc(u, k=k, xd0=xd0):
            u = np.asarray(u, float)
            return stroke(k, u, xd0 + u), u, xd0 + u

        moves.append(_Move("arc", grow, f_arc, k, idx))
        xb = grow
        xd = xd0 + grow
        if L > grow and settings.strategy == "track_free":
            if i != len(segs) - 1 or any(isinstance(sg, Arc) for sg in segs[:i]):
                raise PlanError(
                    f"strategy 'track_free' needs the long arc (segment {idx}, {L:.1f} mm) to be "
                    "the path's first arc and its last segment (free space cannot follow a bend "
                    "after it); use strategy 'hold'"
                )
            move, k_end, xd = _track_free_move(seg, grow, xd0, settings, stroke, idx)
            moves.append(move)
            cur_kappa = k_end
            xt = float(stroke(k_end, xb, xd))
            continue
        if L > grow:

            def f_hold(u, k=k, xd0=xd, xbm=grow):
                u = np.asarray(u, float)
                return stroke(k, np.full_like(u, xbm), xd0 + u), np.full_like(u, xbm), xd0 + u

            moves.append(_Move("arc_hold", L - grow, f_hold, k, idx))
            xd += L - grow
        xt = float(stroke(k, xb, xd))

    _check_x_d_travel(moves, xd, mech.limits["x_d"], settings.x_d_start_mm, path.length_mm)

    # ---- timing, with re-timing of moves that break a limit ------------------------------------
    for _attempt in range(12):
        rows = _time_moves(moves, mech, settings)
        bad = _limit_violations(rows, mech, settings.rate_hz)
        if not bad:
            break
        for j in bad:
            moves[j].scale *= 0.8
    else:  # pragma: no cover - would be a bug in the timing
        raise RuntimeError("plan timing did not converge within the axis limits")

    t, xt_r, xb_r, xd_r, kap_r, ph_r, move_idx, s_r = rows
    _check_ranges(t, (xt_r, xb_r, xd_r), ph_r, s_r, mech)

    plan = Plan(
        t_s=t,
        x_t_mm=xt_r,
        x_b_mm=xb_r,
        x_d_mm=xd_r,
        kappa_target_per_m=kap_r,
        phase=ph_r,
        path=path,
        mechanism=mech,
        settings=settings,
        meta={},
        s_mm=s_r,
    )
    sims = {b: simulate_plan(plan, body=b) for b in ("free", "conforming")}
    k_moves = []
    step = 1.0 / settings.rate_hz
    t0 = 0
    for m in moves:
        k_moves.append(
            {
                "phase": m.phase,
                "segment": m.segment,
                "t_start_s": t0 * step,
                "duration_s": m.n_steps * step,
                "kappa_target_per_m": m.kappa_target_per_m,
            }
        )
        t0 += m.n_steps
    arcs_long = [
        {"segment": i + 1, "arc_length_mm": s.length_mm, "beyond_mm": s.length_mm - xb_max}
        for i, s in enumerate(segs)
        if isinstance(s, Arc) and s.length_mm > xb_max
    ]
    warns = []
    wound = float(mech.params.wound_length_mm)
    if float(np.max(xd_r)) > wound:
        # (the packaged X_d range is 1.5 m, its wound length 330 mm: a plan past it asked for
        # wire the model says is not there, and extrapolated its friction without a word)
        warns.append(
            f"X_d reaches {float(np.max(xd_r)):.1f} mm, past the {wound:g} mm of guidewire the "
            "model takes to be wound on the spool at X_d = 0 (wound_length_mm): the model has no "
            "turns left there (n_rot = 0) and holds the friction at that value; set "
            "wound_length_mm to your spool's, or keep X_d below it")
    plan.meta.update(
        {
            "warnings": warns,
            "strategy": {
                "name": settings.strategy,
                "description": STRATEGY_TEXT[settings.strategy],
                "max_bending_length_mm": xb_max,
                "arcs_beyond_limit": arcs_long,
            },
            "bend_side": side,
            "x_t_on_straights": "0 (slack)",
            "predicted": {b: s.to_dict() for b, s in sims.items()},
            "moves": k_moves,
        }
    )
    return plan


def _straighten(kappa: float, xb: float, xd: float, stroke, idx: int) -> _Move:
    def f(u, k=kappa, xb0=xb, xd0=xd):
        u = np.asarray(u, float)
        b = xb0 - u
        return stroke(k, b, np.full_like(u, xd0)), b, np.full_like(u, xd0)

    return _Move("straighten", xb, f, kappa, idx)


def _track_free_move(seg: Arc, lb: float, xd_arc0: float, settings: PlanSettings, stroke, idx: int):
    """Strategy 'track_free' beyond the longest bending segment ``lb``: X_b = lb, and for each
    arc length ``s`` past ``lb`` the curvature k and the rigid length L_r along the insertion axis
    put the free-space tip on the centreline point P(s):
    ``(1 - cos(k lb)) / k = y_P(s)`` and ``L_r + sin(k lb) / k = x_P(s)`` (arc frame)."""
    R = seg.radius_mm
    L = seg.length_mm
    a_ax = xd_arc0 - settings.x_d_start_mm  # the arc starts this far along the insertion axis
    k_hi = _U_REACH_MAX / lb
    reach = (1 - math.cos(_U_REACH_MAX)) / k_hi
    y_end = R * (1 - math.cos(L / R))
    if y_end > reach:
        s_fail = R * math.acos(1 - reach / R)
        raise PlanError(
            f"strategy 'track_free': in free space a {lb:g} mm bending segment reaches at most "
            f"{reach:.1f} mm sideways, but segment {idx}'s centreline is {y_end:.1f} mm off the "
            f"insertion axis at its end (beyond path arc length {a_ax + s_fail:.1f} mm); use "
            "strategy 'hold'"
        )

    def solve_k(s_arc):
        y = R * (1 - np.cos(np.asarray(s_arc, float) / R))
        lo = np.full(y.shape, 1.0 / R)
        hi = np.full(y.shape, k_hi)
        for _ in range(64):  # bisection on the increasing reach (1 - cos(k lb)) / k
            mid = 0.5 * (lo + hi)
            low = (1 - np.cos(mid * lb)) / mid < y
            lo = np.where(low, mid, lo)
            hi = np.where(low, hi, mid)
        return 0.5 * (lo + hi)

    def geometry(u):
        s_arc = lb + np.asarray(u, float)
        k = solve_k(s_arc)
        x_p = a_ax + R * np.sin(s_arc / R)
        xd = settings.x_d_start_mm + x_p - np.sin(k * lb) / k + lb
        return k, xd

    def f(u):
        k, xd = geometry(u)
        return stroke(k * 1000.0, np.full_like(xd, lb), xd), np.full_like(xd, lb), xd

    def kf(u):
        return geometry(u)[0] * 1000.0

    k_end, xd_end = geometry(np.array([L - lb]))
    move = _Move(
        "arc_track",
        L - lb,
        f,
        seg.kappa_per_m,
        idx,
        kappa_func=kf,
        s_func=lambda u: a_ax + lb + np.asarray(u, float),
    )
    return move, float(k_end[0] * 1000.0), float(xd_end[0])


def _trapezoid(D: float, v: float, a: float, n_min_steps: int, rate: float):
    """Steps and (cruise speed, accel) of a rest-to-rest trapezoid of distance D, rounded up to
    whole rows."""
    if D <= 0:
        return 0, 0.0, a
    if D >= v * v / a:
        T = D / v + v / a
    else:
        T = 2.0 * math.sqrt(D / a)
    n = max(n_min_steps, int(math.ceil(T * rate - 1e-9)))
    T = n / rate
    disc = max(a * a * T * T - 4.0 * a * D, 0.0)
    vc = (a * T - math.sqrt(disc)) / 2.0
    return n, vc, a


def _trap_pos(t: np.ndarray, D: float, T: float, vc: float, a: float) -> np.ndarray:
    ta = vc / a
    u = np.where(
        t < ta,
        0.5 * a * t * t,
        np.where(t <= T - ta, 0.5 * a * ta * ta + vc * (t - ta), D - 0.5 * a * (T - t) ** 2),
    )
    return np.clip(u, 0.0, D)


#: Most samples of the moves :func:`_time_moves` takes to time them (max_step_mm = 1e-6 was a
#: MemoryError after 16 s; 2e6 samples are 0.3 GB, 0.6 s)
MAX_TIMING_SAMPLES = 2_000_000
#: Most rows a plan may have: the packaged mechanism's longest plan (1.5 m of wire) at the highest
#: rate_hz, 10 kHz, has 3.1e6 (1.1 GB while planning); 5e6 are about 1.9 GB
MAX_PLAN_ROWS = 5_000_000


def _round_up(value: float, digits: int = 2) -> float:
    """``value`` rounded up to ``digits`` significant digits (a suggested setting that fits)."""
    e = 10.0 ** (math.floor(math.log10(value)) - digits + 1)
    return math.ceil(value / e * (1 - 1e-12)) * e


def _round_down(value: float) -> float:
    """``value`` rounded down to two significant digits."""
    e = 10.0 ** (math.floor(math.log10(value)) - 1)
    return math.floor(value / e * (1 + 1e-12)) * e


def _check_timing_samples(moves: list[_Move], settings: PlanSettings) -> None:
    """Refuse, before sampling, a ``max_step_mm`` so small that the moves' samples would not fit
    in memory (:data:`MAX_TIMING_SAMPLES`)."""
    total = sum(max(8, math.ceil(m.length / settings.max_step_mm) + 1) for m in moves)
    if total <= MAX_TIMING_SAMPLES:
        return
    length = sum(m.length for m in moves)
    fits = _round_up(length / (MAX_TIMING_SAMPLES - 10 * len(moves)))
    what = (
        f"use max_step_mm >= {fits:g} (the default {PlanSettings.max_step_mm:g} times a move to "
        "well under a percent)"
        if fits <= _MAX_STEP_MM
        else f"even max_step_mm = {_MAX_STEP_MM:g} would not do: the path is too long to plan; "
        "shorten it"
    )
    raise SettingsError(
        f"max_step_mm = {settings.max_step_mm:g} would time the plan's moves ({_mm(length, 1)} mm "
        f"of progress) at {total:.3g} points, more than the {MAX_TIMING_SAMPLES:,} that fit; "
        f"{what}"
    )


def _check_rows(moves: list[_Move], settings: PlanSettings) -> None:
    """Refuse, before any row is made, a plan of more than :data:`MAX_PLAN_ROWS` rows."""
    total = sum(m.n_steps for m in moves) + 1
    if total <= MAX_PLAN_ROWS:
        return
    rate = settings.rate_hz
    duration = (total - 1) / rate
    fits = (MAX_PLAN_ROWS - len(moves) - 1) / duration
    what = (
        f"lower rate_hz to {_round_down(fits):g} Hz or less (the default is "
        f"{PlanSettings.rate_hz:g} Hz)"
        if fits >= 1.0
        else "check the v_max_mm_per_s and a_max_mm_per_s2 of [limits] in the mechanism file, "
        "or plan a shorter path"
    )
    raise SettingsError(
        f"the plan would have {total:.4g} rows ({duration:.6g} s at rate_hz = {rate:g} Hz), more "
        f"than the {MAX_PLAN_ROWS:,} a plan may have; {what}"
    )


def _time_moves(moves: list[_Move], mech: Any, settings: PlanSettings):
    rate = settings.rate_hz
    lims = [mech.limits[a] for a in AXES]
    _check_timing_samples(moves, settings)
    for m in moves:
        n = max(8, int(math.ceil(m.length / settings.max_step_mm)) + 1)
        u = np.linspace(0.0, m.length, n)
        X = np.stack(m.func(u))
        du = u[1] - u[0]
        d1 = np.max(np.abs(np.gradient(X, du, axis=1)), axis=1)
        d2 = (
            np.max(np.abs(np.gradient(np.gradient(X, du, axis=1), du, axis=1)), axis=1)
            if n > 3
            else np.zeros(3)
        )
        v_u = math.inf
        for i, lim in enumerate(lims):
            if d1[i] > 1e-12:
                v_u = min(v_u, lim.v_max_mm_per_s / d1[i])
            if d2[i] > 1e-12:
                v_u = min(v_u, math.sqrt(lim.a_max_mm_per_s2 / (2.0 * d2[i])))
        a_u = math.inf
        for i, lim in enumerate(lims):
            if d1[i] > 1e-12:
                a_u = min(a_u, (lim.a_max_mm_per_s2 - d2[i] * v_u * v_u) / d1[i])
        if not math.isfinite(v_u) or not math.isfinite(a_u):  # nothing moves
            v_u, a_u = 1.0, 1.0
        safety = 0.98 * m.scale
        m.v_u, m.a_u = v_u * safety, a_u * safety * safety
        m.n_steps, _, _ = _trapezoid(m.length, m.v_u, m.a_u, 1, rate)

    _check_rows(moves, settings)
    total = sum(m.n_steps for m in moves)
    k = np.arange(total + 1)
    t = k / rate
    X = np.zeros((3, total + 1))
    kap = np.zeros(total + 1)
    phase = np.empty(total + 1, dtype=object)
    move_idx = np.zeros(total + 1, dtype=int)
    s_rows = np.zeros(total + 1)
    k0 = 0
    for j, m in enumerate(moves):
        last = j == len(moves) - 1
        n = m.n_steps
        ks = np.arange(0, n + (1 if last else 0))
        T = n / rate
        _, vc, a = _trapezoid(m.length, m.v_u, m.a_u, n, rate)
        u = _trap_pos(ks / rate, m.length, T, vc, a)
        if last:
            u[-1] = m.length
        vals = m.func(u)
        for i in range(3):
            X[i, k0 + ks] = vals[i]
        kap[k0 + ks] = m.kappa_target_per_m if m.kappa_func is None else m.kappa_func(u)
        s_rows[k0 + ks] = vals[2] - settings.x_d_start_mm if m.s_func is None else m.s_func(u)
        phase[k0 + ks] = m.phase
        move_idx[k0 + ks] = j
        k0 += n
    if not moves:
        raise PlanError("the path gives nothing to do (zero length)")
    return t, X[0], X[1], X[2], kap, phase.astype(str), move_idx, s_rows


def _limit_usage(t, axes_vals, mech, rate):
    out = {}
    for name, x in zip(AXES, axes_vals, strict=True):
        lim = mech.limits[name]
        xp = np.concatenate([[x[0]], x, [x[-1]]])  # at rest before and after
        v = np.diff(xp) * rate
        acc = np.diff(xp, 2) * rate * rate
        out[name] = {
            "min_mm": float(x.min()),
            "max_mm": float(x.max()),
            "peak_speed_mm_per_s": float(np.abs(v).max()),
            "peak_accel_mm_per_s2": float(np.abs(acc).max()),
            "range_mm": [float(lim.min_mm), float(lim.max_mm)],
            "v_max_mm_per_s": float(lim.v_max_mm_per_s),
            "a_max_mm_per_s2": float(lim.a_max_mm_per_s2),
        }
    return out


def _limit_violations(rows, mech, rate) -> set[int]:
    t, xt, xb, xd, _, _, move_idx, _ = rows
    bad: set[int] = set()
    for name, x in zip(AXES, (xt, xb, xd), strict=True):
        lim = mech.limits[name]
        xp = np.concatenate([[x[0]], x, [x[-1]]])
        v = np.abs(np.diff(xp)) * rate  # v[k] between rows k-1 and k
        acc = np.abs(np.diff(xp, 2)) * rate * rate  # acc[k] at row k
        tol_v = lim.v_max_mm_per_s * (1 + 1e-9) + 1e-12
        tol_a = lim.a_max_mm_per_s2 * (1 + 1e-9) + 1e-12
        for kk in np.nonzero(v > tol_v)[0]:
            bad.add(int(move_idx[min(kk, len(move_idx) - 1)]))
            bad.add(int(move_idx[max(kk - 1, 0)]))
        for kk in np.nonzero(acc > tol_a)[0]:
            bad.add(int(move_idx[kk]))
    return bad


def _check_x_d_travel(moves: list[_Move], x_d_end: float, lim: Any, x_d_start: float,
                      length_mm: float) -> None:
    """Refuse, before any row is made, moves that take X_d above its max (a path longer than the
    wire the mechanism can dispense): the rows of a kilometre of path do not fit in memory (30
    GiB for a = 1e9 mm). X_d never decreases along a plan, so ``x_d_end`` is its largest value.

    Raises
    ------
    PlanError
        As :func:`_check_ranges` says it, with the path arc length, segment and phase where X_d
        first passes its max and by how much at the path's end.
    """
    over = lim.max_mm + 1e-9
    if x_d_end <= over:
        return
    m = next((m for m in moves if m.func(np.array([m.length]))[2][0] > over), moves[-1])
    if m.s_func is None or x_d_start > over:  # s = X_d - x_d_start
        s_first = max(lim.max_mm - x_d_start, 0.0)
    else:  # 'track_free': X_d follows the chord; bisect the move for where it passes
        lo, hi = 0.0, m.length
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if m.func(np.array([mid]))[2][0] > over else (mid, hi)
        s_first = float(m.s_func(np.array([hi]))[0])
    raise PlanError(
        f"x_d would go above its max {lim.max_mm:g} mm: first at path arc length {s_first:.1f} mm "
        f"(segment {m.segment}, phase {m.phase}), by up to {_mm(x_d_end - lim.max_mm, 3)} mm (at "
        f"the path's end, arc length {_mm(length_mm, 1)} mm); the path is longer than the wire the "
        "mechanism can dispense; shorten it or lower x_d_start_mm. The plan is not clipped."
    )


def _mm(value: float, decimals: int) -> str:
    """``value`` with ``decimals`` decimals, or in 4 significant digits past 1e12 (a path of
    1e300 mm printed 300 digits)."""
    return f"{value:.{decimals}f}" if abs(value) < 1e12 else f"{value:.4g}"


def _check_ranges(t, vals, phase, s_rows, mech) -> None:
    for name, x in zip(AXES, vals, strict=True):
        lim = mech.limits[name]
        tol = 1e-9
        for side, mask, excess in (
            ("max", x > lim.max_mm + tol, x - lim.max_mm),
            ("min", x < lim.min_mm - tol, lim.min_mm - x),
        ):
            if mask.any():
                k = int(np.nonzero(mask)[0][0])
                kw = int(np.argmax(np.where(mask, excess, -np.inf)))
                bound = lim.max_mm if side == "max" else lim.min_mm
                s = float(s_rows[k])
                sw = float(s_rows[kw])
                hint = {
                    "x_t": "the curvature needs more tendon stroke than the mechanism has; use a "
                    "path with a larger radius, a different x_d_start_mm (spool friction), or "
                    "check [limits.x_t] and the model parameters",
                    "x_b": "check [limits.x_b] in the mechanism file",
                    "x_d": "the path is longer than the wire the mechanism can dispense; shorten "
                    "it or lower x_d_start_mm",
                }[name]
                raise PlanError(
                    f"{name} would go {'above' if side == 'max' else 'below'} its {side} "
                    f"{bound:g} mm: first at path arc length {s:.1f} mm (t = {t[k]:.2f} s, phase "
                    f"{phase[k]}), by up to {float(excess[kw]):.3f} mm (at arc length {sw:.1f} mm, "
                    f"t = {t[kw]:.2f} s); {hint}. The plan is not clipped."
                )


# --------------------------------------------------------------------------------------------
# Forward kinematics
# --------------------------------------------------------------------------------------------


def simulate_plan(plan: Plan, params: Any = None, *, body: str = "free") -> TipSimulation:
    """Tip trajectory of ``plan`` from its commanded X_t, X_b, X_d (see module docs).

    Parameters
    ----------
    plan : Plan
    params : ModelParams or Mechanism, optional
        Model used for the forward kinematics; default the plan's own (pass another, e.g. a
        calibrated one, to see what the plan does on that wire).
    body : {"free", "conforming"}
        "free": wire behind the bending segment straight along the insertion axis;
        "conforming": wire behind the bending segment on the path's centreline.

    Returns
    -------
    TipSimulation
        Tip pose per row, its distance to the path and heading error.
    """
    from . import model

    if body not in ("free", "conforming"):
        raise ValueError(f"body must be 'free' or 'conforming', got {body!r}")
    if params is None:
        params = plan.mechanism.params
    elif hasattr(params, "params") and hasattr(params, "limits"):
        params = params.params
    _, sign = _notch_sign(plan.mechanism, plan.settings.rolled)
    xb = plan.x_b_mm
    kap = np.zeros(plan.n)
    m = xb > 0
    if m.any():
        kap[m] = np.asarray(model.curvature(plan.x_t_mm[m], xb[m], plan.x_d_mm[m], params), float)
    k_mm = sign * kap / 1000.0  # signed, 1/mm, path frame
    q = plan.x_d_mm - plan.settings.x_d_start_mm - xb  # end of the non-bending segment
    if body == "free":
        x0, y0, h0 = q, np.zeros_like(q), np.zeros_like(q)
    else:
        x0, y0, h0 = plan.path.sample(q)
    tx, ty, th = _arc_end(x0, y0, h0, k_mm, xb)
    d, _, hp = plan.path.nearest(tx, ty)
    herr = np.degrees(np.angle(np.exp(1j * (th - hp))))
    return TipSimulation(
        body=body,
        t_s=plan.t_s,
        tip_x_mm=tx,
        tip_y_mm=ty,
        tip_heading_deg=np.degrees(th),
        kappa_per_m=kap,
        deviation_mm=d,
        heading_error_deg=herr,
        phase=plan.phase,
    )


def settings_from_table(table: Mapping[str, Any] | None, *, where: str = "[plan]") -> PlanSettings:
    """PlanSettings from a recipe's ``[plan]`` table (unknown keys are an error)."""
    return settings_from_mapping(PlanSettings, table, where=where)


def iter_rows(plan: Plan) -> Iterable[dict[str, Any]]:
    """Rows of a plan as dicts keyed by :data:`CSV_COLUMNS`."""
    for i in range(plan.n):
        yield {
            "t_s": float(plan.t_s[i]),
            "x_t_mm": float(plan.x_t_mm[i]),
            "x_b_mm": float(plan.x_b_mm[i]),
            "x_d_mm": float(plan.x_d_mm[i]),
            "kappa_target_per_m": float(plan.kappa_target_per_m[i]),
            "phase": str(plan.phase[i]),
        }
