"""Figures of a follow-the-leader plan: the axes against time, and the path with the tip
trajectories predicted under both body models (free space, conforming to the vessel).

They draw results, they never compute them: pass a :class:`~coast_vision.planner.Plan` and, if
you have them, the :class:`~coast_vision.planner.TipSimulation` s.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..io import save_figure_atomic, write_image_atomic

# the plan overlay's colours (BGR), none of the walls overlay's (coast_vision.plots.walls)
_PLANNED = (255, 255, 0)  # cyan: the planned centreline and its start
_CONFORMING = (255, 255, 255)  # white: the tip's trajectory in the vessel
_FREE = (255, 60, 150)  # violet: the tip in free space

__all__ = ["plot_plan", "draw_plan_on_frame"]

PHASE_COLORS = {
    "straight": "#e8e8e8",
    "tension": "#fde2b8",
    "arc": "#cfe3f7",
    "arc_hold": "#f7cfd4",
    "arc_track": "#f9e79f",
    "straighten": "#d9f0d3",
    "release": "#efe0f5",
}
BODY_STYLE = {
    "conforming": dict(color="#1f5fbf", lw=2.0, ls="-", label="tip, conforming (in a vessel)"),
    "free": dict(color="#d62728", lw=2.0, ls="--", label="tip, free space"),
}


def _phase_spans(t: np.ndarray, phase: np.ndarray):
    spans = []
    start = 0
    for i in range(1, len(phase) + 1):
        if i == len(phase) or phase[i] != phase[start]:
            spans.append((str(phase[start]), float(t[start]), float(t[min(i, len(t) - 1)])))
            start = i
    return spans


def plot_plan(
    plan: Any,
    dest: str | os.PathLike | None = None,
    *,
    sims: Mapping[str, Any] | None = None,
    title: str | None = None,
    theta_lower_bound: bool = False,
):
    """Plot X_t, X_b, X_d against time and the path with the predicted tip trajectories.

    Parameters
    ----------
    plan : Plan
    dest : path-like, optional
        Write the figure there (PNG/SVG/PDF by suffix), atomically.
    sims : mapping of body name to TipSimulation, optional
        Default: :func:`~coast_vision.planner.simulate_plan` under both bodies.
    title : str, optional
    theta_lower_bound : bool, optional
        The path's last arc is only the part of a bend in view (the wall stage's ``bend_cut``):
        its angle is shown as "≥" and the path panel says so in red.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    from ..planner import simulate_plan

    if sims is None:
        sims = {b: simulate_plan(plan, body=b) for b in ("conforming", "free")}
    fig = plt.figure(figsize=(14, 7.5), dpi=100, layout="constrained")
    gs = fig.add_gridspec(3, 2, width_ratios=[1.0, 1.05])
    t = plan.t_s
    spans = _phase_spans(t, plan.phase)
    axes = []
    rows = [
        ("x_t", plan.x_t_mm, "X_t tendon stroke [mm]"),
        ("x_b", plan.x_b_mm, "X_b bending length [mm]"),
        ("x_d", plan.x_d_mm, "X_d displacement [mm]"),
    ]
    for r, (name, y, label) in enumerate(rows):
        ax = fig.add_subplot(gs[r, 0], sharex=axes[0] if axes else None)
        for ph, t0, t1 in spans:
            ax.axvspan(t0, t1, color=PHASE_COLORS.get(ph, "#ffffff"), lw=0)
        ax.plot(t, y, color="k", lw=1.6)
        lim = plan.mechanism.limits[name]
        lo, hi = float(np.min(y)), float(np.max(y))
        pad = 0.08 * max(hi - lo, 1e-3)
        for bound in (lim.min_mm, lim.max_mm):
            if lo - 3 * pad <= bound <= hi + 3 * pad:
                ax.axhline(bound, color="#b00020", lw=1.0, ls=":")
                ax.text(
                    t[-1],
                    bound,
                    f" limit {bound:g}",
                    color="#b00020",
                    va="bottom",
                    ha="right",
                    fontsize=8,
                )
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        usage = plan.limit_usage()[name]
        ax.text(
            0.01,
            0.95,
            f"peak {usage['peak_speed_mm_per_s']:.2f}/{lim.v_max_mm_per_s:g} mm/s, "
            f"{usage['peak_accel_mm_per_s2']:.2f}/{lim.a_max_mm_per_s2:g} mm/s²",
            transform=ax.transAxes,
            fontsize=8,
            va="top",
            bbox=dict(boxstyle="round", fc="white", ec="0.7", alpha=0.85),
        )
        if r < 2:
            plt.setp(ax.get_xticklabels(), visible=False)
        axes.append(ax)
    axes[-1].set_xlabel("t [s]")
    present = list(dict.fromkeys(str(p) for p in plan.phase))
    axes[0].legend(
        handles=[Patch(color=PHASE_COLORS[p], label=p) for p in present],
        loc="lower left",
        bbox_to_anchor=(0.0, 1.01),
        fontsize=8,
        ncol=len(present),
        framealpha=0.9,
        title="phase",
        title_fontsize=8,
        borderaxespad=0.0,
    )

    ax = fig.add_subplot(gs[:, 1])
    s = np.linspace(0.0, plan.path.length_mm, 400)
    px, py, _ = plan.path.sample(s)
    ax.plot(px, py, color="0.55", lw=9, solid_capstyle="round", alpha=0.45, label="path centreline")
    ax.plot(px, py, color="0.25", lw=1.0)
    for body in ("conforming", "free"):
        if body in sims:
            sim = sims[body]
            st = BODY_STYLE[body]
            ax.plot(
                sim.tip_x_mm,
                sim.tip_y_mm,
                **{
                    **st,
                    "label": (
                        f"{st['label']}: max {sim.max_deviation_mm:.2f} mm, "
                        f"RMS {sim.rms_deviation_mm:.2f} mm, "
                        f"heading {sim.max_heading_error_deg:.1f}°"
                    ),
                },
            )
            ax.plot(sim.tip_x_mm[-1], sim.tip_y_mm[-1], "o", color=st["color"], ms=7)
    ax.plot(0, 0, "ks", ms=7)
    ax.annotate("start", (0, 0), textcoords="offset points", xytext=(6, -14), fontsize=9)
    # arc boundaries
    s0 = 0.0
    for seg in plan.path.segments:
        s0 += seg.length_mm
        bx, by, _ = plan.path.sample(np.array([s0]))
        ax.plot(bx, by, "k|", ms=10)
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.set_xlabel("x [mm] (start heading)")
    ax.set_ylabel("y [mm] (left of travel)")
    strat = plan.meta.get("strategy", {})
    last_arc = max((i for i, sg in enumerate(plan.path.segments) if sg.kind != "straight"),
                   default=-1)
    segtxt = ", ".join(
        f"straight {sg.length_mm:.1f}"
        if sg.kind == "straight"
        else f"arc R{sg.radius_mm:.1f} "
        f"{'≥' if theta_lower_bound and i == last_arc else ''}{sg.angle_deg:.2f}° {sg.turn}"
        for i, sg in enumerate(plan.path.segments)
    )
    ax.set_title(f"path: {segtxt}", fontsize=10)
    if theta_lower_bound:
        ax.text(0.01, 0.01, "the bend runs off the view: theta is a lower bound,\n"
                "and the plan covers only the part in view", transform=ax.transAxes,
                ha="left", va="bottom", fontsize=9, color="#c00000",
                bbox={"facecolor": "white", "edgecolor": "#c00000", "alpha": 0.9})
    ax.legend(loc="upper left", fontsize=8, framealpha=0.9)
    note = f"strategy: {strat.get('name', '?')}"
    beyond = strat.get("arcs_beyond_limit") or []
    if beyond:
        note += "; " + "; ".join(
            f"segment {b['segment']}: arc {b['arc_length_mm']:.1f} mm, "
            f"{b['beyond_mm']:.1f} mm beyond X_b max"
            for b in beyond
        )
    ax.text(
        0.99,
        0.01,
        note,
        transform=ax.transAxes,
        ha="right",
        va="bottom",
        fontsize=8,
        bbox=dict(boxstyle="round", fc="white", ec="0.7", alpha=0.9),
    )
    fig.suptitle(
        title
        or f"follow-the-leader plan: {plan.n} rows at {plan.settings.rate_hz:g} Hz, "
        f"{plan.duration_s:.1f} s",
        fontsize=12,
    )
    if dest is not None:
        save_figure_atomic(fig, dest)
        plt.close(fig)
    return fig


def _dashes(pts: np.ndarray, dash: float, gap: float, phase: float = 0.0) -> list[np.ndarray]:
    """The pieces of the polyline ``pts`` (N, 2) that a dashed line draws: ``dash`` long, then
    ``gap`` of nothing, starting ``phase`` into the pattern (lengths in the points' units)."""
    p = np.asarray(pts, float)
    if len(p) < 2:
        return [p]
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
    period = dash + gap
    out = []
    start = -phase
    while start < s[-1]:
        a, b = max(start, 0.0), min(start + dash, s[-1])
        if b > a:
            inner = (s > a) & (s < b)
            q = np.vstack([[np.interp(a, s, p[:, 0]), np.interp(a, s, p[:, 1])], p[inner],
                           [np.interp(b, s, p[:, 0]), np.interp(b, s, p[:, 1])]])
            out.append(q)
        start += period
    return out


def draw_plan_on_frame(
    image: np.ndarray,
    plan: Any,
    *,
    start_px: Sequence[float],
    direction: Sequence[float],
    mm_per_px: float,
    sims: Mapping[str, Any] | None = None,
    dest: str | os.PathLike | None = None,
    px_scale: float = 1,
    origin_px: Sequence[float] = (0.0, 0.0),
) -> np.ndarray:
    """Draw the planned centreline and predicted tip trajectories on a frame (OpenCV).

    The planned centreline is a translucent cyan band with a clear middle, so that the walls
    overlay's own centreline (magenta, 2 px) shows inside it; the predicted tips are dashed on
    top (the conforming tip's dashes between the free tip's where they run together), so that
    every line in the legends shows where a good plan makes them coincide.

    Parameters
    ----------
    image : ndarray
        Gray or BGR frame; any dtype (windowed to 8-bit by min/max).
    plan : Plan
    start_px : (x, y)
        Path start in frame pixels (y down, origin at the top-left pixel centre).
    direction : (dx, dy)
        Direction of travel at the start, in pixel axes.
    mm_per_px : float
    sims : mapping, optional
        TipSimulations to draw (default: none).
    dest : path-like, optional
        Write the PNG there atomically.
    px_scale : float, optional
        ``image`` is the frame scaled up by this factor (e.g. the walls overlay, an integer).
    origin_px : (x0, y0), optional
        The frame pixel at the top left of ``image`` (a zoomed overlay, e.g.
        :func:`coast_vision.plots.walls.zoom_box`): frame pixel ``p`` is drawn at
        ``((p - origin_px) + 0.5) * px_scale - 0.5``.

    Returns
    -------
    ndarray
        The BGR overlay.
    """
    import cv2

    from ..planner import path_to_pixels
    from .walls import text_scale  # the walls overlay's legend size, to match it

    img = np.asarray(image)
    if img.dtype != np.uint8:
        f = img.astype(float)
        lo, hi = float(np.nanmin(f)), float(np.nanmax(f))
        img = np.clip((f - lo) / max(hi - lo, 1e-12) * 255, 0, 255).astype(np.uint8)
    out = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR) if img.ndim == 2 else img.copy()
    scale = max(1, round(max(out.shape[:2]) / 640))
    origin = np.asarray(origin_px, float)

    def to_overlay(q):
        return (np.asarray(q, float) - origin + 0.5) * px_scale - 0.5

    def to_px(xm, ym):
        return to_overlay(path_to_pixels(xm, ym, start_px=start_px, direction=direction,
                                         mm_per_px=mm_per_px))

    def i32(p):  # for OpenCV's shift=4: 1/16 px
        return np.round(np.asarray(p) * 16).astype(np.int32)

    s = np.linspace(0, plan.path.length_mm, 300)
    x, y, _ = plan.path.sample(s)
    pts = to_px(x, y)
    # colours the walls overlay under it does not use (blue, green, yellow, orange, red,
    # magenta, gray there): one meaning per colour in the two legends
    legend = [("planned centreline", _PLANNED, "band")]
    # the planned centreline: a translucent band 10 px wide (per 640 px of overlay) whose
    # middle 4 px stay as they were (the walls' centreline there)
    band = np.zeros(out.shape[:2], np.uint8)
    cv2.polylines(band, [i32(pts)], False, 255, 10 * scale, cv2.LINE_AA, shift=4)
    cv2.polylines(band, [i32(pts)], False, 0, 4 * scale, cv2.LINE_AA, shift=4)
    a = (0.55 * band.astype(np.float32) / 255.0)[..., None]
    out = (out * (1.0 - a) + np.array(_PLANNED, np.float32) * a).astype(np.uint8)
    # the tips dashed on top, a dash per 36 px (per 640 px of overlay): the free tip's after
    # the conforming one's, then a gap in which the walls' centreline shows
    dash, gap = 12.0 * scale, 24.0 * scale
    styles = {
        "conforming": (_CONFORMING, 2 * scale, "tip, conforming", 0.0),
        "free": (_FREE, 2 * scale, "tip, free space", 2 * dash),
    }
    for body in ("conforming", "free"):
        if sims is None or body not in sims:
            continue
        sim = sims[body]
        color, width, label, phase = styles[body]
        p = to_px(sim.tip_x_mm, sim.tip_y_mm)
        cv2.polylines(out, [i32(q) for q in _dashes(p, dash, gap, phase)], False, color, width,
                      cv2.LINE_AA, shift=4)
        end = tuple(int(v) for v in np.round(p[-1]))
        cv2.circle(out, end, 3 * scale, color, -1, cv2.LINE_AA)
        legend.append((f"{label} (max {sim.max_deviation_mm:.2f} mm)", color, "dash"))
    # the start: a dot inside the walls overlay's S ring
    sx, sy = (int(v) for v in np.round(to_overlay(start_px)))
    cv2.circle(out, (sx, sy), 3 * scale, _PLANNED, -1, cv2.LINE_AA)
    legend.append(("start", _PLANNED, "dot"))
    legend.append((f"plan: {plan.n} rows, {plan.duration_s:.1f} s", None, None))  # no swatch
    # legend in the lower-left corner (the walls overlay keeps its legend lower right and its
    # numbers upper left), above a burned-in text line, at the walls legend's text size
    sc = text_scale(out)
    font, fs = cv2.FONT_HERSHEY_SIMPLEX, 0.8 * sc
    u = sc / 0.6  # as the walls legend's layout unit
    line_h = max(int(22 * u), 9)
    sw, gap_t = max(int(28 * u), 8), max(int(10 * u), 4)
    tw = max(cv2.getTextSize(t, font, fs, 1)[0][0] for t, _, _ in legend) + sw + 2 * gap_t
    h_img, w_img = out.shape[:2]
    x0 = max(int(8 * u), 3)
    y1 = h_img - 34 * scale
    y0 = y1 - line_h * len(legend)
    box = out[max(0, y0 - gap_t) : y1, max(0, x0 - gap_t) : min(w_img, x0 + tw)]
    box[:] = (0.3 * box).astype(np.uint8)
    for i, (text, color, kind) in enumerate(legend):
        yy = y0 + i * line_h + line_h // 2 + int(4 * u)
        ym = yy - int(5 * u)
        if kind == "band":
            cv2.line(out, (x0, ym), (x0 + sw, ym), _PLANNED, max(3, int(8 * u)))
            cv2.line(out, (x0, ym), (x0 + sw, ym), (0, 0, 0), max(1, int(3 * u)))
        elif kind == "dash":
            for k in range(3):
                xa = x0 + k * sw // 3
                cv2.line(out, (xa, ym), (xa + sw // 6, ym), color, max(2, int(3 * u)))
        elif kind == "dot":
            cv2.circle(out, (x0 + sw // 2, ym), max(2, int(4 * u)), color, -1, cv2.LINE_AA)
        cv2.putText(out, text, (x0 + sw + gap_t, yy), font, fs, (255, 255, 255), 1,
                    cv2.LINE_AA)
    if dest is not None:
        write_image_atomic(dest, out)
    return out
