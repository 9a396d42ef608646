"""Figures of the discrepancy workflow: residuals before/after, model against data.

They draw a :class:`~coast_vision.discrepancy.DiscrepancyReport`; they compute nothing.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..io import save_figure_atomic

__all__ = ["plot_residuals", "plot_model_vs_data", "plot_rmse_steps"]

_MARKERS = ("o", "s", "^", "D", "v", "P")


def _colors(values: np.ndarray) -> dict[float, Any]:
    import matplotlib

    cmap = matplotlib.colormaps["viridis"]
    levels = np.unique(values)
    n = max(len(levels) - 1, 1)
    return {float(v): cmap(0.1 + 0.75 * i / n) for i, v in enumerate(levels)}


def _scatter_by_group(ax, rep, y, colors, markers, *, label: bool) -> None:
    for xd, mk in markers.items():
        for xb, col in colors.items():
            for sgn, face in ((1.0, col), (-1.0, "none"), (0.0, col)):
                sel = (rep.x_d_mm == xd) & (rep.x_b_mm == xb) & (rep.direction == sgn)
                if not np.any(sel):
                    continue
                lab = None
                if label and sgn >= 0:
                    lab = f"X_d {xd:g}, X_b {xb:g} mm"
                ax.scatter(
                    rep.x_t_mm[sel],
                    y[sel],
                    s=16,
                    marker=mk,
                    facecolors=face,
                    edgecolors=col,
                    linewidths=0.9,
                    label=lab,
                )


def plot_residuals(rep: Any, path: str | Path, *, title: str | None = None) -> Path:
    """Residuals (measured minus model curvature) against X_t, before and after the workflow.

    Colour: X_b; marker: X_d; filled: pulling, open: releasing. The grey band is +-1 noise level.

    Parameters
    ----------
    rep : DiscrepancyReport
    path : path-like
        PNG (or any matplotlib format by suffix), written atomically.
    title : str, optional

    Returns
    -------
    Path
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colors = _colors(rep.x_b_mm)
    markers = {float(v): _MARKERS[i % len(_MARKERS)] for i, v in enumerate(np.unique(rep.x_d_mm))}
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8), constrained_layout=True)
    after_label = " + ".join(rep.effects_added) if rep.effects_added else "nothing added"
    panels = (
        (
            rep.kappa_per_m - rep.kappa_before_per_m,
            f"before: base {rep.base}",
            rep.rmse_before_per_m,
        ),
        (rep.kappa_per_m - rep.kappa_after_per_m, f"after: {after_label}", rep.rmse_after_per_m),
    )
    for i, (ax, (res, name, rmse)) in enumerate(zip(axes, panels, strict=True)):
        ax.axhspan(
            -rep.noise_per_m,
            rep.noise_per_m,
            color="0.88",
            zorder=0,
            label=f"+-noise {rep.noise_per_m:.2f} 1/m",
        )
        ax.axhline(0.0, color="0.4", lw=0.8)
        _scatter_by_group(ax, rep, res, colors, markers, label=(i == 0))
        ax.set_xlabel("tendon stroke X_t [mm]")
        ax.set_ylabel("measured - model curvature [1/m]")
        ax.set_title(f"{name}\nRMSE {rmse:.2f} 1/m", fontsize=10)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=2, loc="best")
    fig.suptitle(
        title or "Model discrepancy: residuals before and after (filled: pulling, open: releasing)",
        fontsize=11,
    )
    save_figure_atomic(fig, path, dpi=120)
    plt.close(fig)
    return Path(path)


def plot_model_vs_data(rep: Any, path: str | Path, *, title: str | None = None) -> Path:
    """Curvature against stroke per X_d: data, base model (dashed), final model (solid).

    Parameters
    ----------
    rep : DiscrepancyReport
    path : path-like
    title : str, optional

    Returns
    -------
    Path
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colors = _colors(rep.x_b_mm)
    xds = np.unique(rep.x_d_mm)
    ncol = min(len(xds), 3)
    nrow = int(np.ceil(len(xds) / ncol))
    fig, axes = plt.subplots(
        nrow,
        ncol,
        figsize=(6.2 * ncol, 4.8 * nrow),
        squeeze=False,
        constrained_layout=True,
        sharey=True,
    )
    after_label = " + ".join(rep.effects_added) if rep.effects_added else "nothing added"
    for ax, xd in zip(axes.ravel(), xds, strict=False):
        for xb, col in colors.items():
            for sgn, face in ((1.0, col), (-1.0, "none"), (0.0, col)):
                sel = (rep.x_d_mm == xd) & (rep.x_b_mm == xb) & (rep.direction == sgn)
                if np.any(sel):
                    ax.scatter(
                        rep.x_t_mm[sel],
                        rep.kappa_per_m[sel],
                        s=14,
                        facecolors=face,
                        edgecolors=col,
                        linewidths=0.8,
                        label=f"X_b {xb:g} mm" if sgn >= 0 else None,
                    )
        for c in rep.curves:
            if c.x_d_mm != xd:
                continue
            col = colors[c.x_b_mm]
            ls_after = "-" if c.direction >= 0 else (0, (4, 1.5))
            ax.plot(c.x_t_mm, c.kappa_before_per_m, color=col, lw=1.0, ls=":", alpha=0.9)
            ax.plot(c.x_t_mm, c.kappa_after_per_m, color=col, lw=1.6, ls=ls_after)
        ax.set_title(f"X_d = {xd:g} mm", fontsize=10)
        ax.set_xlabel("tendon stroke X_t [mm]")
        ax.set_ylabel("curvature [1/m]")
        ax.grid(alpha=0.3)
        ymax = float(np.max(rep.kappa_per_m)) * 1.15 + 1.0
        ax.set_ylim(min(0.0, float(np.min(rep.kappa_per_m)) - 0.5), ymax)
    for ax in axes.ravel()[len(xds) :]:
        ax.axis("off")
    ax0 = axes.ravel()[0]
    ax0.plot([], [], color="0.3", ls=":", label=f"base {rep.base}")
    ax0.plot([], [], color="0.3", ls="-", label=f"after: {after_label}")
    if np.any(rep.direction < 0):
        ax0.plot([], [], color="0.3", ls=(0, (4, 1.5)), label="after, releasing")
    ax0.legend(fontsize=8, loc="upper left")
    fig.suptitle(
        title
        or f"Model against data (markers: filled pulling, open releasing); RMSE "
        f"{rep.rmse_before_per_m:.2f} -> {rep.rmse_after_per_m:.2f} 1/m",
        fontsize=11,
    )
    save_figure_atomic(fig, path, dpi=120)
    plt.close(fig)
    return Path(path)


def plot_rmse_steps(rep: Any, path: str | Path, *, title: str | None = None) -> Path:
    """RMSE per (X_d, X_b) group after each step, with the noise level (the seed's Table II).

    Parameters
    ----------
    rep : DiscrepancyReport
    path : path-like
    title : str, optional

    Returns
    -------
    Path
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stages = rep.stage_names
    fig, ax = plt.subplots(figsize=(7.5, 4.5), constrained_layout=True)
    x = np.arange(len(stages))
    colors = _colors(np.array([g.x_b_mm for g in rep.groups]))
    xds = sorted({g.x_d_mm for g in rep.groups})
    for g in rep.groups:
        ls = "-" if g.x_d_mm == xds[0] else "--"
        ax.plot(
            x,
            g.rmse_per_m,
            marker="o",
            ls=ls,
            color=colors[g.x_b_mm],
            label=f"X_d {g.x_d_mm:g}, X_b {g.x_b_mm:g}",
        )
    ax.axhline(rep.noise_per_m, color="k", lw=1, ls=":", label=f"noise {rep.noise_per_m:.2f} 1/m")
    ax.set_yscale("log")
    ax.set_xticks(x, stages, rotation=15)
    ax.set_ylabel("curvature RMSE [1/m]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, ncol=2)
    ax.set_title(title or "RMSE per (X_d, X_b) group after each added effect", fontsize=10)
    save_figure_atomic(fig, path, dpi=120)
    plt.close(fig)
    return Path(path)
