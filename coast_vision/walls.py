"""C-arm path extraction: the two outer walls of a vessel -> path {a, delta, theta}.

The seed images the aorta on a C-arm, finds its walls with Canny, fits circular arcs to the two
OUTER walls, averages their radii for the centreline radius and reads off the path parameters.
:func:`extract_path` does that on any frame, automatically, and says when it cannot.

Path geometry (the one definition shared with :mod:`coast_vision.sim.carm`)
--------------------------------------------------------------------------
Pixel coordinates are (x, y) with y pointing DOWN and the origin at the centre of the top-left
pixel; millimetres are pixels times ``mm_per_px``. Along the direction of travel the vessel
centreline is a straight part from the **start point** S to the first tangent point T1
(its length is **a**), a circular arc of radius **delta** about a centre C that turns the
heading by **theta** (> 0) to the ``turn`` side and ends at the second tangent point T2, then a
straight exit. ``turn`` is "left"/"right" as seen on screen moving along the direction of
travel: the screen-left normal of a heading u is n_left = (u_y, -u_x); "left" means C lies on
the n_left side of the straight part. T1 is the foot of the perpendicular from C onto the
straight centreline; a is measured along the straight part from S (projected onto it) to T1.
The two outer walls are parallel to the centreline at +-r (r the vessel's outer radius): arcs
of radius delta - r and delta + r about C, so delta is the mean of the two wall radii.

The start point is ``start_px`` when given; otherwise the point where the centreline enters the
field of view (the image intensifier's circle, the ROI and the image border) on the straight
side (at the circle: the middle of its rim, to a fraction of a pixel, see ``_rim_start``; found
beside the vessel when the vessel ends in the rim, ``_rim_beside``),
or where the vessel itself begins if it begins inside the view (the opacity on the
centreline drops to background). The straight side (the entry) is the straight part nearest
``start_px`` when it is given, else the straight part that extends farther along its heading
(the longer visible straight; if the walls cannot be split into a straight and an arc from it,
the other straight is tried before the frame is refused), unless the vessel ends inside the
view behind it and runs out of the view behind the other straight: a wire comes in where the
vessel enters the view, so the other straight is then the entry.

Steps (one function each, in this order)
----------------------------------------
1. :func:`field_of_view_mask` (``_masks``) - the image intensifier's circle (the largest bright
   region of a quarter-resolution copy, holes filled), minus a margin, and burned-in text
   (saturated pixels, dilated).
2. :func:`normalise_contrast` (``_normalise``) - vessel opacity: the deviation from a
   morphological background (closing for dark vessels, opening for bright/inverted ones;
   polarity found automatically), Gaussian-blurred and mapped to 8 bit with the background at
   about 20 and the vessel's core at about 220. A frame without ``min_contrast`` stops here.
3. ``cv2.Canny`` on the opacity, masked by step 1.
4. :func:`_edge_chains` - edge chains (8-connected components labelled by
   ``cv2.connectedComponentsWithAlgorithm``, their sizes counted from the labels); chains
   shorter than ``min_chain_px`` are dropped.
5. :func:`_outer_points` - an edge point is on an OUTER wall when, a few pixels outward (toward
   lower opacity; a little farther on a soft edge), the opacity is background and there is no
   other edge within the maximum wall thickness, and inward it is vessel. This rejects the
   inner walls (wall outside them), the guidewire (lumen outside it), table edges and noise
   (no vessel inside).
6. :func:`_pair_walls` - rays cast inward from outer points find the facing outer wall across
   the vessel; the pair of chains with the most votes is the vessel (chains of one side split by
   a gap or a branch are merged, and so are facing pairs as wide as the vessel that continue
   its chains along the wall across gaps of up to 2.5 widths: a wall broken into pieces where
   its edge is weak; when the best pair is one chain facing itself, a branch's rounded end,
   vessels grown from the next, clearly wider pairs are weighed against it by their votes); a
   second, disjoint pair nearly as good is an ambiguity. Wall
   points that do not face the other wall at the vessel's width (a narrower side branch, the
   vessel's rounded end) are dropped, and :func:`_split_sides` assigns the rest to the two
   walls by the direction of their normals.
7. :func:`_split_wall` - each wall is split into its straight part(s) and its curved part:
   the straights are the two ends of the range of edge headings (:func:`_end_headings`), the
   arc is first fitted (RANSAC) to the headings between them, then the points are re-assigned
   in travel order from the geometry (tangent point = foot of the arc's centre on the line; the
   arc's end from :func:`_arc_end_search`), and a line
   (:func:`coast_vision.fitting.fit_line`) and an arc (:func:`coast_vision.fitting.fit_circle`)
   are fitted to each part; points beyond ``ransac_threshold_px`` are left out (a side branch).
   Each refit of a straight is trimmed as its first fit is (points beyond ``max(thr, 2.5 rms)``
   left out, to a fixed point): a few points off it at one end (a vessel's rounded end) tilt
   a plain fit and then stay within reach of it.
   Wall points are moved to the sub-pixel gradient maximum first (:func:`_subpixel`). When the
   wall's points run on before the fitted straight, turned back from it (the entry heading was
   read a few degrees into a gentle arc behind a short straight), the wall is split again from
   their heading.
8. :func:`_combine` - delta = mean of the two outer-wall radii; C = mean of their centres;
   theta = angle between the straight part and the exit straight (or the arc's last point when
   there is no exit straight); a from S to T1; standard errors propagated from the fits
   (radius_std of both arcs, line direction errors, the arc end's ambiguity) and the
   disagreement between the walls. An exit straight that turns through a clearly different
   angle than its own wall's arc ends at is not used, nor one seen on one wall only when the
   other wall's arc runs clearly past where it begins. Walls that bend opposite ways, arcs that
   are not concentric, walls that turn through different angles, a bend that runs on (on vessel
   opacity) past its walls' last edges with no exit straight, or along the arc's circle rather
   than the short exit straight read where its edges stop, an exit straight the vessel does
   not leave the bend by (it runs on from T2 clearly more or less turned, or its centre, found
   across the exit line, runs off that line by more than ``theta_agreement_deg``:
   :func:`_exit_course`), a start past T1 or
   far off the straight, arc points that lie behind T1 or an entry straight whose points lie on
   their wall's circle as closely as on their line (the pieces taken in the wrong order: a
   stretch of the bend read as the straight) are refused (``NoVesselFound``). Arcs that are not
   concentric get one more try first: the first wall (split on its own) is split again about
   the second's centre, then the second about the new first's (a short arc's first split can
   take in straight points and settle on a larger circle). A bend whose walls' arcs end at the
   edge of the view (the frame, the ROI or the field of view) on the vessel, with no exit
   straight or only exits too short for a straight that run into that edge (their points on
   the walls' circles are then read as the bend's last, and no exit is seen), is read but
   flagged ``bend_cut``: its theta is where the view cuts it, a lower bound. So is one whose
   only exits run into that edge lying on their walls' circles as closely as on their lines
   (a line and the bend fit them alike; theta is then read from them, the exit is seen).

When steps 3-8 cannot read the walls, they run again on the opacity blurred at each sigma of
``soft_edge_blur_px`` in turn (2 and 3 px; the default blur is 1.5): the projected edge of a
thick wall can be a ramp several pixels wide, across which the gradient is flat and Canny's
maxima wander, breaking the walls into short chains. Last, they run once more at the
settings' blur with ``vessel_fraction`` lowered to ``faint_vessel_fraction`` (walls too faint
for the outer-wall test where the contrast fades along the vessel). When every try failed and
some because their walls' arcs were not concentric, those run once more, in order, with the two
walls' arc points refitted as one pair of concentric circles (one centre, two radii): on a bend
of 20-30 deg each wall's own circle is ill-determined, and two of them can disagree by several
widths where the points fit concentric circles as closely as their own. The refit is used only
when its RMS is within 1.25 times the walls' own (+0.05 px), the result then passes every
check and turns through at least ``CONCENTRIC_MIN_THETA_DEG`` (20 deg; below it the arc points
of a short bend do not pin a radius). When none of that reads the walls, all of it runs once
more on the frame (or the ROI) at half its resolution, then at a quarter
(``coarser_levels``): the thresholds in pixels suit vessels some 10-60 px wide, and a vessel
85 px wide whose walls fall over 10 px (the seed frame scaled up 3x) broke into chains too
short to pair at every blur; at half the size it reads as the seed frame does. Not on a frame
whose reading paired walls closer than ``coarser_min_width_px``, nor below ``coarser_min_px``.
The first error is the one raised; a frame without contrast or with two equally good vessels
is not tried again. ``PathEstimate.blur_sigma_px``, ``PathEstimate.vessel_fraction`` and
``PathEstimate.downsample`` say which reading read it.

Standard errors: ``delta_std_mm`` combines the two arcs' ``radius_std``, half the distance
between their centres and the edge locator's bias as a short arc magnifies it
(``EDGE_SYSTEMATIC_PX``); ``a_std_mm`` the arcs' ``radius_std`` (a stand-in for the centre's
error along the straight), the lines' direction errors times the radii (the tangent point is
the foot of the centre on the line) and half the difference of the two walls' tangent points,
and, for a start where the vessel begins inside the view, where along the opacity's fall
beyond it the vessel ends (uniform over the fall's length, :func:`_tip_fall_px`);
``theta_std_deg`` the line directions' errors, the arc-end ambiguity and half the difference of
the two walls' angles. On the rendered benchmark, |error| / std has a median of about 0.7 for
delta, 0.5 for a and 0.6 for theta (0.67 if the stds are right) and a 95th percentile of 1.8,
1.3 and 2.1 (2 if right).
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field, replace
from typing import Any, NamedTuple

import numpy as np

from .errors import NoVesselFound, RoiError, SettingsError, SpacingMissing, StartPointError
from .fitting import (
    CircleFit,
    LineFit,
    _arc_span_deg,
    _hyper_circle,
    circle_distances,
    fit_circle,
    fit_circle_ransac,
)

__all__ = ["WallSettings", "WallFit", "PathEstimate", "WallsSeen", "extract_path",
           "field_of_view_mask", "normalise_contrast"]


# --------------------------------------------------------------------------------------------
# settings and results


def _ge(x: float):
    return lambda v: v >= x


def _gt(x: float):
    return lambda v: v > x


def _le(x: float):
    return lambda v: v <= x


def _lt(x: float):
    return lambda v: v < x


_ANY = _gt(-math.inf)

#: The range of each numeric WallSettings field: (name, lower test, upper test, in words).
#: Out of range is a SettingsError that says so (a 0 max_points_per_wall raised an
#: OverflowError deep in the stage; a negative refine_iterations and a vessel_fraction of 2
#: were taken and read wrong paths).
_SETTING_RANGES = (
    ("blur_sigma_px", _ge(0), _ANY, ">= 0 px (0: no blur)"),
    ("fov_threshold", _ge(0), _lt(255), "a gray level in [0, 255)"),
    ("fov_margin_px", _ge(0), _ANY, ">= 0 px"),
    ("text_level", _gt(0), _le(256), "a gray level in (0, 256] (256: no text masked)"),
    ("text_dilate_px", _ge(0), _ANY, ">= 0 px"),
    ("min_contrast", _ge(0), _lt(255), "gray levels in [0, 255)"),
    ("min_chain_px", _ge(2), _ANY, ">= 2 px"),
    ("probe_px", _gt(0), _ANY, "> 0 px"),
    ("soft_probe_factor", _ge(1), _ANY, ">= 1 (1: off)"),
    ("background_fraction", _gt(0), _lt(1), "a fraction in (0, 1)"),
    ("vessel_fraction", _gt(0), _le(1), "a fraction in (0, 1]"),
    ("max_wall_mm", _gt(0), _ANY, "> 0 mm"),
    ("min_votes", _ge(1), _ANY, ">= 1"),
    ("ambiguity_ratio", _gt(0), _ANY, "> 0 (above 1: never ambiguous)"),
    ("heading_tolerance_deg", _gt(0), _lt(45), "in (0, 45) deg"),
    ("split_margin_px", _ge(0), _ANY, ">= 0 px"),
    ("min_line_points", _ge(3), _ANY, ">= 3"),
    ("min_arc_points", _ge(5), _ANY, ">= 5"),
    ("max_points_per_wall", _ge(1), _ANY, ">= 1"),
    ("refine_iterations", _ge(1), _le(20), "1-20 (each pass refits every wall)"),
    ("theta_agreement_deg", _gt(0), _ANY, "> 0 deg"),
    ("coarser_levels", _ge(0), _le(8), "0-8 (0: off)"),
    ("min_width_mm", _gt(0), _ANY, "> 0 mm"),
    ("max_width_mm", _gt(0), _ANY, "> 0 mm"),
    ("coarser_min_px", _ge(64), _ANY, ">= 64 px"),
    ("coarser_min_width_px", _ge(0), _ANY, ">= 0 px"),
)


@dataclass(frozen=True)
class WallSettings:
    """Every threshold of :func:`extract_path` (the keys of a recipe's ``[walls]`` table).

    Attributes
    ----------
    blur_sigma_px : float
        Gaussian sigma applied before Canny.
    soft_edge_blur_px : tuple of float
        Wider sigmas tried in turn when the walls cannot be read at ``blur_sigma_px`` (an error
        after the contrast check, other than two equally good vessels). A thick wall's
        projected edge falls over several pixels as a nearly linear ramp; across it the
        gradient is flat, Canny's maxima wander from row to row and break the wall into chains
        shorter than ``min_chain_px`` (or into pieces that no longer make one arc), and a wider
        blur rounds the ramp's gradient to one peak. Frames read at ``blur_sigma_px`` are not
        affected. Empty: no second try.
    canny_low, canny_high : float
        Canny hysteresis thresholds (OpenCV Sobel units) on the opacity image, whose vessel core
        is scaled to about 200.
    polarity : {"auto", "dark", "bright"}
        Vessels darker than the background (normal display) or brighter (inverted display).
    fov_threshold : float
        8-bit gray level at or below which a pixel is outside the field of view (black).
    fov_margin_px : int
        Edges closer than this to the field-of-view (or ROI) border are ignored.
    text_level : float
        8-bit gray level at or above which a pixel is burned-in text.
    text_dilate_px : int
        Text pixels are grown by this much before masking.
    min_contrast : float
        Smallest vessel contrast (8-bit gray levels between background and vessel core) that
        counts as a vessel.
    min_chain_px : int
        Edge chains with fewer pixels are dropped.
    probe_px : float
        How far outward/inward of an edge pixel the opacity is sampled.
    soft_probe_factor : float
        Outward, the opacity may instead be background at this multiple of ``probe_px``: the
        edge of a wide lumen with a thin wall (or none, as in a real vessel) falls over many
        pixels at fine pixel sizes, and ``probe_px`` outward is still on its slope. 1 turns
        it off. Not much more than 1.5: farther out, the inner edge of a wall a few pixels
        thick sees background past the wall and would pass.
    background_fraction : float
        Outward of an outer wall the opacity must be below this fraction of the vessel's core.
    vessel_fraction : float
        Inward of an outer wall (and midway across the vessel) the opacity must exceed this
        fraction of the vessel's core.
    faint_vessel_fraction : float
        When the walls cannot be read at any blur, they are read once more at the settings'
        blur with ``vessel_fraction`` lowered to this: contrast that fades along the vessel (a
        diluted bolus) leaves the far part of the bend below ``vessel_fraction`` of the
        strongest part's contrast, its walls are not taken for outer walls, and the stage
        raised "the vessel runs on past the last wall edges". 0 (or not below
        ``vessel_fraction``): no such try.
    max_wall_mm : float
        Thickest vessel wall: an edge with another edge this close outward is an inner wall.
    min_width_mm, max_width_mm : float
        Range of outer vessel diameters searched across.
    min_votes : int
        Fewest inward rays that must agree on a pair of walls.
    ambiguity_ratio : float
        A second vessel with at least this fraction of the best one's votes is an ambiguity
        (a second candidate that is a piece of the same vessel, as wide and joined to it along
        its centreline by vessel opacity, is not a second vessel; nor is a narrower side branch
        joined to it, which is left out).
    ransac_threshold_px : float
        Inlier distance of the line and arc fits (points farther are outliers, e.g. a branch).
    heading_tolerance_deg : float
        Half-width of a straight part's peak in the histogram of edge headings.
    split_margin_px : float
        Points this close (along the wall) to a tangent point are left out of both fits.
    min_line_points, min_arc_points : int
        Fewest points for a straight part's line and for the arc.
    max_points_per_wall : int
        Walls with more outer points are subsampled evenly (speed).
    refine_iterations : int
        Passes of geometric re-assignment of wall points to line / arc / exit line.
    subpixel : bool
        Move each wall point along its normal to the sub-pixel maximum of the gradient before
        fitting.
    theta_agreement_deg : float
        The two walls' turning angles may differ by this much (or by 2.5 of their combined
        standard errors, if more) before the frame is refused as unclear.
    coarser_levels : int
        When no reading at full resolution reads the walls (every blur, the faint fraction and
        the concentric refit; a frame without contrast or with two equally good vessels
        excepted), the frame (or the ROI) is read again at half its resolution (means of 2x2
        pixels), and so on, up to this many halvings. Every threshold above that is in pixels
        (the blur, the probes, the chain length, the rays' spacing) is tuned to vessels some
        10-60 px wide with edges a few pixels soft; a vessel 85 px wide whose edges fall over
        10 px (the seed frame scaled up 3x: 0.12 mm/px) broke into chains too short to pair
        at every blur, and read at half size as well as the frame itself does. Frames read
        at full resolution are not affected. 0: off.
    coarser_min_px : int
        A halving is tried only when it leaves at least this many pixels on the short side.
    coarser_min_width_px : float
        Nor when the failed reading had paired walls narrower than this (px): half as wide,
        they would be thinner than the vessels the stage is tuned to.
    """

    blur_sigma_px: float = 1.5
    soft_edge_blur_px: tuple[float, ...] = (2.0, 3.0)
    canny_low: float = 20.0
    canny_high: float = 50.0
    polarity: str = "auto"
    fov_threshold: float = 8.0
    fov_margin_px: int = 6
    text_level: float = 250.0
    text_dilate_px: int = 3
    min_contrast: float = 25.0
    min_chain_px: int = 40
    probe_px: float = 3.0
    soft_probe_factor: float = 1.5
    background_fraction: float = 0.3
    vessel_fraction: float = 0.3
    faint_vessel_fraction: float = 0.15
    max_wall_mm: float = 4.0
    min_width_mm: float = 2.0
    max_width_mm: float = 40.0
    min_votes: int = 15
    ambiguity_ratio: float = 0.8
    ransac_threshold_px: float = 2.0
    heading_tolerance_deg: float = 4.0
    split_margin_px: float = 4.0
    min_line_points: int = 20
    min_arc_points: int = 30
    max_points_per_wall: int = 1500
    refine_iterations: int = 2
    subpixel: bool = True
    theta_agreement_deg: float = 3.0
    coarser_levels: int = 2
    coarser_min_px: int = 256
    coarser_min_width_px: float = 32.0

    def __post_init__(self) -> None:
        for name, lo, hi, what in _SETTING_RANGES:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or not lo(v) or not hi(v):
                fin = "" if isinstance(v, bool) or not isinstance(v, int | float) or \
                    math.isfinite(v) else "finite and "
                raise SettingsError(f"WallSettings.{name} must be {fin}{what}, got {v!r}")
        if self.max_points_per_wall < self.min_line_points + self.min_arc_points:
            raise SettingsError(
                "WallSettings.max_points_per_wall must be at least min_line_points + "
                f"min_arc_points ({self.min_line_points + self.min_arc_points}), got "
                f"{self.max_points_per_wall}")
        if self.polarity not in ("auto", "dark", "bright"):
            raise SettingsError(f"WallSettings.polarity must be auto, dark or bright, "
                                f"got {self.polarity!r}")
        if not isinstance(self.subpixel, bool | np.bool_):  # ("no" was taken as true)
            raise SettingsError(f"WallSettings.subpixel must be True or False, "
                                f"got {self.subpixel!r}")
        if not 0 < self.canny_low <= self.canny_high:
            raise SettingsError("WallSettings needs 0 < canny_low <= canny_high, got "
                                f"{self.canny_low}, {self.canny_high}")
        if any(not (b > 0 and math.isfinite(b)) for b in self.soft_edge_blur_px):
            raise SettingsError("WallSettings.soft_edge_blur_px must hold sigmas > 0, got "
                                f"{list(self.soft_edge_blur_px)}")
        if self.blur_sigma_px < 0 or self.ransac_threshold_px <= 0:
            raise SettingsError("WallSettings.blur_sigma_px must be >= 0 and "
                                "ransac_threshold_px > 0")
        if not 0 < self.min_width_mm < self.max_width_mm:
            raise SettingsError("WallSettings needs 0 < min_width_mm < max_width_mm")
        if not 0 <= self.faint_vessel_fraction < 1:
            raise SettingsError("WallSettings.faint_vessel_fraction must be in [0, 1) (0: off), "
                                f"got {self.faint_vessel_fraction}")

    @property
    def soft_probe_px(self) -> float:
        """How far outward the outer-wall test looks for background on a soft edge (px)."""
        return self.probe_px * max(1.0, self.soft_probe_factor)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class WallFit:
    """One outer wall: its arc, its straight part(s), and the points used.

    ``side`` is the wall's side of the vessel seen along the direction of travel ("left" or
    "right" on screen). Radii and centres are about the wall's own arc; pixel coordinates are
    (x, y), y down.
    """

    side: str
    radius_px: float
    radius_mm: float
    radius_std_mm: float
    center_px: tuple[float, float]
    rms_px: float
    n_points: int
    arc_span_deg: float
    line_point_px: tuple[float, float]
    line_direction: tuple[float, float]
    line_rms_px: float
    n_line_points: int
    exit_direction: tuple[float, float] | None
    n_exit_points: int
    arc_points_px: np.ndarray = field(repr=False, compare=False)
    line_points_px: np.ndarray = field(repr=False, compare=False)
    exit_points_px: np.ndarray = field(repr=False, compare=False)

    def to_dict(self) -> dict[str, Any]:
        return {"side": self.side, "radius_mm": self.radius_mm,
                "radius_std_mm": self.radius_std_mm, "center_px": list(self.center_px),
                "rms_px": self.rms_px, "n_points": self.n_points,
                "arc_span_deg": self.arc_span_deg, "line_rms_px": self.line_rms_px,
                "n_line_points": self.n_line_points, "n_exit_points": self.n_exit_points}


#: What the CLI, the batch and the pipeline say when :attr:`PathEstimate.entry_guessed`.
ENTRY_GUESSED_NOTE = ("no start point given, and the vessel runs out of the view past the bend "
                      "(along its exit straight, or in the bend itself when that runs off the "
                      "view) or begins inside the view: which end the wire comes in at is a "
                      "guess (the path may be reversed); give --start X,Y on the straight it "
                      "comes in by")


#: What the CLI, the batch and the pipeline say when :attr:`PathEstimate.bend_cut`.
BEND_CUT_NOTE = ("the bend runs off the edge of the view (the frame, the ROI or the field of "
                 "view) before any exit straight that can be told from it: theta is only a "
                 "lower bound (delta and a are read as usual); widen --roi, if one was given, "
                 "to take in the whole bend and some of the straight after it")


@dataclass(frozen=True)
class WallsSeen:
    """What the stage had found when it gave up: attached to the :class:`NoVesselFound` that
    :func:`extract_path` raises, as ``exc.seen``, for a failure overlay
    (:func:`coast_vision.plots.walls.render_failure`). Pixel coordinates (x, y), y down, in the
    full frame; each field is empty where the reading stopped before that step.

    ``edges_px``: the Canny edge pixels of the chains kept; ``outer_px``: those that passed the
    outer-wall test (background outside, vessel inside, no other edge just outside);
    ``walls_px``: the two walls of the vessel chosen (its facing points, one array per side);
    ``arcs_px``: the circles (cx, cy, r) last fitted to the walls' curved parts;
    ``candidates_px``: when two vessels were equally good, the outer-wall points of each (the
    one with more votes first), and ``candidate_rois_px`` the ROI the error suggests for each
    (None where a rectangle cannot part them); ``box_px``: the
    rectangle analysed (x0, y0, x1, y1); ``blur_sigma_px``: the reading's blur (the first, whose
    error is the one raised).
    """

    box_px: tuple[int, int, int, int]
    blur_sigma_px: float
    edges_px: np.ndarray = field(repr=False, compare=False,
                                 default_factory=lambda: np.zeros((0, 2), np.int32))
    outer_px: np.ndarray = field(repr=False, compare=False,
                                 default_factory=lambda: np.zeros((0, 2), np.int32))
    walls_px: tuple[np.ndarray, ...] = field(repr=False, compare=False, default=())
    arcs_px: tuple[tuple[float, float, float], ...] = ()
    candidates_px: tuple[np.ndarray, ...] = field(repr=False, compare=False, default=())
    candidate_rois_px: tuple[tuple[int, int, int, int] | None, ...] = ()


@dataclass(frozen=True)
class PathEstimate:
    """The path read off one frame (see the module docstring for the geometry).

    Attributes
    ----------
    a_mm, delta_mm, theta_deg : float
        Straight length from the start point to T1, centreline radius (mean of the two outer
        wall radii), and the turned angle (> 0).
    turn : {"left", "right"}
        Screen turn seen along the direction of travel (y down).
    start_px : (x, y)
        The start point S projected onto the straight centreline.
    start_source : {"given", "fov_entry", "vessel_start"}
        Whether S came from ``start_px``, from where the centreline enters the field of view, or
        from where the vessel begins inside the view: its end's tip on the centreline, where the
        opacity along it ends (a rounded end's tip lies half a vessel width beyond the end of
        its straight walls, and the renderer's lead-in; ``a_std_mm`` does not count that
        choice of convention, only how well the tip is placed: the vessel ends somewhere
        along the opacity's fall from the vessel level to the background beyond it).
    tangent_px : ((x, y), (x, y))
        T1 (where the curve begins) and T2 (where it ends).
    center_px : (x, y)
        Arc centre C (mean of the two walls' centres).
    heading_deg : float
        Direction of travel on the straight part, from +x toward +y (y down).
    walls : tuple of WallFit
        The two outer walls (left, right).
    a_std_mm, delta_std_mm, theta_std_deg : float
        Standard errors.
    width_mm : float
        Distance between the two outer walls (the vessel's outer diameter as detected).
    mm_per_px : float
    exit_seen : bool
        True when theta came from an exit straight, False when from the arc's last point.
    entry_guessed : bool
        True when no start point was given and the frame does not tell which end the wire
        comes in at: the vessel runs out of the view beyond the bend (along the exit straight,
        or along T2's tangent when no exit straight is seen, e.g. a bend that runs off the
        view, ``bend_cut``) as well as before it, or the vessel begins inside the view behind
        the entry taken (``start_source`` "vessel_start": it then either leaves the view past
        the bend, where the wire more likely comes in but the walls could not be read from,
        or ends inside the view there too). The entry taken may be the exit, which reverses
        the path (turn, a and the start). Give ``start_px`` to choose.
    blur_sigma_px : float
        The blur the walls were read at: the settings' ``blur_sigma_px``, or one of their
        ``soft_edge_blur_px`` when the walls could not be read at it (soft edges).
    edges_px : ndarray, shape (N, 2), int
        All Canny edge pixels after masking (for overlays), (x, y).
    roi_px : (x0, y0, x1, y1) or None
        The rectangle analysed (the ``roi`` given, clipped to the frame; x1, y1 exclusive), or
        None for the whole frame.
    vessel_fraction : float
        The outer-wall test's vessel fraction the walls were read with: the settings'
        ``vessel_fraction``, or their ``faint_vessel_fraction`` when the vessel's contrast
        faded too much for it.
    bend_cut : bool
        True when the bend runs off the view (the frame, the ROI or the field of view) where its
        walls' arcs end, on the vessel, with no exit straight seen (or only exits of fewer
        points than a straight needs, which run into that edge, or exits that run into it and
        lie on their walls' circles as closely as on their lines): the turn may go on out of
        view, so ``theta_deg`` (and T2) are where the view cuts it, a lower bound; delta and a
        are read as usual (see :data:`BEND_CUT_NOTE`).
    downsample : int
        1 when the walls were read at the frame's resolution; 2, 4, ... when they could not be
        and were read at that fraction of it (:attr:`WallSettings.coarser_levels`; every pixel
        quantity above is in the frame's pixels, ``blur_sigma_px`` in those of the reading).
    """

    a_mm: float
    delta_mm: float
    theta_deg: float
    turn: str
    start_px: tuple[float, float]
    start_source: str
    tangent_px: tuple[tuple[float, float], tuple[float, float]]
    center_px: tuple[float, float]
    heading_deg: float
    walls: tuple[WallFit, ...]
    a_std_mm: float
    delta_std_mm: float
    theta_std_deg: float
    width_mm: float
    mm_per_px: float
    exit_seen: bool
    entry_guessed: bool
    blur_sigma_px: float
    edges_px: np.ndarray = field(repr=False, compare=False)
    roi_px: tuple[int, int, int, int] | None = None
    vessel_fraction: float = WallSettings.vessel_fraction
    bend_cut: bool = False
    downsample: int = 1

    def to_dict(self) -> dict[str, Any]:
        """The CLI's ``--json``: a_mm, delta_mm, theta_deg, turn, start_px, mm_per_px, the stds,
        walls (list of {radius_mm, center_px, rms_px, n_points, ...}) and the geometry."""
        return {
            "a_mm": self.a_mm, "delta_mm": self.delta_mm, "theta_deg": self.theta_deg,
            "turn": self.turn, "start_px": list(self.start_px), "mm_per_px": self.mm_per_px,
            "a_std_mm": self.a_std_mm, "delta_std_mm": self.delta_std_mm,
            "theta_std_deg": self.theta_std_deg,
            "walls": [w.to_dict() for w in self.walls],
            "start_source": self.start_source,
            "tangent_px": [list(t) for t in self.tangent_px],
            "center_px": list(self.center_px), "heading_deg": self.heading_deg,
            "width_mm": self.width_mm, "exit_seen": self.exit_seen,
            "entry_guessed": self.entry_guessed, "blur_sigma_px": self.blur_sigma_px,
            "roi_px": list(self.roi_px) if self.roi_px is not None else None,
            "vessel_fraction": self.vessel_fraction, "bend_cut": self.bend_cut,
            "downsample": self.downsample,
        }


def estimate_notes(est: PathEstimate) -> list[str]:
    """The warnings a reading carries (:data:`ENTRY_GUESSED_NOTE`, :data:`BEND_CUT_NOTE`), in
    that order: what the CLI prints, the pipeline says and a batch row's message holds."""
    return ([ENTRY_GUESSED_NOTE] if est.entry_guessed else []) + \
        ([BEND_CUT_NOTE] if est.bend_cut else [])


# --------------------------------------------------------------------------------------------
# step 1-2: masks and contrast


def _check_spacing(mm_per_px) -> float:
    """``mm_per_px`` as a float: a positive, finite number of millimetres per pixel.

    Raises
    ------
    SpacingMissing
        None (a frame without pixel spacing).
    ValueError
        Anything else that is not a positive finite number (a string, 0, NaN, ...)."""
    if mm_per_px is None:
        raise SpacingMissing("no pixel spacing: pass mm_per_px (millimetres per pixel; a DICOM "
                             "frame's is Frame.mm_per_px)")
    if isinstance(mm_per_px, (str, bytes)) or not np.isscalar(mm_per_px) and \
            np.ndim(mm_per_px) != 0:
        raise ValueError(f"mm_per_px must be a positive number, got {mm_per_px!r} (a "
                         f"{type(mm_per_px).__name__})")
    from .frames import _positive_spacing

    return _positive_spacing(mm_per_px, ValueError)


def _numbers(value, n: int, name: str, form: str, error: type[Exception]) -> tuple[float, ...]:
    """``value`` as ``n`` floats, or ``error`` naming ``name`` and its ``form``."""
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise error(f"{name} must be {form}, got {value!r}") from None
    if len(out) != n:
        raise error(f"{name} must be {form} ({n} numbers), got {len(out)}: {value!r}")
    return out


def _to_gray8(image: np.ndarray) -> np.ndarray:
    import cv2

    from .frames import _image_array

    img = _image_array(image, NoVesselFound)
    if img.dtype == bool:
        img = img.astype(np.uint8) * np.uint8(255)
    if img.ndim == 3:
        if img.shape[2] in (1, 2):  # gray, or gray and alpha
            img = img[:, :, 0]
        elif img.shape[2] in (3, 4):
            if img.dtype not in (np.uint8, np.uint16, np.float32):  # what cvtColor takes
                img = img.astype(np.float32)
            img = cv2.cvtColor(np.ascontiguousarray(img[:, :, :3]), cv2.COLOR_BGR2GRAY)
    if img.ndim != 2 or img.shape[0] * img.shape[1] == 0:
        raise NoVesselFound(f"expected a 2-D gray frame (H, W) or a colour frame (H, W, 3), got "
                            f"an array of shape {img.shape}")
    if img.dtype == np.uint8:
        return img
    # a linear map of the full range: black stays black, saturated text stays at 255
    f = img.astype(np.float32)
    if not np.isfinite(f).all():
        f = np.nan_to_num(f)
    lo, hi = float(f.min()), float(f.max())
    sub = f[::4, ::4].ravel()
    # black is the lowest level that more than a few pixels hold: a dead pixel (or a few, under
    # 0.01 % of the frame) at 0 below a pedestal of 1,000 kept the field's black surround at
    # gray 72, so no rim was found and a was measured from the frame's edge (68.4 mm for 60.5
    # on the seed frame as 16 bits); those few go to 0 with it
    k0 = int(1e-4 * (sub.size - 1))
    if k0 > 0:
        lo = max(lo, float(np.partition(sub, k0)[k0]))
    # unless a few pixels lie far above all the others (a hot pixel, an annotation at 65535 on
    # 12-bit data): the full range would squeeze the image into a few gray levels and the
    # stage would see no contrast. Then the top is the highest value within twice the range of
    # the bulk (its 99th percentile, from every 4th pixel: text covers well under 1 % of a
    # frame), and those few saturate, as text does
    k = int(0.99 * (sub.size - 1))
    q = float(np.partition(sub, k)[k])
    if q > lo and hi - lo > 2.0 * (q - lo):
        hi = float(f[f <= lo + 2.0 * (q - lo)].max())
    if hi <= lo:
        hi = lo + 1.0
    return np.clip((f - lo) * (255.0 / (hi - lo)), 0, 255).astype(np.uint8)


def _downsample(gray8: np.ndarray) -> tuple[np.ndarray, int]:
    h, w = gray8.shape
    f = 4 if min(h, w) >= 256 else 1
    if f == 1:
        return gray8, 1
    # two 2x area steps: the 4x4 block means to within one gray level (the middle step
    # rounds), at a seventh of the time OpenCV takes for one 4x step
    return _halve(_halve(gray8)), f


def _halve(gray8: np.ndarray) -> np.ndarray:
    """The uint8 frame at half its resolution: the rounded mean of each 2x2 block (an odd last
    row or column is left out). Pixel (x, y) of the result is centred on (2x + 0.5, 2y + 0.5)
    of ``gray8``."""
    import cv2

    h, w = gray8.shape
    return cv2.resize(gray8[:h // 2 * 2, :w // 2 * 2], (w // 2, h // 2),
                      interpolation=cv2.INTER_AREA)


def _hist_percentiles(hist: np.ndarray, qs) -> list[float]:
    """``np.percentile`` (linear method) of the values whose histogram (value -> count) is
    ``hist``, without sorting: the k-th order statistic is where the cumulative count
    passes k."""
    cum = np.cumsum(hist)
    n = int(cum[-1])
    if n == 0:
        return [math.nan] * len(qs)
    out = []
    for q in qs:
        pos = q / 100.0 * (n - 1)
        k = int(math.floor(pos))
        fr = pos - k
        v0 = int(np.searchsorted(cum, k, side="right"))
        v1 = int(np.searchsorted(cum, k + 1, side="right")) if fr > 0 and k + 1 < n else v0
        out.append(v0 + fr * (v1 - v0))
    return out


def _masked_hist(img: np.ndarray, mask: np.ndarray | None) -> np.ndarray:
    """Counts (256,) int64 of the uint8 ``img``'s values where ``mask`` (uint8) is nonzero (all
    pixels with ``mask`` None), by one ``cv2.calcHist``."""
    import cv2

    hist = cv2.calcHist([np.ascontiguousarray(img)], [0], mask, [256], [0, 256])
    return hist.ravel().astype(np.int64)


def _masked_percentiles(img: np.ndarray, mask: np.ndarray, qs) -> list[float]:
    """Exact ``np.percentile`` of the uint8 ``img`` where ``mask`` (uint8) is nonzero, or of all
    of it when the mask is empty; from one masked histogram."""
    import cv2

    return _hist_percentiles(_masked_hist(img, mask if cv2.countNonZero(mask) else None), qs)


def _labels(mask: np.ndarray) -> tuple[int, np.ndarray]:
    """8-connected component labels of ``mask``: (count with the background, label image).
    16-bit labels (half the memory a 1024 px box's label image writes: 0.54 -> 0.33 ms in the
    pipeline), 32-bit when there are more than 65535 components (OpenCV refuses the 16-bit
    type then)."""
    import cv2

    try:
        return cv2.connectedComponentsWithAlgorithm(mask, 8, cv2.CV_16U, cv2.CCL_DEFAULT)
    except cv2.error:
        return cv2.connectedComponentsWithAlgorithm(mask, 8, cv2.CV_32S, cv2.CCL_DEFAULT)


def _small_masks(small: np.ndarray, f: int, settings: WallSettings):
    """Field of view on the quarter-resolution copy: (m, inner_s), uint8 0/1 (inner_s eroded
    by the margin)."""
    import cv2

    m = (small > settings.fov_threshold).astype(np.uint8)
    m = cv2.morphologyEx(m, cv2.MORPH_OPEN, _ones(3))
    # the largest bright component: its labels, and the areas counted from them (OpenCV's
    # statistics cost 0.28-0.42 ms on a 256 px mask, the labels 0.06 and np.bincount's count
    # 0.11; a histogram of 16-bit labels 0.05, the same counts)
    n, lab = _labels(m)
    if n > 1:
        areas = (cv2.calcHist([lab], [0], None, [n], [0, n]).ravel() if lab.dtype == np.uint16
                 else np.bincount(lab.ravel(), minlength=n))
        k = 1 + int(np.argmax(areas[1:]))
        m = (lab == k).astype(np.uint8)
    # fill holes (dark structures inside the field): background parts not touching the border,
    # as those a flood from a 1 px background rim around the mask does not reach (4-connected;
    # the background's components labelled and sorted by whether they touch the border gave
    # the same mask at three times the cost)
    h, w = m.shape
    pad = np.ones((h + 2, w + 2), np.uint8)
    np.subtract(1, m, out=pad[1:-1, 1:-1])
    cv2.floodFill(pad, None, (0, 0), 2, flags=4)
    m = (pad[1:-1, 1:-1] != 2).view(np.uint8)
    mg = int(math.ceil(max(settings.fov_margin_px, 1) / f))
    inner_s = cv2.erode(m, _ones(2 * mg + 1), borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return m, inner_s


_KERNELS: dict[int, np.ndarray] = {}


def _ones(k: int) -> np.ndarray:
    """A cached k x k uint8 structuring element of ones."""
    ker = _KERNELS.get(k)
    if ker is None:
        ker = _KERNELS[k] = np.ones((k, k), np.uint8)
    return ker


def _upsample(small: np.ndarray, f: int, full_shape: tuple[int, int],
              box: tuple[int, int, int, int], interpolation: int) -> np.ndarray:
    """``cv2.resize(small, full size)[box]`` without resizing outside the box.

    When the full size is ``f`` times the small one and the box starts on multiples of ``f``,
    only the box (with one small pixel of context on each side) is resized, which gives the
    same pixels; otherwise the whole image is resized and cut.
    """
    import cv2

    h, w = full_shape
    x0, y0, x1, y1 = box
    sh, sw = small.shape
    if f == 1:
        return small[y0:y1, x0:x1]
    if (sh * f, sw * f) != (h, w) or x0 % f or y0 % f or x1 % f or y1 % f:
        return cv2.resize(small, (w, h), interpolation=interpolation)[y0:y1, x0:x1]
    sx0, sy0, sx1, sy1 = x0 // f, y0 // f, x1 // f, y1 // f
    px0, py0 = min(1, sx0), min(1, sy0)
    px1, py1 = min(1, sw - sx1), min(1, sh - sy1)
    part = small[sy0 - py0:sy1 + py1, sx0 - px0:sx1 + px1]
    up = cv2.resize(part, (part.shape[1] * f, part.shape[0] * f), interpolation=interpolation)
    return up[py0 * f:py0 * f + (y1 - y0), px0 * f:px0 * f + (x1 - x0)]


def _full_masks(gray8: np.ndarray, m: np.ndarray, inner_s: np.ndarray, f: int,
                box: tuple[int, int, int, int], settings: WallSettings):
    """Full-resolution masks inside ``box`` (x0, y0, x1, y1): fov, valid (fov minus text),
    inner (fov eroded by the margin, minus text and the border of the box), text; uint8 0/1,
    shape of the box."""
    import cv2

    h, w = gray8.shape
    x0, y0, x1, y1 = box
    if f == 1:
        fov, inner = m[y0:y1, x0:x1].copy(), inner_s[y0:y1, x0:x1].copy()
    else:  # one upsampling for both masks: bit 0 = field, bit 1 = inner
        both = _upsample(cv2.add(m, cv2.add(inner_s, inner_s)), f, (h, w), box,
                         cv2.INTER_NEAREST)
        fov = cv2.bitwise_and(both, 1)
        inner = cv2.threshold(both, 1, 1, cv2.THRESH_BINARY)[1]
    b = max(settings.fov_margin_px, 1)
    inner[:b, :] = 0
    inner[-b:, :] = 0
    inner[:, :b] = 0
    inner[:, -b:] = 0
    # text: thresholded with a rim as wide as the dilation, so that text just outside the box
    # still grows into it
    d = max(settings.text_dilate_px, 0)
    gx0, gy0, gx1, gy1 = max(0, x0 - d), max(0, y0 - d), min(w, x1 + d), min(h, y1 + d)
    _, text = cv2.threshold(gray8[gy0:gy1, gx0:gx1], settings.text_level - 1, 1,
                            cv2.THRESH_BINARY)
    if cv2.countNonZero(text):
        if d > 0:
            text = cv2.dilate(text, _ones(2 * d + 1))
        text = np.ascontiguousarray(text[y0 - gy0:y1 - gy0, x0 - gx0:x1 - gx0])
        valid = cv2.subtract(fov, text)
        inner = cv2.subtract(inner, text)
    else:
        text = np.ascontiguousarray(text[y0 - gy0:y1 - gy0, x0 - gx0:x1 - gx0])
        valid = fov
    return fov, valid, inner, text


def _masks(gray8: np.ndarray, small: np.ndarray, f: int, settings: WallSettings):
    """Field-of-view masks of the whole frame (see :func:`_full_masks`)."""
    m, inner_s = _small_masks(small, f, settings)
    h, w = gray8.shape
    fov, valid, inner, text = _full_masks(gray8, m, inner_s, f, (0, 0, w, h), settings)
    return m, inner_s, fov, valid, inner, text


def field_of_view_mask(gray8: np.ndarray, settings: WallSettings | None = None
                       ) -> tuple[np.ndarray, np.ndarray]:
    """The field of view and the burned-in text.

    Parameters
    ----------
    gray8 : (H, W) uint8
        Another frame (16 bits, float, colour) is mapped to 8 bits as :func:`extract_path`
        maps it.
    settings : WallSettings, optional
        The defaults when not given.

    Returns
    -------
    fov : (H, W) bool
        Inside the image intensifier's circle (the largest bright region; black pixels outside
        are excluded, dark structures inside are filled). Computed at a quarter of the
        resolution for frames of 256 px and more.
    text : (H, W) bool
        Saturated text pixels (>= ``text_level``), dilated by ``text_dilate_px``.
    """
    gray8 = _to_gray8(gray8)
    small, f = _downsample(gray8)
    _, _, fov, _, _, text = _masks(gray8, small, f, settings or WallSettings())
    return fov.astype(bool), text.astype(bool)


#: Systematic error (px) of a wall's edge position that varies along the wall, for delta's
#: standard error. The fits' errors shrink with the number of wall points; the edge locator's
#: bias (the sub-pixel peak's pull toward pixel centres, a blurred profile's asymmetry) does
#: not, and an arc of span phi (rad) turns a bias that bends the wall into a radius error of
#: about 8 b / phi^2 (the sagitta's sensitivity), added in quadrature per wall. Chosen on
#: 2026-12-15 from the rendered frames: with it |delta error| / delta_std had a median of 0.66
#: and a 95th percentile of 1.8 on path_accuracy's 60 frames (0.79 and 2.3 without; 0.67 and
#: 2 if right) and 0.55 and 1.9 on path_stress's 257 in-range results (0.69 and 2.4; beyond 3
#: standard errors 1.2 % instead of 3.9 %), where frames of many points had claimed 0.01 %.
EDGE_SYSTEMATIC_PX = 0.025

#: Levels of the 8-bit opacity image: the background maps to about OP_BASE, a vessel's core to
#: about OP_BASE + OP_CORE.
OP_BASE = 20.0
OP_CORE = 200.0


def normalise_contrast(gray8: np.ndarray, fov: np.ndarray, text: np.ndarray, *,
                       mm_per_px: float, settings: WallSettings | None = None
                       ) -> tuple[np.ndarray, float, str]:
    """Vessel opacity: deviation from a morphological background, blurred, on a fixed scale.

    Parameters
    ----------
    gray8 : (H, W) uint8
        Another frame is mapped to 8 bits as :func:`extract_path` maps it.
    fov, text : (H, W) bool
        From :func:`field_of_view_mask`.
    mm_per_px : float
    settings : WallSettings, optional
        The defaults when not given.

    Returns
    -------
    opacity : (H, W) uint8
        Gaussian-blurred (``blur_sigma_px``) deviation of each pixel from the background
        (toward the vessels' polarity), mapped so that the background is about ``OP_BASE`` (20)
        and a vessel's core about ``OP_BASE + OP_CORE`` (220). This is the image Canny sees.
    contrast : float
        The vessel core's contrast in 8-bit gray levels (99.5th percentile of the blurred
        deviation minus its median, inside the field away from its border).
    polarity : {"dark", "bright"}

    Raises
    ------
    NoVesselFound
        The field of view is empty, or nothing in it has ``min_contrast``.
    ValueError
        ``fov`` or ``text`` not of the frame's shape; ``mm_per_px`` not a positive number.
    """
    import cv2

    settings = settings or WallSettings()
    mm_per_px = _check_spacing(mm_per_px)
    gray8 = _to_gray8(gray8)
    for name, m in (("fov", fov), ("text", text)):
        if np.shape(m) != gray8.shape:
            raise ValueError(f"{name} must be a mask of the frame's shape {gray8.shape}, got "
                             f"{np.shape(m)} (field_of_view_mask gives both)")
    small, f = _downsample(gray8)
    valid = (np.asarray(fov, bool) & ~np.asarray(text, bool)).astype(np.uint8)
    sh, sw = small.shape
    fov_s = cv2.resize(valid, (sw, sh), interpolation=cv2.INTER_NEAREST) if f > 1 else valid
    mg = int(math.ceil(max(settings.fov_margin_px, 1) / f))
    inner_s = cv2.erode(fov_s, _ones(2 * mg + 1), borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return _normalise(gray8, small, f, fov_s, inner_s, valid, mm_per_px=mm_per_px,
                      settings=settings)


def _normalise(gray8, small, f, fov_s, inner_s, valid, *, mm_per_px, settings):
    """The opacity of the whole frame (``valid`` full size)."""
    h, w = gray8.shape
    bg_s, polarity, dev_s = _background(small, f, fov_s, mm_per_px=mm_per_px, settings=settings)
    opac, contrast = _opacity(gray8, (0, 0, w, h), bg_s, dev_s, valid, inner_s, f, polarity,
                              settings)
    return opac, contrast, polarity


def _background(small, f, fov_s, *, mm_per_px, settings, region: str = ""):
    """The morphological background of the quarter-resolution copy.

    Returns bg_s (uint8, small), polarity ("dark"/"bright") and dev_s, the small copy's
    deviation from it toward the polarity (0 outside ``fov_s``).

    Raises NoVesselFound when the field of view is (nearly) empty; ``region`` names what was
    analysed in its message (default: the frame).
    """
    import cv2

    n_fov = cv2.countNonZero(fov_s) * f * f
    if n_fov < 100:
        h, w = small.shape[0] * f, small.shape[1] * f
        what = region or f"the {w}x{h} px frame"
        raise NoVesselFound(f"no field of view: {n_fov} px of {what} lie in one (100 needed): "
                            f"{'it' if region else 'the frame'} is (nearly) all black or text, "
                            "or too small; check the frame and --roi")
    # percentiles of the field's pixels below the text level (all of them if none is)
    hist = _masked_hist(small, fov_s)
    below = hist.copy()
    below[max(0, min(256, math.ceil(settings.text_level))):] = 0
    p_lo, med, p_hi = _hist_percentiles(below if below.any() else hist, [1, 50, 99])
    filled = np.full_like(small, np.uint8(med))  # outside the field: the median
    cv2.copyTo(small, fov_s, filled)
    k = int(round(1.5 * settings.max_width_mm / mm_per_px / f)) | 1
    k = max(3, min(k, 2 * (min(small.shape) // 2) - 1))
    kern = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
    polarity = settings.polarity
    if polarity == "auto":
        polarity = "dark" if (med - p_lo) >= (p_hi - med) else "bright"
    if polarity == "dark":
        bg = cv2.morphologyEx(filled, cv2.MORPH_CLOSE, kern)
    else:
        bg = cv2.morphologyEx(filled, cv2.MORPH_OPEN, kern)
    bg = cv2.blur(bg, (k, k))
    dev_s = cv2.subtract(bg, small) if polarity == "dark" else cv2.subtract(small, bg)
    dev_s = cv2.bitwise_and(dev_s, dev_s, mask=fov_s)
    return bg, polarity, dev_s


def _vessel_box(dev_s, fov_s, inner_s, f, full_shape, *, mm_per_px, settings):
    """The part of the frame the full-resolution steps need: (x0, y0, x1, y1).

    Every wall the later steps accept has vessel (opacity above ``vessel_fraction`` of the
    core) within ``probe_px`` of it, so only the bounding box of the quarter-resolution pixels
    with a clear deviation (20 % of the core's, inside the field's margin) is needed, grown by
    what the steps look at around a wall (the thickest wall outward, the probe, the blur, the
    field's margin and a quarter-resolution pixel each side). Corners start on multiples of the
    downsampling factor.
    The whole frame when nothing stands out (the contrast check then speaks).
    """
    import cv2

    h, w = full_shape
    full = (0, 0, w, h)
    if f == 1:
        return full
    base, top = _masked_percentiles(dev_s, inner_s, [50, 99.5])
    if not top - base >= 0.5 * settings.min_contrast:
        return full
    mask = cv2.bitwise_and(cv2.compare(dev_s, base + 0.2 * (top - base), cv2.CMP_GT),
                           255, mask=inner_s)
    bx, by, bw, bh = cv2.boundingRect(mask)
    if bw == 0 or bh == 0:
        return full
    probe = settings.soft_probe_px
    mg = (int(math.ceil(settings.max_wall_mm / mm_per_px)) + int(math.ceil(probe))
          + int(math.ceil(3 * settings.blur_sigma_px)) + 2 * f + settings.fov_margin_px + 2)
    x0 = max(0, (bx * f - mg) // f * f)
    y0 = max(0, (by * f - mg) // f * f)
    x1 = min(w, -(-((bx + bw) * f + mg) // f) * f)
    y1 = min(h, -(-((by + bh) * f + mg) // f) * f)
    return (x0, y0, x1, y1)


def _candidate_rois(cands: list[np.ndarray], box: tuple[int, int, int, int], width_px: float
                    ) -> tuple[tuple[int, int, int, int] | None, ...]:
    """An ROI (x0, y0, x1, y1, full-frame pixels) around each vessel candidate's wall points:
    their bounding box widened by a vessel width (background on both sides of its outer walls,
    for the outer-wall test) and cut to ``box``, the rectangle analysed; None for a candidate
    whose ROI would take in more than a tenth of another's points (crossing or side by side
    closer than that: an ROI cannot part them)."""
    x0b, y0b, x1b, y1b = box
    mg = int(math.ceil(width_px)) + 4
    rois: list[tuple[int, int, int, int] | None] = []
    for i, q in enumerate(cands):
        r = (max(x0b, int(q[:, 0].min()) - mg), max(y0b, int(q[:, 1].min()) - mg),
             min(x1b, int(q[:, 0].max()) + 1 + mg), min(y1b, int(q[:, 1].max()) + 1 + mg))
        clean = True
        for j, o in enumerate(cands):
            if j != i and o.size:
                inside = ((o[:, 0] >= r[0]) & (o[:, 0] < r[2])
                          & (o[:, 1] >= r[1]) & (o[:, 1] < r[3]))
                clean &= np.count_nonzero(inside) <= 0.1 * o.shape[0]
        rois.append(r if clean else None)
    return tuple(rois)


def _roi_suggestion(rois) -> str:
    """The candidates' ROIs as the words of an ambiguity error ("" when there are none)."""
    said = [f"--roi {','.join(str(v) for v in r)} (candidate {i + 1})"
            for i, r in enumerate(rois) if r is not None]
    if not said:
        return ("; the candidates lie too close together for a rectangle to part them: draw "
                "the ROI by hand, or crop the frame")
    return ": " + " or ".join(said) + (" (the other lies too close to it for a rectangle)"
                                       if len(said) < len(rois) else "")


class _LowContrast(NoVesselFound):
    """Nothing in the field of view has ``min_contrast`` (a wider blur would only lower it)."""


class _Ambiguous(NoVesselFound):
    """Two vessels about equally good: what is in the frame, not how its edges came out (a
    wider blur would only tip the balance at random)."""


#: Errors after which no other reading is tried: a wider blur, or a coarser resolution, only
#: lowers the contrast, or picks one of two vessels
_NOT_RETRIED = (_LowContrast, _Ambiguous)


class _Unread(Exception):
    """What :func:`_read_frame` raises when none of its tries reads the frame (internal: the
    caller raises ``first``, or a copy that says more).

    Attributes
    ----------
    first : NoVesselFound
        The first try's error (the one about the user's settings), with ``.seen`` when the
        tries got as far as the edges.
    tried : list of WallSettings
        The tries made, in order (only the settings when the frame failed before them).
    paired_width_px : float
        The walls' distance in the first try that paired them (NaN: none did).
    """

    def __init__(self, first: NoVesselFound, tried: list, paired_width_px: float = math.nan):
        super().__init__(str(first))
        self.first, self.tried, self.paired_width_px = first, tried, paired_width_px


def _opacity(gray8, box, bg_s, dev_s, valid, inner_s, f, polarity, settings):
    """The opacity image inside ``box`` (``valid`` is the box's) and the vessel contrast.

    The contrast's sample is the blurred deviation on the quarter-resolution grid inside the
    field; grid points outside the box (background by the box's construction) take the
    quarter-resolution deviation ``dev_s``.
    """
    import cv2

    h, w = gray8.shape
    x0, y0, x1, y1 = box
    sh, sw = bg_s.shape
    bg = _upsample(bg_s, f, (h, w), box, cv2.INTER_LINEAR)
    g = gray8[y0:y1, x0:x1]
    dev = cv2.subtract(bg, g) if polarity == "dark" else cv2.subtract(g, bg)
    dev = cv2.bitwise_and(dev, dev, mask=valid)
    sig = settings.blur_sigma_px
    devb = cv2.GaussianBlur(dev, (0, 0), sig) if sig > 0 else dev
    # grid points f*i inside the box
    i0, j0 = -(-y0 // f), -(-x0 // f)
    i1, j1 = min(sh, -(-y1 // f)), min(sw, -(-x1 // f))
    sub = devb[i0 * f - y0::f, j0 * f - x0::f][:i1 - i0, :j1 - j0]
    if box == (0, 0, w, h):
        grid = sub
    else:
        grid = dev_s.copy()
        grid[i0:i0 + sub.shape[0], j0:j0 + sub.shape[1]] = sub
    base, top = _masked_percentiles(grid, inner_s, [50, 99.5])
    contrast = float(top - base)
    if contrast < settings.min_contrast:
        raise _LowContrast(
            f"no vessel: the strongest {polarity} structure in the field of view has "
            f"{contrast:.1f} gray levels of contrast (< min_contrast "
            f"{settings.min_contrast:g}); check the frame, the ROI or the polarity")
    alpha = OP_CORE / contrast
    op8 = cv2.convertScaleAbs(devb, alpha=alpha, beta=OP_BASE - float(base) * alpha)
    return op8, contrast


# --------------------------------------------------------------------------------------------
# step 3-6: edges, chains, outer walls, pairing


def _sample(img: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Nearest-pixel values at (x, y) (clipped to the image)."""
    h, w = img.shape
    xi = np.rint(x)
    yi = np.rint(y)
    np.clip(xi, 0, w - 1, out=xi)
    np.clip(yi, 0, h - 1, out=yi)
    xi = xi.astype(np.intp)
    yi = yi.astype(np.intp)
    if img.flags.c_contiguous:  # one flat gather instead of a 2-D fancy index
        yi *= w  # in integers: exact for any frame size, float32 positions included
        yi += xi
        return img.ravel().take(yi)
    return img[yi, xi]


def _stamp(shape, xs: np.ndarray, ys: np.ndarray, values, dtype) -> np.ndarray:
    """An image with ``values`` at the points and their 8 neighbours (a 3x3 dilation, so that
    a ray stepping one pixel at a time cannot slip through a thin 8-connected curve)."""
    h, w = shape
    inside = xs.size == 0 or (xs.min() >= 1 and ys.min() >= 1 and xs.max() <= w - 2
                              and ys.max() <= h - 2)
    if inside:  # no point on the border: stamp in place (the result is contiguous)
        img = np.zeros((h, w), dtype)
        flat = img.ravel()
        base = ys * w + xs
        for d in (-w - 1, -w, -w + 1, -1, 1, w - 1, w, w + 1, 0):
            flat[base + d] = values
        return img
    pad = np.zeros((h + 2, w + 2), dtype)
    flat = pad.ravel()
    base = (ys + 1) * (w + 2) + (xs + 1)
    for d in (-(w + 2) - 1, -(w + 2), -(w + 2) + 1, -1, 1, (w + 2) - 1, (w + 2), (w + 2) + 1, 0):
        flat[base + d] = values
    return np.ascontiguousarray(pad[1:-1, 1:-1])


def _edge_chains(edges: np.ndarray, settings: WallSettings):
    """Edge pixels of chains with >= min_chain_px pixels: (xs, ys, labels, n_chains)."""
    import cv2

    # labels only: the chains' sizes are counted over the edge pixels, which is far cheaper
    # than OpenCV's per-pixel statistics on a sparse edge image
    n, lab = _labels(edges)
    nz = cv2.findNonZero(edges)
    if nz is None:
        e = np.zeros(0, np.intp)
        return e, e, e, 0, lab
    nz = nz.reshape(-1, 2)
    xs = nz[:, 0].astype(np.intp)
    ys = nz[:, 1].astype(np.intp)
    lbl = lab[ys, xs].astype(np.intp)
    big = np.bincount(lbl, minlength=n) >= settings.min_chain_px
    big[0] = False
    keep = big[lbl]
    return xs[keep], ys[keep], lbl[keep], np.count_nonzero(big), lab


def _bilinear(img: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    h, w = img.shape
    x = np.clip(x, 0, w - 1.001)
    y = np.clip(y, 0, h - 1.001)
    x0 = np.floor(x).astype(np.intp)
    y0 = np.floor(y).astype(np.intp)
    fx, fy = x - x0, y - y0
    if img.flags.c_contiguous:  # the four neighbours by flat index: one gather each
        flat = img.ravel()
        i = y0 * w
        i += x0
        v00, v01, v10, v11 = flat.take(i), flat.take(i + 1), flat.take(i + w), flat.take(i + w + 1)
    else:
        v00, v01 = img[y0, x0], img[y0, x0 + 1]
        v10, v11 = img[y0 + 1, x0], img[y0 + 1, x0 + 1]
    gx = 1 - fx
    a = v00 * gx + v01 * fx
    b = v10 * gx + v11 * fx
    return a * (1 - fy) + b * fy


def _subpixel(x: np.ndarray, y: np.ndarray, nx: np.ndarray, ny: np.ndarray,
              opac: np.ndarray) -> np.ndarray:
    """Move Canny's pixel-centre edge points along their normal to the gradient maximum.

    The opacity is sampled (bilinear) at -1.5, -0.5, 0.5, 1.5 px along the normal; the three
    differences are the gradient at -1, 0, 1 and a parabola through them gives the peak's
    offset (clipped to half a pixel).
    """
    xf, yf = x.astype(np.float64), y.astype(np.float64)
    t = np.array([-1.5, -0.5, 0.5, 1.5])
    f = _bilinear(opac, xf[:, None] + t * nx[:, None], yf[:, None] + t * ny[:, None]).T
    g_m, g_0, g_p = f[1] - f[0], f[2] - f[1], f[3] - f[2]
    den = g_m - 2 * g_0 + g_p
    with np.errstate(divide="ignore", invalid="ignore"):
        off = np.where(np.abs(den) > 1e-9, 0.5 * (g_m - g_p) / den, 0.0)
    # finite: the samples are of an 8-bit image, and where den is near 0 the offset is 0
    off = np.clip(off, -0.5, 0.5)
    return np.column_stack([xf + off * nx, yf + off * ny])


def _outer_points(xs, ys, lbl, opac, chain_img, *, mm_per_px, settings):
    """Boolean mask of edge points on an outer wall, and their outward unit normals."""
    x = xs.astype(np.float64)
    y = ys.astype(np.float64)
    h, w = opac.shape
    if (xs.size and opac.flags.c_contiguous and xs.min() >= 1 and ys.min() >= 1
            and xs.max() <= w - 2 and ys.max() <= h - 2):  # neighbours by flat index
        flat = opac.ravel()
        base = ys * w + xs
        gx = flat.take(base + 1).astype(np.float64) - flat.take(base - 1)
        gy = flat.take(base + w).astype(np.float64) - flat.take(base - w)
    else:
        gx = _sample(opac, x + 1, y).astype(np.float64) - _sample(opac, x - 1, y)
        gy = _sample(opac, x, y + 1).astype(np.float64) - _sample(opac, x, y - 1)
    gn = np.hypot(gx, gy)
    gn[gn == 0] = 1.0
    nx, ny = -gx / gn, -gy / gn  # outward: toward lower opacity
    k = settings.probe_px
    ks = np.array([[k], [-k], [settings.soft_probe_px]])
    out_v, in_v, far_v = _sample(opac, x + ks * nx, y + ks * ny)  # one gather
    bg = OP_BASE + settings.background_fraction * OP_CORE
    # background outward (at the probe, or a little farther on a soft edge), vessel inward
    ok = (((out_v < bg) | (far_v < bg))
          & (in_v > OP_BASE + settings.vessel_fraction * OP_CORE))
    # no other edge just outside (an inner wall has its outer wall there)
    jmax = max(3, int(math.ceil(settings.max_wall_mm / mm_per_px)))
    idx = np.nonzero(ok)[0]
    if idx.size:
        hit = _ray_sample(chain_img, xs[idx], ys[idx], -nx[idx], -ny[idx],
                          np.arange(2, jmax + 1)) > 0
        ok[idx[hit.any(axis=1)]] = False
    return ok, nx, ny


def _ray_sample(img: np.ndarray, x, y, nx, ny, js, *, outside_zero: bool = False
                ) -> np.ndarray:
    """Nearest-pixel values at (x - j nx, y - j ny) for every point (rows) and j in ``js``
    (columns): rays cast along -n, positions in float32, gathered as :func:`_sample` does
    (rounded half to even). Positions are clipped to the image, or give 0 off it with
    ``outside_zero`` (without a test per sample when the image's border pixels are all 0, where
    a clipped position lands)."""
    import cv2

    h, w = img.shape
    js32 = np.asarray(js, np.float32)
    # x - j nx, with the product's array reused for the difference (the same float32 values)
    px = np.multiply(np.asarray(nx, np.float32)[:, None], js32)
    np.subtract(np.asarray(x, np.float32)[:, None], px, out=px)
    py = np.multiply(np.asarray(ny, np.float32)[:, None], js32)
    np.subtract(np.asarray(y, np.float32)[:, None], py, out=py)
    check = outside_zero and (img[0].any() or img[-1].any() or img[:, 0].any()
                              or img[:, -1].any())
    if not check and img.dtype in (np.uint8, np.uint16) and px.size and max(px.shape) < 32767:
        # the same gather in one pass: OpenCV's nearest remap rounds a float32 position half
        # to even (as np.rint) and replicates the border (as the clip), or gives 0 off the
        # image, where the clip would land on a border pixel that is 0 anyway (OpenCV takes
        # maps of fewer than 32767 rows and columns)
        border = cv2.BORDER_CONSTANT if outside_zero else cv2.BORDER_REPLICATE
        return cv2.remap(img, px, py, cv2.INTER_NEAREST, borderMode=border, borderValue=0)
    inside = ((px >= 0) & (px <= w - 1) & (py >= 0) & (py <= h - 1)) if check else None
    vals = _sample(img, px, py)
    if check:
        vals[~inside] = 0
    return vals


def _first_hit(img: np.ndarray, x, y, nx, ny, jmin: int, jmax: int
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The first nonzero pixel of ``img`` on each ray (x - j nx, y - j ny), j = jmin..jmax.

    ``img`` must be a :func:`_stamp` image (curves grown to 3 px), which a ray crossing it
    meets in at least two consecutive one-pixel steps: the rays are sampled every second
    pixel and the pixel before a hit is looked at too. That finds the first pixel a one-pixel
    march finds at about half the samples, except where a ray only grazes the corner of a
    curve's end (0.07 % of the rays on the frames of ``benchmarks/path_accuracy.py``; the
    march is in ``tests/test_walls.py``). Off the image counts as 0.

    Returns
    -------
    has : (N,) bool
        The ray hit something.
    j : (N,) float
        Distance of the first hit (meaningless where not ``has``).
    value : (N,) ndarray
        ``img`` at the first hit (0 where not ``has``).
    """
    js = np.arange(jmin, jmax + 1, 2)
    if js[-1] != jmax:
        js = np.append(js, jmax)
    vals = _ray_sample(img, x, y, nx, ny, js, outside_zero=True)
    hit = vals > 0
    has = hit.any(axis=1)
    k = np.argmax(hit, axis=1)
    rows = np.arange(k.size)
    j = js[k].astype(np.float64)
    value = vals[rows, k]
    # the skipped pixel just before each hit
    back = np.nonzero(has & (k > 0))[0]
    back = back[js[k[back]] - 1 > js[k[back] - 1]]
    if back.size:
        jb = (js[k[back]] - 1).astype(np.float32)
        px = np.asarray(x, np.float32)[back] - jb * np.asarray(nx, np.float32)[back]
        py = np.asarray(y, np.float32)[back] - jb * np.asarray(ny, np.float32)[back]
        h, w = img.shape
        vb = _sample(img, px, py)
        vb[(px < 0) | (px > w - 1) | (py < 0) | (py > h - 1)] = 0
        ok = vb > 0
        j[back[ok]] = jb[ok]
        value[back[ok]] = vb[ok]
    return has, j, value


def _facing_distance(x, y, nx, ny, hit_img, jmin: int, jmax: int) -> np.ndarray:
    """Distance along the inward normal (-n) to the first pixel of ``hit_img`` (a
    :func:`_stamp` image); nan if none."""
    has, d, _ = _first_hit(hit_img, x, y, nx, ny, jmin, jmax)
    d[~has] = np.nan
    return d


class _ChainEnds:
    """The two ends of outer-wall chains, for :meth:`continues` (computed on demand).

    An end is the chain's extreme point along its principal direction, with the mean outward
    normal and the outward tangent (away from the chain) of its last ``end_px`` pixels.
    """

    def __init__(self, xs, ys, lbl, nx, ny, end_px: float = 12.0):
        self._xs, self._ys, self._nx, self._ny = xs, ys, nx, ny
        self._order = np.argsort(lbl, kind="stable")
        self._sorted = lbl[self._order]
        self._end_px = end_px
        self._cache: dict[int, list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}

    def ends(self, label: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """[(point, outward normal, outward tangent)] for the chain's two ends ([] if tiny)."""
        got = self._cache.get(label)
        if got is not None:
            return got
        lo, hi = np.searchsorted(self._sorted, [label, label + 1])
        idx = self._order[lo:hi]
        out: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        if idx.size >= 6:
            pts = np.column_stack([self._xs[idx], self._ys[idx]]).astype(np.float64)
            nrm = np.column_stack([self._nx[idx], self._ny[idx]]).astype(np.float64)
            c = pts.mean(axis=0)
            d = np.linalg.eigh(np.cov((pts - c).T))[1][:, 1]  # principal direction
            t = (pts - c) @ d
            for sgn, t_end in ((-1.0, float(t.min())), (1.0, float(t.max()))):
                near = sgn * (t - t_end) >= -self._end_px
                n_m = nrm[near].mean(axis=0)
                nn = math.hypot(n_m[0], n_m[1])
                if nn == 0:
                    continue
                n_m = n_m / nn
                tan = np.array([-n_m[1], n_m[0]])
                if np.dot(tan, d) * sgn < 0:
                    tan = -tan
                out.append((pts[int(np.argmin(t)) if sgn < 0 else int(np.argmax(t))], n_m, tan))
        self._cache[label] = out
        return out

    def continues(self, label: int, members: set[int], max_gap_px: float,
                  max_turn_deg: float = 25.0) -> bool:
        """Whether an end of chain ``label`` meets an end of a chain in ``members`` across a gap
        of at most ``max_gap_px``: the ends face each other along the wall (tangents opposite,
        normals alike within ``max_turn_deg``) and the gap runs along the wall (its offset
        across the wall at most 2 px + 15 % of its length)."""
        cos_t = math.cos(math.radians(max_turn_deg))
        for pa, na, ta in self.ends(label):
            for m in members:
                for pb, nb, tb in self.ends(m):
                    g = pb - pa
                    dist = math.hypot(g[0], g[1])
                    if (dist <= max_gap_px and float(np.dot(na, nb)) >= cos_t
                            and float(np.dot(ta, tb)) <= -cos_t
                            and float(np.dot(g, ta)) >= -2.0
                            and abs(float(np.dot(g, na))) <= 2.0 + 0.15 * dist):
                        return True
        return False


def _pair_walls(xs, ys, lbl, nx, ny, opac, shape, *, mm_per_px, settings):
    """Cast rays inward from outer points to the facing outer wall across the vessel.

    Returns
    -------
    None, or (members, width_px, votes, second, rival)
        ``members``: bool mask of the outer points on the chosen vessel's chains; ``width_px``:
        median distance between facing walls; ``votes``: rays that found the facing wall;
        ``second``: votes of the best vessel candidate on chains disjoint from the chosen one
        (a candidate that is a piece of the chosen vessel itself is taken into it instead, a
        side branch of it is left out, and the vessel that a chosen branch leaves replaces it,
        :func:`_vessel_relation`; then the next one is weighed);
        ``rival``: when ``second`` reaches ``ambiguity_ratio`` of ``votes`` (the frame is
        refused as ambiguous), the bool mask of the outer points on that candidate's chains,
        grown as the chosen one is (for the failure's figure and the ROIs it suggests); else
        None.
    """

    h, w = shape
    lab_img = _stamp((h, w), xs, ys, lbl, np.uint16 if lbl.max(initial=0) < 65535 else np.int32)
    n = xs.size
    step = max(1, n // 400)
    sel = np.arange(0, n, step)
    jmin = max(3, int(settings.min_width_mm / mm_per_px))
    jmax = max(jmin + 2, int(math.ceil(settings.max_width_mm / mm_per_px)))
    has, jh, hv = _first_hit(lab_img, xs[sel], ys[sel], nx[sel], ny[sel], jmin, jmax)
    rows = np.nonzero(has)[0]
    if rows.size == 0:
        return None
    jhit = jh[rows]
    partner = hv[rows]
    src = lbl[sel[rows]]
    # the middle of a pair must be vessel
    mx = xs[sel[rows]] - 0.5 * jhit * nx[sel[rows]]
    my = ys[sel[rows]] - 0.5 * jhit * ny[sel[rows]]
    level = OP_BASE + settings.vessel_fraction * OP_CORE  # opacity that counts as vessel
    good = _sample(opac, mx, my) > level
    src, partner, jhit = src[good], partner[good], jhit[good]
    if src.size == 0:
        return None
    mid = np.column_stack([mx[good], my[good]])  # the pairs' middles: on the centreline
    a = np.minimum(src, partner).astype(np.int64)
    b = np.maximum(src, partner).astype(np.int64)
    big = 1 << 31
    key = a * big + b
    keys, counts = np.unique(key, return_counts=True)
    order = np.argsort(counts)[::-1]
    best = int(order[0])
    if counts[best] < settings.min_votes:
        return None
    pairs = [(int(k // big), int(k % big), int(c))
             for k, c in zip(keys[order], counts[order], strict=True)]

    @functools.cache  # asked again for the same pair by every sweep of grow() and each seed
    def pair_width(p: int, q: int) -> float:
        return _quantile(jhit[key == p * big + q], 50)

    ends = _ChainEnds(xs, ys, lbl, nx, ny)

    def votes_on(chains: set[int]) -> int:  # the votes of the pairs within these chains
        return sum(c for p, q, c in pairs if p in chains and q in chains)

    def grow(seed: tuple[int, int, int]) -> tuple[set[int], int]:
        """The vessel grown from one pair of chains, and its votes."""
        members = {seed[0], seed[1]}
        width0 = pair_width(seed[0], seed[1])
        # gaps of up to 2.5 vessel widths along a wall (two, then 2.5 and 3 and 4 were
        # compared on path_stress seeds 7, 11, 13 and 17: 2.5 read five more frames of 1,800
        # than two, which had raised; three added a reversed reading, four nothing more; none
        # turned silent)
        gap = 2.5 * width0
        for _ in range(8):
            # chains that face the vessel's chains belong to it (gaps, branches), and so does a
            # facing pair as wide as the vessel of which one chain continues one of the
            # vessel's: a wall broken where its edge is weak comes in pieces that face each
            # other, not the vessel's chains (a chain that faces itself, around a vessel's
            # rounded end, joins only by facing)
            grown = False
            for p, q, c in pairs:
                if c < settings.min_votes:
                    break
                pin, qin = p in members, q in members
                if (pin != qin) or (
                        not pin and p != q
                        and abs(pair_width(p, q) - width0) <= 0.25 * width0 + 1.5
                        and (ends.continues(p, members, gap) or ends.continues(q, members, gap))):
                    members |= {p, q}
                    grown = True
            if not grown:
                break
        return members, votes_on(members)

    # the vessel is grown from the pair with the most votes. When that pair is one chain facing
    # itself (around a rounded end) it may be a side branch's end: a large vessel whose walls
    # Canny broke into many pieces splits its votes over many pairs, each of which the branch
    # end outvotes (path_stress: a 14.6 mm vessel read from its 7 mm branch, "no curved part").
    # Then the vessels grown from the next three pairs are weighed too, if they are clearly
    # wider (a branch is narrower than the vessel it leaves; the width test keeps a small
    # tube whose own end faces itself, IM6's hook, from losing to the tubes around it), and the
    # one with the most votes is the vessel
    members, best = grow(pairs[0])
    if pairs[0][0] == pairs[0][1]:
        w_end = pair_width(pairs[0][0], pairs[0][1])
        tried = [members]
        for seed in pairs[1:4]:
            if (seed[2] < settings.min_votes
                    or any(seed[0] in m and seed[1] in m for m in tried)
                    or pair_width(seed[0], seed[1]) < 1.5 * w_end + 3.0):
                continue
            m, v = grow(seed)
            tried.append(m)
            if v > best:
                members, best = m, v
    votes = best
    n_lbl = int(max(lbl.max(initial=0), partner.max(initial=0))) + 1

    def table(chains: set[int]) -> np.ndarray:  # chain label -> in the set (not np.isin)
        is_in = np.zeros(n_lbl, bool)
        is_in[list(chains)] = True
        return is_in

    def on(chains: set[int]) -> np.ndarray:  # the rays between two of these chains
        is_in = table(chains)
        return is_in[src] & is_in[partner]

    # the best candidate on chains disjoint from the vessel's. One as good as the vessel is
    # refused as a second vessel, unless it is a piece of the same one, or one of the two is a
    # side branch of the other (:func:`_vessel_relation`). Where Canny broke a faint outer wall
    # into pieces farther apart than grow() bridges, one vessel's pieces split its votes
    # (path_stress "issue ranges", seed 11 #123: a 7.8 mm vessel in two pieces of 55 votes
    # each, 110 px apart, refused as two vessels and not tried at the wider blur that reads
    # it): such a piece is taken into the vessel. A side branch, whose two walls run unbroken
    # while the vessel's break, can outvote each piece of the vessel (path_stress: four frames
    # refused as two vessels, the branch first): a branch is left out, and when the branch is
    # what was chosen, the vessel it leaves takes its place. Then the next candidate is weighed
    left_out: set[int] = set()
    while True:
        second, rival_seed = 0, None
        taken = members | left_out
        for p, q, c in pairs:
            if p not in taken and q not in taken:
                second, rival_seed = c, (p, q, c)
                break
        if rival_seed is None or second < settings.ambiguity_ratio * votes:
            rival_chains = None
            break
        rival_chains = grow(rival_seed)[0] - members - left_out
        in_m, in_r = on(members), on(rival_chains)
        rel = _vessel_relation(mid[in_m], jhit[in_m], mid[in_r], jhit[in_r], opac, level)
        if rel == "same":
            members |= rival_chains
        elif rel == "b_branch":
            left_out |= rival_chains
        elif rel == "a_branch":
            left_out |= members
            members = rival_chains
        else:
            break
        votes = votes_on(members)
    is_member = table(members)
    width = _quantile(jhit[is_member[src] & is_member[partner]], 50)
    rival = table(rival_chains)[lbl] if rival_chains is not None else None
    return is_member[lbl], width, int(votes), int(second), rival


def _vessel_relation(mid_a: np.ndarray, w_a: np.ndarray, mid_b: np.ndarray, w_b: np.ndarray,
                     opac: np.ndarray, level: float) -> str | None:
    """How two vessel candidates (their pairs' middles, (x, y) px, and the pairs' widths) are
    related: "same" (pieces of one vessel), "a_branch" or "b_branch" (that one is a side branch
    of the other), or None (two vessels, as far as this can tell).

    A side branch is narrower than the vessel it leaves (under 0.7 of its width; 0.6 in the
    renderer) and joins it: the two lie in one connected region of vessel opacity (``level``).
    Pieces of one vessel are as wide (within 25 % + 1.5 px), are joined by vessel opacity at
    nine in ten of the pixels of the line between their nearest middles, and run the same way
    there (their middles within a width of there, within 30 deg) and along that line when it
    is longer than a width (within 30 deg of both). Two vessels side by side are apart across
    background; vessels that cross run different ways where they meet; a piece a bend away,
    whose chord leaves the vessel, is not joined along it.
    """
    if mid_a.shape[0] < 3 or mid_b.shape[0] < 3:
        return None
    wa, wb = _quantile(w_a, 50), _quantile(w_b, 50)
    d2 = ((mid_a[:, None, :] - mid_b[None, :, :]) ** 2).sum(axis=2)
    i, j = np.unravel_index(int(np.argmin(d2)), d2.shape)
    pa, pb = mid_a[i], mid_b[j]
    g = pb - pa
    gap = math.hypot(g[0], g[1])
    if min(wa, wb) < 0.7 * max(wa, wb):  # a branch? It joins the vessel's opacity
        import cv2

        _, comp = cv2.connectedComponents((opac > level).astype(np.uint8), connectivity=8)
        ca, cb = _sample(comp, np.array([pa[0], pb[0]]), np.array([pa[1], pb[1]]))
        if ca == 0 or ca != cb:
            return None
        return "b_branch" if wb < wa else "a_branch"
    n = max(2, int(math.ceil(gap)) + 1)
    t = np.linspace(0.0, 1.0, n)
    if np.mean(_sample(opac, pa[0] + t * g[0], pa[1] + t * g[1]) > level) < 0.9:
        return None
    if abs(wa - wb) > 0.25 * max(wa, wb) + 1.5:
        return None
    cos30 = math.cos(math.radians(30.0))
    dirs = []
    for mids, p0 in ((mid_a, pa), (mid_b, pb)):
        near = mids[np.hypot(mids[:, 0] - p0[0], mids[:, 1] - p0[1]) <= max(wa, wb)]
        if near.shape[0] < 3:
            return None
        ev, vec = np.linalg.eigh(np.cov((near - near.mean(axis=0)).T))
        if ev[1] <= 4.0 * max(ev[0], 1e-12):  # no clear direction there
            return None
        dirs.append(vec[:, 1])
    if abs(float(dirs[0] @ dirs[1])) < cos30:
        return None
    if gap > max(wa, wb) and min(abs(float(d @ g)) for d in dirs) < cos30 * gap:
        return None
    return "same"


def _split_sides(nx: np.ndarray, ny: np.ndarray) -> np.ndarray:
    """Assign outer-wall points to the two sides of the vessel from their outward normals.

    Along a vessel that turns by less than 180 deg, the normals of one wall fill an arc of
    directions and those of the other wall the opposite arc; the dividing diameter is the one
    through the emptiest pair of opposite directions.

    Returns
    -------
    side : (N,) bool ndarray
        True for one wall, False for the other.
    """
    om = np.degrees(np.arctan2(ny, nx))
    hist = np.bincount(np.floor(np.mod(om, 360.0)).astype(np.intp) % 360, minlength=360)
    k = 5
    hs = np.convolve(np.concatenate([hist[-k:], hist, hist[:k]]), np.ones(2 * k + 1),
                     mode="valid")
    fold = hs[:180] + hs[180:]
    mn = fold.min()
    zero = np.nonzero(fold <= mn)[0]
    # middle of the longest run of minimal bins (circular over 180)
    runs, start = [], zero[0]
    for i0, i1 in zip(zero[:-1], zero[1:], strict=False):
        if i1 != i0 + 1:
            runs.append((start, i0))
            start = i1
    runs.append((start, zero[-1]))
    r0, r1 = max(runs, key=lambda r: r[1] - r[0])
    gamma = 0.5 * (r0 + r1) + 0.5
    return np.mod(om - gamma, 360.0) < 180.0


# --------------------------------------------------------------------------------------------
# step 7: split each wall into straight part(s) and arc, fit


def _line_fit(p: np.ndarray) -> LineFit:
    """:func:`coast_vision.fitting.fit_line` (the same TLS line, direction oriented from the
    first point toward the last, RMS perpendicular distance) from the 2x2 scatter matrix in
    closed form instead of an SVD of the points (this stage fits many small sets)."""
    n = p.shape[0]
    if n < 2:
        raise ValueError(f"need at least 2 points to fit, got {n}")
    c = p.sum(axis=0) / n
    q = p - c
    qx, qy = q[:, 0], q[:, 1]
    sxx, syy, sxy = float(qx @ qx), float(qy @ qy), float(qx @ qy)
    if sxx + syy == 0:
        raise ValueError("all points coincide; a line is not defined")
    ang = 0.5 * math.atan2(2.0 * sxy, sxx - syy)
    dx, dy = math.cos(ang), math.sin(ang)
    if (p[-1, 0] - p[0, 0]) * dx + (p[-1, 1] - p[0, 1]) * dy < 0:
        dx, dy = -dx, -dy
    half = 0.5 * (sxx - syy)
    lam = max(0.5 * (sxx + syy) - math.hypot(half, sxy), 0.0)
    return LineFit(float(c[0]), float(c[1]), dx, dy, math.sqrt(lam / n), int(n))


def _quantile(x: np.ndarray, q: float) -> float:
    """``np.percentile(x, q)`` (linear method) by a partial sort."""
    n = x.size
    pos = q / 100.0 * (n - 1)
    k = int(math.floor(pos))
    fr = pos - k
    if fr > 0 and k + 1 < n:
        part = np.partition(x, (k, k + 1))
        return float(part[k] + fr * (part[k + 1] - part[k]))
    return float(np.partition(x, k)[k])


def _median(x: np.ndarray) -> float:
    """``np.median`` of a 1-D float array, to the last bit (the mean of the two middle values
    of an even count, as it takes it), without its NaN check, which imports ``numpy.ma``
    (10-20 ms at the first call in every process: a batch worker's first frame)."""
    n = x.size
    k = n // 2
    if n % 2:
        return float(np.partition(x, k)[k])
    part = np.partition(x, (k - 1, k))
    return float((part[k - 1] + part[k]) / 2.0)


def _robust_line(p: np.ndarray, thr: float, min_pts: int) -> tuple[LineFit, np.ndarray] | None:
    """The fixed point of fitting the points and keeping those within ``max(thr, 2.5 rms)``
    of the fit, started from them all (at most four refits); None when fewer than
    ``min_pts`` are left."""
    if p.shape[0] < min_pts:
        return None
    mask = np.ones(p.shape[0], bool)
    lf = None
    for _ in range(4):
        if np.count_nonzero(mask) < min_pts:
            return None
        lf = _line_fit(p[mask])
        d = np.abs(lf.distances(p))
        new = d < max(thr, 2.5 * lf.rms)
        if np.array_equal(new, mask):
            return lf, mask  # converged: lf is the fit of exactly these points
        mask = new
    if np.count_nonzero(mask) < min_pts:
        return None
    return _line_fit(p[mask]), mask


class _Circle(NamedTuple):
    """A circle from the trimmed Hyper fits, without standard errors (see ``_robust_circle``)."""

    center_x: float
    center_y: float
    radius: float
    rms: float
    n_points: int


def _robust_circle(p: np.ndarray, thr: float, min_pts: int) -> tuple[_Circle, np.ndarray] | None:
    """Trimmed circle fit: Hyper fits, each dropping the points beyond ``max(thr, 2.5 rms)`` of
    the last, until the kept set no longer changes (at most 4). Returns the Hyper circle of the
    kept points as a :class:`_Circle` (no standard errors: its callers want only the circle,
    the pieces are refitted later) and the kept mask, or None."""
    if p.shape[0] < min_pts:
        return None
    if not np.isfinite(p).all():
        return None
    mask = np.ones(p.shape[0], bool)
    circ = rms = None
    converged = False
    for _ in range(4):
        if np.count_nonzero(mask) < min_pts:
            return None
        circ = _hyper_circle(p[mask])
        if circ is None:
            return None
        d = np.abs(np.hypot(p[:, 0] - circ[0], p[:, 1] - circ[1]) - circ[2])
        rms = math.sqrt(float(np.mean(d[mask] ** 2)))
        new = d < max(thr, 2.5 * rms)
        if np.array_equal(new, mask):
            converged = True
            break
        mask = new
    n = np.count_nonzero(mask)
    if n < min_pts:
        return None
    if not converged:  # the last fit was of the previous mask: fit the kept points
        circ = _hyper_circle(p[mask])
        if circ is None:
            return None
        d = np.abs(np.hypot(p[mask, 0] - circ[0], p[mask, 1] - circ[1]) - circ[2])
        rms = math.sqrt(float(np.mean(d ** 2)))
    if not math.isfinite(circ[2]):
        return None
    return _Circle(float(circ[0]), float(circ[1]), float(circ[2]), rms, n), mask


def _dir_std(p: np.ndarray, lf: LineFit) -> float:
    """Standard error of a TLS line's direction (radians)."""
    t = (p[:, 0] - lf.point_x) * lf.direction_x + (p[:, 1] - lf.point_y) * lf.direction_y
    s = float(np.sqrt(np.sum((t - t.mean()) ** 2)))
    return float(lf.rms / s) if s > 0 else math.inf


@dataclass
class _Wall:
    line: LineFit
    line_pts: np.ndarray
    circle: CircleFit
    arc_pts: np.ndarray
    exit: LineFit | None
    exit_pts: np.ndarray
    arc_end_angle: float  # signed angle (travel sense) of the last arc point from T1, rad
    beyond_px: float  # arc length from the arc's end to the farthest wall point past it


def _heading_peaks(psi: np.ndarray, tol_deg: float) -> list[float]:
    """Up to two peaks (deg) of the circular histogram of headings, >= 3 tol apart."""
    bins = np.bincount(np.floor(np.mod(psi, 360.0)).astype(np.intp) % 360, minlength=360)
    k = int(max(1, round(tol_deg)))
    ker = np.ones(2 * k + 1)
    sm = np.convolve(np.concatenate([bins[-k:], bins, bins[:k]]), ker, mode="valid")
    peaks = []
    sm = sm.astype(float)
    for _ in range(2):
        i = int(np.argmax(sm))
        if sm[i] <= 0:
            break
        peaks.append(float(i) + 0.5)
        lo = i - int(3 * tol_deg)
        idx = np.arange(lo, i + int(3 * tol_deg) + 1) % 360
        sm[idx] = 0
    return peaks


def _end_headings(psi: np.ndarray, tol_deg: float, min_points: int) -> list[float]:
    """Headings (deg) of the straight parts: the two ends of the range of wall headings.

    Along a line-arc-line wall the heading is constant on each straight and turns monotonically
    on the arc, so the straights sit at the two ends of the (circular) heading range. An end is
    kept when at least ``min_points`` headings lie within ``tol_deg`` of it; the end with more
    such points comes first.
    """
    if psi.size == 0:
        return []
    z = np.exp(1j * np.radians(psi)).mean()
    ref = float(np.degrees(np.angle(z)))
    d = _angdiff(psi, ref)
    # counts within +-tol of each 1-degree heading; the ends are the outermost headings with
    # at least min_points (sparse outliers beyond them do not count)
    k = max(1, int(round(tol_deg)))
    hist = np.bincount(np.clip(np.floor(d + 180.0).astype(np.intp), 0, 359), minlength=360)
    win = np.convolve(hist, np.ones(2 * k + 1), mode="same")
    sig = np.nonzero(win >= min_points)[0]
    if sig.size == 0:
        return []
    ends = []
    w3 = int(3 * tol_deg)
    for i0, i1 in ((sig[0], min(359, sig[0] + w3)), (max(0, sig[-1] - w3), sig[-1])):
        j = i0 + int(np.argmax(win[i0:i1 + 1]))
        pk = j - 180.0 + 0.5
        near = np.abs(d - pk) <= tol_deg
        if np.count_nonzero(near) >= min_points:
            pk = _quantile(d[near], 50)
            near = np.abs(d - pk) <= tol_deg
        if np.count_nonzero(near) >= min_points:
            ends.append((np.count_nonzero(near), (pk + ref) % 360.0))
    if len(ends) == 2 and abs(_angdiff(ends[0][1], ends[1][1])) < 3 * tol_deg:
        ends = [max(ends)]
    ends.sort(key=lambda t: -t[0])
    return [h for _, h in ends]


#: What the errors of a wall without a straight part say to do.
_NO_STRAIGHT_HINT = "give --roi that takes in the straight before the bend, or --start on it"


def _angdiff(a, b):
    """a - b wrapped to (-180, 180] degrees."""
    return (np.asarray(a) - b + 180.0) % 360.0 - 180.0


_RANGES: dict[int, np.ndarray] = {}


def _grid(lo: float, hi: float, n: int) -> np.ndarray:
    """``np.linspace(lo, hi, n)`` to the last bit (the same arithmetic), without its call
    overhead (this stage makes a dozen small grids per frame)."""
    r = _RANGES.get(n)
    if r is None:
        r = _RANGES[n] = np.arange(n, dtype=np.float64)
    g = r * ((hi - lo) / (n - 1))
    g += lo
    g[-1] = hi
    return g


def _arc_end_search(rho: np.ndarray, ang_t: np.ndarray, R: float, mr: float,
                    thr: float) -> float:
    """Angle (travel sense, from T1) where a wall's arc ends and its exit straight begins.

    For each candidate end angle phi the wall is the arc up to phi and the tangent line at phi
    beyond it; the truncated squared residual is minimised over phi (coarse grid, then fine).
    With no exit straight the minimum is at the arc's last point.
    """
    sel = (ang_t > mr) & (ang_t < math.pi) & (np.abs(rho - R) < 10.0 * thr + 0.5 * R)
    n = np.count_nonzero(sel)
    if n < 3:
        return float(np.max(ang_t)) if ang_t.size else 0.0
    r, a = rho[sel], ang_t[sel]
    if n > 300:
        keep = _grid(0.0, n - 1.0, 300).astype(np.intp)  # np.linspace's indices
        r, a = r[keep], a[keep]
        n = 300
    amax = float(a.max())
    t2 = thr * thr
    res_arc = np.minimum((r - R) ** 2, t2)
    # r cos(a - phi) - R = [X, Y, -R] . [cos(phi), sin(phi), 1] with X, Y = r cos(a), r sin(a):
    # one matrix product per grid; beyond a quarter turn it is negative, so the residual
    # exceeds R^2 >= t2 and is truncated, as with the cosine clipped at 90 deg
    xy1 = np.empty((n, 3))
    np.multiply(r, np.cos(a), out=xy1[:, 0])
    np.multiply(r, np.sin(a), out=xy1[:, 1])
    xy1[:, 2] = -R

    def cost(phis: np.ndarray, rows) -> np.ndarray:
        ar, ra = a[rows, None], res_arc[rows, None]
        if R >= thr:
            w = np.empty((3, phis.size))
            np.cos(phis, out=w[0])
            np.sin(phis, out=w[1])
            w[2] = 1.0
            res = xy1[rows] @ w
        else:
            res = r[rows, None] * np.cos(np.clip(ar - phis[None, :], 0.0, 0.5 * math.pi)) - R
        res *= res
        np.minimum(res, t2, out=res)
        np.copyto(res, ra, where=ar <= phis[None, :])  # the arc's residual up to phi
        return res.sum(axis=0)

    lo = _quantile(a, 5)
    coarse = _grid(lo, amax, 48)
    cc = cost(coarse, slice(None))
    j = int(np.flatnonzero(cc <= cc.min() + 1e-9)[0])
    step = coarse[1] - coarse[0] if coarse.size > 1 else 0.01
    fine = _grid(coarse[j] - step, coarse[j] + step, 25)
    # the points before the fine grid are on the arc for every candidate there: the same
    # term in every cost, left out (most of the arc; the argmin does not change)
    rows = np.flatnonzero(a >= fine[0])
    if rows.size == 0:
        return float(fine[0])
    cf = cost(fine, rows)
    return float(fine[int(np.flatnonzero(cf <= cf.min() + 1e-9)[0])])


def _longest_run(t: np.ndarray, gap: float) -> float:
    """Length of the longest stretch of the positions ``t`` without a gap wider than ``gap``
    (the extent of a straight's points along it, not counting stray points far off it)."""
    t = np.sort(t)
    cut = np.flatnonzero(np.diff(t) > gap)
    lo = np.concatenate([[0], cut + 1])
    hi = np.concatenate([cut, [t.size - 1]])
    return float(np.max(t[hi] - t[lo]))


def _narrow(sel: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """The mask ``sel`` with only those of its True entries kept that ``keep`` (one entry per
    True of ``sel``, in order) marks."""
    out = np.zeros_like(sel)
    out[np.nonzero(sel)[0][keep]] = True
    return out


def _split_wall(p: np.ndarray, psi: np.ndarray, peaks: list[float], entry_peak: int,
                settings: WallSettings, center_hint: np.ndarray | None = None,
                exit_trim_px: float = 0.0, _retries: int = 2) -> _Wall:
    """Split one wall's points into entry straight, arc and exit straight; fit each.

    ``center_hint`` (the other wall's arc centre; the walls are concentric) replaces the RANSAC
    start of the arc when the points around it at one radius fit a circle cleanly.
    ``exit_trim_px``: the exit straight's points within this distance (along it) of its
    farthest one are left out of its fit. A vessel that ends does so in a rounded end as wide as
    the vessel, whose first points still lie within the inlier distance of the straight and tilt
    a short one toward the centreline (theta read 2-4 deg low on 3-8 mm exits; at 10 mm the
    two walls disagreed). Half the vessel's width is passed; on an exit that runs out of the
    view it only drops a few of many points.
    """
    thr = settings.ransac_threshold_px
    tol = settings.heading_tolerance_deg
    pk_in = peaks[entry_peak]
    pk_out = peaks[1 - entry_peak] if len(peaks) > 1 else None
    d_in = _angdiff(psi, pk_in)
    near_in = np.abs(d_in) <= tol
    r = _robust_line(p[near_in], thr, settings.min_line_points)
    if r is None:
        raise NoVesselFound(f"a wall has no straight part ({np.count_nonzero(near_in)} points near "
                            f"its entry heading); the vessel may be all curve in this view: "
                            f"{_NO_STRAIGHT_HINT}")
    line, _ = r
    # a second heading peak is an exit straight only at the end of the turn: few headings
    # beyond it (else it is a dense stretch of the arc itself)
    if pk_out is not None:
        sp = _angdiff(pk_out, pk_in)
        dd0 = d_in * (1.0 if sp > 0 else -1.0)
        between = np.count_nonzero((dd0 > 1.5 * tol) & (dd0 < abs(sp) - 1.5 * tol))
        beyond = np.count_nonzero(dd0 > abs(sp) + 2 * tol)
        at_peak = np.count_nonzero(np.abs(_angdiff(psi, pk_out)) <= tol)
        if beyond > max(0.25 * between, 0.5 * at_peak):
            pk_out = None
    # the arc lies on the side of headings that the wall turns toward
    if pk_out is not None:
        span = _angdiff(pk_out, pk_in)
    else:
        far = d_in[np.abs(d_in) > 2 * tol]
        if far.size < settings.min_arc_points:
            raise NoVesselFound("a wall has no curved part: its edge headings do not turn (the "
                                "vessel found is straight here, or its bend's edges were not "
                                "found); give --roi around the bend")
        span = float(np.sign(_quantile(far, 50))) * _quantile(np.abs(far), 95)
    sgn = 1.0 if span > 0 else -1.0
    dd = d_in * sgn
    # the arc's points are the headings a margin inside the two straights' (whose headings
    # scatter by about the tolerance). On a gentle bend 1.5 tolerances at each end leave few
    # of them (a 21 deg bend: 9 of its 21 deg; path_stress raised "arcs disagree" there), so
    # the margin is at most a quarter of the turn (a third and a fifth were compared on
    # path_stress seeds 7, 11, 13, 17: a fifth read more frames but added a silent one)
    mg = min(1.5 * tol, 0.25 * abs(span))
    arc_sel = (dd > mg) & (dd < abs(span) - (mg if pk_out is not None else 0))
    rc = None
    if center_hint is not None and np.count_nonzero(arc_sel) >= settings.min_arc_points:
        q = p[arc_sel]
        rho = np.hypot(q[:, 0] - center_hint[0], q[:, 1] - center_hint[1])
        near = np.abs(rho - _quantile(rho, 50)) < 3.0 * thr
        r0 = _robust_circle(q[near], thr, settings.min_arc_points) \
            if np.count_nonzero(near) >= settings.min_arc_points else None
        if r0 is not None and r0[0].rms < 0.5 * thr and \
                math.hypot(r0[0].center_x - center_hint[0], r0[0].center_y - center_hint[1]) \
                < 0.1 * r0[0].radius + 5.0 * thr:
            arc_sel = _narrow(_narrow(arc_sel, near), r0[1])
            rc = r0
    if rc is None and np.count_nonzero(arc_sel) >= settings.min_arc_points:
        # a trimmed Hyper fit first: on a clean curved part (nearly every point kept, a small
        # rms) it is the circle RANSAC would find, at a fraction of the cost; else RANSAC
        r0 = _robust_circle(p[arc_sel], thr, settings.min_arc_points)
        if r0 is not None and r0[0].rms < 0.2 * thr and r0[1].mean() >= 0.95:
            arc_sel = _narrow(arc_sel, r0[1])
            rc = r0
    if rc is None and np.count_nonzero(arc_sel) >= settings.min_arc_points:
        try:
            cf0, inl = fit_circle_ransac(p[arc_sel], threshold=thr, max_trials=128, rng=0,
                                         method="hyper")
            if np.count_nonzero(inl) >= settings.min_arc_points and math.isfinite(cf0.radius):
                arc_sel = _narrow(arc_sel, inl)
                rc = (cf0, inl)
        except ValueError:
            rc = None
    if rc is None:
        raise NoVesselFound(f"a wall has no arc: {np.count_nonzero(arc_sel)} points on its "
                            "curved part do not fit a circle (noise, or another edge crossing "
                            "the bend); try --roi around the bend or another frame")
    circ = None  # the reported fit: geometric, made in the last refinement
    geom = (rc[0].center_x, rc[0].center_y, rc[0].radius)  # the circle the pieces are cut by
    # geometric refinement: assign points to the pieces in travel order
    m = settings.split_margin_px
    line_pts = arc_pts = exit_pts = np.zeros((0, 2))
    exit_line = None
    arc_end = 0.0
    beyond_px = 0.0
    cut = None  # (rho, ang_t, phi2, R, mr) of the last pass that assigned the pieces
    for it in range(max(1, settings.refine_iterations)):
        c = np.array(geom[:2])
        u, _, f1 = _toward(line, c)  # toward the arc; f1 the tangent point
        t_in = (p - f1) @ u
        d_line = np.abs((p - f1) @ np.array([-u[1], u[0]]))
        r0 = f1 - c
        rn = float(np.linalg.norm(r0))
        if rn == 0:
            break
        r0 = r0 / rn
        v = p - c
        rho = np.hypot(v[:, 0], v[:, 1])
        ang = np.arctan2(r0[0] * v[:, 1] - r0[1] * v[:, 0], v @ r0)  # image sense, from T1
        s_ang = 1.0 if _quantile(ang[arc_sel], 50) >= 0 else -1.0  # travel sense
        ang_t = s_ang * ang
        R = geom[2]
        d_arc = np.abs(rho - R)
        mr = m / max(R, 1.0)
        phi2 = _arc_end_search(rho, ang_t, R, mr, settings.ransac_threshold_px)
        in_line = (t_in < -m) & (d_line < thr)
        in_arc = (ang_t > mr) & (ang_t < phi2 - mr) & (d_arc < thr)
        if (np.count_nonzero(in_line) < settings.min_line_points
                or np.count_nonzero(in_arc) < settings.min_arc_points):
            break
        lp, ap = p[in_line], p[in_arc]
        # trimmed: a line tilted by a group of points off it at one end keeps that group
        # within thr of itself, refit after refit (path_stress "begins in view" seed 7 #128:
        # ten points of a rounded end, 3.6 px inside the wall, held a line 0.8 deg off)
        rl = _robust_line(lp, thr, settings.min_line_points)
        if rl is not None:
            line, keep = rl
            lp = lp[keep]
        else:  # (too few left within thr of one line: as before, the fit of them all)
            line = _line_fit(lp)
        last = it == max(1, settings.refine_iterations) - 1
        if last:  # the reported fit: geometric, with its standard errors
            try:
                circ = fit_circle(ap, method="geometric")
            except ValueError:
                break
            geom = (circ.center_x, circ.center_y, circ.radius)
        else:  # an intermediate Hyper refit: centre and radius only
            g = _hyper_circle(ap)
            if g is None:
                break
            geom, circ = g, None
        arc_sel = in_arc
        line_pts, arc_pts = lp, ap
        arc_end = s_ang * phi2
        cut = (rho, ang_t, phi2, R, mr)
    if cut is not None:
        # the exit straight of the last pass's pieces: on the tangent line at phi2, beyond it
        # (cut once, here: a pass's exit is used only when no later pass assigns the pieces)
        rho_c, ang_c, phi_c, R_c, mr_c = cut  # (a pass that broke off may follow it)
        past = ang_c[ang_c > phi_c]
        beyond_px = float(past.max() - phi_c) * R_c if past.size else 0.0
        d_exit = np.abs(rho_c * np.cos(ang_c - phi_c) - R_c)
        in_exit = (ang_c > phi_c + mr_c) & (ang_c - phi_c < 0.5 * math.pi) & (d_exit < thr)
        if exit_trim_px > 0 and np.count_nonzero(in_exit):
            ie = np.flatnonzero(in_exit)
            along = rho_c[ie] * np.sin(ang_c[ie] - phi_c)  # distance along the exit from T2
            in_exit[ie[along > float(along.max()) - exit_trim_px]] = False
        if np.count_nonzero(in_exit) >= settings.min_line_points:
            exit_pts = p[in_exit]
            exit_line = _line_fit(exit_pts)
    if exit_line is None and pk_out is not None and arc_pts.shape[0] > 0:
        # a short exit straight: the points at the exit heading beyond the arc's end
        sel = (np.abs(_angdiff(psi, pk_out)) <= tol) & (ang_t > phi2 - mr)
        if np.count_nonzero(sel) >= max(5, settings.min_line_points // 2):
            rl = _robust_line(p[sel], thr, max(5, settings.min_line_points // 2))
            if rl is not None:
                exit_line, exit_pts = rl[0], p[sel][rl[1]]
    if circ is None and arc_pts.shape[0] >= 3:  # refinement stopped after a Hyper refit
        circ = fit_circle(arc_pts, method="hyper")
    if line_pts.shape[0] == 0 or arc_pts.shape[0] == 0:
        first = rc[0]
        raise NoVesselFound(
            "a wall could not be split into a straight part and an arc: the circle first "
            f"fitted to its curved part (radius {first.radius:.1f} px, {first.n_points} points) "
            "does not continue its straight part (straight "
            f"{int(line_pts.shape[0])}, arc {int(arc_pts.shape[0])} points after refinement); "
            "another edge (a crossing vessel, a border) is probably taken for the curve: "
            "tighten --roi around one vessel")
    if _retries > 0:
        # the entry heading is the densest one near the end of the wall's heading range; on a
        # gentle bend behind a short straight the arc's first degrees hold more points than
        # the straight does, and that heading is a tangent of the arc. The wall's points then
        # run on before the fitted straight, turned back from it toward the true entry
        # heading (path_stress: a 27 mm straight read as 48). Split again from theirs
        u, _, f1 = _toward(line, np.array(geom[:2]))
        t_all = (p - f1) @ u
        up = t_all < float(((line_pts - f1) @ u).min()) - m
        if np.count_nonzero(up) >= max(5, settings.min_line_points // 2):
            back = _quantile(_angdiff(psi[up], pk_in) * sgn, 50)
            if -3.0 * tol <= back <= -0.5 * tol:
                new_peaks = list(peaks)
                new_peaks[entry_peak] = (pk_in + sgn * back) % 360.0
                try:
                    w2 = _split_wall(p, psi, new_peaks, entry_peak, settings,
                                     center_hint=center_hint, exit_trim_px=exit_trim_px,
                                     _retries=_retries - 1)
                except NoVesselFound:
                    w2 = None
                if w2 is not None and w2.line_pts.shape[0] >= settings.min_line_points:
                    return w2
    return _Wall(line, line_pts, circ, arc_pts, exit_line, exit_pts, arc_end, beyond_px)


# --------------------------------------------------------------------------------------------
# step 8: combine the two walls


#: The concentric refit (:func:`_concentric`) is taken for bends of at least this many degrees
#: (the issue's range begins there). On path_stress's bends of 10-16 deg the refit agreed with
#: arc points that were not on the bend's circle (delta 17-144 % off at 13-34 of its standard
#: errors), on 4 of 14 frames it read; above 20 deg it read 11 frames within the bounds.
CONCENTRIC_MIN_THETA_DEG = 20.0


def _concentric(fits: list[_Wall]) -> list[_Wall] | None:
    """The walls with their arcs refitted as two concentric circles (one centre, a radius
    each; geometric least squares started from the mean of the two centres), or None when
    that fit is clearly worse than the walls' own (RMS above 1.25 times theirs + 0.05 px: the
    walls are then not one vessel's). Standard errors from the joint fit's covariance, with
    half the distance between the walls' own centres added (their disagreement is what the
    refit resolves, not a measurement it makes better)."""
    from scipy.optimize import least_squares

    a, b = fits[0].arc_pts, fits[1].arc_pts
    na = a.shape[0]
    if na < 3 or b.shape[0] < 3:
        return None
    p = np.vstack([a, b])
    c0 = 0.5 * np.array([fits[0].circle.center_x + fits[1].circle.center_x,
                         fits[0].circle.center_y + fits[1].circle.center_y])
    if not np.isfinite(c0).all():
        return None
    d0 = np.hypot(p[:, 0] - c0[0], p[:, 1] - c0[1])
    x0 = np.array([c0[0], c0[1], d0[:na].mean(), d0[na:].mean()])
    on_a = np.arange(p.shape[0]) < na

    def fun(x):
        d = np.hypot(p[:, 0] - x[0], p[:, 1] - x[1])
        return d - np.where(on_a, x[2], x[3])

    def jac(x):
        dx, dy = p[:, 0] - x[0], p[:, 1] - x[1]
        d = np.maximum(np.hypot(dx, dy), 1e-12)
        return np.column_stack([-dx / d, -dy / d, -on_a.astype(float), -(~on_a).astype(float)])

    r = least_squares(fun, x0, jac=jac, method="lm")
    if not (r.success and np.isfinite(r.x).all() and r.x[2] > 0 and r.x[3] > 0):
        return None
    res = r.fun
    rms = (math.sqrt(float(np.mean(res[:na] ** 2))), math.sqrt(float(np.mean(res[na:] ** 2))))
    if any(q > 1.25 * f.circle.rms + 0.05 for q, f in zip(rms, fits, strict=True)):
        return None
    try:
        cov = (float(res @ res) / max(p.shape[0] - 4, 1)) * np.linalg.inv(r.jac.T @ r.jac)
    except np.linalg.LinAlgError:
        return None
    cx, cy = float(r.x[0]), float(r.x[1])
    half_sep = 0.5 * math.hypot(fits[0].circle.center_x - fits[1].circle.center_x,
                                fits[0].circle.center_y - fits[1].circle.center_y)
    out = []
    for k, (f, q, n) in enumerate(zip(fits, (a, b), rms, strict=True)):
        radius = float(r.x[2 + k])
        sd = math.hypot(math.sqrt(max(float(cov[2 + k, 2 + k]), 0.0)), half_sep)
        circ = CircleFit(cx, cy, radius, n, int(q.shape[0]),
                         _arc_span_deg(q[:, 0], q[:, 1], cx, cy), sd, sd / radius ** 2,
                         "concentric", bool(r.status > 0))
        out.append(replace(f, circle=circ))
    return out


def _foot(c: np.ndarray, p0: np.ndarray, u: np.ndarray) -> np.ndarray:
    return p0 + np.dot(c - p0, u) * u


def _toward(line: LineFit, c: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A fitted line's direction oriented toward the foot of ``c`` (an arc's centre) on it,
    its point and that foot (the tangent point): (u, p0, foot)."""
    u = np.array([line.direction_x, line.direction_y])
    p0 = np.array([line.point_x, line.point_y])
    f = _foot(c, p0, u)
    if np.dot(f - p0, u) < 0:
        u = -u
    return u, p0, f


def _fov_entry(t1: np.ndarray, u: np.ndarray, valid: np.ndarray, opac: np.ndarray | None = None,
               level: float = 0.0, gap_px: int = 3) -> tuple[np.ndarray, bool, np.ndarray]:
    """Where the straight centreline, followed back from T1, leaves the field of view (or the
    vessel: the opacity on it stays below ``level`` for ``gap_px`` samples in a row), whether
    it was the vessel that ended first, and where the field of view ends on it."""
    h, w = valid.shape
    ts = np.arange(0.0, float(h + w), 1.0)
    px = t1[0] - ts * u[0]
    py = t1[1] - ts * u[1]
    ok = _in_view(px, py, valid)
    j_fov = int(np.argmin(ok)) if not ok.all() else ts.size
    j = j_fov
    if opac is not None and j_fov > 0:
        low = _sample(opac, px[:j_fov], py[:j_fov]) < level
        if low.size >= gap_px:
            run = np.convolve(low.astype(np.int32), np.ones(gap_px, np.int32), mode="valid")
            hits = np.nonzero(run >= gap_px)[0]
            if hits.size:
                j = int(hits[0])
    def at(k: int) -> np.ndarray:  # halfway between sample k - 1 and sample k
        t = max(k - 0.5, 0.0) if k < ts.size else float(ts[-1])
        return np.array([t1[0] - t * u[0], t1[1] - t * u[1]])

    return at(j), j < j_fov, at(j_fov)


def _tip_fall_px(p: np.ndarray, u: np.ndarray, opac: np.ndarray, level: float,
                 width_px: float) -> float:
    """Length (px) over which the opacity falls from ``level`` to the background at a vessel's
    end inside the view, ``p`` (found by :func:`_fov_entry`, which follows ``-u``).

    The end is taken where the opacity on the centreline drops below the vessel level; the
    vessel itself ends somewhere between there and where the opacity reaches the background
    (a rounded end thins to nothing, blurred). That length is the level's height above the
    background over the opacity's slope there (a least-squares line through the samples
    within 3 px); at least 1 px (the search's step), at most half the vessel's width (the
    radius of a rounded end).
    """
    s = np.arange(-3.0, 3.5, 1.0)  # beyond the end for s > 0
    v = _bilinear(opac, p[0] - s * u[0], p[1] - s * u[1])
    drop = -float(np.dot(s, v - v.mean()) / np.dot(s, s))  # opacity lost per px outward
    height = level - OP_BASE
    hi = max(0.5 * width_px, 1.0)
    if drop <= height / hi:  # no fall, or one slower than over half the width
        return hi
    return max(height / drop, 1.0)  # under hi here


#: A rise of the gray level just inside the field of view's rim on the vessel's centreline, as
#: a share of the rim's step, above which the vessel is taken to end in the rim (and the rim is
#: found beside the vessel, :func:`_rim_beside`).
RIM_BUMP = 0.15


class _Beside(NamedTuple):
    t: float  # the rim's middle on the centreline, along u from p (px)
    tg: np.ndarray  # px from the rim's middle, along u
    side: np.ndarray  # the level beside the vessel there (the lines' mean, each at its crossing)
    field: float  # the field's level beside the vessel, inside the rim


def _rim_start(gray: np.ndarray, p: np.ndarray, u: np.ndarray, f: int,
               threshold: float, width_px: float | None = None, vessel_fraction: float = 0.3
               ) -> tuple[np.ndarray, bool] | None:
    """Where the field of view's rim crosses the line through ``p`` along ``u`` (``u`` points
    into the view), to a fraction of a pixel; None when the line there does not cross a rim.

    ``p`` is where the field-of-view mask ends on the line: the mask is made on the f x f block
    means, so its edge lies on that grid and at the ``threshold`` level, up to a block and a
    few pixels from the rim (noisy_table read a 1.6 mm short, 4 px inside). The rim is taken
    where the gray level, the mean of 5 samples across the line (the vessel's core), is halfway
    between the black outside and the field just inside (the middle of the rim's blurred step).
    The window reaches ``3 f`` px (at least 6) to either side of ``p``; where the frame's edge
    comes first outside the field (a field that fills the frame leaves a few black pixels
    beyond its rim), it ends there, as long as ``f`` + 1 px (at least 3) of it lie outside ``p``
    (on 512 and 640 px frames the rim is 7-9 px from the edge, and the mask's edge, 1-3 px off
    it, stood). No black outside (an ROI's or the frame's edge), no clear step, or a window
    that leaves the frame inside the field: None, and the mask's edge stands.

    ``width_px`` (the vessel's width) given: where the level on the centreline rises just
    inside the rim above the inside level (by ``RIM_BUMP`` of the step), the vessel ends in the
    rim and the halfway level lies outward of the rim's middle (path_stress "begins in view":
    1.2-2.5 px, at 5-20 of a's standard errors); the rim is then taken beside the vessel
    (:func:`_rim_beside`) when that reads within -0.5 .. 2 blocks of the centreline's own.
    There the vessel may also end inside the rim's middle, in the view: where the centreline's
    level against the level beside it (the rim's dimming divided out) shows less than
    ``vessel_fraction`` of the vessel's opacity at the rim's middle (the share that counts as
    vessel, as on the centreline's opacity image), the start is where it reaches that share,
    and the second value, "the vessel ends in the view", is True
    (path_stress "begins in view": seed 7 #58 and seed 13 #91, tips 1.5 and 2.5 px inside the
    rim's middle, were read at the rim, a 2-3 px long at 17-20 of its standard errors).

    Returns
    -------
    None, or (point, ended): the start, and whether it is the vessel's end inside the view.
    """
    half = 3.0 * max(f, 2)
    ts = np.arange(-half, half + 0.25, 0.5)  # along u, negative outside
    across = np.arange(-2.0, 2.5, 1.0)
    nx, ny = -u[1], u[0]
    x = p[0] + ts[:, None] * u[0] + across[None, :] * nx
    y = p[1] + ts[:, None] * u[1] + across[None, :] * ny
    h, w = gray.shape
    fits = ((x >= 0) & (y >= 0) & (x <= w - 1.001) & (y <= h - 1.001)).all(axis=1)
    if not fits.all():
        if not fits[ts >= 0].all():
            return None
        first = int(np.flatnonzero(~fits)[-1]) + 1  # the rows outside p from the frame's edge on
        if -ts[first] < max(f, 2) + 1.0:
            return None
        ts, x, y = ts[first:], x[first:], y[first:]
    prof = _bilinear(gray, x.ravel(), y.ravel()).reshape(x.shape).mean(axis=1)
    out_lv = _median(prof[ts <= ts[0] + max(f, 2)])
    in_lv = _median(prof[ts >= half - max(f, 2)])
    if not (out_lv <= threshold and in_lv >= out_lv + 2.0 * threshold):
        return None
    t = _halfway(ts, prof, 0.5 * (out_lv + in_lv))
    if t is None:
        return None
    ended = False
    if width_px is not None:
        # the vessel ends in the rim: the field between its end and the rim is brighter than
        # the vessel the inside level was taken on, and the halfway level lies low on the rim's
        # ramp, outward of its middle
        inner = (ts >= t) & (ts < half - max(f, 2))
        if inner.any() and float(prof[inner].max()) > in_lv + RIM_BUMP * (in_lv - out_lv):
            bs = _rim_beside(gray, p, u, t, width_px, f, threshold)
            if bs is not None and -0.5 <= bs.t - t <= 2.0 * max(f, 2):
                t = bs.t
                t_end = _vessel_end_past_rim(ts, prof, t, in_lv, bs, vessel_fraction)
                if t_end is not None:
                    t, ended = t + t_end, True
    return np.array([p[0] + t * u[0], p[1] + t * u[1]]), ended


def _halfway(ts: np.ndarray, prof: np.ndarray, mid: float) -> float | None:
    """Where ``prof`` (sampled along ``ts``, 0.5 px apart, from outside the rim inward) first
    reaches the level ``mid``, interpolated between its samples; None when its first sample
    is already there, or none is."""
    k = int(np.argmax(prof >= mid))
    if k == 0:
        return None
    return float(ts[k - 1] + 0.5 * (mid - prof[k - 1]) / (prof[k] - prof[k - 1]))


def _vessel_end_past_rim(ts: np.ndarray, prof: np.ndarray, t_rim: float, in_lv: float,
                         bs: _Beside, fraction: float) -> float | None:
    """How far (px) inside the rim's middle ``t_rim`` the vessel ends on the centreline
    (``prof`` along ``ts``, its level ``in_lv`` inside), None when it reaches the middle.

    The level on the centreline over the level beside the vessel at the same place on the rim
    (``bs``) is the vessel's transmission with the rim's dimming divided out; its opacity is
    one minus that over one minus the vessel's own (``in_lv`` over the field's level beside).
    The end is where it first reaches ``fraction`` of the vessel's opacity from the rim's
    middle inward, None also when the vessel is too faint against the field to tell (under
    10 %) or does not reach that within the profile."""
    rho_core = in_lv / max(bs.field, 1e-9)
    if 1.0 - rho_core < 0.1:
        return None
    keep = (bs.tg >= 0) & (t_rim + bs.tg <= ts[-1]) & (bs.side >= 0.25 * bs.field)
    if keep.sum() < 2:
        return None
    tg = bs.tg[keep]
    o = (1.0 - np.interp(t_rim + tg, ts, prof) / bs.side[keep]) / (1.0 - rho_core)
    if o[0] >= fraction:
        return None
    j = int(np.argmax(o >= fraction))
    if o[j] < fraction:
        return None
    return float(tg[j - 1] + (tg[j] - tg[j - 1]) * (fraction - o[j - 1]) / (o[j] - o[j - 1]))


def _rim_beside(gray: np.ndarray, p: np.ndarray, u: np.ndarray, t_c: float, width_px: float,
                f: int, threshold: float) -> _Beside | None:
    """Where the rim crosses the centreline through ``p`` along ``u`` (``u`` into the view; the
    result is the distance along ``u`` from ``p``), from the rim beside the vessel: on six
    lines parallel to the centreline, three on each side at 4 px and more beyond the vessel's
    edges, each crossing taken as :func:`_rim_start` takes it on the centreline (halfway between
    the black outside and the field just inside), and a parabola t(s) through the six (s
    across the line: the rim's slope and curvature) read at s = 0. ``t_c``: the centreline's
    own (biased) crossing, where the search starts. None unless at least two lines on each
    side cross a rim and the parabola fits them within 0.5 px (rms). Also the level beside the
    vessel along the rim, for :func:`_vessel_end_past_rim`."""
    b = max(f, 2)
    d1 = 0.5 * width_px + 4.0
    g = max(4.0, 0.25 * width_px)
    s = np.array([-(d1 + 2 * g), -(d1 + g), -d1, d1, d1 + g, d1 + 2 * g])
    half = 3.0 * b + 1.8 * (d1 + 2 * g)  # the rim up to 60 deg from square to the line
    ts = np.arange(-half, half + 0.25, 0.5)
    across = np.arange(-2.0, 2.5, 1.0)
    nx, ny = -u[1], u[0]
    off = s[:, None, None] + across[None, None, :]
    x = p[0] + (t_c + ts[None, :, None]) * u[0] + off * nx
    y = p[1] + (t_c + ts[None, :, None]) * u[1] + off * ny
    h, w = gray.shape
    fits = ((x >= 0) & (y >= 0) & (x <= w - 1.001) & (y <= h - 1.001)).all(axis=2)
    prof = _bilinear(gray, x.ravel(), y.ravel()).reshape(x.shape).mean(axis=2)
    n_out = int(2 * b)  # samples in b px
    got_s, got_t, got_p = [], [], []
    for sk, pk, fk in zip(s, prof, fits, strict=True):
        # from the frame's edge on, where the line leaves the frame outside the field
        j0 = int(np.flatnonzero(~fk)[-1]) + 1 if not fk.all() else 0
        pk, tk = pk[j0:], ts[j0:]
        if pk.size < n_out + 6 * b:
            continue
        out_lv = _median(pk[:n_out])
        if out_lv > threshold:
            continue
        hi = np.flatnonzero(pk > out_lv + 2.0 * threshold)
        if hi.size == 0 or hi[0] + 6 * b > pk.size:
            continue
        in_lv = _median(pk[hi[0] + 4 * b: hi[0] + 6 * b])
        if in_lv < out_lv + 2.0 * threshold:
            continue
        tc = _halfway(tk, pk, 0.5 * (out_lv + in_lv))
        if tc is None:
            continue
        got_s.append(sk)
        got_t.append(tc)
        got_p.append((tk, pk, in_lv))
    sa, ta = np.array(got_s), np.array(got_t)
    if (sa < 0).sum() < 2 or (sa > 0).sum() < 2:
        return None
    a = np.stack([np.ones_like(sa), sa, sa * sa], axis=1)
    coef, *_ = np.linalg.lstsq(a, ta, rcond=None)
    rms = float(np.sqrt(np.mean((a @ coef - ta) ** 2)))
    if rms > 0.5:
        return None
    tg = np.arange(-2.0 * b, 3.0 * b + 0.25, 0.5)
    side = np.mean([np.interp(tc + tg, tk, pk) for tc, (tk, pk, _) in zip(ta, got_p,
                                                                           strict=True)], axis=0)
    return _Beside(t_c + float(coef[0]), tg, side, _median(np.array([q[2] for q in got_p])))


def extract_path(image: np.ndarray, *, mm_per_px: float,
                 start_px: tuple[float, float] | None = None,
                 roi: tuple[int, int, int, int] | None = None,
                 settings: WallSettings | None = None) -> PathEstimate:
    """Read the path {a, delta, theta} of the vessel in one C-arm frame from its two outer walls.

    Parameters
    ----------
    image : (H, W) or (H, W, 3) ndarray
        The frame (uint8, uint16 or float; colour is converted to gray).
    mm_per_px : float
        Pixel spacing in the image plane (mm per pixel).
    start_px : (x, y), optional
        The start point S in pixels (y down). Default: where the centreline enters the field of
        view on the straight side (or where the vessel begins, if that is inside the view).
    roi : (x0, y0, x1, y1), optional
        Only this rectangle (pixels, inclusive-exclusive) is analysed; coordinates in the result
        stay in the full frame.
    settings : WallSettings, optional
        Every threshold. When the walls cannot be read at ``blur_sigma_px``, the frame is tried
        again at each of ``soft_edge_blur_px``, then with ``faint_vessel_fraction``, then all
        of that at half the resolution and a quarter (``coarser_levels``; see the module
        docstring).

    Returns
    -------
    PathEstimate
        ``blur_sigma_px``, ``vessel_fraction`` and ``downsample`` say which reading read it.

    Raises
    ------
    NoVesselFound
        No field of view or no contrast, no vessel (no pair of outer walls), only one wall, two
        equally good candidates, or a wall without a straight part or an arc. The message says
        what was seen.
    RoiError
        A ``roi`` that leaves less than 16 x 16 pixels of the frame (a ValueError and a
        CoastError).
    StartPointError
        A ``start_px`` not finite, or farther outside the frame than its diagonal (a
        ValueError and a CoastError).
    ValueError
        ``mm_per_px`` not positive.
    """
    s = settings or WallSettings()
    mm_per_px = _check_spacing(mm_per_px)
    gray = _to_gray8(image)
    H, W = gray.shape
    if start_px is not None:
        # a start outside the ROI or the view is taken (the straight is followed back to it:
        # the wire may start before the field, as the renderer's S may), but one farther off
        # the frame than the frame's own size is a slip (a mistyped coordinate, or one of
        # another image), which the search would only report, three blurs later, as no
        # straight passing near it
        sx, sy = _numbers(start_px, 2, "start_px", "(x, y) in pixels", StartPointError)
        if not (math.isfinite(sx) and math.isfinite(sy)):
            raise StartPointError(f"start point {tuple(start_px)} is not finite; give the start "
                                  "as X,Y in pixels of this frame")
        off = math.hypot(max(-sx, sx - W, 0.0), max(-sy, sy - H, 0.0))
        if off > math.hypot(W, H):
            raise StartPointError(
                f"start point ({sx:g}, {sy:g}) lies {off:.0f} px outside the {W}x{H} px frame "
                "(more than its diagonal); give the start as X,Y in pixels of this frame (x "
                "right, y down, 0,0 the top left pixel)")
    ox = oy = 0
    roi_px = None
    if roi is not None:
        r4 = _numbers(roi, 4, "roi", "(x0, y0, x1, y1) in pixels", RoiError)
        if not all(math.isfinite(v) for v in r4):
            raise RoiError(f"roi {tuple(roi)} is not finite; give (x0, y0, x1, y1) in pixels")
        x0, y0, x1, y1 = (int(round(v)) for v in r4)
        x0, y0 = max(0, x0), max(0, y0)
        x1, y1 = min(W, x1), min(H, y1)
        if x1 - x0 < 16 or y1 - y0 < 16:
            raise RoiError(f"roi {roi} leaves less than 16x16 pixels of a {W}x{H} frame; give "
                           "an ROI (x0, y0, x1, y1 in pixels) inside the frame")
        gray = np.ascontiguousarray(gray[y0:y1, x0:x1])
        ox, oy = x0, y0
        roi_px = (x0, y0, x1, y1)
    # the vessel widths searched, in pixels, must fit the frame (a spacing in the wrong unit,
    # m or um, would otherwise search rays millions of pixels long)
    diag = math.hypot(*gray.shape)
    if s.min_width_mm / mm_per_px > diag or s.max_width_mm / mm_per_px < 3.0:
        raise NoVesselFound(
            f"at {mm_per_px:g} mm/px the vessels searched ({s.min_width_mm:g}-"
            f"{s.max_width_mm:g} mm wide) are {s.min_width_mm / mm_per_px:.3g}-"
            f"{s.max_width_mm / mm_per_px:.3g} px wide, which cannot be seen in a "
            f"{gray.shape[1]}x{gray.shape[0]} px frame; check the pixel spacing (millimetres "
            "per pixel, e.g. 0.1-1 for a C-arm) or min_width_mm / max_width_mm")
    try:
        return _read_frame(gray, (ox, oy), roi, roi_px, (W, H), mm_per_px=mm_per_px,
                           start_px=start_px, settings=s)
    except _Unread as unread:
        coarser: list[int] = []
        if not isinstance(unread.first, _NOT_RETRIED) and s.coarser_levels >= 1:
            # last, the frame at half its resolution, a quarter, ... (soft walls many pixels
            # wide, see WallSettings.coarser_levels)
            est, coarser = _read_coarser(gray, unread.paired_width_px, (ox, oy), roi_px,
                                         mm_per_px=mm_per_px, start_px=start_px, settings=s)
            if est is not None:
                return est
        raise _failure(unread, s, coarser, start_px, roi_px, W, H) from None


def _read_frame(gray: np.ndarray, offset: tuple[int, int], roi, roi_px, frame_wh: tuple[int, int],
                *, mm_per_px: float, start_px, settings: WallSettings) -> PathEstimate:
    """Steps 1-8 of :func:`extract_path` on ``gray`` (the frame, or its ROI ``roi_px``, at
    ``offset`` in the ``frame_wh`` frame), with every try of the settings (see the module
    docstring).

    Raises
    ------
    _Unread
        No try reads it: the first try's error (with ``.seen``), the tries, the walls' width.
    """
    s = settings
    ox, oy = offset
    W, H = frame_wh
    # 1. field of view (on a quarter-resolution copy) and the background
    small, f = _downsample(gray)
    region = "" if roi_px is None else (
        f"the ROI {tuple(roi)}" + (f" (its {gray.shape[1]}x{gray.shape[0]} px inside the {W}x{H} "
                                   "px frame)" if tuple(roi_px) != tuple(roi) else
                                   f" ({gray.shape[1]}x{gray.shape[0]} px)"))
    try:
        fov_s, inner_s = _small_masks(small, f, s)
        bg_s, polarity, dev_s = _background(small, f, fov_s, mm_per_px=mm_per_px, settings=s,
                                            region=region)
    except NoVesselFound as exc:  # before any try
        raise _Unread(exc, [s]) from None
    # the full-resolution steps only run in the box around what stands out from the background
    box = _vessel_box(dev_s, fov_s, inner_s, f, gray.shape, mm_per_px=mm_per_px, settings=s)
    fov, valid, inner, _ = _full_masks(gray, fov_s, inner_s, f, box, s)
    ox, oy = ox + box[0], oy + box[1]

    # 2-8 at the settings' blur; when the walls cannot be read there, at the wider blurs of
    # soft_edge_blur_px (the first error is the one raised: it is about the user's settings)
    # and last, when the far part of a fading vessel is too faint for the outer-wall test, at
    # the settings' blur with faint_vessel_fraction
    first: NoVesselFound | None = None
    wider = dict.fromkeys(b for b in s.soft_edge_blur_px if b > s.blur_sigma_px)  # in order

    def retries() -> Iterator[WallSettings]:
        # made only when the first try fails (each replace() validates a WallSettings: 0.1 ms
        # a frame that the first try reads would spend on settings it never uses)
        for b in wider:
            yield replace(s, blur_sigma_px=b)
        if 0 < s.faint_vessel_fraction < s.vessel_fraction:
            yield replace(s, vessel_fraction=s.faint_vessel_fraction)

    tries = itertools.chain([s], retries())

    def read(st: WallSettings, **kw) -> PathEstimate:
        est = _read_path(gray, box, bg_s, dev_s, fov, valid, inner, inner_s, f, polarity,
                         (ox, oy), mm_per_px=mm_per_px, start_px=start_px, settings=st, **kw)
        return est if roi_px is None else replace(est, roi_px=roi_px)

    tried: list[WallSettings] = []
    first_seen: dict = {}
    disagree: list[WallSettings] = []  # the tries whose walls' arcs disagreed
    paired_width = math.nan  # the walls' distance in the first try that paired them
    for st in tries:
        seen: dict = {}
        try:
            return read(st, seen=seen)
        except NoVesselFound as exc:
            tried.append(st)
            if math.isnan(paired_width) and "width_px" in seen:
                paired_width = float(seen["width_px"])
            if first is None:
                first, first_seen = exc, seen
            if isinstance(exc, _ArcsDisagree):
                disagree.append(st)
            if isinstance(exc, _NOT_RETRIED):
                break  # a wider blur only lowers the contrast, or picks one of two vessels
    for st in disagree:
        # last, those tries again (in order) with the walls' arcs refitted as concentric
        # circles (only now: a frame another try reads without it is that try's)
        try:
            return read(st, concentric=True)
        except NoVesselFound:
            pass
    assert first is not None
    # what the first reading had found, for the failure overlay; the tries, for its message
    # (:func:`_failure`, once the coarser readings are known)
    first.seen = _walls_seen(first_seen, (ox, oy, ox + box[2] - box[0], oy + box[3] - box[1]),
                             s.blur_sigma_px)
    raise _Unread(first, tried, paired_width)


def _failure(unread: _Unread, settings: WallSettings, coarser: list[int], start_px,
             roi_px, w: int, h: int) -> NoVesselFound:
    """The error :func:`extract_path` raises: the first try's (``unread.first``, from
    :func:`_read_frame`), saying which other tries did not read the frame either (the wider
    blurs, the faint fraction, the ``coarser`` factors) and where a given start lies off the
    frame or the ROI; the first try's itself when there is nothing to add."""
    s = settings
    first, tried = unread.first, unread.tried
    blurs = [f"{t.blur_sigma_px:g}" for t in tried[1:] if t.blur_sigma_px != s.blur_sigma_px]
    also = ([f"at {', '.join(blurs)} px"] if blurs else []) + \
        [f"with vessel_fraction {t.vessel_fraction:g}" for t in tried[1:]
         if t.vessel_fraction != s.vessel_fraction] + \
        ([f"at {' or '.join(f'1/{k}' for k in coarser)} of the resolution"] if coarser else [])
    err = first
    if also:  # say that the other tries did not read it either
        err = type(first)(f"{first} (at blur {s.blur_sigma_px:g} px; not read "
                          f"{' or '.join(also)} either)")
    where = _start_outside(start_px, roi_px, w, h)
    if where:  # a start the reading could not have used is worth a word
        err = type(first)(f"{err} (note: the start point given lies {where})")
    if err is not first:
        err.seen = getattr(first, "seen", None)
    return err


def _read_coarser(gray: np.ndarray, width: float, offset: tuple[int, int], roi_px, *,
                  mm_per_px: float, start_px, settings: WallSettings
                  ) -> tuple[PathEstimate | None, list[int]]:
    """The reading of ``gray`` (the frame or its ROI, at ``offset`` in the frame) at half its
    resolution, then a quarter, ... (``settings.coarser_levels`` halvings, each leaving at least
    ``coarser_min_px`` on the short side), after the full resolution's reading failed; not
    when the first of its tries that paired walls (:func:`_read_frame`) found them ``width`` px
    apart, closer than ``coarser_min_width_px`` (NaN: none paired them).

    Returns
    -------
    estimate : PathEstimate or None
        The first that reads, in the frame's pixels (``downsample`` says at which), or None.
    tried : list of int
        The factors tried (2, 4, ...).
    """
    s = settings
    tried: list[int] = []
    if math.isfinite(width) and width < s.coarser_min_width_px:
        return None, tried
    ox, oy = offset
    g = gray
    k = 1
    for _ in range(int(s.coarser_levels)):
        if min(g.shape) // 2 < s.coarser_min_px:
            break
        g = _halve(g)
        k *= 2
        tried.append(k)
        c = (k - 1) / 2.0  # pixel x of the halved frame is centred on k x + c of gray
        sp = None if start_px is None else ((float(start_px[0]) - ox - c) / k,
                                           (float(start_px[1]) - oy - c) / k)
        try:
            est = _read_frame(g, (0, 0), None, None, (g.shape[1], g.shape[0]),
                              mm_per_px=mm_per_px * k, start_px=sp, settings=s)
        except _Unread:
            continue
        return _enlarged(est, k, (ox + c, oy + c), mm_per_px, roi_px), tried
    return None, tried


def _enlarged(est: PathEstimate, k: int, shift: tuple[float, float], mm_per_px: float,
              roi_px) -> PathEstimate:
    """``est`` read on a frame ``k`` times smaller, in the frame's pixels: x -> k x + shift."""
    sx, sy = shift

    def pt(p) -> tuple[float, float]:
        return (float(k * p[0] + sx), float(k * p[1] + sy))

    def pts(a: np.ndarray) -> np.ndarray:
        return a * k + np.array([sx, sy])

    walls = tuple(replace(w, radius_px=w.radius_px * k, center_px=pt(w.center_px),
                          rms_px=w.rms_px * k, line_point_px=pt(w.line_point_px),
                          line_rms_px=w.line_rms_px * k, arc_points_px=pts(w.arc_points_px),
                          line_points_px=pts(w.line_points_px),
                          exit_points_px=pts(w.exit_points_px)) for w in est.walls)
    edges = (est.edges_px.astype(np.int64) * k
             + np.array([int(sx), int(sy)])).astype(np.int32)
    return replace(est, start_px=pt(est.start_px),
                   tangent_px=(pt(est.tangent_px[0]), pt(est.tangent_px[1])),
                   center_px=pt(est.center_px), walls=walls, mm_per_px=float(mm_per_px),
                   edges_px=edges, roi_px=roi_px, downsample=k * est.downsample)


def _start_outside(start_px, roi_px, w: int, h: int) -> str:
    """Where a given start point lies outside of: "outside the ROI (x0, y0, x1, y1)", "outside
    the W x H px frame", or "" (inside both, or none given). A start outside them is taken (the
    straight is followed back to it), but when the walls cannot be read it is often why: the
    ROI holds another part of the vessel, or the point is of another frame."""
    if start_px is None:
        return ""
    x, y = float(start_px[0]), float(start_px[1])
    if not (-0.5 <= x < w - 0.5 and -0.5 <= y < h - 0.5):
        return f"outside the {w}x{h} px frame"
    if roi_px is not None:
        x0, y0, x1, y1 = roi_px
        if not (x0 - 0.5 <= x < x1 - 0.5 and y0 - 0.5 <= y < y1 - 0.5):
            return f"outside the ROI {tuple(roi_px)}"
    return ""


def _walls_seen(raw: dict, box_px: tuple[int, int, int, int], blur: float) -> WallsSeen:
    """A :class:`WallsSeen` from what :func:`_read_path` left in its ``seen`` dict."""
    kw: dict[str, Any] = {}
    edges = raw.get("edges_px")
    if edges is not None:
        kw["edges_px"] = edges
        if "outer" in raw:
            kw["outer_px"] = edges[raw["outer"]]
    if "sides" in raw:
        xo, yo, side, ox, oy = raw["sides"]
        kw["walls_px"] = tuple(np.column_stack([xo[m] + ox, yo[m] + oy]).astype(np.int32)
                               for m in (side, ~side))
    if "candidates" in raw:
        kw["candidates_px"], kw["candidate_rois_px"] = raw["candidates"]
    if "fits" in raw:
        fits, ox, oy = raw["fits"]
        kw["arcs_px"] = tuple((w.circle.center_x + ox, w.circle.center_y + oy, w.circle.radius)
                              for w in fits)
    return WallsSeen(box_px=tuple(int(v) for v in box_px), blur_sigma_px=blur, **kw)


def _read_path(gray, box, bg_s, dev_s, fov, valid, inner, inner_s, f, polarity, offset, *,
               mm_per_px, start_px, settings, seen: dict | None = None,
               concentric: bool = False) -> PathEstimate:
    """Steps 2-8 of :func:`extract_path` in ``box`` (at ``offset`` in the frame), at the
    settings' blur. ``seen`` (a dict) receives what each step found, for the failure overlay
    (see :func:`_walls_seen`). ``concentric``: walls whose arcs disagree are refitted as
    concentric circles (:func:`_concentric`) before the reading gives up."""
    import cv2

    s = settings
    ox, oy = offset
    seen = {} if seen is None else seen
    # 2. contrast
    opac, contrast = _opacity(gray, box, bg_s, dev_s, valid, inner_s, f, polarity, s)
    h, w = opac.shape

    # 3. Canny
    edges = cv2.Canny(opac, s.canny_low, s.canny_high, L2gradient=True)
    edges = cv2.bitwise_and(edges, edges, mask=inner)

    # 4. chains
    xs, ys, lbl, n_chains, lab = _edge_chains(edges, s)
    all_edges = np.column_stack([xs + ox, ys + oy]).astype(np.int32)
    seen["edges_px"] = all_edges
    if xs.size == 0:
        raise NoVesselFound(f"no vessel: no edge chain of >= {s.min_chain_px} px in the field "
                            f"of view (contrast {contrast:.0f} gray levels, {polarity}); check "
                            "--roi, or lower canny_low and canny_high ([walls] settings) for a "
                            "faint vessel")
    chain_img = np.zeros((h, w), np.uint8)
    chain_img[ys, xs] = 1

    # 5. outer walls
    outer, nx, ny = _outer_points(xs, ys, lbl, opac, chain_img, mm_per_px=mm_per_px, settings=s)
    if np.count_nonzero(outer) < 2 * s.min_arc_points:
        raise NoVesselFound(f"no vessel: {n_chains} edge chains but only {np.count_nonzero(outer)} "
                            "edge pixels look like an outer wall (background outside, vessel "
                            "inside); check mm/px (the wall and vessel sizes are in mm) and "
                            "--roi")
    xo, yo, lo, nxo, nyo = xs[outer], ys[outer], lbl[outer], nx[outer], ny[outer]
    seen["outer"] = outer  # (arrays for the failure overlay are made only on a failure)

    # 6. pair the walls
    pr = _pair_walls(xo, yo, lo, nxo, nyo, opac, (h, w), mm_per_px=mm_per_px, settings=s)
    if pr is None:
        n_outer_chains = np.unique(lo).size
        raise NoVesselFound(
            f"only one wall: {n_outer_chains} outer-wall chain(s) but none faces another across "
            f"a vessel {s.min_width_mm:g}-{s.max_width_mm:g} mm wide (at least {s.min_votes} "
            "rays); widen the ROI or check mm/px")
    members, width_px, votes, second, rival = pr
    seen["width_px"] = width_px
    if rival is not None:
        cands = [np.column_stack([xo[m] + ox, yo[m] + oy]).astype(np.int32)
                 for m in (members, rival)]
        rois = _candidate_rois(cands, (ox, oy, ox + w, oy + h), width_px)
        seen["candidates"] = (tuple(cands), rois)
        raise _Ambiguous(
            f"two equally good vessel candidates ({votes} and {second} wall-pair votes); "
            f"give --roi around the vessel to follow{_roi_suggestion(rois)}")
    xo, yo, lo, nxo, nyo = xo[members], yo[members], lo[members], nxo[members], nyo[members]
    # keep wall points that face the other wall at the vessel's width: a side branch is
    # narrower, and the vessel's rounded end faces nothing
    # (rays from every point. Thinning them here, as was done beyond 2 max_points_per_wall
    # outer points, took every second point of the raster order, which alternates between the
    # two walls row by row where they run down the frame: one wall's every point and none of
    # the other's, and a clean 2048 px frame raised. Each wall is thinned below, on its own)
    hit_img = _stamp((h, w), xo, yo, 1, np.uint8)
    jmin = max(3, int(0.6 * width_px))
    dist = _facing_distance(xo.astype(float), yo.astype(float), nxo, nyo, hit_img, jmin,
                            int(math.ceil(1.4 * width_px)) + 2)
    consistent = np.abs(dist - width_px) <= 0.25 * width_px + 1.5
    xo, yo, lo, nxo, nyo = (v[consistent] for v in (xo, yo, lo, nxo, nyo))
    side = _split_sides(nxo, nyo)
    seen["sides"] = (xo, yo, side, ox, oy)
    if min(np.count_nonzero(side), np.count_nonzero(~side)) < s.min_arc_points:
        raise NoVesselFound(f"only one wall: {np.count_nonzero(side)} and "
                            f"{np.count_nonzero(~side)} outer wall pixels on the two sides of "
                            "the vessel; widen --roi to take in both walls")

    # 7. split and fit each wall
    walls_pts, walls_psi, steps = [], [], []
    for msk in (side, ~side):
        step = max(1, int(math.ceil(np.count_nonzero(msk) / s.max_points_per_wall)))
        steps.append(step)
        idx = np.nonzero(msk)[0][::step]
        walls_pts.append(_subpixel(xo[idx], yo[idx], nxo[idx], nyo[idx], opac)
                         if s.subpixel else
                         np.column_stack([xo[idx], yo[idx]]).astype(np.float64))
        # heading: outward normal rotated by +90 deg (image sense); consistent along a wall
        walls_psi.append(np.degrees(np.arctan2(nxo[idx], -nyo[idx])))
    # headings of both walls in one histogram (wall b's tangent runs the other way)
    psi_all = np.concatenate([walls_psi[0], walls_psi[1] + 180.0])
    # a straight needs 2 min_line_points wall pixels (both walls), counted before subsampling
    peaks = _end_headings(psi_all, s.heading_tolerance_deg,
                          max(6, int(round(2 * s.min_line_points / max(steps)))))
    if not peaks:
        raise NoVesselFound("no straight part: the wall headings have no end with a straight "
                            "stretch (the vessel may be all curve in this view); "
                            f"{_NO_STRAIGHT_HINT}")
    # entry: nearest the start point when given, else the straight with more points
    entry = 0
    if len(peaks) > 1:
        if start_px is not None:
            sp = np.array([start_px[0] - ox, start_px[1] - oy], float)
            dist = []
            for pk in peaks:
                near = np.abs(_angdiff(walls_psi[0], pk)) <= s.heading_tolerance_deg
                q = walls_pts[0][near]
                dist.append(float(np.min(np.hypot(q[:, 0] - sp[0], q[:, 1] - sp[1])))
                            if q.size else math.inf)
            entry = int(np.argmin(dist))
        else:
            # the longer visible straight: extent of the wall points along each peak heading
            # (wall b runs the other way, as in psi_all; its heading pk + 180 on wall a would
            # be the far side of a rounded vessel end, not this straight)
            ext = []
            for pk in peaks:
                u = np.array([math.cos(math.radians(pk)), math.sin(math.radians(pk))])
                e_pk = 0.0
                for q, ps, turn in zip(walls_pts, walls_psi, (0.0, 180.0), strict=True):
                    near = np.abs(_angdiff(ps, pk + turn)) <= s.heading_tolerance_deg
                    if np.count_nonzero(near) >= 2:
                        e_pk = max(e_pk, _longest_run(q[near] @ u, 4.0 * max(steps) + 4.0))
                ext.append(e_pk)
            entry = int(np.argmax(ext))

    def split(ent: int, hint: np.ndarray | None = None) -> list[_Wall]:
        trim = 0.5 * width_px  # a rounded vessel end is as wide as the vessel
        first = _split_wall(walls_pts[0], walls_psi[0], peaks, ent, s, center_hint=hint,
                            exit_trim_px=trim)
        fits = [first,
                _split_wall(walls_pts[1], walls_psi[1], [(pk + 180.0) % 360.0 for pk in peaks],
                            ent, s, center_hint=np.array([first.circle.center_x,
                                                          first.circle.center_y]),
                            exit_trim_px=trim)]
        seen["fits"] = (fits, ox, oy)
        return fits

    def combine(fits: list[_Wall], ent: int) -> PathEstimate:
        def comb(fs: list[_Wall]) -> PathEstimate:
            return _combine(fs, opac=opac, valid=fov, offset=(ox, oy), mm_per_px=mm_per_px,
                            start_px=start_px, width_px=width_px, edges_px=all_edges,
                            settings=s, gray=gray, gray_offset=(box[0], box[1]),
                            fov_block=f)

        try:
            return comb(fits)
        except _ArcsDisagree as exc:
            # the walls are concentric, and the first was split on its own: on a short arc
            # (a 20 deg bend) its curved part can take in straight points and settle on a
            # larger circle that touches the straights farther out. Split it again around the
            # second wall's centre (and the second around the new first's)
            try:
                again = split(ent, np.array([fits[1].circle.center_x, fits[1].circle.center_y]))
            except NoVesselFound:
                again = None
            if again is not None:
                try:
                    return comb(again)
                except _ArcsDisagree:
                    if not concentric:
                        raise  # the second split's disagreement, as before the refit
            elif not concentric:
                raise exc from None
            # when asked (extract_path's last try), the two walls' arc points as one pair of
            # concentric circles: on a bend of 20-30 deg each wall's own circle is
            # ill-determined (its radius trades against its centre), and two such circles can
            # disagree by 2-4 widths when the points fit concentric circles a width apart as
            # closely as their own
            joint = _concentric(fits)
            if joint is None:
                raise exc from None
            try:
                est = comb(joint)
            except _ArcsDisagree:
                raise exc from None
            if est.theta_deg < CONCENTRIC_MIN_THETA_DEG:
                raise exc from None
            return est

    if start_px is not None or len(peaks) < 2:
        return combine(split(entry), entry)
    # without a start point the longer straight is only a guess at the entry: when the walls
    # cannot be split from it, or their pieces come out in the wrong order, the other straight
    # is tried before giving up
    try:
        fits = split(entry)
    except NoVesselFound:
        return combine(split(1 - entry), 1 - entry)
    try:
        est = combine(fits, entry)
    except _PiecesOutOfOrder:
        return combine(split(1 - entry), 1 - entry)
    if est.start_source == "vessel_start":
        # the vessel ends inside the view behind that straight, so the wire did not come in
        # there: when the vessel behind the other straight runs out of the view, that one is
        # where the centreline enters the field of view, the entry
        try:
            other = combine(split(1 - entry), 1 - entry)
        except NoVesselFound:
            return est
        if other.start_source == "fov_entry":
            return other
    return est


def _arc_end_std(radius_px: float, settings: WallSettings) -> float:
    """Standard error (rad) of an arc's end found from the wall points' distances alone.

    Beyond its tangent point a straight stays within the inlier distance t of the circle for an
    arc length of about sqrt(2 R t), so the end is only known to within about that much; half of
    it, as an angle, is used.
    """
    r = max(radius_px, 1.0)
    return 0.5 * math.sqrt(2.0 * settings.ransac_threshold_px / r)


def _runs_on_along_arc(c: np.ndarray, t2: np.ndarray, radius_px: float, sgn: float,
                       length_px: float, valid: np.ndarray, opac: np.ndarray,
                       level: float, from_px: float = 0.0,
                       min_in_view: int | None = None) -> float:
    """Fraction of the centreline circle's continuation past T2 (one sample per pixel of arc
    length, from ``from_px`` past T2 for ``length_px``, turning on in the sense ``sgn``) that
    lies on vessel opacity (>= ``level``); out of the view as :func:`_on_vessel` says."""
    px, py = _circle_walk(c, t2, sgn, from_px + np.arange(1.0, max(length_px, 2.0), 1.0),
                          radius_px)
    return _on_vessel(px, py, valid, opac, level, min_in_view)


def _circle_walk(c: np.ndarray, p0: np.ndarray, sgn: float, s: np.ndarray,
                 radius_px: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Positions at the arc lengths ``s`` (px) along the circle about ``c`` through ``p0``,
    turning in the image sense ``sgn``; the angles are ``s / radius_px`` (default: the
    distance from ``c`` to ``p0``)."""
    vx, vy = p0[0] - c[0], p0[1] - c[1]
    r = math.hypot(vx, vy) if radius_px is None else radius_px
    phis = sgn * s / max(r, 1.0)
    return (c[0] + np.cos(phis) * vx - np.sin(phis) * vy,
            c[1] + np.sin(phis) * vx + np.cos(phis) * vy)


def _in_view(px: np.ndarray, py: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Which of the positions lie in the view: in the array analysed and on ``valid``."""
    h, w = valid.shape
    return ((px >= 0) & (px <= w - 1) & (py >= 0) & (py <= h - 1)
            & (_sample(valid, px, py) > 0))  # (_sample clips: no position is read outside)


def _in_view_run(px: np.ndarray, py: np.ndarray, valid: np.ndarray) -> int:
    """How many of the positions (in order) lie in the view (the array analysed, then
    ``valid``) before the first that does not."""
    inv = _in_view(px, py, valid)
    return int(np.argmin(inv)) if not inv.all() else inv.size


def _edge_distance(valid: np.ndarray, x: float, y: float, within: float) -> float:
    """Distance (px) from ``(x, y)`` to the nearest position out of the view: a pixel of
    ``valid`` that is 0, or the edge of the array; ``math.inf`` when none lies within
    ``within``."""
    h, w = valid.shape
    if not (0 <= x <= w - 1 and 0 <= y <= h - 1):
        return 0.0
    d = min(x, y, w - 1 - x, h - 1 - y)
    n = int(math.ceil(within))
    xi, yi = int(round(x)), int(round(y))
    x0, y0 = max(0, xi - n), max(0, yi - n)
    oy, ox = np.nonzero(valid[y0:yi + n + 1, x0:xi + n + 1] == 0)
    if oy.size:
        d = min(d, float(np.sqrt(np.min((ox + x0 - x) ** 2 + (oy + y0 - y) ** 2))))
    return d if d <= within else math.inf


def _view_cuts_bend(fits: list[_Wall], cs: list[np.ndarray], t1s: list[np.ndarray],
                    c: np.ndarray, t2: np.ndarray, sgn: float, near_px: float, rim_px: float,
                    valid: np.ndarray, opac: np.ndarray, level: float,
                    settings: WallSettings, slant: bool = True) -> bool:
    """Whether the view cuts a bend read without an exit straight: each wall's arc, followed
    on its own circle from its end, leaves the view (the frame, the ROI or the field of view)
    within ``near_px`` plus the uncertainty of that end (:func:`_arc_end_std`, as arc length:
    its edges stopped because the view does, not because the bend did), and the centreline
    circle past T2 is on vessel opacity (>= ``level``, nine tenths of it) as far as it is in
    view, but for the last ``rim_px`` before its edge.

    A wall that crosses the view's edge at a slant runs on in view along its circle well past
    the point where its edges faded in the field's dim rim: it also counts when its arc ends
    within ``near_px`` of the view's edge (in a straight line) and its circle leaves the view
    within three times that reach (path_stress "small field": the outer wall's circle left the
    view 20-41 px past its arc's end, the inner wall's 60-102 px, 6-11 px beyond its reach,
    from an arc end 25-47 px from the field's edge; theta was read 5-16 deg short as the full
    turn). ``slant`` False: only the first test."""
    reach = []
    for f, cc, t1 in zip(fits, cs, t1s, strict=True):
        r = f.circle.radius
        lim = max(near_px + r * _arc_end_std(r, settings), 2.0)
        a = f.arc_end_angle  # the circle through T1 on from the arc's end (a from T1)
        turn, s0 = 1.0 if a >= 0 else -1.0, abs(a) * math.hypot(*(t1 - cc))
        steps = np.arange(1.0, 3.0 * lim, 1.0)  # the slanted test's reach; the first's is k
        k = int(np.count_nonzero(steps < lim))
        px, py = _circle_walk(cc, t1, turn, s0 + steps)
        n = _in_view_run(px, py, valid)
        if n < k:
            reach.append(steps[k - 1])
            continue
        if not slant:
            return False
        ex, ey = _circle_walk(cc, t1, turn, np.array([s0]))
        if _edge_distance(valid, float(ex[0]), float(ey[0]), near_px) > near_px:
            return False  # this wall's circle stays in view, away from its edge: the bend ended
        if n == steps.size:
            return False  # it runs on along the view's edge, not out of it
        reach.append(steps[n])
    px, py = _circle_walk(c, t2, sgn, np.arange(1.0, max(reach) + 1.0, 1.0))
    # (False when the vessel itself ends there; the last rim_px before the view's edge are not
    # asked, where the field's dim rim takes the opacity below the level, as in _fov_entry)
    n = _in_view_run(px, py, valid) - int(rim_px)
    return n <= 0 or bool(np.mean(_sample(opac, px[:n], py[:n]) >= level) >= 0.9)


def _runs_on_along_line(t2: np.ndarray, u2: np.ndarray, length_px: float, valid: np.ndarray,
                        opac: np.ndarray, level: float, from_px: float = 0.0,
                        min_in_view: int | None = None) -> float:
    """As :func:`_runs_on_along_arc`, along the exit straight from T2 in the direction ``u2``."""
    s = from_px + np.arange(1.0, max(length_px, 2.0), 1.0)
    return _on_vessel(t2[0] + s * u2[0], t2[1] + s * u2[1], valid, opac, level, min_in_view)


def _run_from(p: np.ndarray, turns: np.ndarray, u: np.ndarray, steps: np.ndarray, sgn: float,
              opac: np.ndarray, valid: np.ndarray, level: float) -> np.ndarray:
    """For rays from ``p`` in the direction ``u`` turned by each of ``turns`` (rad, toward the
    bend's turn for positive: ``sgn`` its image-sense rotation), the share of the positions
    ``steps`` (px along the ray) before the first one off vessel opacity or out of the view."""
    ang = math.atan2(u[1], u[0]) + sgn * np.asarray(turns, float)
    px = p[0] + np.cos(ang)[:, None] * steps[None, :]
    py = p[1] + np.sin(ang)[:, None] * steps[None, :]
    on = _in_view(px, py, valid) & (_sample(opac, px, py) >= level)
    return np.where(on.all(axis=1), steps.size, np.argmin(on, axis=1)) / steps.size


def _on_vessel(px: np.ndarray, py: np.ndarray, valid: np.ndarray, opac: np.ndarray,
               level: float, min_in_view: int | None = None) -> float:
    """Fraction of the positions (in order along a curve) on vessel opacity (>= ``level``).

    The positions up to the first one out of the view (the image, then ``valid``) count, and
    at least ``min_in_view`` of them must be in it (else 0); None: all of them.
    """
    need = px.size if min_in_view is None else max(min_in_view, 1)
    n = _in_view_run(px, py, valid)
    if n < need:
        return 0.0
    return float(np.mean(_sample(opac, px[:n], py[:n]) >= level))


def _lies_on_circle(pts: np.ndarray, line: LineFit, circle) -> bool:
    """Whether a straight's points lie on their wall's circle as closely as on their line (rms
    distance to the circle under 1.3 times the line's rms): a line and the bend fit them
    alike, so they do not show a straight."""
    d = circle_distances(pts, circle.center_x, circle.center_y, circle.radius)
    return math.sqrt(float(np.mean(d ** 2))) < 1.3 * line.rms


def _leaves_as_tangent(pts: np.ndarray, line: LineFit, circle) -> bool:
    """Whether a straight's points show that it leaves its wall's circle as a tangent does.

    A straight tangent to the circle at T1 lies ``sqrt(R**2 + t**2) - R`` outside it at ``t``
    from T1; points of the bend itself keep one distance to it. The slope ``beta`` of the
    points' circle distances on that departure, fitted with an offset (edges near the rim of
    the field sit a tenth of a pixel off the bend's circle), is 1 on the tangent (R / D on a
    line D from the centre) and 0 on the bend; the points are a straight when ``beta`` is
    nearer 1 (over 0.5), or when they are too few or too short to tell (its standard error over
    1: a 20 px straight on a 3,000 px radius departs by 0.07 px, under the edges' noise, and
    such straights were refused one time in 13).

    path_stress "small field" seed 7 #142: the field cut the straight off, and 22-27 px of the
    bend by the rim, 0.15 px from the circle and 0.10 from their line, passed the rms test of
    :func:`_lies_on_circle` and read a 23 mm long at 53 stated stds; beta 0.38 +- 0.37 on one
    wall (0.11-0.13 on both walls of another such reading, seed 13 #127). On the 2,060 readings
    whose a was right, of path_accuracy and of five path_stress sets at seeds 7, 11, 13 and 17,
    beta was 0.82-1.20 (median 1.000). Requiring beta above two of its standard errors instead
    refused two of those (a 14 px straight, 0.86 +- 0.53, and a noisy 27 px one at 0.46 mm/px,
    0.82 +- 0.42): short straights cannot be told from the bend that well, and what this test
    catches is points that favour the bend.
    """
    n = pts.shape[0]
    if n < 3:
        return True  # (nothing to tell; min_line_points keeps a straight from so few)
    u = np.array([line.direction_x, line.direction_y])
    t1 = _foot(np.array([circle.center_x, circle.center_y]),
               np.array([line.point_x, line.point_y]), u)
    t = (pts - t1) @ u  # along the line, from T1
    x = t * t / (np.hypot(circle.radius, t) + circle.radius)  # sqrt(R^2 + t^2) - R
    xm = x - x.mean()
    sxx = float(xm @ xm)
    if not sxx > 0:  # (a radius so large that no point departs: nothing to tell)
        return True
    d = circle_distances(pts, circle.center_x, circle.center_y, circle.radius)
    beta = float(xm @ d) / sxx
    if beta > 0.5:
        return True
    res = d - d.mean() - beta * xm
    return math.sqrt(float(res @ res) / (n - 2) / sxx) > 1.0  # too short to tell


def _exit_at_view_edge(f: _Wall, u2: np.ndarray, near_px: float, valid: np.ndarray) -> bool:
    """Whether a wall's exit runs into the view's edge: from its farthest point along the exit
    direction ``u2``, the view ends within ``near_px``."""
    steps = np.arange(1.0, max(near_px, 2.0), 1.0)
    last = f.exit_pts[int(np.argmax(f.exit_pts @ u2))]
    return _in_view_run(last[0] + steps * u2[0], last[1] + steps * u2[1], valid) < steps.size


def _exit_course(t2: np.ndarray, u2: np.ndarray, sgn: float, opac: np.ndarray,
                 valid: np.ndarray, level: float, width_px: float, s_from: float, s_to: float,
                 rim_px: float = 0.0) -> tuple[float, float, float] | None:
    """The direction the vessel takes past T2, against the exit straight read (``u2``).

    Across the exit line, every 2 px of travel from ``s_from`` to ``s_to`` (px from T2; at
    most 48 rows, evenly spaced, on a longer stretch), the run of vessel opacity
    (>= ``level``) that holds the line is found within 1.5 widths each side; its middle is the
    vessel's centre there. Rows where the line is off the vessel (a course turned by a from it
    leaves a vessel of width w after about w / 2 sin(a)) or whose run is not as wide as the
    vessel (0.6-1.5 ``width_px``: its rounded end, a branch or a crossing vessel joining it)
    are left out; the rows stop at the first whose run comes within ``rim_px`` of the view's
    edge. A line through the centres gives the vessel's course.

    Returns
    -------
    (angle, std, span) or None
        The course's angle from ``u2`` (rad, positive turned further toward the bend's turn,
        ``sgn`` its image-sense rotation), its standard error, and the travel (px) the rows
        used span; None with fewer than 8 rows.
    """
    nx, ny = -sgn * u2[1], sgn * u2[0]  # across the exit, toward the turn
    n_rows = min(int((s_to - s_from) // 2.0) + 1, 48)  # every 2 px, at most 48 rows
    if n_rows < 8:
        return None
    s = _grid(s_from, s_from + 2.0 * (n_rows - 1) if n_rows < 48 else s_to, n_rows)
    half = int(math.ceil(1.5 * width_px))
    o = np.arange(-half, half + 1, 1.0)
    px = t2[0] + s[:, None] * u2[0] + o[None, :] * nx
    py = t2[1] + s[:, None] * u2[1] + o[None, :] * ny
    h, w = valid.shape
    inside = ((px >= 0) & (px <= w - 1) & (py >= 0) & (py <= h - 1)).all(axis=1)
    rows = np.flatnonzero(inside)
    if rows.size < 8:
        return None
    px, py = px[rows], py[rows]
    on = (_sample(opac, px.ravel(), py.ravel()) >= level).reshape(px.shape)
    c = half  # the exit line's column
    idx = np.arange(o.size)
    # the run holding column c: from the last column off vessel before it to the first after
    left = np.where(~on & (idx < c), idx, -1).max(axis=1) + 1
    right = np.where(~on & (idx > c), idx, o.size).min(axis=1) - 1
    wid = (right - left + 1).astype(float)
    ok = (on[:, c] & (left > 0) & (right < o.size - 1)
          & (wid >= 0.6 * width_px) & (wid <= 1.5 * width_px))
    # the opacity is 0 out of the view: a run ends on the vessel's edge only where the view
    # goes on past it, by rim_px: nearer the view's edge the centres read went wrong (7-9 deg
    # off a right exit that ran into the field's edge at a slant: path_stress "small field"
    # seed 17 #17; the rendered rim is 3 px, so it is not the rim's ramp alone, and the cause
    # is not known). The rows stop at the first that fails so
    r = np.flatnonzero(ok)
    ss = s[rows]
    for edge in (o[left[r]] - 1.0 - rim_px, o[right[r]] + 1.0 + rim_px):
        qx = t2[0] + ss[r] * u2[0] + edge * nx
        qy = t2[1] + ss[r] * u2[1] + edge * ny
        ok[r] &= _in_view(qx, qy, valid)
    gone = np.flatnonzero(~ok[r])
    if gone.size:
        ok[r[gone[0]]:] = False
    if np.count_nonzero(ok) < 8:
        return None
    ss = ss[ok]
    mid = o[left[ok]] + 0.5 * (wid[ok] - 1.0)
    ds = ss - ss.mean()
    sxx = float(ds @ ds)
    if sxx <= 0:
        return None
    k = float(ds @ mid) / sxx  # the least-squares line through the centres
    res = mid - mid.mean() - k * ds
    k_std = math.sqrt(float(res @ res) / max(ss.size - 2, 1) / sxx)
    return math.atan(k), k_std, float(ss.max() - ss.min())


def _fold_short_exit(f: _Wall, cc: np.ndarray, t1: np.ndarray, thr: float) -> _Wall:
    """The wall with its (short) exit's points that lie on its arc's circle (within ``thr``,
    as the arc's own points do) taken as the bend's last points: the arc then ends at the
    farthest of them (angle from the wall's tangent point ``t1`` about its centre ``cc``, in
    the travel sense), and the wall has no exit."""
    if f.exit is None:
        return f
    q = f.exit_pts
    v = q - cc
    on = np.abs(np.hypot(v[:, 0], v[:, 1]) - f.circle.radius) < thr
    r0 = (t1 - cc) / max(float(np.linalg.norm(t1 - cc)), 1e-9)
    s = 1.0 if f.arc_end_angle >= 0 else -1.0
    ang = s * np.arctan2(r0[0] * v[:, 1] - r0[1] * v[:, 0], v @ r0)
    end = max(abs(f.arc_end_angle), float(ang[on].max()) if on.any() else 0.0)
    return replace(f, exit=None, exit_pts=np.zeros((0, 2)), arc_pts=np.vstack([f.arc_pts, q[on]]),
                   arc_end_angle=s * end,
                   beyond_px=max(0.0, f.beyond_px - (end - abs(f.arc_end_angle))
                                 * f.circle.radius))


class _ArcsDisagree(NoVesselFound):
    """The two walls' arcs are not concentric a vessel apart (see :func:`_combine`)."""


class _PiecesOutOfOrder(NoVesselFound):
    """A wall's arc lies behind its tangent point: the straight taken is a stretch of the bend
    (see :func:`_combine`); without a start point the other straight is tried."""


def _combine(fits: list[_Wall], *, opac, valid, offset, mm_per_px, start_px, width_px,
             edges_px, settings, gray: np.ndarray | None = None,
             gray_offset: tuple[int, int] = (0, 0), fov_block: int = 4,
             short_exits_folded: bool = False) -> PathEstimate:
    """The path from the two walls' fits. ``gray`` (optional): the frame (or the ROI) the box
    was cut from, the box at ``gray_offset`` in it, for the field-of-view rim at the entry
    (:func:`_rim_start`); ``fov_block`` the block size the field-of-view mask was made on.
    ``short_exits_folded``: the fits' short exits were read as their bends' last points (the
    second reading below)."""
    ox, oy = offset
    off = np.array([ox, oy], float)
    # common direction of travel, oriented from the straight toward the arc
    cs = [np.array([f.circle.center_x, f.circle.center_y]) for f in fits]
    us, ps = [], []
    for f, c in zip(fits, cs, strict=False):
        u, p0, _ = _toward(f.line, c)
        us.append(u)
        ps.append(p0)
    u1 = us[0] + us[1]
    u1 = u1 / np.linalg.norm(u1)
    p_mid = 0.5 * (ps[0] + ps[1])
    c = 0.5 * (cs[0] + cs[1])
    radii = [f.circle.radius for f in fits]
    delta_px = 0.5 * (radii[0] + radii[1])
    t1 = _foot(c, p_mid, u1)
    n_left = np.array([u1[1], -u1[0]])
    turn = "left" if np.dot(c - t1, n_left) > 0 else "right"
    sgn = -1.0 if turn == "left" else 1.0  # image-sense rotation of a left/right turn

    # theta per wall and combined
    def theta_of(f: _Wall, u: np.ndarray) -> tuple[float, float, bool]:
        if f.exit is not None:
            ue = np.array([f.exit.direction_x, f.exit.direction_y])
            # orient the exit direction along travel: rotated from u toward the turn
            if np.dot(ue, u) < 0 and abs(np.dot(ue, u)) > 0.2:
                ue = -ue
            cr = u[0] * ue[1] - u[1] * ue[0]
            th = math.atan2(sgn * cr, float(np.dot(u, ue)))
            if th < 0:
                ue = -ue
                cr = u[0] * ue[1] - u[1] * ue[0]
                th = math.atan2(sgn * cr, float(np.dot(u, ue)))
            sd = _dir_std(f.exit_pts, f.exit)
            return th, sd, True
        th = abs(f.arc_end_angle)
        return th, _arc_end_std(f.circle.radius, settings), False

    # an exit straight continues its wall's arc: it turns through the angle at which the arc
    # ends. One that turns through a clearly different angle (another structure's edge beyond
    # the bend, a few points long) is not that wall's exit: the wall's theta then comes from its
    # arc's end (else it would also decide the other wall's theta, below, unchecked)
    fits = list(fits)
    th_w, th_sd, seen = [], [], []
    for i, (f, u) in enumerate(zip(fits, us, strict=True)):
        th, sd, ex = theta_of(f, u)
        if ex and abs(th - abs(f.arc_end_angle)) > max(
                math.radians(settings.theta_agreement_deg),
                3.0 * math.hypot(sd, _arc_end_std(f.circle.radius, settings))):
            fits[i] = f = replace(f, exit=None, exit_pts=np.zeros((0, 2)))
            th, sd, ex = theta_of(f, u)
        th_w.append(th)
        th_sd.append(sd)
        seen.append(ex)
    if sum(seen) == 1:
        # an exit seen on one wall only decides both walls' theta (below). It begins where
        # that wall's arc ends; the other wall's arc may run past that angle only as far as
        # the exit's first points stay within the inlier distance t of the circle, sqrt(2 t /
        # R). An arc that runs on clearly farther (path_stress: 16 deg, on a bend whose
        # "exit" was 10 edge points where one wall's edges broke off) says the exit is part of
        # the bend
        k = seen.index(True)
        j = 1 - k
        reach = 2.0 * _arc_end_std(fits[j].circle.radius, settings)  # sqrt(2 t / R)
        if abs(fits[j].arc_end_angle) > abs(fits[k].arc_end_angle) + reach \
                + math.radians(settings.theta_agreement_deg):
            fits[k] = replace(fits[k], exit=None, exit_pts=np.zeros((0, 2)))
            th_w[k], th_sd[k], seen[k] = theta_of(fits[k], us[k])
    exit_seen = all(seen)
    if any(seen) and not exit_seen:
        # one wall's exit straight was seen: the other wall turns by the angle from its own
        # entry straight to that exit direction
        k = seen.index(True)
        fk = fits[k]
        ue = np.array([fk.exit.direction_x, fk.exit.direction_y])
        uk = us[k]
        ue = ue if math.atan2(sgn * (uk[0] * ue[1] - uk[1] * ue[0]), float(uk @ ue)) >= 0 \
            else -ue
        for j in range(2):
            if not seen[j]:
                uj = us[j]
                th_w[j] = math.atan2(sgn * (uj[0] * ue[1] - uj[1] * ue[0]), float(uj @ ue))
                th_sd[j] = th_sd[k]
        exit_seen = True
    elif not exit_seen:
        th_w = [abs(f.arc_end_angle) for f in fits]
        th_sd = [_arc_end_std(f.circle.radius, settings) for f in fits]
    # the two walls turn through the same angle; a large disagreement means a wall's straight or
    # arc end was not found (say so rather than average two different answers)
    tol_th = max(math.radians(settings.theta_agreement_deg),
                 2.5 * math.hypot(th_sd[0], th_sd[1]))
    if abs(th_w[0] - th_w[1]) > tol_th:
        raise NoVesselFound(
            f"the two outer walls turn through different angles ({math.degrees(th_w[0]):.1f} and "
            f"{math.degrees(th_w[1]):.1f} deg); the end of the bend is not clear in this view "
            "(try --roi or another frame)")
    theta = 0.5 * (th_w[0] + th_w[1])
    in_sd = [_dir_std(f.line_pts, f.line) for f in fits]
    theta_var = (in_sd[0] ** 2 + in_sd[1] ** 2) / 4 + (th_sd[0] ** 2 + th_sd[1] ** 2) / 4 \
        + ((th_w[0] - th_w[1]) / 2) ** 2
    rot = np.array([[math.cos(sgn * theta), -math.sin(sgn * theta)],
                    [math.sin(sgn * theta), math.cos(sgn * theta)]])
    t2 = c + rot @ (t1 - c)
    u2 = rot @ u1  # along the exit straight

    # sanity: both walls bend the same way about (nearly) the same centre, a vessel apart
    t1_walls = [_foot(cc, p0, u) for cc, p0, u in zip(cs, ps, us, strict=True)]  # each one's T1
    for cc, ft in zip(cs, t1_walls, strict=True):
        if (np.dot(cc - ft, n_left) > 0) != (turn == "left"):
            raise NoVesselFound("the two outer walls bend opposite ways; the straight part or "
                                "the arc is not fully in view (try --roi or another frame)")
    sep = float(np.linalg.norm(cs[0] - cs[1]))
    wr = abs(radii[0] - radii[1])
    tol_c = 0.5 * wr + 3.0 * math.hypot(fits[0].circle.radius_std, fits[1].circle.radius_std) + 3
    if sep > tol_c or not (0.5 * width_px <= wr <= 1.6 * width_px + 4):
        raise _ArcsDisagree(
            f"the two outer-wall arcs disagree (centres {sep:.0f} px apart, radii differ by "
            f"{wr:.0f} px for a vessel {width_px:.0f} px wide); the walls are not one vessel's: "
            "give --roi around one vessel's bend, or --start on its straight")
    if not (math.radians(2.0) < theta < math.radians(175.0)):
        raise NoVesselFound(f"the vessel turns {math.degrees(theta):.1f} deg: not a bend "
                            "this stage can read (it reads 2-175 deg)")
    # an arc begins at T1 and turns by less than 180 deg, so its points lie ahead of T1 along
    # the travel. Arc points mostly behind it mean the pieces were taken in the wrong order
    # (path_stress: on a 13 deg bend of radius 3,000 px a stretch in the middle of the arc was
    # read as the straight, the arc and the real entry straight behind it as the arc, and the
    # exit as the exit: a = 105 mm for 40 with a stated std of 0.6)
    for f in fits:
        behind = _median((f.arc_pts - t1) @ u1)
        if behind < 0:
            raise _PiecesOutOfOrder(
                f"a wall's arc lies {-behind * mm_per_px:.0f} mm behind the point where its "
                "straight part meets it: the straight found is a stretch of the bend (a gentle "
                f"bend?); {_NO_STRAIGHT_HINT}")
    # and a straight is straight: entry points that lie on their wall's circle as closely as on
    # their line are a stretch of the bend, the real straight being out of view (path_stress
    # "small field": the field cut it off, and a read 8-35 mm off at 5-36 stated stds; their
    # ratio of the two rms 0.76-1.21 on at least one wall, against 1.6-50 on 77 frames with a
    # real straight)
    for f in fits:
        if _lies_on_circle(f.line_pts, f.line, f.circle):
            raise _PiecesOutOfOrder(
                "the straight part found before the bend lies on the bend's circle as closely "
                "as on a line: it is a stretch of the bend (the straight it comes in by is out "
                f"of view, or its edges were not found); {_NO_STRAIGHT_HINT}")
        if not _leaves_as_tangent(f.line_pts, f.line, f.circle):
            raise _PiecesOutOfOrder(
                f"the straight part found before the bend ({f.line.n_points} points) does not "
                "leave the bend's circle as a tangent does: it is a stretch of the bend, or too "
                "short to be told from it (the straight it comes in by is out of view, or its "
                f"edges were not found); {_NO_STRAIGHT_HINT}")

    # without an exit straight theta is the direction at the arcs' last wall points; when the
    # walls stop soon after them but the vessel runs on along the same circle (all in view, on
    # vessel opacity) for three widths or a tenth of the radius, the walls of the rest of the
    # bend faded out of the edges: say so rather than report the part of the bend that was seen
    run_px = max(3.0 * wr, 15.0, 0.1 * delta_px)
    lev = OP_BASE + settings.vessel_fraction * OP_CORE  # opacity that counts as vessel
    if not exit_seen and max(f.beyond_px for f in fits) < run_px:
        on = _runs_on_along_arc(c, t2, delta_px, sgn, run_px, valid, opac, lev)
        if on >= 0.9:
            raise NoVesselFound(
                f"the vessel runs on for {run_px * mm_per_px:.0f} mm past the last wall edges "
                f"found on its bend ({math.degrees(theta):.0f} deg into it) and no exit "
                "straight was seen: the end of the bend is not in the edges (low contrast "
                "there?); try --roi around the whole bend, lower Canny thresholds or another "
                "frame")
    # the view may end on the vessel before the bend does: the bend runs off the frame, the
    # field of view or the ROI before its exit straight, and its last wall points in view give
    # only a lower bound of theta (the seed path with ROI 200,60,640,420 read 34.1 +- 2.1 deg
    # for 40.45; a 90 deg bend that the field cuts read 60.1 +- 2.0). Said, not refused: delta
    # and a are read as well as ever (IM6's hook runs off its ROI so)
    bend_cut = False
    near_px = 1.5 * width_px + 2.0 * settings.fov_margin_px
    if not exit_seen:
        # near: the walls' arcs end about half a width plus the field's margin before the
        # view's edge (14-48 px on 28.6 px wide vessels cut by the field or an ROI, 5-11 px on
        # IM6's 8 px tube); a bend that ended in view with no exit straight found (thin walls,
        # radius 1,216 px) had 3.5 widths there, 3 of its arc end's standard errors
        # (short exits read as the bend's last points are kept on the stricter test alone, a
        # wall's circle leaving the view near its arc's end: with the slanted crossing's test
        # too, IM6 frame 6 in a neighbouring ROI read 15.8 mm for the other frames' 11.8 so)
        bend_cut = _view_cuts_bend(fits, cs, t1_walls, c, t2, sgn, near_px, max(width_px, 10.0),
                                   valid, opac, lev, settings,
                                   slant=not short_exits_folded)
    elif all(f.exit is None or f.exit.n_points < settings.min_line_points for f in fits):
        # exits of fewer points than a straight needs (the short-exit reading of _split_wall)
        # that run into the view's edge: the bend's last few edges before it, as likely as an
        # exit (IM6 frame 8: exits of 5 and 9 points at the ROI's edge, on their walls' circles
        # to 0.04-0.17 px, gave theta 69.1 +- 1.3 deg from their directions where the other
        # frames' arcs end at 73-78 deg)
        bend_cut = all(_exit_at_view_edge(f, u2, near_px, valid) for f in fits
                       if f.exit is not None)
        if bend_cut:
            # then they are read as the bend's last points, as such edges are on the frames
            # where the arc takes them in: theta from the farthest of them on the wall's
            # circle, with the arc end's std, and no exit seen (the exits' directions gave a
            # lower bound with a line's std, 1.3 deg, and "exit seen" beside "cut before any
            # exit straight"). Kept when the bend so read is cut by the view, as checked there
            folded = [_fold_short_exit(f, cc, ft, settings.ransac_threshold_px)
                      for f, cc, ft in zip(fits, cs, t1_walls, strict=True)]
            try:
                est = _combine(folded, opac=opac, valid=valid, offset=offset,
                               mm_per_px=mm_per_px, start_px=start_px, width_px=width_px,
                               edges_px=edges_px, settings=settings, gray=gray,
                               gray_offset=gray_offset, fov_block=fov_block,
                               short_exits_folded=True)
            except NoVesselFound:
                est = None
            if est is not None and est.bend_cut and not est.exit_seen:
                return est

    # with an exit straight seen, the same question where the wall points end: a short "exit"
    # at the end of a bend's wall edges fits a line as well as the arc (over the sqrt(2 R t)
    # of arc that it covers), so one that the walls stop soon after while the vessel runs on
    # along the circle, and not along that line, was the bend's last edges seen (its walls
    # faded or broke up beyond them). Tested over twice sqrt(R w) of travel, where the circle
    # and the line are two widths apart, as far as the view goes (at least run_px of it)
    if exit_seen:
        b = max(f.beyond_px for f in fits)
        run2 = max(run_px, 2.0 * math.sqrt(delta_px * max(wr, 1.0)))
        on_arc = _runs_on_along_arc(c, t2, delta_px, sgn, run2, valid, opac, lev, from_px=b,
                                    min_in_view=int(run_px))
        if on_arc >= 0.9 and _runs_on_along_line(t2, u2, run2, valid, opac, lev,
                                                 from_px=b, min_in_view=int(run_px)) < 0.9:
            raise NoVesselFound(
                f"the wall edges stop {b * mm_per_px:.0f} mm past the bend's arc, where the "
                f"vessel runs on along the same circle rather than along the exit straight "
                f"read there ({math.degrees(theta):.0f} deg into the bend): that exit is "
                "probably the last of the bend's edges (low contrast or thin walls beyond); "
                "try --roi around the whole bend, lower Canny thresholds or another frame")

    # an exit straight whose points lie on their wall's circle as closely as on their line (the
    # entries' test above) and that runs into the view's edge is as likely the bend's last
    # edges before the view cuts it as an exit: theta, read from its direction, is then only a
    # lower bound (path_stress "small field" seed 11 #147: 22 exit points, 0.16 px from their
    # line and 0.14 from the circle, at the field's edge, theta 28.1 deg for 37.1)
    if exit_seen and not bend_cut:
        bend_cut = all(_lies_on_circle(f.exit_pts, f.exit, f.circle)
                       and _exit_at_view_edge(f, u2, near_px, valid)
                       for f in fits if f.exit is not None)
    # the vessel leaves the bend along the exit straight read. Where it does not (off vessel
    # within a few widths) but runs on in a direction turned clearly more or less from T2, the
    # "exit" was a few edges of the bend before a gap in its walls (path_stress beyond #41,
    # seed 11: 13 points past a gap on one wall read as the exit, theta 47 deg for 65). Also
    # where a line along the exit stays on the vessel only part of the way (under 90 %) and a
    # turned one runs on fully, a quarter of the way further: a wide vessel keeps a line 10 deg
    # off on it for a while (path_stress "begins in view" seed 17 #83, 600 photons: the exit's
    # edges not taken, the arc's last points gave theta 44.7 deg for 55.3; its run-on was 71 %)
    # (every 2 px, every 4 deg: this runs on most frames with an exit, and costs 0.1 ms so)
    steps = np.arange(wr, max(3.0 * wr, 2.0 * math.sqrt(delta_px * max(wr, 1.0))), 2.0)
    run0 = _run_from(t2, np.zeros(1), u2, steps, sgn, opac, valid, lev)[0] \
        if exit_seen and steps.size >= 3 else 1.0
    if run0 < 0.9:
        d_deg = np.arange(-40.0, 41.0, 4.0)
        runs = _run_from(t2, np.radians(d_deg), u2, steps, sgn, opac, valid, lev)
        other = (np.abs(d_deg) > settings.theta_agreement_deg) & (runs >= 0.9) \
            & (runs >= run0 + 0.25)
        if other.any():
            d_best = float(d_deg[other][np.argmin(np.abs(d_deg[other]))])
            raise NoVesselFound(
                f"the vessel leaves the bend {abs(d_best):.0f} deg "
                f"{'further' if d_best > 0 else 'less'} turned than the exit straight read "
                f"({math.degrees(theta):.0f} deg into the bend): that exit is probably a few "
                "edges of the bend before a gap in its walls; try --roi around the whole bend, "
                "lower Canny thresholds or another frame")

    # and where it does stay on the vessel, its centre past T2 must run along the exit read:
    # a wide vessel holds an exit line a few degrees off for hundreds of px, and one that ends
    # in view cuts every ray short, so the tests above cannot tell. The exit's edges not
    # taken, a few edges of the bend's end (or of the exit's start) read as the exit gave
    # theta 5-21 deg short with nothing said (path_stress "scaled up": seed 7 #46, 17 #45 and
    # #55, 13 #97; the centres' course 5.3-7.8 deg from the exit read, 0.0-0.1 on readings
    # of the right exit). Over half a width of travel at least: on a vessel 174 px wide
    # (seed 7 #106, 12.5 deg short, its course 12.3 +- 0.2 deg off) the rows used spanned 103 px
    if exit_seen and steps.size >= 3:
        crs = _exit_course(t2, u2, sgn, opac, valid, lev, width_px, float(steps[0]),
                           float(steps[-1]) + 2.0, rim_px=max(width_px, 10.0))
        if crs is not None and crs[2] >= 0.5 * width_px and abs(crs[0]) > max(
                math.radians(settings.theta_agreement_deg), 3.0 * crs[1]):
            raise NoVesselFound(
                f"the vessel's centre runs on past the bend {abs(math.degrees(crs[0])):.0f} "
                f"deg {'further' if crs[0] > 0 else 'less'} turned than the exit straight read "
                f"({math.degrees(theta):.0f} deg into the bend), over "
                f"{crs[2] * mm_per_px:.0f} mm: the exit's wall edges were probably not found, "
                "and the last edges of the bend taken for them; try --roi around the whole "
                "bend and its exit, lower Canny thresholds or another frame")
    # start point and a
    if start_px is not None:
        sp = np.array(start_px, float) - off
        source = "given"
    else:
        sp, ended, p_fov = _fov_entry(t1, u1, valid, opac, lev)
        # not ended: sp is where the field mask ends on the line, up to a block off the rim.
        # Ended within the mask's own resolution (a block and the search's step) of its
        # edge: the opacity fell off over the field's dim rim, and the vessel runs out of the
        # view if the field's rim is there (black beyond it, not the edge of the box read).
        # path_stress "begins in view", seed 17: two such, 3 px from it, said "vessel_start",
        # a 13 and 20 mm short. A vessel that ends inside the view, however near the rim, was
        # 7 px or more from it (its rounded end); a width, as at the exit below, took 40 of
        # 600 such ends for the rim and read a up to 62 px long
        if gray is not None and (not ended
                                 or float(np.linalg.norm(p_fov - sp)) <= fov_block + 1.0):
            g_off = np.array(gray_offset, float)
            rim = _rim_start(gray, p_fov + g_off, u1, fov_block, settings.fov_threshold,
                             width_px=width_px, vessel_fraction=settings.vessel_fraction)
            if rim is not None:
                sp, ended = rim[0] - g_off, rim[1]
        source = "vessel_start" if ended else "fov_entry"
    # without a start point the direction of travel is read from the image: the entry is the
    # straight whose vessel comes in from outside the view. When the vessel leaves the view
    # along the exit straight too, nothing in the frame tells the two ends apart. When it
    # begins inside the view behind this entry, the entry is a guess either way: if it leaves
    # the view past the bend, the wire more likely comes in there, but the walls could not be
    # split from that side (see extract_path); if it ends inside the view there too, nothing
    # tells the two ends apart (path_stress "begins in view", seed 17 #31, #68 and #117:
    # vessels with both ends in view, read reversed without the flag). And a bend that runs
    # off the view (bend_cut) leaves it in the bend itself, as a vessel coming in from outside
    # at the entry does (small field, seed 7 #12: a bend across the field, read from the wrong
    # end without the flag)
    entry_guessed = start_px is None and (source == "vessel_start" or bend_cut)
    if start_px is None and exit_seen and not entry_guessed:
        p_end, ended, p_fov = _fov_entry(t2, -u2, valid, opac, lev)
        # the opacity falls off over the field's dim rim: a vessel that stops within a width
        # of the border is taken to leave the view
        entry_guessed = not ended or float(np.linalg.norm(p_fov - p_end)) <= max(width_px, 10.0)
    s_proj = _foot(sp, p_mid, u1)
    off_px = float(np.linalg.norm(sp - s_proj))
    if start_px is not None and off_px > 2.0 * width_px + 5.0:
        # a start on the vessel's straight lies within half a width of its centreline; one
        # far off it means the straight found is another one (path_stress: a 141 deg bend
        # whose entry straight had one wall in the edges, read from a stretch of the arc)
        raise NoVesselFound(
            f"the start point lies {off_px * mm_per_px:.1f} mm from the straight part found "
            f"(the vessel is {width_px * mm_per_px:.1f} mm wide): the straight it is on was not "
            "found in the edges; check the start point, or give --roi around that straight and "
            "the bend")
    a_px = float(np.dot(t1 - s_proj, u1))
    if a_px < -2.0 / mm_per_px:
        raise NoVesselFound(f"the start point lies {-a_px * mm_per_px:.1f} mm past the tangent "
                            "point where the curve begins; give a start point on the straight "
                            "part before the bend")
    # per-wall tangent points, for the disagreement between walls
    a_w = [float(np.dot(_foot(cc, p0, u1) - s_proj, u1)) for cc, p0 in zip(cs, ps, strict=False)]
    rstd = [f.circle.radius_std if math.isfinite(f.circle.radius_std) else math.inf
            for f in fits]
    # the edge locator's bias does not shrink with the number of points; a bias that varies
    # along a wall changes its sagitta, to which a short arc's radius is sensitive as 8 / span^2
    sys_r = [8.0 * EDGE_SYSTEMATIC_PX / max(math.radians(f.circle.arc_span_deg), 0.2) ** 2
             for f in fits]
    delta_var = (rstd[0] ** 2 + rstd[1] ** 2) / 4 + (np.linalg.norm(cs[0] - cs[1]) / 2) ** 2 \
        + (sys_r[0] ** 2 + sys_r[1] ** 2) / 4
    # T1 is the foot of the centre on the straight: turning the line by its direction error
    # moves that foot along it by the radius times the error (the start's foot hardly moves)
    a_var = (rstd[0] ** 2 + rstd[1] ** 2) / 4 + ((a_w[0] - a_w[1]) / 2) ** 2 \
        + ((radii[0] * in_sd[0]) ** 2 + (radii[1] * in_sd[1]) ** 2) / 4
    if source == "vessel_start":
        # the vessel ends somewhere along the opacity's fall beyond the start taken (uniform)
        a_var += _tip_fall_px(sp, u1, opac, lev, width_px) ** 2 / 12.0

    # sides of the walls relative to travel
    walls = []
    for f, cc, u in zip(fits, cs, us, strict=False):
        p0 = np.array([f.line.point_x, f.line.point_y])
        side = "left" if np.dot(p0 - p_mid, n_left) > 0 else "right"
        ex = None if f.exit is None else (f.exit.direction_x, f.exit.direction_y)
        walls.append(WallFit(
            side=side, radius_px=float(f.circle.radius),
            radius_mm=float(f.circle.radius * mm_per_px),
            radius_std_mm=float(f.circle.radius_std * mm_per_px),
            center_px=(float(cc[0] + ox), float(cc[1] + oy)), rms_px=float(f.circle.rms),
            n_points=int(f.circle.n_points), arc_span_deg=float(f.circle.arc_span_deg),
            line_point_px=(float(p0[0] + ox), float(p0[1] + oy)),
            line_direction=(float(u[0]), float(u[1])), line_rms_px=float(f.line.rms),
            n_line_points=int(f.line.n_points), exit_direction=ex,
            n_exit_points=int(f.exit.n_points) if f.exit is not None else 0,
            arc_points_px=f.arc_pts + off, line_points_px=f.line_pts + off,
            exit_points_px=f.exit_pts + off))
    walls.sort(key=lambda w_: 0 if w_.side == "left" else 1)
    width = abs(radii[0] - radii[1])
    return PathEstimate(
        a_mm=a_px * mm_per_px, delta_mm=float(delta_px * mm_per_px),
        theta_deg=float(math.degrees(theta)), turn=turn,
        start_px=(float(s_proj[0] + ox), float(s_proj[1] + oy)), start_source=source,
        tangent_px=((float(t1[0] + ox), float(t1[1] + oy)), (float(t2[0] + ox),
                                                             float(t2[1] + oy))),
        center_px=(float(c[0] + ox), float(c[1] + oy)),
        heading_deg=float(math.degrees(math.atan2(u1[1], u1[0]))),
        walls=tuple(walls),
        a_std_mm=float(math.sqrt(a_var) * mm_per_px),
        delta_std_mm=float(math.sqrt(delta_var) * mm_per_px),
        theta_std_deg=float(math.degrees(math.sqrt(theta_var))),
        width_mm=float(width * mm_per_px), mm_per_px=float(mm_per_px), exit_seen=exit_seen,
        entry_guessed=entry_guessed, blur_sigma_px=float(settings.blur_sigma_px),
        edges_px=edges_px, vessel_fraction=float(settings.vessel_fraction), bend_cut=bend_cut)
