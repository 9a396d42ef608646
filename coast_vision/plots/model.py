"""Figures of the bending-joint model: kappa-X_t curves (the seed's Fig. 5) and fit reports.

They draw results; the numbers come from :mod:`coast_vision.model`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["plot_curves", "plot_fit"]


def _mpl():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _colours(n: int) -> list:
    plt = _mpl()
    cmap = plt.get_cmap("viridis")
    return [cmap(v) for v in np.linspace(0.0, 0.85, max(n, 1))]


def _curve(params: Any, x_b: float, x_d: float, x_t_max: float, n: int = 200):
    from ..model import curvature

    xt = np.linspace(0.0, x_t_max, n)
    return xt, np.asarray(curvature(xt, x_b, x_d, params), dtype=float)


def plot_curves(
    params: Any,
    *,
    x_b_mm: Any,
    x_d_mm: Any,
    out: str | Path,
    data: Any = None,
    kappa_end_per_m: float = 30.0,
    x_t_max_mm: float | None = None,
    title: str | None = None,
) -> Path:
    """Curvature against tendon stroke for each X_b, one panel per X_d (the seed's Fig. 5).

    Parameters
    ----------
    params : ModelParams
    x_b_mm, x_d_mm : sequence of float
        Bending lengths (one curve each) and advancements (one panel each) [mm].
    out : path-like
        PNG (or any matplotlib format by suffix), written atomically.
    data : Measurements, optional
        Measurements overlaid as points, coloured like the curve of the same X_b; points at an
        X_d with no panel are drawn in an extra panel.
    kappa_end_per_m : float, optional
        Each curve runs to the stroke reaching this curvature (unless ``x_t_max_mm``).
    x_t_max_mm : float, optional
        Common stroke range of all curves [mm].
    title : str, optional

    Returns
    -------
    Path
        ``out``.
    """
    from ..io import save_figure_atomic
    from ..model import section_properties, tendon_stroke

    plt = _mpl()
    xbs = [float(v) for v in np.atleast_1d(x_b_mm)]
    xds = [float(v) for v in np.atleast_1d(x_d_mm)]
    if data is not None:
        extra = sorted(set(np.round(data.x_d_mm, 6).tolist()) - set(xds))
        xds = xds + extra
        xbs = sorted(set(xbs) | set(np.round(data.x_b_mm, 6).tolist()))
    cols = dict(zip(xbs, _colours(len(xbs)), strict=True))
    fig, axes = plt.subplots(1, len(xds), figsize=(5.2 * len(xds), 4.4), squeeze=False, sharey=True)
    kmax = section_properties(params).kappa_max_per_m
    for ax, xd in zip(axes[0], xds, strict=True):
        for xb in xbs:
            if x_t_max_mm is not None:
                xmax = x_t_max_mm
            else:
                xmax = tendon_stroke(min(kappa_end_per_m, kmax), xb, xd, params)
                if data is not None:
                    sel = np.isclose(data.x_d_mm, xd) & np.isclose(data.x_b_mm, xb)
                    if np.any(sel):
                        xmax = max(xmax, float(data.x_t_mm[sel].max()) * 1.03)
            xt, k = _curve(params, xb, xd, xmax)
            ax.plot(xt, k, color=cols[xb], lw=2, label=f"$X_b$ = {xb:g} mm")
            if data is not None:
                sel = np.isclose(data.x_d_mm, xd) & np.isclose(data.x_b_mm, xb)
                if np.any(sel):
                    first = not any(h.get_label() == "measured" for h in ax.lines)
                    ax.plot(
                        data.x_t_mm[sel],
                        data.kappa_per_m[sel],
                        "o",
                        ms=4,
                        mfc="none",
                        color=cols[xb],
                        label="measured" if first else "_nolegend_",
                    )
        ax.set_title(f"$X_d$ = {xd:g} mm")
        ax.set_xlabel("tendon stroke $X_t$ [mm]")
        ax.grid(alpha=0.3)
        ax.set_xlim(left=0)
    axes[0][0].set_ylabel(r"curvature $\kappa$ [1/m]")
    axes[0][0].legend(fontsize=8, loc="lower right", title="model (lines)", title_fontsize=8)
    fig.suptitle(
        title
        or (
            f"bending-joint model: $\\eta$ = {params.eta:.5g}, "
            f"$\\mu_{{inn}}$ = {params.mu_inn:.3g}, "
            f"$\\mu_{{poly}}$ = {params.mu_poly:.3g}"
        )
    )
    fig.tight_layout()
    save_figure_atomic(fig, out, dpi=120)
    plt.close(fig)
    return Path(out)


def plot_fit(fit: Any, data: Any, *, out: str | Path) -> Path:
    """Fit report figure: data with the fitted (solid) and initial (dashed) model per X_d, the
    residuals below, and the estimates with standard errors and RMSEs.

    Parameters
    ----------
    fit : ModelFit
    data : Measurements
        The data that were fitted.
    out : path-like
        Written atomically.

    Returns
    -------
    Path
    """
    from ..io import save_figure_atomic

    plt = _mpl()
    xds = sorted(set(np.round(data.x_d_mm, 6).tolist()))
    xbs = sorted(set(np.round(data.x_b_mm, 6).tolist()))
    cols = dict(zip(xbs, _colours(len(xbs)), strict=True))
    ncol = len(xds) + 1
    fig, axes = plt.subplots(
        2, ncol, figsize=(4.8 * ncol, 7.6), squeeze=False, gridspec_kw={"height_ratios": [2.2, 1]}
    )
    rmse = {(g.x_d_mm, g.x_b_mm): g.rmse_fitted_per_m for g in fit.groups}
    for c, xd in enumerate(xds):
        ax, axr = axes[0][c], axes[1][c]
        for xb in xbs:
            sel = np.isclose(data.x_d_mm, xd) & np.isclose(data.x_b_mm, xb)
            if not np.any(sel):
                continue
            xmax = float(data.x_t_mm[sel].max()) * 1.03 or 1e-3
            xt, k = _curve(fit.params, xb, xd, xmax)
            _, k0 = _curve(fit.initial_params, xb, xd, xmax)
            ax.plot(xt, k, color=cols[xb], lw=2)
            ax.plot(xt, k0, color=cols[xb], lw=1, ls="--", alpha=0.7)
            ax.plot(
                data.x_t_mm[sel],
                data.kappa_per_m[sel],
                "o",
                ms=3.5,
                mfc="none",
                color=cols[xb],
                label=f"$X_b$ = {xb:g} mm (RMSE {rmse.get((xd, xb), np.nan):.2f} 1/m)",
            )
            axr.plot(data.x_t_mm[sel], fit.residuals_per_m[sel], "o-", ms=3, lw=0.8, color=cols[xb])
        ax.set_title(f"$X_d$ = {xd:g} mm")
        ax.set_xlabel("tendon stroke $X_t$ [mm]")
        ax.set_ylabel(r"curvature $\kappa$ [1/m]")
        ax.grid(alpha=0.3)
        ax.legend(
            fontsize=7.5,
            loc="lower right",
            title="solid: fitted, dashed: initial",
            title_fontsize=7.5,
        )
        axr.axhline(0.0, color="k", lw=0.8)
        axr.set_xlabel("tendon stroke $X_t$ [mm]")
        axr.set_ylabel(r"model $-$ data [1/m]")
        axr.grid(alpha=0.3)
    # text panel
    ax = axes[0][-1]
    ax.axis("off")
    lines = ["estimate ± standard error", ""]
    for k in fit.free:
        lines.append(f"{k:>10s} = {fit.estimates[k]:.5g} ± {fit.std_errors[k]:.2g}")
    lines += [
        "",
        f"RMSE fitted  {fit.rmse_per_m:.3f} 1/m",
        f"RMSE initial {fit.rmse_initial_per_m:.3f} 1/m",
        f"n = {fit.n_points}, dof = {fit.dof}",
        "",
    ]
    if len(fit.free) > 1:
        lines.append("correlation:")
        for i, k in enumerate(fit.free):
            row = " ".join(f"{v:+.2f}" for v in fit.correlation[i])
            lines.append(f"{k:>10s} {row}")
    ax.text(
        0.0,
        1.0,
        "\n".join(lines),
        va="top",
        ha="left",
        family="monospace",
        fontsize=9,
        transform=ax.transAxes,
    )
    if fit.warnings:
        import textwrap

        wtxt = "\n".join(textwrap.fill("! " + w, 48) for w in fit.warnings)
        ax.text(
            0.0,
            0.02,
            wtxt,
            va="bottom",
            ha="left",
            fontsize=7.5,
            color="firebrick",
            transform=ax.transAxes,
        )
    # group RMSE bars
    axb = axes[1][-1]
    labels = [f"{g.x_d_mm:g}/{g.x_b_mm:g}" for g in fit.groups]
    x = np.arange(len(labels))
    axb.bar(x - 0.2, [g.rmse_initial_per_m for g in fit.groups], 0.4, label="initial", color="0.7")
    axb.bar(
        x + 0.2, [g.rmse_fitted_per_m for g in fit.groups], 0.4, label="fitted", color="tab:blue"
    )
    axb.set_xticks(x, labels, rotation=45, fontsize=7.5)
    axb.set_xlabel("$X_d$ / $X_b$ [mm]")
    axb.set_ylabel("RMSE [1/m]")
    axb.legend(fontsize=8)
    axb.grid(alpha=0.3, axis="y")
    fig.suptitle("bending-joint model fit: curvature residuals (model inverse at measured $X_t$)")
    fig.tight_layout()
    save_figure_atomic(fig, out, dpi=110)
    plt.close(fig)
    return Path(out)
