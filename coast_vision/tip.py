"""Bending-tip curvature from a top-view camera frame.

The seed measures the tip's curvature by fitting a circle, minimising geometric distance, to the
bending segment seen by a CMOS camera above the wire. :func:`measure_tip` does that in five steps:

1. **Segmentation** on a downsampled copy (wire about 2 px wide): a morphological black-hat
   (top-hat for a bright wire) keeps thin dark structures and drops the clamp, the ruler strip,
   shadows and uneven lighting; the longest thin connected component is the wire, and the longest
   path through its skeleton is its coarse centreline.
2. **Base and tip ends**: the end that runs into the clamp (dark beyond it), or off the image
   while the other end is free, or the straighter end, is the base.
3. **Sub-pixel centreline**: intensity profiles across the wire every
   ``TipSettings.station_step`` pixels (1 px, or 0.15 wire diameters on finely sampled frames)
   at full resolution; the centre is the midpoint of the two wire edges (gradient extrema,
   Gaussian three-point interpolation), which a specular line inside the wire does not bias.
   Done twice, the second time along the normals of the first centreline (the first pass, which
   only places the second, at twice the spacing). Stations whose width
   disagrees with the median (clutter crossing, the clamp face, the tip's end) are dropped.
4. **Split**: the heading along the centreline is fitted by a hinge, constant up to the junction
   and then rising linearly (a change point in curvature); or, when ``bending_length_mm`` is
   given and the tip is in view, the junction is that arc length back from the tip's end.
5. **Fit**: :func:`coast_vision.fitting.fit_circle` (geometric) on the bending part only.

Sign of the curvature
---------------------
Pixel coordinates are (x, y) with y down, origin at the centre of the top-left pixel. Walking
along the wire from the base to the tip with travel direction ``(tx, ty)`` (image axes), the
screen-left normal is ``(ty, -tx)`` (for travel to the right, +x, it points up the image). The
bend turns *left on screen* when the fitted circle's centre lies on that side. ``kappa_per_m`` is
positive toward the notch side: with ``TipSettings.notch_side = "left"`` (the packaged
mechanism's orientation) a screen-left turn is positive; with ``"right"`` a screen-right turn is.
Headings (``tip_heading_deg``) are degrees counter-clockwise on screen from +x,
``atan2(-ty, tx)``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
from scipy.ndimage import gaussian_filter1d, uniform_filter1d
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from .errors import CoastError, NoWireFound, RoiError, SettingsError
from .fitting import fit_circle

__all__ = [
    "TipSettings",
    "TipMeasurement",
    "TipRow",
    "measure_tip",
    "measure_tip_sequence",
    "roi_box",
    "Centreline",
    "wire_centreline",
]


@dataclass(frozen=True)
class TipSettings:
    """Settings of :func:`measure_tip` (``coast tip`` sets ``notch_side``, ``polarity`` and
    ``base_px`` from its options; the recipes have no ``[tip]`` table).

    Attributes
    ----------
    notch_side : {"left", "right"}
        Screen side (seen along the travel direction) toward which a positive curvature bends.
    polarity : {"dark", "bright"}
        Dark wire on a bright background (the default) or the reverse.
    wire_diameter_mm : float
        Outer diameter of the bending segment (the external tube, 0.48 mm).
    coarse_width_px : float
        Wire width aimed at in the downsampled detection image.
    min_length_mm : float
        Shortest visible wire accepted.
    min_bending_points : int
        Fewest centreline stations on the bending part for a circle fit.
    station_step_px : float
        Smallest spacing of the cross-wire profiles along the wire (pixels).
    station_step_diameters : float
        Spacing of the profiles in wire diameters, when that is more than ``station_step_px``:
        on finely sampled frames (a wire 16 px wide) neighbouring 1 px profiles say the same
        thing, and the fit's standard error accounts for correlated stations either way.
    end_trim_diameters : float
        Stations within this many wire diameters of either end are not fitted.
    width_tolerance : float
        Stations whose edge-to-edge width differs from the median by more than this fraction
        (plus one pixel) are dropped.
    junction_margin_mm : float
        Arc length after the detected junction left out of the circle fit.
    std_floor_per_m : float
        Absolute floor added (in quadrature) to kappa_std_per_m.
    std_rel_floor : float
        Relative floor (fraction of |kappa|) added in quadrature to kappa_std_per_m.
    base_px : tuple
        Optional (x, y) near the base (clamp) end of the wire; empty = decide automatically.
    join_gap_mm : float
        Longest gap across which the pieces of a wire that an occluder (a blob, a ruler's
        edge, a shadow) cut apart are joined, in the wire's direction; 0 takes one piece only.
    """

    notch_side: str = "left"
    polarity: str = "dark"
    wire_diameter_mm: float = 0.48
    coarse_width_px: float = 2.0
    min_length_mm: float = 5.0
    min_bending_points: int = 12
    station_step_px: float = 1.0
    station_step_diameters: float = 0.15
    end_trim_diameters: float = 1.5
    width_tolerance: float = 0.25
    junction_margin_mm: float = 0.0
    std_floor_per_m: float = 0.02
    std_rel_floor: float = 0.003
    base_px: tuple = ()
    join_gap_mm: float = 10.0

    def __post_init__(self) -> None:
        if self.notch_side not in ("left", "right"):
            raise SettingsError(
                f"TipSettings.notch_side must be 'left' or 'right', got {self.notch_side!r}"
            )
        if self.polarity not in ("dark", "bright"):
            raise SettingsError(
                f"TipSettings.polarity must be 'dark' or 'bright', got {self.polarity!r}"
            )
        if not self.wire_diameter_mm > 0:
            raise SettingsError(
                f"TipSettings.wire_diameter_mm must be > 0, got {self.wire_diameter_mm}"
            )
        if not self.station_step_px > 0:
            raise SettingsError(
                f"TipSettings.station_step_px must be > 0, got {self.station_step_px}"
            )
        if not self.station_step_diameters >= 0:
            raise SettingsError(
                "TipSettings.station_step_diameters must be >= 0, got "
                f"{self.station_step_diameters}"
            )
        if len(self.base_px) not in (0, 2):
            raise SettingsError(f"TipSettings.base_px must be () or (x, y), got {self.base_px!r}")
        if not self.join_gap_mm >= 0:
            raise SettingsError(f"TipSettings.join_gap_mm must be >= 0, got {self.join_gap_mm}")

    def station_step(self, mm_per_px: float) -> float:
        """The spacing of the profiles along the wire (pixels) at this pixel spacing."""
        w_px = self.wire_diameter_mm / mm_per_px
        return max(self.station_step_px, self.station_step_diameters * w_px)


@dataclass(frozen=True)
class TipMeasurement:
    """The bending tip measured in one frame.

    Attributes
    ----------
    kappa_per_m : float
        Curvature of the bending part, 1/m, positive toward the notch side (module docstring).
    radius_mm : float
        Fitted radius (inf for a straight wire).
    kappa_std_per_m : float
        Uncertainty of kappa: the circle fit's standard error, inflated for correlated
        centreline noise (residual autocorrelation) and for the junction's uncertainty, with
        floors of ``std_floor_per_m`` and ``std_rel_floor * |kappa|`` (the relative floor stands
        for the pixel-spacing uncertainty, which scales kappa one to one) added in quadrature.
        On the rendered benchmark |error| <= kappa_std in about 95 % of frames.
    bend_angle_deg : float
        kappa times ``bending_length_mm`` (junction to the tip, or to the last visible point),
        signed like kappa.
    junction_px : (x, y)
        Where bending starts (pixels, y down).
    tip_px : (x, y)
        The wire's free end (the last visible centreline point if the tip left the view).
    tip_heading_deg : float
        Travel direction at the tip, degrees counter-clockwise on screen from +x.
    rms_px : float
        RMS distance of the fitted stations from the circle.
    n_points : int
        Centreline stations fitted.
    tip_in_view : bool
        False when the wire runs off the image (or the roi) before its end.
    bending_length_mm : float
        Arc length from the junction to the tip (to the last visible point if out of view).
    straight_length_mm : float
        Visible arc length from the base end to the junction.
    junction_source : str
        "change-point", "bending-length", or "whole-wire" when the curvature does not change
        significantly along the visible wire (a straight wire, or one bent from its base): then
        the whole visible wire is fitted and junction_px is its base end.
    turn : str
        Screen turn along the travel direction: "left", "right" or "straight" (|kappa| below
        its uncertainty).
    base_end : str
        How the base end was told from the tip end (:attr:`Centreline.base_end`): "given",
        "clamp", "blocked", "view" or "shape" (a guess, also in ``warnings``).
    warnings : tuple of str
        What the measurement did other than asked, or could not tell, in words (empty when
        nothing): a ``bending_length_mm`` longer than the wire in view (the whole visible wire
        was fitted), or one not used because the tip is out of view (the change point was); a
        wire narrower than its diameter gives; which end is the base guessed
        (:attr:`Centreline.base_end` "shape": the sign may be wrong); a tip out of view with no
        change of curvature in view (the bend may lie beyond the image).
    """

    kappa_per_m: float
    radius_mm: float
    kappa_std_per_m: float
    bend_angle_deg: float
    junction_px: tuple[float, float]
    tip_px: tuple[float, float]
    tip_heading_deg: float
    rms_px: float
    n_points: int
    tip_in_view: bool
    bending_length_mm: float = math.nan
    straight_length_mm: float = math.nan
    junction_source: str = "change-point"
    turn: str = "straight"
    base_end: str = "shape"
    warnings: tuple[str, ...] = ()
    centreline_px: np.ndarray | None = field(default=None, repr=False, compare=False)
    bending_mask: np.ndarray | None = field(default=None, repr=False, compare=False)
    circle_px: tuple[float, float, float] | None = field(default=None, repr=False, compare=False)

    def to_dict(self) -> dict[str, Any]:
        """The result as plain values (the CLI's ``--json``); the centreline is left out."""
        return {
            "kappa_per_m": self.kappa_per_m,
            "radius_mm": self.radius_mm,
            "kappa_std_per_m": self.kappa_std_per_m,
            "bend_angle_deg": self.bend_angle_deg,
            "junction_px": list(self.junction_px),
            "tip_px": list(self.tip_px),
            "tip_heading_deg": self.tip_heading_deg,
            "rms_px": self.rms_px,
            "n_points": self.n_points,
            "tip_in_view": self.tip_in_view,
            "bending_length_mm": self.bending_length_mm,
            "straight_length_mm": self.straight_length_mm,
            "junction_source": self.junction_source,
            "turn": self.turn,
            "base_end": self.base_end,
            "warnings": list(self.warnings),
        }


@dataclass(frozen=True)
class Centreline:
    """Sub-pixel centreline of the wire, ordered from the base end to the tip end.

    Attributes
    ----------
    points_px : (N, 2) array
        Station centres (x, y), pixels, y down (only valid stations).
    s_px : (N,) array
        Arc length from the first station along the smoothed centreline (pixels).
    width_px : float
        Median edge-to-edge width.
    tip_px : (x, y)
        The wire's end (apex of the tip) or the last visible point.
    tip_s_px : float
        Arc length of ``tip_px``.
    tip_in_view : bool
    base_px : (x, y)
        First visible centre point at the base end.
    base_end : str
        How the base end was told from the tip end: "given" (``TipSettings.base_px``),
        "clamp" (one end runs into something unlike the background that runs on to the
        image's edge, as the clamp or its tube does, and the other does not; or one end runs
        into something and the other ends free in view), "blocked" (one end runs into
        something that ends in the view, the other off the image: the first is taken for the
        base, right for a short clamp with the tip beyond the image, wrong for a blob over a
        tip whose clamp is beyond it; a warning says so), "view" (one end is free, the other
        runs off the image), or "shape" (none of these: both ends blocked, or both free, or
        both off the image; the straighter end was taken, a guess, which can flip the
        curvature's sign; a warning says so).
    """

    points_px: np.ndarray
    s_px: np.ndarray
    width_px: float
    tip_px: tuple[float, float]
    tip_s_px: float
    tip_in_view: bool
    base_px: tuple[float, float]
    base_end: str = "shape"


# --------------------------------------------------------------------------------------------
# step 1: segmentation
# --------------------------------------------------------------------------------------------
def _check_roi(roi) -> tuple[int, int, int, int]:
    """A roi (x, y, width, height) as whole pixels; RoiError unless four finite numbers with
    a positive width and height."""
    try:
        vals = tuple(float(v) for v in roi)
    except (TypeError, ValueError):
        vals = ()
    if len(vals) != 4 or not all(math.isfinite(v) for v in vals):
        raise RoiError(f"roi must be four finite numbers (x, y, width, height) in pixels, got "
                       f"{roi!r}")
    if not (vals[2] > 0 and vals[3] > 0):
        raise RoiError(f"roi {roi!r}: width and height must be > 0 (x, y, width, height)")
    return tuple(int(round(v)) for v in vals)  # type: ignore[return-value]


def roi_box(roi, frame_shape: tuple[int, ...]) -> tuple[int, int, int, int]:
    """The rectangle of a frame that a tip ``roi`` analyses.

    Parameters
    ----------
    roi : (x, y, width, height)
        In pixels (x right, y down), as :func:`measure_tip` takes it.
    frame_shape : tuple
        The frame's ``shape`` ((H, W) or (H, W, channels)).

    Returns
    -------
    (x0, y0, x1, y1) : tuple of int
        The ROI clipped to the frame (x1, y1 exclusive).

    Raises
    ------
    RoiError
        Not four finite numbers with a positive width and height, or less than 16 x 16 pixels
        of the frame left (an ROI off the frame, or of another frame size).
    """
    x, y, rw, rh = _check_roi(roi)
    H, W = int(frame_shape[0]), int(frame_shape[1])
    x0, y0, x1, y1 = max(0, x), max(0, y), min(W, x + rw), min(H, y + rh)
    if x1 - x0 < 16 or y1 - y0 < 16:
        raise RoiError(f"roi {roi} leaves less than 16 x 16 pixels of the {W} x {H} frame; "
                       "give x, y, width, height in pixels of this frame")
    return x0, y0, x1, y1


def _as_gray(image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(uint8 detection image, float32 measurement image) from any grey or colour frame."""
    from .frames import _image_array

    img = _image_array(image, NoWireFound)
    if img.ndim == 3:
        if img.shape[2] == 1:
            img = img[:, :, 0]
        elif img.shape[2] in (3, 4):
            if img.dtype != np.uint8 and img.dtype != np.uint16:
                img = img.astype(np.float32)
            img = cv2.cvtColor(
                img, cv2.COLOR_BGR2GRAY if img.shape[2] == 3 else cv2.COLOR_BGRA2GRAY
            )
        else:
            raise NoWireFound(f"expected a grey or colour image, got shape {img.shape}")
    if img.ndim != 2 or min(img.shape) < 16:
        raise NoWireFound(f"expected a 2-D image at least 16 x 16 pixels, got shape {img.shape}")
    if img.dtype == np.uint8:
        return img, None  # the float copy is made later, of the wire's neighbourhood only
    f = img.astype(np.float32)
    if not np.all(np.isfinite(f)):
        f = np.nan_to_num(f, nan=float(np.nanmedian(f)))
    lo, hi = np.percentile(f[::4, ::4], [0.1, 99.9])
    scale = 255.0 / max(float(hi - lo), 1e-12)
    f = (f - lo) * scale
    return np.clip(f, 0, 255).astype(np.uint8), f


def _hist_percentiles(img_u8: np.ndarray, qs: tuple[float, ...]) -> list[float]:
    hist = cv2.calcHist([img_u8], [0], None, [256], [0, 256]).ravel()
    cdf = np.cumsum(hist) / max(hist.sum(), 1)
    return [float(np.searchsorted(cdf, q)) for q in qs]


def _longest_path(ys: np.ndarray, xs: np.ndarray) -> np.ndarray:
    """Indices of the longest shortest path through an 8-connected pixel set (the skeleton)."""
    n = len(xs)
    if n < 2:
        return np.arange(n)
    h, w = ys.max() + 3, xs.max() + 3
    lut = np.full((h, w), -1, np.int64)
    lut[ys + 1, xs + 1] = np.arange(n)
    rows, cols, wts = [], [], []
    for dy, dx, wt in ((0, 1, 1.0), (1, 0, 1.0), (1, 1, math.sqrt(2)), (1, -1, math.sqrt(2))):
        nb = lut[ys + 1 + dy, xs + 1 + dx]
        ok = nb >= 0
        rows.append(np.arange(n)[ok])
        cols.append(nb[ok])
        wts.append(np.full(ok.sum(), wt))
    r = np.concatenate(rows)
    c = np.concatenate(cols)
    g = coo_matrix((np.concatenate(wts), (r, c)), shape=(n, n)).tocsr()
    d0 = dijkstra(g, directed=False, indices=0)
    d0[~np.isfinite(d0)] = -1
    a = int(np.argmax(d0))
    da, pred = dijkstra(g, directed=False, indices=a, return_predecessors=True)
    da[~np.isfinite(da)] = -1
    b = int(np.argmax(da))
    path = [b]
    while path[-1] != a:
        p = pred[path[-1]]
        if p < 0:
            break
        path.append(int(p))
    return np.array(path[::-1])


def _factor(w_px: float, s: TipSettings) -> int:
    """The detection image's shrink factor: the wire ``w_px`` wide becomes about
    ``s.coarse_width_px``."""
    return max(1, int(round(w_px / s.coarse_width_px)))


def _downsample(u8: np.ndarray, w_px: float, s: TipSettings) -> tuple[np.ndarray, int]:
    """The detection image: ``u8`` shrunk by an integer factor so that the wire is about
    ``s.coarse_width_px`` wide; (image, factor)."""
    h, w = u8.shape
    f = _factor(w_px, s)
    if f == 1:
        return u8, f
    return cv2.resize(u8, (max(8, w // f), max(8, h // f)), interpolation=cv2.INTER_AREA), f


def _thin_response(small: np.ndarray, wc: float, polarity: str) -> np.ndarray:
    """Black-hat (top-hat for ``polarity`` "bright") of the detection image: the thin
    structures about ``wc`` pixels wide, in grey levels."""
    k = int(2 * math.ceil(1.5 * wc + 1) + 1)
    kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
    op = cv2.MORPH_BLACKHAT if polarity == "dark" else cv2.MORPH_TOPHAT
    return cv2.morphologyEx(small, op, kernel)


def _nearest(img: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Values of ``img`` at the points ``q`` (N, 2) (x, y), nearest pixel, clipped to it."""
    xi = np.clip(np.rint(q[:, 0]).astype(np.intp), 0, img.shape[1] - 1)
    yi = np.clip(np.rint(q[:, 1]).astype(np.intp), 0, img.shape[0] - 1)
    return img[yi, xi]


def _length(q: np.ndarray) -> float:
    """Length of the polyline ``q`` (N, 2), pixels."""
    return float(np.sum(np.hypot(*np.diff(q, axis=0).T))) if len(q) > 1 else 0.0


def _is_blob(area: float, n_skeleton: int, wc: float) -> bool:
    """A component of ``area`` pixels whose skeleton has ``n_skeleton`` is a blob, not a
    line ``wc`` wide."""
    return area / n_skeleton > 3.0 * wc + 2.0


def _along_border(q: np.ndarray, wc: float, shape: tuple[int, int]) -> bool:
    """The path ``q`` (detection pixels) runs along the image's border (more than a fifth of
    it within ``2 + wc`` of an edge): the dark rim of an undistorted frame, not a wire."""
    hs, ws = shape
    rim = ((q[:, 0] < 2 + wc) | (q[:, 1] < 2 + wc) | (q[:, 0] > ws - 3 - wc)
           | (q[:, 1] > hs - 3 - wc))
    return bool(rim.mean() > 0.2)


def _line_score(resp: np.ndarray, pts: np.ndarray, scale: tuple[float, float]) -> tuple:
    """(score, median contrast in grey levels) of a centreline ``pts`` (full-resolution pixels)
    in a thin-structure response ``resp`` of the detection image (``scale``: full-resolution
    pixels per detection pixel, x and y): :func:`_best_first`'s score, length (detection
    pixels) times median contrast."""
    q = np.stack([(pts[:, 0] + 0.5) / scale[0] - 0.5, (pts[:, 1] + 0.5) / scale[1] - 0.5], 1)
    contrast = float(np.median(_nearest(resp, q)))
    return _length(q) * contrast, contrast


#: The polarity check (:func:`_check_polarity`) runs unless the line taken as the wire
#: measures between these many times the wire's expected width across. On the 60 frames of
#: benchmarks/tip_accuracy.py (dark, and the same rendered bright) and its 100 harder-condition
#: frames, read with the wrong polarity, the lines checked measured 0.49-0.77 widths (a bright
#: wire's dark shadow) or 1.043-2.63 (the gap between a dark wire and its shadow); read right,
#: 0.966-1.357 (median 1.01; about a fifth outside the band, which are checked). The speed
#: benchmark's frames, 1.00-1.02, are not: the check cost them up to 3 ms of 10-14, and the
#: ratio to blur + Canny went from 5.0 to 6.5 at worst (target 6).
POLARITY_CHECK_WIDTH = (0.9, 1.03)

#: A wire measured narrower than this fraction of the width its diameter gives at the pixel
#: spacing is said (:attr:`TipMeasurement.warnings`): blur only widens it. Read right, 250
#: random frames (0.03-0.2 mm/px, blur 0-3 px, noise, clutter, either polarity) measured
#: 0.956-2.38 widths; the wide end is blur on a 2-3 px wire, so there is no upper line.
NARROW_WIRE = 0.75

#: A line wider than this many times the wire's expected width is not taken for the wire (the
#: next candidate is tried): a ruler's tick edge, 4.1 widths at 0.2 mm/px, outscored a bent
#: wire and was read as a straight one with a tight std. Right readings of the 250 random
#: frames above measured at most 2.38 (blur 3 px on a 2.4 px wire).
WIDE_LINE = 3.0


def _check_polarity(u8: np.ndarray, small: np.ndarray, resp: np.ndarray, pts: np.ndarray,
                    w_px: float, s: TipSettings, mm_per_px: float) -> None:
    """Raise NoWireFound when the frame holds a thin line of the other polarity that scores
    higher (length times contrast, as candidates are ranked) than the line ``pts`` (its
    coarse centreline, full-resolution pixels) taken as the wire (``small``: the detection
    image, :func:`_downsample`; ``resp``: its thin-structure response of ``s.polarity``).

    With the wrong polarity the "wire" found is the background between the wire and its
    shadow, or the shadow itself, and the real wire, of the other polarity, has several times
    its contrast: on the rendered samples and benchmark frames (every condition of
    benchmarks/tip_accuracy.py, with either polarity) the other polarity's best line scores
    at most 0.5 times the wire, and at least twice the line found with the wrong polarity.
    """
    scale = (u8.shape[1] / small.shape[1], u8.shape[0] / small.shape[0])
    score, contrast = _line_score(resp, pts, scale)
    other = "bright" if s.polarity == "dark" else "dark"
    so = TipSettings(polarity=other, coarse_width_px=s.coarse_width_px,
                     min_length_mm=s.min_length_mm)
    resp_o = _thin_response(small, w_px / _factor(w_px, s), other)
    try:  # only a line that could outscore the wire is traced
        opp = next(_detect(u8, w_px, so, mm_per_px, small=small, resp=resp_o, beat=score), None)
    except NoWireFound:
        return
    if opp is None:
        return
    score_o, contrast_o = _line_score(resp_o, opp, scale)
    if score_o > score:
        seen = "darker" if s.polarity == "dark" else "brighter"
        seen_o = "brighter" if s.polarity == "dark" else "darker"
        raise NoWireFound(
            f"the wire looks {other}, not {s.polarity}: the thin {s.polarity} line found is "
            f"{contrast:.0f} grey levels {seen} than its surroundings, but a thin {seen_o} line "
            f"of {contrast_o:.0f} grey levels outscores it {score_o / max(score, 1e-12):.1f} "
            "times (length times contrast; with the wrong polarity the gap between the wire "
            f"and its shadow, or the shadow, is found); try polarity='{other}' (--polarity "
            f"{other}), or, if the wire is {s.polarity}, a roi without the {seen_o} line"
        )


def _detect(u8: np.ndarray, w_px: float, s: TipSettings, mm_per_px: float, *,
            small: np.ndarray | None = None, resp: np.ndarray | None = None,
            beat: float = 0.0, join_gap_mm: float = 0.0):
    """Coarse centrelines (N, 2) of up to 3 wire candidates, best first, in full-resolution
    pixels, each in path order (end to end): an iterator that finds the next candidate only
    when it is asked for (most frames need only the first). Raises NoWireFound (at once when
    nothing thin and dark is in the frame, else on the first ``next``) when there is none.
    ``small``: the detection image, if already made (:func:`_downsample`), and ``resp`` its
    thin-structure response of ``s.polarity`` (:func:`_thin_response`); ``beat``: skip the
    candidates whose score cannot exceed this (none left: an empty iterator, no error);
    ``join_gap_mm``: > 0 joins each candidate to the pieces of the wire beyond its ends that
    an occluder cut off, across gaps up to this long (:class:`_Joiner`)."""
    from skimage.morphology import skeletonize

    h, w = u8.shape
    f = _factor(w_px, s)
    if small is None:
        small, f = _downsample(u8, w_px, s)
    fx = w / small.shape[1]
    fy = h / small.shape[0]
    wc = w_px / f
    if resp is None:
        resp = _thin_response(small, wc, s.polarity)
    p50, p75, p25, ptop = _hist_percentiles(resp, (0.5, 0.75, 0.25, 0.9995))
    sigma = max((p75 - p25) / 1.35, 1.0)
    # above the noise, and above a third of the strongest thin structure (drops soft shadows)
    thr = max(p50 + 6.0 * sigma, p50 + 8.0, p50 + 0.3 * (ptop - p50))
    binary = (resp > thr).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(binary, connectivity=8)
    if n <= 1:
        raise NoWireFound(
            "no wire found: nothing darker than the background along a thin line "
            f"(black-hat threshold {thr:.0f} grey levels); check the polarity setting, the roi "
            "and mm_per_px (the wire should be about "
            f"{w_px:.1f} px wide)"
        )
    min_len_c = s.min_length_mm / mm_per_px / f
    order = np.argsort(-stats[1:, cv2.CC_STAT_AREA])[:8] + 1
    # skeletons first; the (costlier) longest path only for candidates that could still be the
    # next best: skeleton length * sqrt(2) * peak response bounds a candidate's score
    skels = []
    short = []  # skeletons too short to be the wire, largest first: for the error message
    for lab in order:
        x0, y0, bw, bh, area = stats[lab]
        if area < 0.5 * min_len_c * wc or max(bw, bh) < 0.3 * min_len_c:
            continue
        crop = labels[y0 : y0 + bh, x0 : x0 + bw] == lab
        if beat > 0 and area * math.sqrt(2) * float(
                resp[y0 : y0 + bh, x0 : x0 + bw][crop].max()) <= beat:
            continue  # (a skeleton has at most the component's pixels: it cannot score more)
        sk = skeletonize(crop)
        ys, xs = np.nonzero(sk)
        if len(xs) < 2:
            continue
        if _is_blob(area, len(xs), wc):
            continue
        on = resp[ys + y0, xs + x0]
        bound = len(xs) * math.sqrt(2) * float(on.max())
        if len(xs) * math.sqrt(2) < min_len_c:
            short.append((ys, xs))
        elif bound > beat and (beat == 0 or len(xs) * math.sqrt(2) * float(np.median(on)) > beat):
            # (against a score to beat, the polarity check: the skeleton's length times its
            # median response estimates the score that tracing its longest path would give,
            # the costly part; lines of the other polarity score at most half the wire or
            # twice it, and only one that may beat it is traced)
            skels.append((bound, x0, y0, ys, xs, lab))
    skels.sort(key=lambda c: -c[0])
    if beat > 0 and not skels:
        return iter(())

    def none_error(traced: float = 0.0, rim: float = 0.0) -> NoWireFound:
        # lengths along the lines' longest paths, what min_length_mm is held against (the
        # skeleton's size, sqrt(2) px a pixel, only bounds it: a 6.4 mm line along the image
        # border was said to be a 9.2 mm line, too short for 5 mm)
        longest = max([traced] + [_path_length(ys, xs) for ys, xs in short[:3]])
        return _no_long_wire(longest * f * mm_per_px, rim * f * mm_per_px, s, w_px)

    if not skels:
        raise none_error()
    join = None
    if join_gap_mm > 0:
        join = _Joiner(labels, stats, resp, wc, join_gap_mm / mm_per_px / f, small)
    return _best_first(skels, resp, small.shape, wc, min_len_c, (fx, fy), none_error,
                       join=join)


def _path_length(ys: np.ndarray, xs: np.ndarray) -> float:
    """Length (pixels) of the longest path through a skeleton."""
    path = _longest_path(ys, xs)
    return float(np.sum(np.hypot(np.diff(xs[path]), np.diff(ys[path]))))


def _no_long_wire(seen_mm: float, rim_mm: float, s: TipSettings, w_px: float) -> NoWireFound:
    """The error for no line as long as ``min_length_mm``: ``seen_mm`` the longest line away
    from the image border, ``rim_mm`` the longest along it (0: none)."""
    kind = "dark" if s.polarity == "dark" else "bright"
    other = "bright" if s.polarity == "dark" else "dark"
    seen = (f"the longest thin {kind} line is {seen_mm:.1f} mm long" if seen_mm > 0
            else f"no thin {kind} line was found")
    rim = (f" (a {rim_mm:.1f} mm one runs along the image border, as the rim of an "
           "undistorted frame does, and is not taken as the wire)" if rim_mm > 0 else "")
    return NoWireFound(
        f"no wire long enough: {seen}, at least {s.min_length_mm:g} mm is needed{rim}; check "
        f"the polarity (is the wire {other}?), mm_per_px (wire expected {w_px:.1f} px wide), "
        "the roi, and that the wire is in focus"
    )


#: Joining a piece across an occluder (:class:`_Joiner`): the wire's direction from the
#: candidate's end to the piece's may differ by at most ``JOIN_TURN_TOL_DEG`` from the turn the
#: candidate's own curvature at its end predicts over that distance (a ruler's tick at the
#: wire's end turns 30-50 deg, a fragment of a wire bent to 17 mm across a 6 mm blob 21 deg, as
#: predicted); the gap's direction may differ from either end's by at most
#: ``JOIN_MAX_TURN_DEG``, and those two angles from each other by at most
#: ``JOIN_MAX_ASYMMETRY_DEG`` (a circle's chord makes equal angles with its two end tangents;
#: the wire's shadow, parallel beside it, makes opposite ones). Pieces shorter than
#: ``JOIN_MIN_PIECE_WIDTHS`` wire widths are not joined (their direction is a pixel's step, and
#: a ruler's ticks are that short): the gap is bridged to the next piece.
JOIN_TURN_TOL_DEG = 15.0
JOIN_MAX_TURN_DEG = 30.0
JOIN_MAX_ASYMMETRY_DEG = 12.0
JOIN_MIN_PIECE_WIDTHS = 4.0
#: A gap is bridged only over an occluder: along the gap's chord the detection image's grey
#: level must differ from the background beside the candidate's end by more than this fraction
#: of the wire's own contrast there, on at least half the chord (a blob, a ruler's edge, a
#: shadow, or the wire itself where only its response broke). Over clean background it is a
#: free tip with a scratch or a line beyond it, which joined read 35.9 for 33.3 1/m with the
#: tip 10 mm off, and said nothing.
JOIN_OCCLUDER_CONTRAST = 0.3


def _out_direction(q: np.ndarray, length: float) -> np.ndarray | None:
    """Unit direction of the path ``q`` (N, 2) out of its last point: from the point about
    ``length`` back along it (or its first point) to the last; None for a path of one point."""
    if len(q) < 2:
        return None
    v = q[-1] - q[min(_back(q, length), len(q) - 2)]
    n = math.hypot(v[0], v[1])
    return v / n if n > 0 else None


def _back(q: np.ndarray, length: float) -> int:
    """Index of the point about ``length`` back along the path ``q`` from its last point."""
    d = np.hypot(*np.diff(q, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(d)])
    return max(int(np.searchsorted(s, s[-1] - length, side="right")) - 1, 0)


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    """Signed angle (deg) that turns the unit vector ``a`` onto ``b``."""
    return math.degrees(math.atan2(a[0] * b[1] - a[1] * b[0], a[0] * b[0] + a[1] * b[1]))


class _Joiner:
    """Extends a wire candidate across occluders: a blob, a ruler's edge or a shadow lying on
    the wire darkens the background around it, its thin-line response falls below the
    threshold there, and the wire falls apart into pieces. The tracer took one piece, and with
    both its ends at an occluder it could take the wrong one for the base (the curvature's sign
    flipped: 9 of benchmarks/tip_stress.py's 600 random cluttered frames; 6 with the clamp
    rule of :func:`_runs_to_border`, 5 with it and joined).

    A piece of the detection image (at least :data:`JOIN_MIN_PIECE_WIDTHS` wire widths long)
    is joined at an end of the candidate when one of its ends lies within ``gap_px`` of it, in
    the direction the candidate runs out in, with its own direction there continuing the
    candidate's curve (:data:`JOIN_TURN_TOL_DEG`, :data:`JOIN_MAX_TURN_DEG`,
    :data:`JOIN_MAX_ASYMMETRY_DEG`), and with a response at least a quarter of the candidate's
    (not a faint scratch); the nearest such piece, then again from the new end. The gap is
    bridged by a straight chord; the cross-sections there that do not find the wire are
    dropped as any are. Blobs and lines along the image border are not pieces, as for the
    candidates. The pieces' skeletons and longest paths are made only for components near an
    end, once each. Coordinates are the detection image's (x, y), y down.
    """

    def __init__(self, labels: np.ndarray, stats: np.ndarray, resp: np.ndarray, wc: float,
                 gap_px: float, small: np.ndarray) -> None:
        self.labels, self.stats, self.resp, self.small = labels, stats, resp, small
        self.wc, self.gap = wc, gap_px
        self._paths: dict[int, np.ndarray | None] = {}

    def _path(self, lab: int) -> np.ndarray | None:
        """The component's longest skeleton path (N, 2), or None when it is no piece of a
        wire."""
        if lab in self._paths:
            return self._paths[lab]
        from skimage.morphology import skeletonize

        x0, y0, bw, bh, area = self.stats[lab]
        path = None
        shortest = JOIN_MIN_PIECE_WIDTHS * self.wc
        if area < shortest or math.hypot(bw, bh) < shortest:  # (too small to be that long)
            self._paths[lab] = None
            return None
        crop = self.labels[y0:y0 + bh, x0:x0 + bw] == lab
        ys, xs = np.nonzero(skeletonize(crop))
        if len(xs) >= shortest and not _is_blob(area, len(xs), self.wc):
            order = _longest_path(ys, xs)
            q = np.stack([xs[order] + x0, ys[order] + y0], axis=1).astype(np.float64)
            if _length(q) >= shortest and not _along_border(q, self.wc, self.small.shape):
                path = q
        self._paths[lab] = path
        return path

    def _near(self, p: np.ndarray, used: set[int]) -> list[int]:
        """Labels of the components whose bounding box lies within the gap of ``p``."""
        st = self.stats[1:]
        x0, y0 = st[:, 0], st[:, 1]
        dx = np.maximum(0, np.maximum(x0 - p[0], p[0] - (x0 + st[:, 2] - 1)))
        dy = np.maximum(0, np.maximum(y0 - p[1], p[1] - (y0 + st[:, 3] - 1)))
        near = np.flatnonzero(np.hypot(dx, dy) <= self.gap) + 1
        return [int(k) for k in near if int(k) not in used]

    def _end_levels(self, pts: np.ndarray, t: np.ndarray) -> tuple[float, float]:
        """The detection image's background beside the candidate's end ``pts[-1]`` (its
        direction there ``t``) and the wire's contrast against it there."""
        p, wc = pts[-1], self.wc
        nrm = np.array([-t[1], t[0]])
        back = p - t[None, :] * np.linspace(0.0, 4.0 * wc, 5)[:, None]
        side = np.concatenate([back + 3.0 * wc * nrm, back - 3.0 * wc * nrm])
        bg = float(np.median(_nearest(self.small, side).astype(np.float64)))
        wire = float(np.median(_nearest(self.small, pts[_back(pts, 4.0 * wc):])
                               .astype(np.float64)))
        return bg, abs(bg - wire)

    def _occluded(self, p: np.ndarray, levels: tuple[float, float], q0: np.ndarray) -> bool:
        """Whether the chord from the candidate's end ``p`` to ``q0`` lies over something
        unlike the background beside that end (:data:`JOIN_OCCLUDER_CONTRAST`; ``levels``:
        :meth:`_end_levels` there)."""
        bg, contrast = levels
        if contrast <= 0:
            return False
        g = q0 - p
        n = max(2, int(math.ceil(math.hypot(g[0], g[1]))) + 1)
        chord = p + g[None, :] * np.linspace(0.0, 1.0, n)[1:-1, None]
        if len(chord) == 0:  # (adjacent pixels: nothing between them)
            return True
        gray = _nearest(self.small, chord).astype(np.float64)
        return float(np.median(np.abs(gray - bg))) > JOIN_OCCLUDER_CONTRAST * contrast

    def _level(self, q: np.ndarray) -> float:
        return float(np.median(_nearest(self.resp, q)))

    def _next(self, pts: np.ndarray, used: set[int], level: Callable[[], float]
              ) -> tuple[int, np.ndarray] | None:
        """The piece that continues ``pts`` beyond its last point (its label and its path, from
        the joining end on), or None. ``level()``: the candidate's response."""
        near = self._near(pts[-1], used)
        if not near:  # (most ends: checked before the directions, a clean frame's cost)
            return None
        tail = 5.0 * self.wc
        t = _out_direction(pts, tail)
        if t is None:
            return None
        # the candidate's curvature at its end (deg per pixel): the turn from the direction of
        # the stretch one tail before the last to the last's
        t0 = _out_direction(pts[:_back(pts, tail) + 1], tail)
        bend = _angle(t0, t) / tail if t0 is not None and _length(pts) >= 2.5 * tail else 0.0
        p = pts[-1]
        levels = functools.cache(lambda: self._end_levels(pts, t))  # (once, when needed)
        best = None
        for lab in near:
            q = self._path(lab)
            if q is None:
                continue
            for qq in (q, q[::-1]):  # qq runs from its joining end into the piece
                g = qq[0] - p
                gl = math.hypot(g[0], g[1])
                if gl > self.gap:
                    continue
                lq = min(tail, 0.5 * _length(qq))
                out = _out_direction(qq[::-1], lq)
                if out is None:
                    continue
                t_in = -out  # the piece's direction at its joining end, into it
                # (t and t_in are chords: their directions are the tangents half a chord from
                # the end on either side of the gap)
                ok = abs(_angle(t, t_in) - bend * (0.5 * tail + gl + 0.5 * lq)) \
                    <= JOIN_TURN_TOL_DEG
                if ok and gl >= 3.0 * self.wc:
                    a, b = _angle(t, g / gl), _angle(g / gl, t_in)
                    ok = (abs(a) <= JOIN_MAX_TURN_DEG and abs(b) <= JOIN_MAX_TURN_DEG
                          and abs(a - b) <= JOIN_MAX_ASYMMETRY_DEG)
                elif ok:  # a short gap's direction is a pixel's step: ahead, and not aside
                    # (a parallel line 1.2 mm beside the tip was joined, the tip 8 mm off)
                    ok = float(t @ g) > 0 and abs(float(t[0] * g[1] - t[1] * g[0])) <= 1.5 * self.wc
                if ok and (best is None or gl < best[0]) and self._level(qq) >= 0.25 * level() \
                        and self._occluded(p, levels(), qq[0]):
                    best = (gl, lab, qq)
        return None if best is None else (best[1], best[2])

    def __call__(self, pts: np.ndarray, lab: int) -> np.ndarray:
        """``pts`` (the candidate's path, component ``lab``) with the pieces joined at both
        ends, in path order (a new array)."""
        if len(self.stats) <= 2:  # the candidate is the only component
            return pts.copy()
        used = {lab}
        first = pts
        level = functools.cache(lambda: self._level(first))  # (made once, when a piece is near)
        for _ in range(2):  # the last point's end, then (reversed) the first's
            for _ in range(16):
                nxt = self._next(pts, used, level)
                if nxt is None:
                    break
                used.add(nxt[0])
                pts = np.concatenate([pts, nxt[1]])
            pts = pts[::-1]
        return pts.copy()


def _best_first(skels, resp, small_shape, wc, min_len_c, scale, none_error, limit: int = 3,
                join: _Joiner | None = None):
    """Candidates (N, 2) in full-resolution pixels, in path order, best score first, at most
    ``limit``, computed lazily: a candidate's longest path (the costly part) is computed only
    when its bound (skeleton length * sqrt(2) * peak response, sorted in ``skels``) could still
    beat the best score not yet yielded. The order is that of computing every score and
    sorting. Raises ``none_error(traced, rim)`` when no skeleton gives a candidate (the
    longest paths, detection pixels, of the lines too short and of those along the border).
    ``join``: each candidate yielded is first extended across occluders by it."""
    fx, fy = scale
    pending: list[tuple[float, np.ndarray, int]] = []  # scored, not yet yielded (and label)
    traced = rim_len = 0.0  # longest paths traced too short, and along the border (message)
    k = 0  # next skeleton to score
    given = 0
    while given < limit:
        # score skeletons until the best pending score beats every bound left
        while k < len(skels) and (not pending or skels[k][0] > max(c[0] for c in pending)):
            _, x0, y0, ys, xs, lab = skels[k]
            k += 1
            path = _longest_path(ys, xs)
            pts = np.stack([xs[path] + x0, ys[path] + y0], axis=1).astype(np.float64)
            length = _length(pts)
            # a line running along the image border is the dark rim of an undistorted frame
            if _along_border(pts, wc, small_shape):
                rim_len = max(rim_len, length)
                continue
            # score: length times contrast, so that a wire beats its own (longer, fainter)
            # shadow
            score = length * float(np.median(resp[ys[path] + y0, xs[path] + x0]))
            if length >= min_len_c:
                pending.append((score, pts, lab))
            else:
                traced = max(traced, length)
        if not pending:
            if given == 0:
                raise none_error(traced, rim_len)
            return
        j = max(range(len(pending)), key=lambda i: pending[i][0])
        _, pts, lab = pending.pop(j)
        pts = join(pts, lab) if join is not None else pts.copy()
        pts[:, 0] = (pts[:, 0] + 0.5) * fx - 0.5
        pts[:, 1] = (pts[:, 1] + 0.5) * fy - 0.5
        given += 1
        yield pts


# --------------------------------------------------------------------------------------------
# step 3: sub-pixel centreline
# --------------------------------------------------------------------------------------------
def _resample(pts: np.ndarray, step: float, smooth_px: float) -> tuple[np.ndarray, np.ndarray]:
    """Points smoothed along the curve and resampled at a uniform arc-length step; tangents."""
    seg = np.hypot(*np.diff(pts, axis=0).T)
    keep = np.concatenate([[True], seg > 1e-9])
    pts = pts[keep]
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    if s[-1] < 2 * step:
        raise NoWireFound(f"the wire is only {s[-1]:.1f} px long, too short to measure")
    n = int(s[-1] / step) + 1
    su = np.linspace(0.0, s[-1], n)
    x = np.interp(su, s, pts[:, 0])
    y = np.interp(su, s, pts[:, 1])
    sig = smooth_px / (s[-1] / max(n - 1, 1))
    if sig > 0.3:
        x = gaussian_filter1d(x, sig, mode="nearest")
        y = gaussian_filter1d(y, sig, mode="nearest")
    tx = np.gradient(x)
    ty = np.gradient(y)
    norm = np.hypot(tx, ty)
    norm[norm == 0] = 1.0
    return np.stack([x, y], axis=1), np.stack([tx / norm, ty / norm], axis=1)


def _subpixel_peak(v: np.ndarray, i: np.ndarray) -> np.ndarray:
    """Sub-sample offset of positive peaks ``v[r, i[r]]`` (Gaussian 3-point, parabola fallback)."""
    r = np.arange(len(i))
    i = np.clip(i, 1, v.shape[1] - 2)
    a, b, c = v[r, i - 1], v[r, i], v[r, i + 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        pos = (a > 0) & (b > 0) & (c > 0)
        la, lb, lc = (np.log(np.where(pos, t, 1.0)) for t in (a, b, c))
        den_g = la - 2 * lb + lc
        off_g = 0.5 * (la - lc) / den_g
        den_p = a - 2 * b + c
        off_p = 0.5 * (a - c) / den_p
    off = np.where(pos & (den_g < 0), off_g, np.where(den_p < 0, off_p, 0.0))
    return i + np.clip(np.nan_to_num(off), -1.0, 1.0)


def _profiles(
    img: np.ndarray, c: np.ndarray, nrm: np.ndarray, half: int, origin: tuple[int, int] = (0, 0)
) -> np.ndarray:
    t = np.arange(-half, half + 1, dtype=np.float32)
    mx = (c[:, 0:1] - origin[0] + nrm[:, 0:1] * t[None, :]).astype(np.float32)
    my = (c[:, 1:2] - origin[1] + nrm[:, 1:2] * t[None, :]).astype(np.float32)
    return cv2.remap(
        img, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=np.nan
    )


def _edges(
    prof: np.ndarray, half: int, w_px: float, dark: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Left/right edge positions (offsets from the station, px) and the wire's contrast."""
    p = prof if dark else -prof
    d = np.diff(p, axis=1)  # d[k] between samples k and k+1, at offset k - half + 0.5
    n, m = p.shape
    # the darkest point of the profile smoothed over about the wire's radius
    kw = max(1, int(round(0.5 * w_px)))
    big = float(np.nanmax(np.abs(p))) * 4.0 + 1.0 if np.isfinite(p).any() else 1.0
    filled = np.where(np.isfinite(p), p, big)
    sm = uniform_filter1d(filled, kw, axis=1, mode="nearest") if kw > 1 else filled
    lim = int(math.ceil(0.9 * w_px)) + 1
    lo, hi = max(0, half - lim), min(m, half + lim + 1)
    cmin = np.argmin(sm[:, lo:hi], axis=1) + lo
    cols = np.arange(m - 1)[None, :]
    dd = np.nan_to_num(d, nan=0.0)
    left = np.where(cols < cmin[:, None], -dd, -np.inf)
    right = np.where(cols >= cmin[:, None], dd, -np.inf)
    il = np.argmax(left, axis=1)
    ir = np.argmax(right, axis=1)
    gl = np.where(np.isfinite(left), left, 0.0)
    gr = np.where(np.isfinite(right), right, 0.0)
    el = _subpixel_peak(gl, il) - half + 0.5
    er = _subpixel_peak(gr, ir) - half + 0.5
    r = np.arange(n)
    contrast = (
        np.minimum(np.nan_to_num(p[:, 0], nan=-np.inf), np.nan_to_num(p[:, -1], nan=-np.inf))
        - p[r, cmin]
    )
    bad = (il == 0) | (ir == 0) | ~np.isfinite(el) | ~np.isfinite(er)
    el = np.where(bad, np.nan, el)
    return el, er, contrast


def _tip_end(
    img: np.ndarray,
    c: np.ndarray,
    t: np.ndarray,
    w_px: float,
    dark: bool,
    shape: tuple[int, int],
    origin: tuple[int, int] = (0, 0),
) -> tuple[float | None, float]:
    """Arc-length offset beyond the last station where the wire ends; None if it leaves the view.

    Returns (offset_px or None, how unlike the background it is beyond the end: (background -
    beyond) / (background - wire), 0 for a free end, near 1 for a clamp as dark as the wire).
    """
    h, w = shape
    reach = 4.0 * w_px + 4.0
    ts = np.arange(-2.0 * w_px, reach, 0.5, dtype=np.float32)
    across = np.array([-1.5, -0.25, 0.0, 0.25, 1.5], np.float32) * w_px
    nrm = np.array([-t[1], t[0]])
    px = c[0] + t[0] * ts[None, :] + nrm[0] * across[:, None]
    py = c[1] + t[1] * ts[None, :] + nrm[1] * across[:, None]
    inside = (px >= 0) & (px <= w - 1) & (py >= 0) & (py <= h - 1)
    if not inside.all():
        return None, math.nan  # the wire runs off the image (or comes within 4 diameters of it)
    c = np.asarray(c, np.float64) - origin  # sample the cropped float image
    px, py = px - origin[0], py - origin[1]
    prof = cv2.remap(
        img,
        px[1:4].astype(np.float32),
        py[1:4].astype(np.float32),
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    ).mean(axis=0)
    if not dark:
        prof = -prof
    # local background: two patches beside the wire's last stretch; beyond: a patch past the end
    sgn = 1.0 if dark else -1.0
    tb = np.linspace(-2.0 * w_px, 0.0, 5, dtype=np.float32)
    lat = np.array([2.5, 3.0, -2.5, -3.0], np.float32) * w_px
    bx = c[0] + t[0] * tb[None, :] + nrm[0] * lat[:, None]
    by = c[1] + t[1] * tb[None, :] + nrm[1] * lat[:, None]
    bgs = sgn * cv2.remap(
        img,
        bx.astype(np.float32),
        by.astype(np.float32),
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    )
    bg = float(max(np.median(bgs[:2]), np.median(bgs[2:])))
    core = float(np.median(prof[ts <= 0]))
    contrast = bg - core
    if contrast <= 0:
        return None, 0.0
    tf = np.linspace(2.5 * w_px, reach, 5, dtype=np.float32)
    lat2 = np.linspace(-1.5 * w_px, 1.5 * w_px, 5, dtype=np.float32)
    fx = c[0] + t[0] * tf[None, :] + nrm[0] * lat2[:, None]
    fy = c[1] + t[1] * tf[None, :] + nrm[1] * lat2[:, None]
    far = sgn * cv2.remap(
        img,
        fx.astype(np.float32),
        fy.astype(np.float32),
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    )
    beyond = float(np.median(far))
    darkness = (bg - beyond) / contrast
    if abs(darkness) > 0.3:
        return None, darkness  # runs into something unlike the background (the clamp): not free
    g = np.diff(prof)
    g[ts[:-1] < -0.5 * w_px] = 0
    i = int(np.argmax(g))
    if g[i] <= 0.15 * contrast / max(w_px, 1.0):
        return None, darkness
    off = float(_subpixel_peak(g[None, :], np.array([i]))[0])
    return float(ts[0] + 0.5 * off + 0.25), darkness


def _end_chords(q: np.ndarray, length: float) -> list[np.ndarray | None]:
    """Unit directions out of the path ``q`` (N, 2) at its first and its last point, each the
    chord from the point ``length`` in from that end (None for a path too short)."""
    return [_out_direction(q[::-1], length), _out_direction(q, length)]


def _runs_to_border(u8: np.ndarray, p: np.ndarray, t: np.ndarray, w_px: float, dark: bool,
                    mm_per_px: float) -> bool:
    """Whether what the wire's end at ``p`` (direction out of the wire ``t``; pixels of ``u8``,
    y down) runs into is unlike the background all the way to the image's edge and at least
    2 mm wide: the clamp, or the tube it sits on, which the wire leaves from outside the view;
    not a blob lying over the wire's tip. Unlike: beyond the background by more than 0.3 of
    the wire's contrast, toward the wire's side, on 90 % of the samples of a march along ``t``
    to the edge (on the line and 1 mm to either side)."""
    h, w = u8.shape
    sgn = 1.0 if dark else -1.0
    nrm = np.array([-t[1], t[0]])

    def at(q: np.ndarray) -> np.ndarray:
        return _nearest(u8, q).astype(np.float64)

    back = p[None, :] - t[None, :] * np.linspace(0.0, 2.0 * w_px, 5)[:, None]
    bg = float(np.median(at(np.concatenate([back + 3.0 * w_px * nrm, back - 3.0 * w_px * nrm]))))
    core = float(np.median(at(back)))
    contrast = sgn * (bg - core)
    if contrast <= 0:
        return False
    # the march: from 3 wire widths beyond the end (past the clamp face, its chamfer and the
    # blur) to the image's edge, every wire width; nearer the end, in 8 steps, when the edge is
    # near (a clamp 2 mm in view)
    with np.errstate(divide="ignore"):
        reach = min((w - 1 - p[0]) / t[0] if t[0] > 0 else (-p[0] / t[0] if t[0] < 0 else np.inf),
                    (h - 1 - p[1]) / t[1] if t[1] > 0 else (-p[1] / t[1] if t[1] < 0 else np.inf))
    start = min(3.0 * w_px, 0.3 * reach)
    d = np.arange(start, reach, max(1.0, min(w_px, (reach - start) / 8.0)))
    if d.size < 3:
        return False
    lat = np.array([0.0, -1.0, 1.0]) / mm_per_px
    q = (p[None, None, :] + d[:, None, None] * t[None, None, :]
         + lat[None, :, None] * nrm[None, None, :]).reshape(-1, 2)
    inside = (q[:, 0] >= 0) & (q[:, 0] <= w - 1) & (q[:, 1] >= 0) & (q[:, 1] <= h - 1)
    unlike = sgn * (bg - at(q)) > 0.3 * contrast
    return bool(np.mean(unlike[inside]) >= 0.9) if inside.any() else False


def wire_centreline(
    image: np.ndarray,
    *,
    mm_per_px: float,
    roi: tuple[int, int, int, int] | None = None,
    settings: TipSettings | None = None,
) -> Centreline:
    """Segment the wire and return its sub-pixel centreline, base end first.

    Parameters
    ----------
    image : ndarray
        Grey (H, W) or colour (H, W, 3) frame, any dtype.
    mm_per_px : float
        Pixel spacing in the wire's plane.
    roi : (x, y, width, height), optional
        Only this rectangle is searched; results are in full-frame pixels.
    settings : TipSettings, optional

    Returns
    -------
    Centreline

    Raises
    ------
    NoWireFound
        No wire, or one shorter than ``settings.min_length_mm``; an image that is not an
        array of numbers; a wire that looks of the other polarity than ``settings.polarity``.
    RoiError
        A roi that is not four finite numbers with a positive width and height, or that
        leaves less than 16 x 16 pixels of the frame (a ValueError too).
    """
    s = settings or TipSettings()
    from .frames import _positive_spacing

    mm_per_px = _positive_spacing(mm_per_px, NoWireFound)
    u8, img = _as_gray(image)
    frame_u8 = u8  # (the clamp is looked for up to the frame's edge, not the roi's)
    ox = oy = 0
    if roi is not None:
        x0, y0, x1, y1 = roi_box(roi, u8.shape)
        u8 = u8[y0:y1, x0:x1]
        img = None if img is None else img[y0:y1, x0:x1]
        ox, oy = x0, y0
    dark = s.polarity == "dark"
    w_px = s.wire_diameter_mm / mm_per_px
    small, f = _downsample(u8, w_px, s)
    resp = _thin_response(small, w_px / f, s.polarity)  # (the polarity check scores with it)
    candidates = _detect(u8, w_px, s, mm_per_px, small=small, resp=resp,
                         join_gap_mm=s.join_gap_mm)
    shape = u8.shape
    full_img = img  # a float frame (undistorted), or None: each candidate gets its own crop

    def around(pts: np.ndarray):
        # float copy of the candidate's neighbourhood only (speed), unless a float frame exists
        if full_img is not None:
            return full_img, (0, 0)
        m = 6.0 * w_px + 24
        cx0 = int(max(0, math.floor(pts[:, 0].min() - m)))
        cy0 = int(max(0, math.floor(pts[:, 1].min() - m)))
        cx1 = int(min(shape[1], math.ceil(pts[:, 0].max() + m) + 1))
        cy1 = int(min(shape[0], math.ceil(pts[:, 1].max() + m) + 1))
        return u8[cy0:cy1, cx0:cx1].astype(np.float32), (cx0, cy0)

    half = int(math.ceil(1.0 * w_px + 4))
    step = s.station_step(mm_per_px)

    def pass_(pts: np.ndarray, smooth: float, step: float):
        c, t = _resample(pts, step, smooth)
        nrm = np.stack([-t[:, 1], t[:, 0]], axis=1)
        prof = _profiles(img, c, nrm, half, origin)
        el, er, con = _edges(prof, half, w_px, dark)
        width = er - el
        mid = 0.5 * (el + er)
        ok = np.isfinite(width)
        if ok.sum() < 3:
            raise NoWireFound(
                "the wire's edges could not be found across it; check polarity and focus"
            )
        wmed = float(np.median(width[ok]))
        cmed = float(np.median(con[ok]))
        ok &= np.abs(width - wmed) <= s.width_tolerance * wmed + 1.0
        ok &= con > 0.4 * cmed
        return c, t, nrm, mid, ok, wmed

    first_error = None
    for coarse in candidates:
        img, origin = around(coarse)
        try:
            # the first pass only places the centreline for the second: twice the spacing
            c, t, nrm, mid, ok, wmed = pass_(coarse, max(2.0, 1.0 * w_px), 2.0 * step)
            if ok.sum() < max(3, 0.3 * len(ok)):
                raise NoWireFound("too few clean cross-sections of the wire (is it in focus?)")
            if wmed > WIDE_LINE * w_px:  # not the wire: the next candidate is tried
                raise NoWireFound(
                    f"the line found is {wmed:.1f} px across, {wmed / w_px:.1f} times the "
                    f"{w_px:.1f} px of the wire's {s.wire_diameter_mm:g} mm at {mm_per_px:g} "
                    "mm/px: not the wire (a ruler's or a table's edge?), or the pixel spacing "
                    "is too large; check --mm-per-px, or give a roi around the wire")
            lo, hi = POLARITY_CHECK_WIDTH
            if not lo * w_px <= wmed < hi * w_px:
                # (the check costs up to 3 ms, a third of a frame; a line of the wrong polarity
                # is the gap between the wire and its shadow, or the shadow, never as narrow
                # as the wire: see POLARITY_CHECK_WIDTH)
                _check_polarity(u8, small, resp, coarse, w_px, s, mm_per_px)
            break
        except NoWireFound as exc:
            first_error = first_error or exc
    else:
        raise first_error
    refined = c[ok] + nrm[ok] * mid[ok, None]

    # --- which end is the base? ---------------------------------------------------------------
    ends = [(refined[0], -t[ok][0]), (refined[-1], t[ok][-1])]
    H, W = shape
    info = []
    # the march toward the frame's edge follows the chord of the refined centreline's last
    # 2 mm (at most 0.3 of the wire), not the first pass's end tangent, 3-24 deg off: over the
    # 35-50 mm to the edge a 5 mm clamp sampled 1 mm to either side tolerates about 2 deg (the
    # clamp end was missed in 28 of 60 clean frames, and a dark strip over the tip taken for it)
    chords = _end_chords(refined, min(2.0 / mm_per_px, 0.3 * _length(refined)))
    for (p, tang), chord in zip(ends, chords, strict=True):
        off, darkness = _tip_end(img, p, tang, w_px, dark, shape, origin)
        blocked = bool(abs(darkness) > 0.3)
        info.append({"blocked": blocked, "free": off is not None,
                     "clamp": blocked and chord is not None
                     and _runs_to_border(frame_u8, p + (ox, oy), chord, w_px, dark, mm_per_px)})
    flip = None
    if len(s.base_px) == 2:
        bp = np.array(s.base_px, float) - (ox, oy)
        flip = np.hypot(*(refined[-1] - bp)) < np.hypot(*(refined[0] - bp))
        base_end = "given"
    else:
        a, b = info
        if a["clamp"] != b["clamp"]:
            # one end runs into something that runs on to the image's edge, as the clamp (or
            # the tube it sits on) does; a blob over the other end does not
            flip = b["clamp"]
            base_end = "clamp"
        elif a["blocked"] != b["blocked"]:
            flip = b["blocked"]
            # the other end free in view: the tip; else it runs off the image (a blob over a
            # tip whose clamp is beyond the image would look the same)
            base_end = "clamp" if (b if a["blocked"] else a)["free"] else "blocked"
        elif a["free"] != b["free"]:
            flip = a["free"]
            base_end = "view"
        else:  # the straighter end is the base
            base_end = "shape"
            ang = np.unwrap(np.arctan2(t[ok][:, 1], t[ok][:, 0]))
            q = max(2, len(ang) // 4)
            flip = abs(ang[-1] - ang[-q]) < abs(ang[q - 1] - ang[0])
    if flip:
        refined = refined[::-1]

    # --- second pass along the refined centreline's normals --------------------------------------
    c, t, nrm, mid, ok, wmed = pass_(refined, max(1.5, 0.5 * w_px), step)
    pts = c + nrm * mid[:, None]
    sfull = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(c, axis=0).T))])
    trim = s.end_trim_diameters * w_px
    ok &= (sfull >= trim) & (sfull <= sfull[-1] - trim)
    if ok.sum() < 3:
        raise NoWireFound("too few clean cross-sections of the wire after trimming its ends")
    last = np.nonzero(ok)[0][-1]
    off, _ = _tip_end(img, pts[last], t[last], w_px, dark, shape, origin)
    if off is not None:
        tip = pts[last] + t[last] * off
        tip_s = sfull[last] + off
        tip_in_view = True
    else:
        tip = pts[last]
        tip_s = sfull[last]
        tip_in_view = False
    first = np.nonzero(ok)[0][0]
    return Centreline(
        points_px=pts[ok] + (ox, oy),
        s_px=sfull[ok],
        width_px=wmed,
        tip_px=(float(tip[0] + ox), float(tip[1] + oy)),
        tip_s_px=float(tip_s),
        tip_in_view=bool(tip_in_view),
        base_px=(float(pts[first, 0] + ox), float(pts[first, 1] + oy)),
        base_end=base_end,
    )


# --------------------------------------------------------------------------------------------
# step 4: split, step 5: fit
# --------------------------------------------------------------------------------------------
def _hinge(s: np.ndarray, psi: np.ndarray, smin: float, smax: float, step: float):
    """Least-squares hinge psi = a + c * max(0, s - s0) over a grid of s0; (s0, c, rss curve)."""
    if smax <= smin:
        return smin, 0.0, np.array([smin]), np.array([0.0])
    grid = np.arange(smin, smax + 0.5 * step, step)
    n = len(s)
    h = np.maximum(0.0, s[None, :] - grid[:, None])  # (M, N)
    sh = h.sum(axis=1)
    shh = (h * h).sum(axis=1)
    sp = psi.sum()
    shp = h @ psi
    spp = psi @ psi
    # normal equations for [a, c]
    det = n * shh - sh * sh
    det = np.where(det <= 1e-12, np.nan, det)
    a = (shh * sp - sh * shp) / det
    c = (n * shp - sh * sp) / det
    rss = spp - a * sp - c * shp
    rss = np.where(np.isfinite(rss), rss, np.inf)
    j = int(np.argmin(rss))
    s0 = grid[j]
    if 0 < j < len(grid) - 1 and np.isfinite(rss[j - 1]) and np.isfinite(rss[j + 1]):
        den = rss[j - 1] - 2 * rss[j] + rss[j + 1]
        if den > 0:
            s0 = grid[j] + 0.5 * step * (rss[j - 1] - rss[j + 1]) / den
    return float(s0), float(c[j]), grid, rss


def _eff_factor(r: np.ndarray, max_lag: int) -> float:
    """Variance inflation (1 + 2 sum rho_k) of a mean from autocorrelated residuals."""
    r = r - r.mean()
    v = float(r @ r)
    if v <= 0 or len(r) < 8:
        return 1.0
    tot = 1.0
    for k in range(1, min(max_lag, len(r) // 4) + 1):
        rho = float(r[:-k] @ r[k:]) / v
        if rho <= 0.05:
            break
        tot += 2.0 * rho * (1 - k / len(r))
    return tot


def measure_tip(
    image: np.ndarray,
    *,
    mm_per_px: float,
    bending_length_mm: float | None = None,
    roi: tuple[int, int, int, int] | None = None,
    settings: TipSettings | None = None,
) -> TipMeasurement:
    """Measure the curvature of the bending tip in one top-view frame.

    Parameters
    ----------
    image : ndarray
        Grey (H, W) or colour (H, W, 3) frame of any dtype, undistorted (see
        :func:`coast_vision.calibration.undistort`). Pixel coordinates (x, y), y down.
    mm_per_px : float
        Pixel spacing in the wire's plane.
    bending_length_mm : float, optional
        Known bending length X_b: the junction is put this arc length back from the tip's end
        (only when the tip is in view; otherwise the change point is used). Default: the junction
        is found from the data as a change point in curvature.
    roi : (x, y, width, height), optional
        Search only this rectangle (pixels); results stay in full-frame pixels.
    settings : TipSettings, optional
        Defaults: a dark 0.48 mm wire, notch on the screen-left.

    Returns
    -------
    TipMeasurement
        kappa_per_m is positive toward the notch side (module docstring); a straight wire gives
        kappa near 0 with its uncertainty.

    Raises
    ------
    NoWireFound
        No wire in the frame (or roi), the wire is shorter than ``settings.min_length_mm``, or
        the bending part has fewer than ``settings.min_bending_points`` clean stations; a
        line of the other polarity outscores the one found (the wire looks bright when dark
        was asked, or the reverse).
    RoiError
        A roi that is not four finite numbers with a positive width and height, or that
        leaves less than 16 x 16 pixels of the frame.
    """
    s = settings or TipSettings()
    if bending_length_mm is not None and not (
        math.isfinite(bending_length_mm) and bending_length_mm > 0
    ):
        raise NoWireFound(f"bending_length_mm must be > 0 and finite, got {bending_length_mm}")
    cl = wire_centreline(image, mm_per_px=mm_per_px, roi=roi, settings=s)
    pts, sv = cl.points_px, cl.s_px
    w_px = s.wire_diameter_mm / mm_per_px
    n = len(pts)

    # heading along the centreline (screen angle, counter-clockwise positive), smoothed
    st_px = s.station_step(mm_per_px)
    sig = max(3.0, 1.5 * w_px) / st_px
    xs = gaussian_filter1d(pts[:, 0], sig, mode="nearest")
    ys = gaussian_filter1d(pts[:, 1], sig, mode="nearest")
    psi = np.unwrap(
        np.arctan2(-np.gradient(ys, sv, edge_order=1), np.gradient(xs, sv, edge_order=1))
    )

    min_bend = s.min_bending_points * st_px
    source = "change-point"
    notes = []
    if cl.base_end == "blocked":
        notes.append(
            f"the base end, at ({cl.base_px[0]:.0f}, {cl.base_px[1]:.0f}) px, was taken to be "
            "the one that runs into something, but that ends in the view where a clamp (or its "
            "tube) would run on to the image's edge, and the other end runs off the image: if "
            "it is a blob over the tip, the curvature's sign is wrong: give the base end "
            "(--base X,Y, TipSettings.base_px)"
        )
    if cl.base_end == "shape":
        # (a blob over the tip end reads as a clamp, a tip fading into a bright background as
        # a wire that runs on: of benchmarks/tip_stress.py's 600 frames 5 read the sign wrong,
        # all of them with this warning, which 7 right readings carry too)
        notes.append(
            f"which end is the base was guessed: neither end of the wire in view runs into "
            f"the clamp alone or off the image alone, and the straighter end, at "
            f"({cl.base_px[0]:.0f}, {cl.base_px[1]:.0f}) px, was taken; if that is the tip, "
            "the curvature's sign is wrong: give the base end (--base X,Y, TipSettings.base_px)"
        )
    if cl.width_px < NARROW_WIRE * w_px:
        # blur only widens a wire: one narrower than its diameter gives is not at this spacing
        # (--mm-per-px 0.03 for a 0.06 mm/px frame read twice the curvature, and said nothing)
        notes.append(
            f"the wire measures {cl.width_px:.1f} px across, {cl.width_px / w_px:.2f} times the "
            f"{w_px:.1f} px its {s.wire_diameter_mm:g} mm diameter gives at {mm_per_px:g} mm/px: "
            "the pixel spacing is probably too small (the curvature read scales with it), or "
            "wire_diameter_mm is not this wire's"
        )
    if bending_length_mm is not None and cl.tip_in_view:
        s0 = cl.tip_s_px - bending_length_mm / mm_per_px
        source = "bending-length"
        s0_std = 0.0
        # the arc length of the visible wire runs from 0 (its base end) to the tip; a wire
        # diameter of slack for where the ends are found
        if s0 < -w_px:
            notes.append(
                f"the bending length {bending_length_mm:g} mm is longer than the wire in view "
                f"({cl.tip_s_px * mm_per_px:.2f} mm from its base end to the tip): the whole "
                "visible wire was fitted as the bending part; check the bending length (or the "
                "pixel spacing)"
            )
    else:
        if bending_length_mm is not None:
            notes.append(
                f"the tip is out of view: the bending length {bending_length_mm:g} mm cannot be "
                "measured back from it, so the junction was found as a change point in curvature"
            )
        # the hinge on the inner part (smoothing bends the heading near both ends)
        inner = (sv > sv[0] + 2 * sig) & (sv < sv[-1] - 2 * sig)
        if inner.sum() < 10:
            inner = np.ones(n, bool)
        lo_s, hi_s = sv[0], sv[-1] - min_bend
        step = max(st_px, 0.2 / mm_per_px, (hi_s - lo_s) / 80.0)
        s0, _, grid, rss = _hinge(sv[inner], psi[inner], lo_s, hi_s, step)
        fine = max(st_px, 0.2 / mm_per_px)
        if step > fine:  # refine around the coarse minimum, keep the coarse curve for the std
            s0, _, g2, r2 = _hinge(
                sv[inner], psi[inner], max(lo_s, s0 - 2 * step), min(hi_s, s0 + 2 * step), fine
            )
            grid = np.concatenate([grid, g2])
            rss = np.concatenate([rss, r2])
            order = np.argsort(grid)
            grid, rss = grid[order], rss[order]
        # junction uncertainty from the rss curve (effective noise with correlated headings)
        k = max(int(inner.sum()) - 3, 1)
        s2 = float(np.min(rss)) / k * (2.0 * math.sqrt(math.pi) * sig)
        within = grid[rss <= np.min(rss) + s2]
        s0_std = float(0.5 * (within.max() - within.min())) if len(within) else 0.0
        pin = psi[inner]
        rss_const = float(((pin - pin.mean()) ** 2).sum())
        if rss_const - float(np.min(rss)) < 16.0 * s2:
            # no significant change of curvature along the wire (a straight wire, or one bent
            # from its base): the whole visible wire is the bending part
            s0, s0_std = float(sv[0]), 0.0
            source = "whole-wire"
            if not cl.tip_in_view:
                # (the wire in view may be all straight part: a wire that runs off the image
                # before its bend read 0.01 1/m for 48, and said nothing; tip_in_view is also
                # False where the wire runs into an occluder in view)
                notes.append(
                    "the tip's end was not found (the wire runs off the image, or into "
                    "something that hides it) and the curvature does not change along the wire "
                    "in view: the whole visible wire was fitted, which is the bending part only "
                    "if the wire bends from where it enters the view; if the bend lies beyond, "
                    "kappa is not of it: frame the tip, or clear what hides it"
                )
        s0 = s0 + s.junction_margin_mm / mm_per_px
    bend = sv >= s0
    if bend.sum() < s.min_bending_points:
        if source == "bending-length" and s0 > sv[0]:
            # the junction is in view: the bending length is too short for the stations (a
            # bending length longer than the wire in view fits the whole wire, with a warning)
            need = (cl.tip_s_px - sv[-1] + (s.min_bending_points - 1) * st_px) * mm_per_px
            raise NoWireFound(
                f"bending_length_mm={bending_length_mm:g} puts the junction so close to the "
                f"tip that the bending part has only {int(bend.sum())} clean centreline points "
                f"(at least {s.min_bending_points} needed, about {need:.1f} mm of bending "
                "length): check the bending length (millimetres), or leave it out to find the "
                "junction as a change point in curvature"
            )
        raise NoWireFound(
            f"the bending part has only {int(bend.sum())} clean centreline points (at least "
            f"{s.min_bending_points} needed): the wire in view is too short "
            f"({(sv[-1] - sv[0]) * mm_per_px:.1f} mm of clean centreline)"
        )
    bp = pts[bend]
    fit = fit_circle(bp, method="geometric")
    kappa_px = fit.curvature  # unsigned, 1/px
    # sign: side of the centre relative to the travel direction, at the middle of the arc
    mid_i = len(bp) // 2
    j0, j1 = max(0, mid_i - 3), min(len(bp) - 1, mid_i + 3)
    tvec = bp[j1] - bp[j0]
    tvec = tvec / max(np.hypot(*tvec), 1e-12)
    left = np.array([tvec[1], -tvec[0]])
    if math.isfinite(fit.center_x) and math.isfinite(fit.center_y):
        side = float((np.array([fit.center_x, fit.center_y]) - bp[mid_i]) @ left)
        screen_sign = 1.0 if side > 0 else -1.0
    else:
        screen_sign = 1.0 if psi[-1] >= psi[bend][0] else -1.0
    notch = 1.0 if s.notch_side == "left" else -1.0
    kappa = screen_sign * notch * kappa_px / mm_per_px * 1e3

    # uncertainty: fit standard error, inflated for correlated residuals
    if math.isfinite(fit.center_x):
        resid = np.hypot(bp[:, 0] - fit.center_x, bp[:, 1] - fit.center_y) - fit.radius
    else:
        resid = np.zeros(len(bp))
    infl = _eff_factor(resid, max_lag=int(4 * w_px / st_px) + 4)
    k_std = fit.curvature_std * math.sqrt(infl) / mm_per_px * 1e3
    if source == "change-point" and s0_std > 0:  # (whole-wire and bending-length: no term)
        # junction: refit with the junction moved by its uncertainty either way; the change
        # of curvature is taken between Hyper fits (the same method at all three junctions, a
        # third of the geometric fits' cost; the difference, not the value, is wanted)
        ks = {}
        for d in (0.0, -s0_std, s0_std):
            m = sv >= s0 + d
            if m.sum() >= s.min_bending_points:
                ks[d] = fit_circle(pts[m], method="hyper").curvature / mm_per_px * 1e3
        if 0.0 in ks and len(ks) > 1:
            k_std = math.hypot(k_std, max(abs(kk - ks[0.0]) for d, kk in ks.items() if d))
    k_std = math.sqrt(k_std**2 + s.std_floor_per_m**2 + (s.std_rel_floor * kappa) ** 2)

    junction = (float(np.interp(s0, sv, pts[:, 0])), float(np.interp(s0, sv, pts[:, 1])))
    if s0 < sv[0]:
        junction = (float(pts[0, 0]), float(pts[0, 1]))
    # heading at the tip: tangent of the fitted circle at the last station, along travel
    end = np.array(cl.tip_px) if cl.tip_in_view else bp[-1]
    if math.isfinite(fit.center_x) and fit.radius > 0:
        rvec = end - np.array([fit.center_x, fit.center_y])
        tan = np.array([-rvec[1], rvec[0]]) / max(np.hypot(*rvec), 1e-12)
        if tan @ (bp[-1] - bp[max(0, len(bp) - 6)]) < 0:
            tan = -tan
    else:
        tan = bp[-1] - bp[0]
        tan = tan / max(np.hypot(*tan), 1e-12)
    tip_heading = math.degrees(math.atan2(-tan[1], tan[0]))
    bend_len = ((cl.tip_s_px if cl.tip_in_view else sv[-1]) - max(s0, sv[0])) * mm_per_px
    turn = "straight" if abs(kappa) < 2 * k_std else ("left" if screen_sign > 0 else "right")
    if source == "whole-wire" and cl.tip_in_view and turn != "straight":
        # (a gentle bend, 6 deg over 14 mm behind a straight part, shows no significant change
        # point: the whole wire's mean curvature read 4.3 for 6.8 and 4.4 for 7.7, silently)
        notes.append(
            "no junction was found (the curvature does not change significantly along the "
            "wire in view): the whole visible wire was fitted as the bending part; if part of "
            "it is straight, kappa is too low: give the bending length (--bending-length)"
        )
    return TipMeasurement(
        kappa_per_m=float(kappa),
        radius_mm=float(fit.radius * mm_per_px) if math.isfinite(fit.radius) else math.inf,
        kappa_std_per_m=float(k_std),
        bend_angle_deg=float(math.degrees(kappa * 1e-3 * bend_len)),
        junction_px=junction,
        tip_px=cl.tip_px,
        tip_heading_deg=float(tip_heading),
        rms_px=float(fit.rms),
        n_points=int(fit.n_points),
        tip_in_view=cl.tip_in_view,
        bending_length_mm=float(bend_len),
        straight_length_mm=float(max(0.0, s0 - sv[0]) * mm_per_px),
        junction_source=source,
        turn=turn,
        base_end=cl.base_end,
        warnings=tuple(notes),
        centreline_px=pts,
        bending_mask=bend,
        circle_px=(fit.center_x, fit.center_y, fit.radius),
    )


# --------------------------------------------------------------------------------------------
# sequences
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TipRow:
    """One frame of :func:`measure_tip_sequence`: the measurement, or the error it raised.

    ``message`` is the error (status "error"), or the measurement's warnings joined by "; "
    (status "ok"; empty when it has none).
    """

    frame: int
    t_s: float
    status: str
    message: str
    measurement: TipMeasurement | None

    @property
    def kappa_per_m(self) -> float:
        return self.measurement.kappa_per_m if self.measurement else math.nan

    @property
    def kappa_std_per_m(self) -> float:
        return self.measurement.kappa_std_per_m if self.measurement else math.nan

    def to_dict(self) -> dict[str, Any]:
        """frame, t_s, kappa_per_m, kappa_std_per_m, status, message, then the other fields."""
        d: dict[str, Any] = {
            "frame": self.frame,
            "t_s": self.t_s,
            "kappa_per_m": self.kappa_per_m,
            "kappa_std_per_m": self.kappa_std_per_m,
            "status": self.status,
            "message": self.message,
        }
        if self.measurement is not None:
            for k, v in self.measurement.to_dict().items():
                d.setdefault(k, v)
        return d


def measure_tip_sequence(
    frames: Iterable[Any],
    *,
    mm_per_px: float | None = None,
    bending_length_mm: float | None = None,
    roi: tuple[int, int, int, int] | None = None,
    settings: TipSettings | None = None,
    on_frame: Callable[[TipRow], None] | None = None,
) -> list[TipRow]:
    """Measure every frame of a sequence; a frame that fails is kept as a row with its error.

    Parameters
    ----------
    frames : iterable
        :class:`coast_vision.frames.Frame` objects (``image``, ``index``, ``time_s``,
        ``mm_per_px``) or plain arrays (index = position, t_s = NaN); a Frame whose source
        has no timing (``time_source == "index"``) gets t_s NaN too. A CoastError in their
        place is a frame that could not be read: an error row with its message, at its
        ``index`` attribute if it has one (else the position).
    mm_per_px : float, optional
        Overrides each frame's own ``mm_per_px``; one of the two is needed.
    bending_length_mm, roi, settings
        As in :func:`measure_tip`.
    on_frame : callable, optional
        Called with each :class:`TipRow` as it is done (the CLI prints progress with it).

    Returns
    -------
    list of TipRow
        One row per frame, status "ok" or "error" (with the message; a frame that is not an
        image array, e.g. None, is an error row).

    Raises
    ------
    RoiError
        A roi that is not four finite numbers with a positive width and height (one that
        leaves too little of a frame is that frame's error row).
    """
    if roi is not None:
        _check_roi(roi)  # the same for every frame: an error, not a row per frame
    rows = []
    for pos, fr in enumerate(frames):
        row = _tip_row(fr, pos, mm_per_px, bending_length_mm, roi, settings)
        rows.append(row)
        if on_frame is not None:
            on_frame(row)
    return rows


def _tip_row(fr: Any, pos: int, mm_per_px: float | None, bending_length_mm: float | None,
             roi, settings: TipSettings | None) -> TipRow:
    """The row of :func:`measure_tip_sequence` of one item ``fr`` at position ``pos``."""
    if isinstance(fr, CoastError):  # a frame that could not be read
        index = getattr(fr, "index", None)
        return TipRow(pos if index is None else int(index), math.nan, "error", str(fr), None)
    if isinstance(fr, np.ndarray) or not hasattr(fr, "image"):
        # a plain array; anything else (None, a path) is an error row, from measure_tip
        image, index, t_s, own = fr, pos, math.nan, None
    else:
        image = fr.image
        index = int(getattr(fr, "index", pos))
        # a source without timing gives its frame indices as times (time_source
        # "index"): not seconds, so NaN here (a folder of PNGs put 0, 1, 2 ... under t_s)
        t_s = (math.nan if getattr(fr, "time_source", "") == "index"
               else float(getattr(fr, "time_s", math.nan)))
        own = getattr(fr, "mm_per_px", None)
    scale = mm_per_px if mm_per_px is not None else own
    try:
        if scale is None:
            raise NoWireFound(
                "no pixel spacing for this frame: pass mm_per_px (--mm-per-px) or a camera "
                "calibration (--calibration)"
            )
        m = measure_tip(
            image,
            mm_per_px=float(scale),
            bending_length_mm=bending_length_mm,
            roi=roi,
            settings=settings,
        )
        return TipRow(index, t_s, "ok", "; ".join(m.warnings), m)
    except CoastError as exc:
        return TipRow(index, t_s, "error", str(exc), None)
