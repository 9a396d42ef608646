"""Overlay of a tip measurement: segmented wire, junction, fitted circle and the value."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..io import save_figure_atomic

__all__ = ["plot_tip_overlay"]


def plot_tip_overlay(
    image: np.ndarray,
    m: Any,
    path: str | Path,
    *,
    mm_per_px: float | None = None,
    title: str | None = None,
    truth: dict | None = None,
) -> None:
    """Draw ``m`` (a :class:`coast_vision.tip.TipMeasurement`) over ``image`` and save a PNG.

    Parameters
    ----------
    image : ndarray
        The frame that was measured (grey or BGR), pixel coordinates (x, y), y down.
    m : TipMeasurement
        Result of :func:`coast_vision.tip.measure_tip` (its centreline, bending mask and circle
        are drawn).
    path : path
        Output PNG (written atomically).
    mm_per_px : float, optional
        Shown in the caption.
    title : str, optional
    truth : dict, optional
        Renderer truth (``kappa_per_m``, ``junction_px``) drawn for comparison.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    img = np.asarray(image)
    h, w = img.shape[:2]
    fig = plt.figure(figsize=(11, 11.4), dpi=110)
    gs = fig.add_gridspec(3, 1, height_ratios=[4.2, 0.95, 1.0], hspace=0.22)
    ax = fig.add_subplot(gs[0])
    if img.ndim == 3:
        ax.imshow(img[:, :, ::-1])
    else:
        ax.imshow(img, cmap="gray", vmin=0, vmax=255 if img.dtype == np.uint8 else None)
    pts = m.centreline_px
    bend = m.bending_mask
    if pts is not None and bend is not None:
        ax.plot(
            pts[~bend, 0],
            pts[~bend, 1],
            "-",
            color="#00d5ff",
            lw=1.6,
            label="straight part (not fitted)",
        )
        ax.plot(
            pts[bend, 0], pts[bend, 1], "-", color="#ff8c00", lw=1.6, label="bending part (fitted)"
        )
    if m.circle_px is not None and all(math.isfinite(v) for v in m.circle_px):
        cx, cy, r = m.circle_px
        ax.add_patch(
            Circle((cx, cy), r, fill=False, ls="--", lw=1.1, color="#ff2bd6", label="fitted circle")
        )
        ax.plot([cx], [cy], "+", color="#ff2bd6", ms=10)
    jx, jy = m.junction_px
    ax.plot([jx], [jy], "o", ms=11, mfc="none", mew=2.2, color="#ffe600", label="junction")
    tx, ty = m.tip_px
    ax.plot(
        [tx],
        [ty],
        "x",
        ms=11,
        mew=2.5,
        color="#ff3030",
        label="tip" if m.tip_in_view else "last visible point (tip out of view)",
    )
    if truth is not None and "junction_px" in truth:
        ax.plot(
            [truth["junction_px"][0]],
            [truth["junction_px"][1]],
            "s",
            ms=7,
            mfc="none",
            mew=1.5,
            color="#7CFC00",
            label="true junction",
        )
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    ax.set_xlabel("x (px)")
    ax.set_ylabel("y (px, down)")
    sign = "+" if m.kappa_per_m >= 0 else "-"
    text = (
        f"kappa = {sign}{abs(m.kappa_per_m):.3f} +/- {m.kappa_std_per_m:.3f} 1/m   "
        + (
            f"(R = {m.radius_mm:.1f} mm, turn {m.turn})\n"
            if m.turn != "straight"
            else f"(straight within 2 sigma; R = {m.radius_mm:.3g} mm)\n"
        )
        + f"bend angle {m.bend_angle_deg:.1f} deg over {m.bending_length_mm:.1f} mm, "
        f"junction by {m.junction_source}\n"
        f"{m.n_points} points, rms {m.rms_px:.3f} px, tip heading {m.tip_heading_deg:.1f} deg"
    )
    if mm_per_px:
        text += f", {mm_per_px:.4g} mm/px"
    if truth is not None and "kappa_per_m" in truth:
        text += f"\ntruth: kappa = {truth['kappa_per_m']:.3f} 1/m"
    ax.set_title(title or "bending tip: segmented wire, junction and fitted circle")
    # the value and the legend below the image, so that they never hide the wire
    sub = gs[1].subgridspec(1, 2, width_ratios=[1.55, 1.0], wspace=0.02)
    axt = fig.add_subplot(sub[0])
    axt.axis("off")
    axt.text(
        0.0,
        0.5,
        text,
        transform=axt.transAxes,
        va="center",
        ha="left",
        fontsize=9.5,
        family="monospace",
        bbox=dict(boxstyle="round", fc="white", ec="0.5"),
    )
    axl = fig.add_subplot(sub[1])
    axl.axis("off")
    handles, labels = ax.get_legend_handles_labels()
    axl.legend(handles, labels, loc="center right", fontsize=9, ncol=1, frameon=True)

    ax2 = fig.add_subplot(gs[2])
    if (
        pts is not None
        and bend is not None
        and m.circle_px is not None
        and math.isfinite(m.circle_px[0])
    ):
        bp = pts[bend]
        cx, cy, r = m.circle_px
        res = np.hypot(bp[:, 0] - cx, bp[:, 1] - cy) - r
        s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(bp, axis=0).T))])
        if mm_per_px:
            s = s * mm_per_px
        ax2.plot(s, res, lw=0.8, color="#ff8c00")
        ax2.axhline(0, color="0.3", lw=0.8)
        ax2.set_xlabel("arc length from the junction (" + ("mm" if mm_per_px else "px") + ")")
        ax2.set_ylabel("residual (px)")
        ax2.set_title(
            "distance of the fitted centreline points from the circle (outside +)", fontsize=10
        )
        ax2.grid(alpha=0.3)
    else:
        ax2.axis("off")
    save_figure_atomic(fig, path, bbox_inches="tight")
    plt.close(fig)
