"""Figure of a batch: a, delta and theta of every frame of every source, with their standard
errors, the frames that failed, the readings whose entry was a guess and the thetas that are
only lower bounds.

One row of panels per series, the frame index on the x axis: a multi-frame file (a static
phantom's run, a sequence of one patient) is a series, and so is a folder of single-frame
files (over their order). Drawn from :class:`~coast_vision.batch.BatchRow` s; it computes
nothing the batch did not: the band is the mean +- std over the series' frames that gave a
result, the error bars the stage's own standard errors. Two groups of points where one would
expect one band (a box that takes in a second vessel in some frames) are what this figure is
for.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..io import save_figure_atomic

__all__ = ["plot_batch", "MAX_SERIES"]

#: Series drawn (one row of panels each); the title says how many more there are.
MAX_SERIES = 8

#: A folder's series of at most this many files has every file's name under its point; a longer
#: one names the files at the ticks the axis picks.
MAX_FILE_TICKS = 16

_PARAMS = (("a_mm", "a_std_mm", "a (mm)"), ("delta_mm", "delta_std_mm", "delta (mm)"),
           ("theta_deg", "theta_std_deg", "theta (deg)"))
_OK = "#1f5fbf"
_FAIL = "#d62728"


def plot_batch(rows: Sequence[Any], dest: str | os.PathLike, *,
               title: str | None = None) -> Path:
    """Plot a, delta and theta against the frame index, one row of panels per series.

    Parameters
    ----------
    rows : sequence of BatchRow
        A batch's rows (:attr:`BatchResult.rows`, or read back from ``results.csv``).
    dest : path-like
        The figure (PNG/SVG/PDF by suffix), written atomically.
    title : str, optional
        The figure's title (default: the number of frames, results and failures).

    Returns
    -------
    Path
        ``dest``.

    Raises
    ------
    ValueError
        No rows.

    Notes
    -----
    Results are filled dots with error bars of +- one standard error (the stage's own); a
    result whose entry was a guess (``BatchRow.entry_guessed``) is a hollow dot, the theta of a
    bend that runs off the view (``BatchRow.bend_cut``: a lower bound) a triangle
    pointing up (hollow too when the entry was a guess); a frame that failed is a
    red cross on the bottom edge of each of its series' panels. The grey band is the mean +-
    std of the series' results, and the panel titles give delta's coefficient of variation.
    A multi-frame source is one series (x: frame index); single-frame files are one series per
    folder (x: their order in the rows, which :func:`~coast_vision.batch.run_batch` writes in
    natural order), with the files' names (stems) on the x axis, every one up to
    :data:`MAX_FILE_TICKS` files. At most :data:`MAX_SERIES` series are drawn.
    """
    from matplotlib.ticker import FuncFormatter, MaxNLocator

    from .model import _mpl

    if not rows:
        raise ValueError("no batch rows to plot")
    plt = _mpl()
    series = _series(rows)
    names = list(series)
    shown = names[:MAX_SERIES]
    fig, axes = plt.subplots(len(shown), 3, figsize=(13, 2.4 * len(shown) + 1.1), squeeze=False,
                             constrained_layout=True)
    for i, key in enumerate(shown):
        pts = series[key]
        ok = [(x, r) for x, r in pts if r.status == "ok"]
        bad = [x for x, r in pts if r.status != "ok"]
        xs = np.array([x for x, _ in ok], float)
        guessed = np.array([r.entry_guessed for _, r in ok], bool)
        cut = np.array([r.bend_cut for _, r in ok], bool)
        for j, (attr, std_attr, label) in enumerate(_PARAMS):
            ax = axes[i, j]
            v = np.array([getattr(r, attr) for _, r in ok], float)
            sd = np.array([getattr(r, std_attr) for _, r in ok], float)
            if v.size > 1:
                m, s = float(v.mean()), float(v.std(ddof=1))
                ax.axhspan(m - s, m + s, color="0.88", zorder=0, label="+- one std of the results")
                ax.axhline(m, color="0.55", lw=1.0, zorder=1, label="their mean")
            if v.size:
                ax.errorbar(xs, v, yerr=np.where(np.isfinite(sd), sd, 0.0), fmt="none",
                            ecolor=_OK, elinewidth=1.0, alpha=0.6, zorder=2)
                # theta of a bend that runs off the view is a lower bound: a triangle
                low = cut if attr == "theta_deg" else np.zeros_like(cut)
                plain, hollow = ~guessed & ~low, guessed & ~low
                if plain.any():
                    ax.plot(xs[plain], v[plain], "o", color=_OK, ms=4, zorder=3,
                            label="result (+- its std)")
                if hollow.any():
                    ax.plot(xs[hollow], v[hollow], "o", mfc="white", mec=_OK, ms=5,
                            zorder=3, label="entry a guess (no start point)")
                for sel, mfc, lab in ((low & ~guessed, _OK, "at least (the bend runs off "
                                                           "the view)"),
                                      (low & guessed, "white", "at least, entry a guess")):
                    if sel.any():
                        ax.plot(xs[sel], v[sel], "^", mfc=mfc, mec=_OK, ms=6, zorder=3,
                                label=lab)
            else:
                ax.set_yticks([])
                ax.text(0.5, 0.5, "no result", transform=ax.transAxes, ha="center",
                        va="center", color=_FAIL)
            if bad:  # just above the axis (on it, the spine cut the crosses in half)
                ax.plot(bad, np.full(len(bad), 0.05), "x", color=_FAIL, ms=6, mew=1.5,
                        transform=ax.get_xaxis_transform(), clip_on=False, zorder=4,
                        label="no result (the stage raised)")
            head = label
            if attr == "delta_mm" and v.size > 1 and v.mean() != 0:
                head += f": CV {100.0 * v.std(ddof=1) / v.mean():.2f} %"
            ax.set_title(head, fontsize=10, loc="left")
            x_all = [x for x, _ in pts]
            ax.set_xlim(min(x_all) - 0.5, max(x_all) + 0.5)
            files = key.endswith(os.sep)
            if files and len(pts) <= MAX_FILE_TICKS:  # every file named under its point
                ax.set_xticks([x for x, _ in pts])
            else:
                ax.xaxis.set_major_locator(MaxNLocator(integer=True))
                if max(x_all) - min(x_all) < 2:
                    ax.set_xticks(sorted(set(x_all)))
            if files:  # the file's name under its tick, not its place in the folder
                names_at = {x: _short(Path(r.source).stem, 14) for x, r in pts}
                ax.xaxis.set_major_formatter(FuncFormatter(
                    lambda x, _pos, n=names_at: n.get(int(round(x)), "")
                    if abs(x - round(x)) < 1e-6 else ""))
                ax.tick_params(axis="x", labelsize=7, labelrotation=35)
                for lab_ in ax.get_xticklabels():
                    lab_.set_horizontalalignment("right")
            if j == 0:
                ax.set_ylabel(_short(key), fontsize=9)
            ax.set_xlabel("file" if files else "frame", fontsize=9)
            ax.grid(True, alpha=0.3)
    handles, labels = [], []
    for ax in axes.ravel():
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    if handles:  # below the panels: above them, a key of six or seven ran under the title
        fig.legend(handles, labels, loc="outside lower center", ncol=min(len(handles), 4),
                   fontsize=8, frameon=False)
    n_ok = sum(r.status == "ok" for r in rows)
    head = title or (f"{len(rows)} frame{'s' if len(rows) != 1 else ''} in {len(names)} "
                     f"series: {n_ok} results, {len(rows) - n_ok} failed")
    if len(names) > len(shown):
        head += f" (first {len(shown)} series shown; {len(names) - len(shown)} more in " \
                "results.csv)"
    fig.suptitle(head, fontsize=11, x=0.01, ha="left")
    save_figure_atomic(fig, dest, dpi=110)  # (at 90 the legend's letters were 8 px)
    plt.close(fig)
    return Path(dest)


def _series(rows: Sequence[Any]) -> dict[str, list[tuple[int, Any]]]:
    """Rows grouped into series, each (x, row) in the rows' order: a multi-frame source (DICOM,
    video) is one series over its frame index; single-frame files (a folder of exported frames)
    are one series per folder, over their order (keys of those end in the path separator)."""
    per_source: dict[str, int] = {}
    for r in rows:
        per_source[r.source] = per_source.get(r.source, 0) + 1
    out: dict[str, list[tuple[int, Any]]] = {}
    for r in rows:
        if per_source[r.source] == 1 and r.frame == 0:
            key = str(Path(r.source).parent) + os.sep
            pts = out.setdefault(key, [])
            pts.append((len(pts), r))
        else:
            out.setdefault(r.source, []).append((int(r.frame), r))
    return out


def _short(source: str, width: int = 28) -> str:
    """A series' label for an axis: its file or folder name, shortened from the left."""
    name = (Path(source).name + os.sep if source.endswith(os.sep) else Path(source).name) \
        or str(source)
    return name if len(name) <= width else "..." + name[-(width - 3):]
