"""Overlay of a path extraction: the frame, Canny edges, the chosen outer walls, the fitted arcs
and lines, the centreline, the start and tangent points, and a, delta, theta written on it.

Drawn with OpenCV (fast enough for a batch of hundreds of frames). Pixel coordinates are (x, y)
with y down; the overlay is the frame scaled by an integer factor so that it is at least
``min_size_px`` wide, and every coordinate is scaled with it.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np

from ..io import write_image_atomic
from ..walls import WallSettings

__all__ = ["render_overlay", "render_failure", "save_overlay", "save_failure_overlay"]

_EDGE = (160, 110, 40)       # dim blue: all Canny edges
_ARC_PTS = (60, 220, 60)     # green: wall points used for the arcs
_LINE_PTS = (0, 215, 255)    # yellow: wall points used for the straight lines
_EXIT_PTS = (0, 140, 255)    # orange: exit straight
_FIT = (40, 40, 255)         # red: fitted arcs and lines
_CENTRE = (255, 0, 255)      # magenta: centreline
_ROI = (190, 190, 190)       # light gray: the rectangle analysed
_OUTER = (230, 220, 0)       # cyan: edge points that passed the outer-wall test (failures)
_CANDIDATES = ((0, 215, 255), (255, 120, 255))  # yellow, pink: two equally good vessels
_VF = WallSettings.vessel_fraction  # the default: the overlay says so when another read it
_TEXT_BG = (0, 0, 0)


_DIM = 0.75  # the frame's brightness under the drawing


@functools.lru_cache(maxsize=8)
def _dim_lut(levels: int) -> np.ndarray:
    """Gray level -> dimmed level (x 0.75, rounded as cv2.convertScaleAbs does), then, below
    256 ``levels``, the middle of its bin of ``256 // levels`` dimmed levels (read-only)."""
    d = np.rint(np.arange(256) * _DIM)
    step = 256 // max(1, min(256, int(levels)))
    if step > 1:
        d = d - d % step + step // 2
    lut = np.clip(d, 0, 255).astype(np.uint8)
    lut.flags.writeable = False
    return lut


def _base(image: np.ndarray, min_size_px: int, max_size_px: int = 0,
          levels: int = 256) -> tuple[np.ndarray, float]:
    """The dimmed BGR frame to draw on and its scale factor k (overlay px per frame px): an
    integer >= 1 so that it is at least ``min_size_px`` wide, or below 1 when the frame is
    wider than ``max_size_px`` (> 0). ``levels``: the dimmed frame's gray levels (see
    :func:`render_overlay`)."""
    import cv2

    img = np.asarray(image)
    if img.ndim == 3:
        img = cv2.cvtColor(np.ascontiguousarray(img[:, :, :3]), cv2.COLOR_BGR2GRAY)
    if img.dtype != np.uint8:
        f = img.astype(np.float32)
        lo, hi = np.percentile(f, [0.5, 99.5])
        img = np.clip((f - lo) * 255.0 / max(hi - lo, 1e-6), 0, 255).astype(np.uint8)
    h, w = img.shape
    k: float = max(1, int(math.ceil(min_size_px / max(w, 1))))
    if max_size_px and w > max_size_px:
        k = max_size_px / w
        nw, nh = max_size_px, max(1, int(round(h * k)))
        # exact 2x area steps (fast in OpenCV), then linear for the rest (less than 2x): a
        # non-integer INTER_AREA from 1024 px took 1.3 ms, this 0.1 ms
        while img.shape[1] >= 2 * nw and img.shape[0] >= 2 * nh:
            img = cv2.resize(img, (img.shape[1] // 2, img.shape[0] // 2),
                             interpolation=cv2.INTER_AREA)
        if img.shape[:2] != (nh, nw):
            img = cv2.resize(img, (nw, nh), interpolation=cv2.INTER_LINEAR)
    elif k > 1:
        img = cv2.resize(img, (w * k, h * k), interpolation=cv2.INTER_NEAREST)
    # dim the frame so the drawing stands out (on the gray image: a third of the work)
    if levels >= 256:
        img = cv2.convertScaleAbs(img, alpha=_DIM)
    else:
        img = cv2.LUT(img, _dim_lut(levels))
    return cv2.cvtColor(img, cv2.COLOR_GRAY2BGR), k


#: Overlays narrower than this (the batch's 320 px quick looks) get the compact text: the
#: numbers on three short lines at a font that stays readable, labels and legend to match
COMPACT_BELOW_PX = 480


def text_scale(img: np.ndarray) -> float:
    """The OpenCV font scale of the overlay's text block for its width (the legend: 0.8 of it);
    at least 0.32 (7 px letters) on a compact overlay, whose lines are short enough for it.
    The plan overlay (:func:`coast_vision.plots.planner.draw_plan_on_frame`) sizes its legend
    with it too, so that the two figures of one frame read alike."""
    sc = img.shape[1] / 2200.0 + 0.1
    return max(sc, 0.32) if img.shape[1] < COMPACT_BELOW_PX else sc


def _pts(p: np.ndarray, k: int) -> np.ndarray:
    """Sub-pixel polyline points for cv2 (shift = 4), pixel centres mapped through the scale."""
    q = (np.asarray(p, float) + 0.5) * k - 0.5
    return np.rint(q * 16).astype(np.int32).reshape(-1, 1, 2)


def _dot_layers(img: np.ndarray, layers, k: float) -> None:
    """Several sets of frame points as dots, each ``(points (N, 2), colour)`` or ``(points,
    colour, min_px)``, later ones over earlier ones; every dot is a frame pixel's size in the
    overlay (k x k), at least ``min_px`` (default 1) wide.

    The points' overlay pixels are computed in one pass over all the layers (the edges and
    each wall's line, arc and exit points: seven sets, whose separate passes cost twice as
    much on a batch overlay), then each layer's pixels are set in order.
    """
    layers = [(ly[0], ly[1], ly[2] if len(ly) > 2 else 1) for ly in layers
              if ly[0] is not None and len(ly[0])]
    if not layers:
        return
    pts = np.concatenate([np.asarray(p, float) for p, _, _ in layers])
    q = pts + 0.5
    q *= k
    q -= 0.5
    np.rint(q, out=q)
    q = q.astype(np.intp)
    h, w = img.shape[:2]
    qx, qy = q[:, 0], q[:, 1]
    ok = (qx >= 0) & (qx < w) & (qy >= 0) & (qy < h)
    flat = img.reshape(-1, img.shape[2]) if img.flags.c_contiguous else None
    bounds = np.cumsum([0] + [len(p) for p, _, _ in layers])
    for (_, color, min_px), a, b in zip(layers, bounds[:-1], bounds[1:], strict=True):
        n = max(min_px, int(k))  # a frame pixel's size in the overlay
        offsets = [(dy, dx) for dy in range(-(n // 2), n - n // 2)
                   for dx in range(-(n // 2), n - n // 2)]
        sel = ok[a:b]
        xs, ys = qx[a:b][sel], qy[a:b][sel]
        for dy, dx in offsets:
            if n > 1:
                yy, xx = np.clip(ys + dy, 0, h - 1), np.clip(xs + dx, 0, w - 1)
            else:
                yy, xx = ys, xs
            if flat is not None:  # one flat scatter instead of a 2-D fancy index
                flat[yy * w + xx] = color
            else:
                img[yy, xx] = color


def _text_block(img: np.ndarray, lines: list[str], org: tuple[int, int], scale: float,
                color=(255, 255, 255)) -> None:
    import cv2

    font = cv2.FONT_HERSHEY_SIMPLEX
    th = max(1, int(round(scale * 2)))
    sizes = [cv2.getTextSize(t, font, scale, th)[0] for t in lines]
    lh = int(max(s[1] for s in sizes) * 1.7)
    wmax = max(s[0] for s in sizes)
    x, y = org
    x0, y0 = max(0, x - 6), max(0, y - lh + 2)
    x1, y1 = min(img.shape[1], x + wmax + 8), min(img.shape[0], y + lh * (len(lines) - 1) + 10)
    roi = img[y0:y1, x0:x1]
    # a dark backing, the frame faintly through it (at 0.35 the frame's own burned-in text
    # showed through the title line)
    roi[:] = cv2.convertScaleAbs(roi, alpha=0.15)
    for i, t in enumerate(lines):
        cv2.putText(img, t, (x, y + i * lh), font, scale, color, th, cv2.LINE_AA)


def _arc_points(c, r, a0, a1, n: int | None = None, k: float = 1.0) -> np.ndarray:
    """Points of the arc about ``c`` from angle ``a0`` to ``a1``; ``r`` a radius, or a pair of
    radii at the two ends (interpolated linearly in between). ``n`` points, by default one per
    3 px of the arc drawn at scale ``k`` (16 to 400): the chords then stray less than 0.01 px
    from a circle of 100 px, and a thick anti-aliased polyline, which OpenCV draws segment by
    segment with round joints, costs a third of the 200 points it had on a batch overlay."""
    if n is None:
        r_max = max(r) if isinstance(r, tuple) else r
        n = int(min(400, max(16, math.ceil(abs(a1 - a0) * r_max * k / 3.0))))
    t = np.linspace(a0, a1, n)
    rr = np.linspace(r[0], r[1], n) if isinstance(r, tuple) else r
    return np.column_stack([c[0] + rr * np.cos(t), c[1] + rr * np.sin(t)])


def _angle(c, p) -> float:
    return math.atan2(p[1] - c[1], p[0] - c[0])


def _sweep(c, p0, p1, turn: str) -> tuple[float, float]:
    """Start and end angles (image sense) of the arc from p0 to p1 about c for a turn."""
    a0, a1 = _angle(c, p0), _angle(c, p1)
    if turn == "right":  # image-sense positive rotation
        while a1 < a0:
            a1 += 2 * math.pi
    else:
        while a1 > a0:
            a1 -= 2 * math.pi
    return a0, a1


def _shifted(estimate, dx: float, dy: float):
    """The estimate with every pixel coordinate moved by (dx, dy) (for a crop of its frame)."""
    import dataclasses

    d = np.array([dx, dy], float)

    def pt(p):
        return (float(p[0] + dx), float(p[1] + dy))

    walls = tuple(dataclasses.replace(
        w, center_px=pt(w.center_px), line_point_px=pt(w.line_point_px),
        arc_points_px=np.asarray(w.arc_points_px) + d,
        line_points_px=np.asarray(w.line_points_px) + d,
        exit_points_px=np.asarray(w.exit_points_px) + d) for w in estimate.walls)
    roi = estimate.roi_px
    return dataclasses.replace(
        estimate, start_px=pt(estimate.start_px), center_px=pt(estimate.center_px),
        tangent_px=tuple(pt(t) for t in estimate.tangent_px), walls=walls,
        edges_px=np.asarray(estimate.edges_px) + d.astype(np.asarray(estimate.edges_px).dtype),
        roi_px=None if roi is None else (roi[0] + int(dx), roi[1] + int(dy), roi[2] + int(dx),
                                         roi[3] + int(dy)))


def zoom_box(roi_px, shape, *, margin: float = 0.15, min_margin_px: int = 10):
    """The rectangle an overlay of an ROI shows: the ROI grown by ``margin`` of its size on
    each side (at least ``min_margin_px``), inside the frame of ``shape`` (rows, cols)."""
    x0, y0, x1, y1 = roi_px
    mx = max(min_margin_px, int(round(margin * (x1 - x0))))
    my = max(min_margin_px, int(round(margin * (y1 - y0))))
    h, w = shape[:2]
    return (max(0, x0 - mx), max(0, y0 - my), min(w, x1 + mx), min(h, y1 + my))


def _zoomed(image: np.ndarray, zoom_px) -> tuple[np.ndarray, tuple[int, int]]:
    """The part of ``image`` in the rectangle ``zoom_px`` (cut to the frame) and its top left
    corner; ValueError when the rectangle holds less than 2 x 2 pixels of it."""
    x0, y0, x1, y1 = (int(v) for v in zoom_px)
    h, w = np.asarray(image).shape[:2]
    x0, y0, x1, y1 = max(0, x0), max(0, y0), min(w, x1), min(h, y1)
    if x1 - x0 < 2 or y1 - y0 < 2:
        raise ValueError(f"zoom_px {tuple(zoom_px)} holds no part of the {w}x{h} px frame")
    return np.asarray(image)[y0:y1, x0:x1], (x0, y0)


def render_overlay(image: np.ndarray, estimate, *, title: str | None = None,
                   min_size_px: int = 900, max_size_px: int = 0,
                   levels: int = 256, zoom_px=None) -> np.ndarray:
    """Draw a :class:`~coast_vision.walls.PathEstimate` on its frame.

    Parameters
    ----------
    image : ndarray
        The frame the estimate came from.
    estimate : PathEstimate
    title : str, optional
        A first line of text (e.g. the source and frame index).
    min_size_px : int
        The frame is scaled up by an integer factor to at least this width.
    max_size_px : int
        When > 0 and the frame is wider, it is scaled down to this width (batch overlays:
        a quarter of the pixels to encode at half the size).
    levels : int
        Gray levels of the dimmed frame under the drawing (default 256, all of them; the
        drawing itself is never reduced). The batch's quick looks use 64 (see
        :data:`coast_vision.batch.OVERLAY_LEVELS`): no difference to see at their size, a
        third faster to encode as PNG and a third smaller.
    zoom_px : (x0, y0, x1, y1), optional
        Show only this rectangle of the frame (pixels, y down; e.g. :func:`zoom_box` of the
        ROI), scaled up to ``min_size_px``: a small ROI's walls and fits then have room (drawn
        on the whole frame, a 110 px ROI of a 512 px frame was 220 px of a 1024 px overlay,
        under the labels).

    Returns
    -------
    overlay : (H', W', 3) uint8 BGR
    """
    import cv2

    if zoom_px is not None:
        image, (x0, y0) = _zoomed(image, zoom_px)
        estimate = _shifted(estimate, -x0, -y0)

    img, k = _base(image, min_size_px, max_size_px, levels)
    sc = text_scale(img)
    compact = img.shape[1] < COMPACT_BELOW_PX
    e = estimate
    roi = getattr(e, "roi_px", None)
    if roi is not None:  # the rectangle analysed, on the outer edges of its pixels
        _box(img, roi, k, label="ROI", sc=sc)  # at the legend's size
    # the walls' points at least 2 px wide on a full-size overlay, so that their colour (which
    # piece each point went to) shows on both sides of the 1 px fit drawn over them
    dot = 1 if compact else 2
    _dot_layers(img, [(e.edges_px, _EDGE)]
                + [(p, c, dot) for w in e.walls for p, c in ((w.line_points_px, _LINE_PTS),
                                                             (w.arc_points_px, _ARC_PTS),
                                                             (w.exit_points_px, _EXIT_PTS))], k)
    lw = 1
    s = e.mm_per_px
    t1, t2 = np.array(e.tangent_px[0]), np.array(e.tangent_px[1])
    c = np.array(e.center_px)
    u1 = np.array([math.cos(math.radians(e.heading_deg)), math.sin(math.radians(e.heading_deg))])
    for w in e.walls:
        cw = np.array(w.center_px)
        r = w.radius_px
        # wall arc over the same sweep as the centreline, a little extended
        a0, a1 = _sweep(cw, cw + (t1 - c), cw + (t2 - c), e.turn)
        ext = 0.05 * (a1 - a0)
        cv2.polylines(img, [_pts(_arc_points(cw, r, a0 - ext, a1 + ext, k=k), k)], False, _FIT, lw,
                      cv2.LINE_AA, shift=4)
        # wall straight line through its points
        lp = w.line_points_px
        if len(lp):
            d = np.array(w.line_direction)
            p0 = np.array(w.line_point_px)
            tt = (lp - p0) @ d
            seg = np.array([p0 + tt.min() * d, p0 + tt.max() * d])
            cv2.polylines(img, [_pts(seg, k)], False, _FIT, lw, cv2.LINE_AA, shift=4)
        ep = w.exit_points_px
        if len(ep) >= 2 and w.exit_direction is not None:
            d = np.array(w.exit_direction)
            p0 = ep.mean(axis=0)
            tt = (ep - p0) @ d
            seg = np.array([p0 + tt.min() * d, p0 + tt.max() * d])
            cv2.polylines(img, [_pts(seg, k)], False, _FIT, lw, cv2.LINE_AA, shift=4)
    # centreline: start -> T1, arc T1 -> T2, a short exit
    sp = np.array(e.start_px)
    cv2.polylines(img, [_pts(np.array([sp, t1]), k)], False, _CENTRE, lw + 1, cv2.LINE_AA,
                  shift=4)
    a0, a1 = _sweep(c, t1, t2, e.turn)
    # through T1 and T2: on real frames they lie up to a pixel off delta (the walls' mean
    # radius) from the centre, and an arc of radius delta stepped at both (IM6, IM8)
    r = (float(np.linalg.norm(t1 - c)), float(np.linalg.norm(t2 - c)))
    cv2.polylines(img, [_pts(_arc_points(c, r, a0, a1, k=k), k)], False, _CENTRE, lw + 1,
                  cv2.LINE_AA, shift=4)
    sgn = 1.0 if e.turn == "right" else -1.0
    th = math.radians(e.theta_deg) * sgn
    u2 = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]]) @ u1
    cv2.arrowedLine(img, tuple(_pts(t2, k)[0, 0]), tuple(_pts(t2 + u2 * 12.0 / s, k)[0, 0]),
                    _CENTRE, lw + 1, cv2.LINE_AA, shift=4, tipLength=0.25)
    for p, col, lab in ((sp, (255, 255, 255), "S"), (t1, (0, 255, 255), "T1"),
                        (t2, (0, 255, 255), "T2")):
        q = tuple(int(v) for v in np.rint((p + 0.5) * k - 0.5))
        rad = 3 if compact else int(round(4 + 2 * k))
        cv2.circle(img, q, rad, col, 1 if compact else 2, cv2.LINE_AA)
        cv2.putText(img, lab, (q[0] + 2 + rad, q[1] - 3), cv2.FONT_HERSHEY_SIMPLEX,
                    sc if compact else 0.6, col, 1 if compact else 2, cv2.LINE_AA)
    cut = getattr(e, "bend_cut", False)  # theta a lower bound
    lines = [] if title is None else [title]
    if compact:  # the numbers only, short enough for a readable font (the rest: results.csv)
        lines += [
            f"a {e.a_mm:.2f} +- {e.a_std_mm:.2f} mm" + (" (entry a guess)" if e.entry_guessed
                                                        else ""),
            f"delta {e.delta_mm:.2f} +- {e.delta_std_mm:.2f} mm",
            f"theta {'>' if cut else '='} {e.theta_deg:.2f} +- {e.theta_std_deg:.2f} deg "
            f"{e.turn}",
        ]
    else:
        lines += [
            f"a     = {e.a_mm:7.2f} +- {e.a_std_mm:.2f} mm  (start: {e.start_source}"
            + (", a guess: give --start)" if e.entry_guessed else ")"),
            f"delta = {e.delta_mm:7.2f} +- {e.delta_std_mm:.2f} mm",
            f"theta {'>' if cut else '='} {e.theta_deg:7.2f} +- {e.theta_std_deg:.2f} deg, "
            f"turn {e.turn}" + ("  (the bend runs off the view)" if cut else ""),
            f"walls R = {', '.join(f'{w.radius_mm:.1f}' for w in e.walls)} mm, "
            f"width {e.width_mm:.1f} mm, {e.mm_per_px:.4g} mm/px, blur {e.blur_sigma_px:g} px"
            + (f", vessel fraction {e.vessel_fraction:g}"
               if getattr(e, "vessel_fraction", _VF) != _VF else "")
            + (f", read at 1/{e.downsample}" if getattr(e, "downsample", 1) > 1 else ""),
        ]
    _text_block(img, lines, (12, int(30 * sc / 0.8)), sc)
    keys = [("edges", _EDGE), ("arc pts", _ARC_PTS), ("line pts", _LINE_PTS)]
    if any(len(w.exit_points_px) for w in e.walls):
        keys.append(("exit pts", _EXIT_PTS))
    keys += [("fits", _FIT), ("centreline", _CENTRE)] + ([("roi", _ROI)] if roi else [])
    _legend(img, [t for t, _ in keys], [c for _, c in keys], sc)
    return img


def _legend(img: np.ndarray, labels: list[str], colors: list, sc: float) -> None:
    """A colour key in the bottom right corner, as wide as its longest label (a fixed width
    clipped "box analysed" on the batch's small failure overlays)."""
    import cv2

    font, fs = cv2.FONT_HERSHEY_SIMPLEX, 0.8 * sc
    u = sc / 0.6  # the layout's unit: 1 at the font scale it was drawn for
    step = max(int(22 * u), 9)
    sw, gap = max(int(28 * u), 8), max(int(6 * u), 3)
    tw = max(cv2.getTextSize(t, font, fs, 1)[0][0] for t in labels)
    x = max(0, img.shape[1] - tw - sw - gap - max(int(8 * u), 3))
    y = img.shape[0] - step * len(labels)
    for i, (t, col) in enumerate(zip(labels, colors, strict=True)):
        yy = y + i * step + step // 2
        cv2.line(img, (x, yy - step // 4), (x + sw, yy - step // 4), col, max(2, int(3 * u)))
        cv2.putText(img, t, (x + sw + gap, yy), font, fs, (255, 255, 255), 1, cv2.LINE_AA)


def _box(img: np.ndarray, box, k: float, color=_ROI, label: str | None = None,
         sc: float = 1.0) -> None:
    """The rectangle (x0, y0, x1, y1) of frame pixels, on their outer edges; ``label`` written
    inside its top left corner."""
    import cv2

    x0, y0, x1, y1 = (float(v) - 0.5 for v in box)
    cv2.polylines(img, [_pts(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]), k)], True,
                  color, 1, cv2.LINE_AA, shift=4)
    if label:
        q = _pts(np.array([[x0, y0]]), k)[0, 0] // 16
        cv2.putText(img, label, (int(q[0]) + 3, int(q[1]) + int(26 * 0.8 * sc)),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.8 * sc, color, 1, cv2.LINE_AA)


def _shifted_seen(seen, dx: int, dy: int):
    """``seen`` (a :class:`~coast_vision.walls.WallsSeen`) with every coordinate moved by
    (dx, dy) pixels (for a zoomed failure overlay)."""
    from dataclasses import replace

    d = np.array([dx, dy])

    def mv(r):
        return None if r is None else (r[0] + dx, r[1] + dy, r[2] + dx, r[3] + dy)

    return replace(seen, box_px=mv(seen.box_px), edges_px=seen.edges_px + d,
                   outer_px=seen.outer_px + d, walls_px=tuple(w + d for w in seen.walls_px),
                   arcs_px=tuple((cx + dx, cy + dy, r) for cx, cy, r in seen.arcs_px),
                   candidates_px=tuple(c + d for c in seen.candidates_px),
                   candidate_rois_px=tuple(mv(r) for r in seen.candidate_rois_px))


def render_failure(image: np.ndarray, message: str, *, seen=None, title: str | None = None,
                   min_size_px: int = 900, max_size_px: int = 0,
                   levels: int = 256, zoom_px=None) -> np.ndarray:
    """The frame with the reason the stage gave up written on it, and what it had found.

    Parameters
    ----------
    image : ndarray
        The frame.
    message : str
        The error's message.
    seen : WallsSeen, optional
        ``exc.seen`` of the :class:`~coast_vision.errors.NoVesselFound` raised: the Canny
        edges (blue), the points that passed the outer-wall test (cyan), the two walls of the
        vessel chosen (green), the circles last fitted to their curved parts (red) and the
        rectangle analysed (gray) are drawn, as far as the reading got. When two vessels were
        equally good, each one's walls and the ROI suggested for it are drawn in its own
        colour (yellow, pink) and numbered as in the message.
    title : str, optional
        A first line of text.
    min_size_px, max_size_px, levels : int
        As :func:`render_overlay`.
    zoom_px : (x0, y0, x1, y1), optional
        As :func:`render_overlay`: only this rectangle of the frame is shown.

    Returns
    -------
    overlay : (H', W', 3) uint8 BGR
    """
    import cv2

    if zoom_px is not None:
        image, (x0, y0) = _zoomed(image, zoom_px)
        if seen is not None:
            seen = _shifted_seen(seen, -x0, -y0)
    img, k = _base(image, min_size_px, max_size_px, levels)
    sc = text_scale(img)
    if seen is not None:
        cands = list(zip(seen.candidates_px, _CANDIDATES, strict=False))
        _dot_layers(img, [(seen.edges_px, _EDGE), (seen.outer_px, _OUTER)]
                    + [(w, _ARC_PTS) for w in seen.walls_px]
                    + [(c, col, 2) for c, col in cands], k)
        for i, ((_, col), r) in enumerate(zip(cands, seen.candidate_rois_px, strict=False)):
            if r is not None:
                _box(img, r, k, color=col, label=f"--roi {i + 1}", sc=sc)
        lw = max(1, int(round(k)))
        for cx, cy, r in seen.arcs_px:
            if math.isfinite(r) and r * k < 1e5:
                pts = _arc_points(np.array([cx, cy]), r, 0.0, 2.0 * math.pi, n=360)
                cv2.polylines(img, [_pts(pts, k)], True, _FIT, lw, cv2.LINE_AA, shift=4)
        _box(img, seen.box_px, k)
        have = [(t, c) for t, c, on in (
            ("edges", _EDGE, len(seen.edges_px)), ("outer-wall test", _OUTER, len(seen.outer_px)),
            ("walls chosen", _ARC_PTS, len(seen.walls_px)), ("arcs fitted", _FIT,
                                                             len(seen.arcs_px)),
            *((f"candidate {i + 1}", col, True) for i, (_, col) in enumerate(cands)),
            ("box analysed", _ROI, True)) if on]
        _legend(img, [t for t, _ in have], [c for _, c in have], sc)
    # wrapped to the overlay's width (at 60 characters the batch's small overlays cut it off)
    cw = cv2.getTextSize("abcdefghij", cv2.FONT_HERSHEY_SIMPLEX, sc, max(1, int(round(sc * 2))))
    per_line = max(16, min(60, int((img.shape[1] - 24) / max(cw[0][0] / 10.0, 1.0))))
    words, lines, cur = message.split(), [], ""
    for wd in words:
        if len(cur) + len(wd) > per_line:
            lines.append(cur)
            cur = wd
        else:
            cur = f"{cur} {wd}".strip()
    lines.append(cur)
    _text_block(img, ([title] if title else []) + ["NO PATH:"] + lines,
                (12, int(30 * sc / 0.8)), sc, color=(80, 80, 255))
    return img


def save_overlay(path: str | Path, image: np.ndarray, estimate, *,
                 title: str | None = None, zoom_px=None) -> None:
    """Render the overlay and write it atomically as PNG (or any OpenCV format by suffix);
    ``zoom_px`` as for :func:`render_overlay`."""
    write_image_atomic(path, render_overlay(image, estimate, title=title, zoom_px=zoom_px))


def save_failure_overlay(path: str | Path, image: np.ndarray, error: Exception, *,
                         title: str | None = None, zoom_px=None) -> None:
    """:func:`render_failure` of ``error`` (its message, and its ``seen`` when it has one),
    written atomically; ``zoom_px`` as for :func:`render_overlay`."""
    write_image_atomic(path, render_failure(image, str(error), seen=getattr(error, "seen", None),
                                            title=title, zoom_px=zoom_px))
