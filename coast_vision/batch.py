"""Batch path extraction: every frame of every source, on a local process pool or a Dask cluster.

:func:`run_batch` expands the sources into tasks (a folder into its files in natural order, a
multi-frame file into chunks of frames), runs :func:`process_task` on each (read the frame with
:func:`coast_vision.frames.read_frames`, :func:`coast_vision.walls.extract_path`, write the
overlay), and writes into the output folder

* ``results.csv`` - one row per frame: source, frame, a_mm, delta_mm, theta_deg, their standard
  errors, turn, bend_cut and entry_guessed (true/false: theta only a lower bound; the entry a
  guess), mm_per_px, mm_per_px_source ("user" for ``--mm-per-px``, else the file's
  tag, or "none") and file_mm_per_px (the file's own spacing, which ``--mm-per-px`` may have
  overridden), blur_px and vessel_fraction (the blur and the outer-wall test's
  vessel fraction the walls were read with: the settings', unless the edges were too soft or
  the walls too faint, see ``soft_edge_blur_px`` and ``faint_vessel_fraction`` of
  :class:`coast_vision.walls.WallSettings`), downsample (1, or 2, 4: the walls could only be
  read at that fraction of the frame's resolution, ``coarser_levels``), status ("ok" or
  "error"), message, overlay;
* ``overlays/`` - one PNG per frame (the path drawn on it, or the reason it failed with what the
  stage had found: edges, outer-wall points, the walls chosen, their arcs);
* ``summary.json`` - per source as given (a folder of single-frame files is one source, as a
  multi-frame file is): count, failures, mean and std of a, delta and theta (and the
  coefficient of variation of delta), plus the settings used;
* ``summary.png`` - with ``plot=True``: a, delta and theta of every frame against its index, one
  row of panels per multi-frame file or folder (:func:`coast_vision.plots.batch.plot_batch`).

:func:`read_results` reads a ``results.csv`` back into rows (to plot or compare batches later).

A frame that fails is a row with status "error" and the message of the error, and so is a file
that cannot be read (corrupt, no decoder: one row; a truncated multi-frame file: its readable
frames, then one row for the first frame missing); the batch goes on. A row with
status "ok" carries a message only when its reading carries a warning
(:func:`coast_vision.walls.estimate_notes`, joined by "; "): its entry is a guess (no start
point and the vessel runs out of the view past the bend;
:attr:`~coast_vision.walls.PathEstimate.entry_guessed`) or its bend runs off the view, so that
theta is a lower bound (:attr:`~coast_vision.walls.PathEstimate.bend_cut`); ``summary.json``
counts those rows per source (``entry_guessed``, ``bend_cut``).

Everything is written into a temporary folder beside the output folder, which then replaces
it, so a re-run into the same folder never leaves a mix of old and new results (an existing
folder is replaced only if it is empty or holds a previous batch's results). Ctrl-C and SIGTERM
remove the temporary folder; one that a batch killed outright left (SIGKILL, a shut-down
machine) is removed by the next batch into the same folder (:func:`stale_work_folders`).

``workers`` > 1 uses a local :class:`concurrent.futures.ProcessPoolExecutor`; ``scheduler``
(an address such as ``tcp://host:8786``, or a :class:`distributed.Client`) runs the same tasks on
a Dask distributed cluster (the optional extra ``pip install "coast-vision[dask]"``).
"""

from __future__ import annotations

import collections
import csv
import errno
import io
import math
import os
import re
import shutil
import tempfile
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from .errors import CoastError, FrameReadError, OutputWriteError
from .io import write_json_atomic, write_text_atomic

__all__ = ["BatchRow", "BatchResult", "Task", "expand_sources", "process_task", "process_tasks",
           "run_batch", "COLUMNS"]

#: Columns of ``results.csv``, in order.
COLUMNS = ("source", "frame", "a_mm", "delta_mm", "theta_deg", "a_std_mm", "delta_std_mm",
           "theta_std_deg", "turn", "bend_cut", "entry_guessed", "mm_per_px", "mm_per_px_source",
           "file_mm_per_px", "blur_px", "vessel_fraction", "downsample", "status", "message",
           "overlay")

#: Columns :func:`read_results` does without (results written before they were added).
_OPTIONAL_COLUMNS = ("blur_px", "vessel_fraction", "mm_per_px_source", "file_mm_per_px",
                     "bend_cut", "entry_guessed", "downsample")


@dataclass(frozen=True)
class BatchRow:
    """One frame's outcome (a row of ``results.csv``); NaN parameters when status is "error".

    ``mm_per_px`` is the spacing the frame was read at; ``mm_per_px_source`` where it came from
    ("user" for ``--mm-per-px``, else the file's tag as :data:`coast_vision.frames.SPACING_SOURCES`
    names it, "none"; empty when the file could not be read); ``file_mm_per_px`` the file's own
    spacing (NaN when it has none), which a ``--mm-per-px`` may have overridden
    (:attr:`spacing_overridden`). ``bend_cut``: theta is a lower bound (the bend runs off the
    view); ``entry_guessed``: which end the wire comes in at is a guess (no start given); both
    are also said in the message (:func:`~coast_vision.walls.estimate_notes`).
    """

    source: str
    frame: int
    a_mm: float
    delta_mm: float
    theta_deg: float
    a_std_mm: float
    delta_std_mm: float
    theta_std_deg: float
    turn: str
    mm_per_px: float
    status: str
    message: str
    overlay: str
    blur_px: float = math.nan  # the Gaussian sigma the frame was read at (NaN: not read)
    vessel_fraction: float = math.nan  # the outer-wall test's vessel fraction (NaN: not read)
    mm_per_px_source: str = ""
    file_mm_per_px: float = math.nan
    bend_cut: bool = False
    entry_guessed: bool = False
    downsample: float = math.nan  # 1: at the frame's resolution, 2: at half, ... (NaN: not read)
    #: what reading the file warned of (a detector spacing, non-square pixels; also at the end
    #: of ``message``); not a column of results.csv (``summary.json`` lists them per source)
    warnings: tuple[str, ...] = ()

    @property
    def spacing_overridden(self) -> bool:
        """A ``--mm-per-px`` replaced the file's own spacing, which differs from it by more
        than 1 %."""
        return self.mm_per_px_source == "user" and _overrides(self.mm_per_px,
                                                              self.file_mm_per_px)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class Task:
    """Frames ``frames`` of one file ``source`` (``None`` = all), with their overlay names;
    ``label`` is the rows' source, ``series`` the source as given (a folder for its files),
    which ``summary.json`` summarises over (empty: the label)."""

    source: str
    frames: tuple[int, ...] | None
    overlay_names: tuple[str, ...] | None
    label: str
    series: str = ""
    #: the overlay names' stem for frames not in ``overlay_names`` (``frames`` None); empty:
    #: the file's stem
    overlay_base: str = ""


@dataclass(frozen=True)
class BatchResult:
    """What :func:`run_batch` wrote: the rows, the per-source summary, the folder, the time."""

    rows: tuple[BatchRow, ...]
    summary: dict[str, Any]
    out_dir: Path
    elapsed_s: float
    #: work folders a killed batch into the same folder had left, removed by this run
    #: (:func:`stale_work_folders`)
    removed_stale: tuple[Path, ...] = ()

    @property
    def n_ok(self) -> int:
        return sum(r.status == "ok" for r in self.rows)

    @property
    def n_error(self) -> int:
        return sum(r.status != "ok" for r in self.rows)

    def to_dict(self) -> dict[str, Any]:
        return {"out_dir": str(self.out_dir), "frames": len(self.rows), "ok": self.n_ok,
                "errors": self.n_error, "elapsed_s": self.elapsed_s,
                "removed_stale": [str(p) for p in self.removed_stale], "summary": self.summary}


# --------------------------------------------------------------------------------------------
# tasks


def _natural_key(name: str):
    from .frames import natural_key

    return natural_key(name)


def expand_sources(sources: Sequence[str | os.PathLike], *, chunk_frames: int = 4
                   ) -> tuple[list[Task], list[str]]:
    """Tasks for every frame of every source.

    Parameters
    ----------
    sources : sequence of path-like
        Files (image, DICOM, video) and folders of them.
    chunk_frames : int
        A multi-frame file is split into tasks of at most this many frames.

    Returns
    -------
    tasks : list of Task
    skipped : list of str
        What was left out, with the reason: files in folders that are not frames (by their
        suffix, as the readers take them, or by their content when the suffix is not one of
        theirs), folders inside a folder given (not searched: give them as sources), and a file
        given twice (read once). A folder's videos are read, each a multi-frame file.

    A file whose frames cannot be counted (corrupt, truncated, no decoder) is one task of all
    its frames: :func:`process_task` reads what it can and turns the first frame it cannot read
    (frame 0 of a file that does not open) into an error row with the reason; the batch goes
    on. Overlay names are unique over the whole batch (``a_f0000.png``, then ``a-1_f0000.png``
    for the next file with the stem ``a``, skipping names another file's stem already takes).

    Raises
    ------
    FrameReadError
        A source that does not exist (a typo in a name is better said before any work).
    """
    from .frames import _TIFF_SUFFIXES, IMAGE_SUFFIXES, QUIET_SPACING, _file_kind, probe

    single = IMAGE_SUFFIXES - _TIFF_SUFFIXES  # one frame a file (a TIFF can hold pages)
    files: list[tuple[Path, str]] = []  # (path, the source given: a folder for its files)
    skipped: list[str] = []
    seen: set[Path] = set()

    def add(path: Path, series: str) -> None:
        key = path.resolve()
        if key in seen:
            skipped.append(f"{path}: given twice; read once")
            return
        seen.add(key)
        files.append((path, series))

    for src in sources:
        p = Path(src)
        if p.is_dir():
            entries = sorted((e for e in p.iterdir() if not e.name.startswith(".")),
                             key=lambda e: _natural_key(e.name))
            for e in entries:
                if e.is_dir():
                    skipped.append(f"{e}: a folder inside {p}, not searched; give it as a "
                                   "source to include it")
                elif not e.is_file():
                    continue
                elif _file_kind(e) in ("image", "dicom", "video"):
                    # what the readers take, by suffix or, without a known one, by content
                    # (a DICOM without a suffix); it was a list of its own here, in which a
                    # README without a suffix was a frame that failed and a .jpe none
                    add(e, str(p))
                else:
                    skipped.append(f"{e}: not an image, DICOM or video file")
        elif p.exists():
            add(p, str(p))
        else:
            raise FrameReadError(f"{p}: no such file or folder")
    tasks: list[Task] = []
    used: set[str] = set()  # overlay stems taken (a.png and a.tif; a-1.png after them)
    for path, series in files:
        label = str(path)
        if path.suffix.lower() in single:
            n = 1
        else:
            token = QUIET_SPACING.set(True)  # (its spacing: the task's rows say it)
            try:
                n = probe(path).frames
            except CoastError:  # read in its task as far as it goes; its rows then say why
                n = None
            finally:
                QUIET_SPACING.reset(token)
        stem = path.stem or path.name
        base, k = stem, 0
        while base in used:
            k += 1
            base = f"{stem}-{k}"
        used.add(base)
        if n is None:  # a video that does not say how long it is, or a file that did not open
            tasks.append(Task(str(path), None, None, label, series, base))
            continue
        if n == 1:
            tasks.append(Task(str(path), (0,), (f"{base}_f0000.png",), label, series))
            continue
        for i0 in range(0, n, max(1, chunk_frames)):
            idx = tuple(range(i0, min(n, i0 + chunk_frames)))
            tasks.append(Task(str(path), idx, tuple(f"{base}_f{i:04d}.png" for i in idx),
                              label, series))
    return tasks, skipped


# --------------------------------------------------------------------------------------------
# the work


#: The OSErrors of writing the output that the batch says as an OutputWriteError (what to
#: do is the same: room, or another --out): a full disk, a file-size limit, a quota, a
#: read-only file system, no permission, an I/O error.
_WRITE_ERRNOS = frozenset({errno.ENOSPC, errno.EFBIG, errno.EDQUOT, errno.EROFS, errno.EACCES,
                           errno.EPERM, errno.EIO})


def _nan_row(source: str, frame: int, mm: float | None, message: str, overlay: str,
             spacing: tuple[str, float] = ("", math.nan)) -> BatchRow:
    nan = math.nan
    # one line (pydicom's messages can hold several: the progress line and a CSV cell broke)
    message = " ".join(message.split())
    return BatchRow(source, frame, nan, nan, nan, nan, nan, nan, "", mm if mm else nan, "error",
                    message, overlay, mm_per_px_source=spacing[0], file_mm_per_px=spacing[1])


#: Overlay formats of ``coast batch``. PNG at zlib level 1 without row filters (see
#: :func:`_overlay_params`), on a frame of :data:`OVERLAY_LEVELS` gray levels. JPEG (quality
#: 92) encodes about 5x faster and is half the size (0.30 against 1.57 ms, 23 against 42 kB
#: for ten overlays of 1024 px frames), at the price of faint ringing around the drawn lines.
OVERLAY_FORMATS = ("png", "jpg")


#: Gray levels of the dimmed frame in the batch's overlays (the drawing keeps its colours; the
#: measurements in :func:`_overlay_params` are of overlays with all 256).
#: 64 instead of 256: on the 320 px quick looks no difference shows (the dimmed frame's levels
#: 0-191 in steps of 4, at most 2 levels off), and their PNG encodes a third faster (ten
#: overlays of 1024 px frames 2.19 -> 1.52 ms, 65 -> 42 kB; 32 levels, 1.14 ms, showed
#: contours in a smooth background). ``coast walls --overlay`` and ``coast run`` keep all 256.
OVERLAY_LEVELS = 64


def _overrides(given: float | None, own: float | None) -> bool:
    """A given spacing that replaces a file's own, different one (by more than 1 %)."""
    return bool(given and own and math.isfinite(given) and math.isfinite(own)
                and abs(given / own - 1.0) > 0.01)


def _overlay_params(suffix: str) -> list[int] | None:
    """OpenCV encoder flags of a batch overlay file.

    PNG: zlib level 1 and no row filter. On the 320 px overlays (a dimmed gray frame with a few
    coloured lines) that encodes faster and smaller than OpenCV's default (level 1 with the Sub
    filter): ten overlays of 1024 px frames 2.29 ms and 70 kB against 2.49 ms and 107 kB, of
    640 px frames 2.83 ms and 77 kB against 3.15 ms and 121 kB (OpenCV 5.1, medians). An older
    OpenCV without the filter flag (``cv2.IMWRITE_PNG_FILTER``) keeps its default.
    """
    import cv2

    if suffix == ".jpg":
        return [cv2.IMWRITE_JPEG_QUALITY, 92]
    flag = getattr(cv2, "IMWRITE_PNG_FILTER", None)
    if flag is None:
        return None
    return [cv2.IMWRITE_PNG_COMPRESSION, 1, flag, cv2.IMWRITE_PNG_FILTER_NONE]


def _write_overlay(path: Path, image: np.ndarray) -> None:
    """An overlay file (format by suffix, see :data:`OVERLAY_FORMATS`): atomic rename but no
    fsync (an overlay is cheap to make again, and hundreds of fsyncs cost more than the wall
    stage)."""
    from .io import write_image_atomic

    write_image_atomic(path, image, params=_overlay_params(path.suffix), fsync=False)


def _overlay_view(shape: tuple[int, ...], roi, min_px: int, max_px: int
                  ) -> tuple[tuple[int, int, int, int] | None, int]:
    """What a batch overlay shows and its least width: with an ROI, the ROI and a margin
    (:func:`~coast_vision.plots.walls.zoom_box`, as ``coast walls --overlay`` shows it),
    scaled up by the whole factor that brings it nearest ``max_px`` (0: the frame's width; on
    the whole frame a
    130 px ROI of a 512 px frame was 80 px of a 320 px overlay, its top under the reason's
    text; at its own 170 px the text and legend covered half of it); without one (or one off
    the frame), the frame and ``min_px``."""
    if roi is None:
        return None, min_px
    from .plots.walls import zoom_box

    h, w = shape[:2]
    x0, y0, x1, y1 = (int(round(v)) for v in roi)
    x0, y0, x1, y1 = max(0, x0), max(0, y0), min(w, x1), min(h, y1)
    if x1 - x0 < 2 or y1 - y0 < 2:
        return None, min_px
    zoom = zoom_box((x0, y0, x1, y1), shape)
    wz = zoom[2] - zoom[0]
    width = max_px or w  # the width the frame itself would be drawn at
    fit = max(1, round(width / wz)) * wz if wz < width else 0
    return zoom, max(min_px, fit)


def process_tasks(tasks: Sequence[Task], config: dict[str, Any]) -> list[list[BatchRow]]:
    """:func:`process_task` on several tasks in one call (one round trip to a worker)."""
    return [process_task(t, config) for t in tasks]


def process_task(task: Task, config: dict[str, Any]) -> list[BatchRow]:
    """Run the wall stage on the frames of one task (this runs inside a worker).

    Parameters
    ----------
    task : Task
    config : dict
        ``mm_per_px`` (float or None), ``settings`` (a WallSettings mapping), ``start_px``,
        ``roi``, ``overlay_dir`` (str or None: no overlays), ``overlay_min_px``,
        ``overlay_max_px`` (see :func:`run_batch`), ``cv2_threads`` (default 1).

    Returns
    -------
    list of BatchRow
        One per frame; failures are rows with status "error".
    """
    import cv2

    from .plots.walls import render_failure, render_overlay
    from .settings import settings_from_mapping
    from .walls import WallSettings, estimate_notes, extract_path

    cv2.setNumThreads(int(config.get("cv2_threads", 1)))
    settings = settings_from_mapping(WallSettings, config.get("settings") or {})
    out_dir = config.get("overlay_dir")
    max_px = int(config.get("overlay_max_px", 0))
    rows: list[BatchRow] = []
    names = dict(zip(task.frames or (), task.overlay_names or (), strict=False))
    suffix = "." + str(config.get("overlay_format", "png"))
    # read with the file's own spacing, so that a --mm-per-px that overrides a different one
    # can be said on the row (a folder of PNGs with a DICOM among them)
    given = config.get("mm_per_px")

    def one(fr) -> None:
        """The row (and the overlay) of one frame read."""
        stem = task.overlay_base or Path(task.source).stem
        name = str(Path(names.get(fr.index, f"{stem}_f{fr.index:04d}.png"))
                   .with_suffix(suffix))
        ov = f"overlays/{name}" if out_dir else ""
        title = f"{Path(fr.source).name} #{fr.index}"
        own = fr.mm_per_px
        mm = given or own
        spacing = ("user" if given else fr.mm_per_px_source, own if own else math.nan)
        override = (f"--mm-per-px {given:g} overrides the file's {own:g} mm/px (its "
                    f"{fr.mm_per_px_source})" if _overrides(given, own) else "")
        zoom, min_px = _overlay_view(fr.image.shape, config.get("roi"),
                                     int(config.get("overlay_min_px", 0)), max_px)
        try:
            if not mm:
                raise CoastError(f"{fr.source}: no pixel spacing in the file; give "
                                 "--mm-per-px")
            est = extract_path(fr.image, mm_per_px=mm, start_px=config.get("start_px"),
                               roi=config.get("roi"), settings=settings)
        except (CoastError, ValueError) as exc:
            rows.append(_nan_row(task.label, fr.index, mm,
                                 "; ".join(m for m in (str(exc), override) if m), ov,
                                 spacing))
            if out_dir:
                _write_overlay(Path(out_dir) / name,
                               render_failure(fr.image, str(exc), title=title,
                                              seen=getattr(exc, "seen", None),
                                              min_size_px=min_px, max_size_px=max_px,
                                              levels=OVERLAY_LEVELS, zoom_px=zoom))
            return
        rows.append(BatchRow(task.label, fr.index, est.a_mm, est.delta_mm, est.theta_deg,
                             est.a_std_mm, est.delta_std_mm, est.theta_std_deg, est.turn,
                             mm, "ok", "; ".join(n for n in (*estimate_notes(est),
                                                             override) if n), ov,
                             est.blur_sigma_px, est.vessel_fraction, *spacing,
                             bend_cut=est.bend_cut, entry_guessed=est.entry_guessed,
                             downsample=float(est.downsample)))
        if out_dir:
            img = render_overlay(fr.image, est, title=title, min_size_px=min_px,
                                 max_size_px=max_px, levels=OVERLAY_LEVELS, zoom_px=zoom)
            _write_overlay(Path(out_dir) / name, img)

    # what reading the file warns of (a detector spacing, non-square pixels) goes on its rows:
    # the frames carry it (Frame.warnings). (It went to the worker's stderr as a raw Python
    # warning with a source line, once a task; capturing the warnings themselves is not safe
    # in a Dask worker's threads, where one task's landed in another's rows)
    said: dict[str, None] = {}

    def one_said(fr) -> None:
        said.update(dict.fromkeys(getattr(fr, "warnings", ())))
        one(fr)

    from .frames import QUIET_SPACING

    token = QUIET_SPACING.set(True)  # (the rows carry the reader's spacing warnings)
    try:
        _read_task(task, config, rows, one_said)
    finally:
        QUIET_SPACING.reset(token)
    if said:
        rows = [replace(r, message="; ".join(m for m in (r.message, *said) if m),
                        warnings=tuple(said)) for r in rows]
    return rows


def _read_task(task: Task, config: dict[str, Any], rows: list[BatchRow], one) -> None:
    """Read the frames of ``task`` and hand each to ``one``; a frame that cannot be read is a
    row in ``rows`` that says why, and the frames after it are read (the reader yields its
    error in its place: ``read_frames(on_error="yield")``). A source that cannot be opened is
    a row for each of the task's frames (one, at frame 0, when they are not known), and so are
    the task's frames after an error that ended the source (a video cut short: it cannot skip
    to the frames after one it cannot read)."""
    from .frames import read_frames

    mm = config.get("mm_per_px")
    try:
        items = read_frames(task.source, frames=task.frames, on_error="yield")
    except CoastError as exc:
        for i in task.frames or [0]:
            rows.append(_nan_row(task.label, i, mm, str(exc), ""))
        return
    error, done = None, set()
    for item in items:  # (read_frames gives each error the index of its frame)
        if isinstance(item, CoastError):
            rows.append(_nan_row(task.label, item.index, mm, str(item), ""))
            error = str(item)
        else:
            one(item)  # (its errors are not the file's: a full disk ends the batch)
        done.add(item.index)
    if error is not None:
        for i in task.frames or ():
            if i not in done:
                rows.append(_nan_row(task.label, i, mm, error, ""))


# --------------------------------------------------------------------------------------------
# summary and output


def _summary(rows: Iterable[BatchRow], series: Iterable[str] | None = None) -> dict[str, Any]:
    """Per source: ``series`` (one key per row; default each row's source) groups the rows, so
    that a folder of single-frame files is one source, as a multi-frame file is."""

    rows = list(rows)
    keys = list(series) if series is not None else [r.source for r in rows]
    by: dict[str, list[BatchRow]] = {}
    for k, r in zip(keys, rows, strict=True):
        by.setdefault(k, []).append(r)
    out = {}
    for src, rs in by.items():
        ok = [r for r in rs if r.status == "ok"]
        d: dict[str, Any] = {"count": len(rs), "failures": len(rs) - len(ok)}
        for key in ("a_mm", "delta_mm", "theta_deg"):
            v = np.array([getattr(r, key) for r in ok], float)
            d[f"{key}_mean"] = float(v.mean()) if v.size else None
            # the spread between frames; undefined (None) for fewer than two results
            d[f"{key}_std"] = float(v.std(ddof=1)) if v.size > 1 else None
        if len(ok) > 1 and d["delta_mm_mean"]:
            d["delta_cv_percent"] = 100.0 * d["delta_mm_std"] / d["delta_mm_mean"]
        turns = sorted({r.turn for r in ok})
        d["turns"] = turns
        # the errors' messages, the most frequent first (then alphabetical), at most five
        errs = collections.Counter(r.message for r in rs if r.status != "ok")
        d["messages"] = [m for m, _ in sorted(errs.items(), key=lambda kv: (-kv[1], kv[0]))][:5]
        d["entry_guessed"] = sum(1 for r in ok if r.entry_guessed)
        d["bend_cut"] = sum(1 for r in ok if r.bend_cut)
        # what reading the files warned of (a detector spacing, ...), each once, in order
        d["warnings"] = list(dict.fromkeys(w for r in rs for w in r.warnings))
        # how many frames each blur read (more than one key: some had soft wall edges)
        blurs = sorted({r.blur_px for r in ok if math.isfinite(r.blur_px)})
        d["blur_px"] = {f"{b:g}": sum(1 for r in ok if r.blur_px == b) for b in blurs}
        # and how many frames only a coarser reading read (soft walls many pixels wide)
        d["coarser"] = sum(1 for r in ok if r.downsample > 1)
        out[src] = d
    return out


def _csv_text(rows: Sequence[BatchRow]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    for r in rows:
        vals = []
        for c in COLUMNS:
            v = getattr(r, c)
            if isinstance(v, bool):
                v = "true" if v else "false"
            elif isinstance(v, float):
                v = "" if not math.isfinite(v) else f"{v:.6g}"
            vals.append(v)
        w.writerow(vals)
    return buf.getvalue()


def read_results(path: str | os.PathLike) -> tuple[BatchRow, ...]:
    """The rows of a batch's ``results.csv`` (or of the batch folder holding it).

    Parameters
    ----------
    path : path-like
        ``results.csv`` or the folder :func:`run_batch` wrote.

    Returns
    -------
    tuple of BatchRow
        In the file's order; empty numbers read as NaN.

    Raises
    ------
    CoastError
        No such file, or a file whose header is not a batch's (it names the columns missing).
    """
    from .walls import BEND_CUT_NOTE, ENTRY_GUESSED_NOTE

    p = Path(path)
    if p.is_dir():
        p = p / "results.csv"
    if not p.is_file():
        raise CoastError(f"{p}: no such file; give a batch folder or its results.csv")
    with p.open(newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        have = set(reader.fieldnames or ())
        missing = [c for c in COLUMNS if c not in have and c not in _OPTIONAL_COLUMNS]
        if missing:
            raise CoastError(f"{p}: not a batch's results.csv (no column {', '.join(missing)})")
        # each column back to its BatchRow field's type (an empty number is NaN, as written)
        kinds = {f.name: f.type for f in fields(BatchRow)}
        rows = []
        for i, rec in enumerate(reader, start=2):
            try:
                kw = {c: _parse_cell(rec[c], kinds[c]) for c in COLUMNS if c in have}
                # a file from before the flag columns: the flags from the notes in the message
                for flag, note in (("bend_cut", BEND_CUT_NOTE),
                                   ("entry_guessed", ENTRY_GUESSED_NOTE)):
                    if flag not in have:
                        kw[flag] = note in kw.get("message", "")
                rows.append(BatchRow(**kw))
            except ValueError as exc:
                raise CoastError(f"{p}, line {i}: {exc}") from None
    return tuple(rows)


def _parse_cell(text: str, kind: str) -> Any:
    """A results.csv cell back to its BatchRow field's type (``kind``: the annotation)."""
    if kind == "int":
        return int(text)
    if kind == "float":
        return float(text) if text != "" else math.nan
    if kind == "bool":
        if text.lower() not in ("true", "false"):
            raise ValueError(f"{text!r} is not true or false")
        return text.lower() == "true"
    return text


#: what a batch's folder holds; a folder with anything else is not replaced
BATCH_ENTRIES = frozenset({"results.csv", "summary.json", "summary.png", "overlays"})


def _is_batch_folder(out_dir: Path) -> str | None:
    """None if ``out_dir`` holds only what a batch writes (its results.csv starting with this
    module's columns, its summary.json, overlays/ of files), else what does not fit."""
    names = {p.name for p in out_dir.iterdir()}
    foreign = sorted(names - BATCH_ENTRIES)
    if foreign:
        more = f" and {len(foreign) - 3} more" if len(foreign) > 3 else ""
        return f"it holds {', '.join(foreign[:3])}{more}, which a batch does not write"
    if not {"results.csv", "summary.json"} <= names:
        return "it lacks a batch's results.csv and summary.json"
    try:
        with open(out_dir / "results.csv", encoding="utf-8") as f:
            head = f.readline().strip().split(",")
    except (OSError, UnicodeDecodeError):
        head = []
    if head[:2] != list(COLUMNS[:2]):
        return "its results.csv is not a batch's (another header)"
    ov = out_dir / "overlays"
    if ov.exists() and (not ov.is_dir() or any(e.is_dir() for e in ov.iterdir())):
        return "its overlays/ is not a batch's (a file, or it holds folders)"
    return None


def _host() -> str:
    """This machine's name as the work folders carry it (no dots or dashes: the name parses)."""
    import socket

    return re.sub(r"[^A-Za-z0-9_]", "_", socket.gethostname()) or "host"


def _work_prefix(out_dir: Path) -> str:
    """The name prefix of a batch's work folders beside ``out_dir`` (the temporary folder it
    writes into, ``.tmp``, and the previous results it swaps out, ``.old``):
    ``.<out>.<host>-<pid>.``, so that a later run can tell a killed batch's folders from a
    running one's (:func:`stale_work_folders`)."""
    return f".{out_dir.name}.{_host()}-{os.getpid()}."


def _pid_alive(pid: int) -> bool:
    """Whether a process ``pid`` exists on this machine (POSIX; signal 0 only checks)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):  # it exists (another user's), or cannot be told
        return True
    return True


def stale_work_folders(out_dir: str | os.PathLike) -> list[Path]:
    """The work folders beside ``out_dir`` that a killed batch left behind.

    A batch writes into ``.<out>.<host>-<pid>.<random>.tmp`` beside ``out_dir`` and swaps the
    previous results out to a ``.old`` folder of the same form; Ctrl-C and SIGTERM remove
    them, but a batch killed outright (SIGKILL, a machine shut down, the out-of-memory killer)
    cannot, and its folder of overlays stayed, hidden, for good. A folder is stale when it was
    made on this machine by a process that no longer runs. A running batch's folders, another
    machine's (a shared file system) and anything else are not. Never any on Windows (no
    harmless way to ask whether a process runs).

    Returns
    -------
    list of Path
        In name order.
    """
    if os.name == "nt":
        return []
    out = Path(out_dir).resolve()
    pat = re.compile(r"\." + re.escape(out.name) + r"\.(?P<host>[A-Za-z0-9_]+)-(?P<pid>\d+)\."
                     r"[A-Za-z0-9_]+\.(?:tmp|old)")
    found = []
    try:
        entries = sorted(out.parent.iterdir())
    except OSError:
        return []
    for e in entries:
        m = pat.fullmatch(e.name)
        if m is None or m["host"] != _host() or not e.is_dir() or e.is_symlink():
            continue
        pid = int(m["pid"])
        if pid != os.getpid() and not _pid_alive(pid):
            found.append(e)
    return found


def _prepare_out(out_dir: Path, sources: Sequence[str | os.PathLike] = ()) -> Path:
    """A new temporary folder beside ``out_dir``, after checking that ``out_dir`` may be
    replaced: it does not exist, is empty, or holds only a previous batch's files; and no
    source lies in it (replacing it would delete them)."""
    out_dir = out_dir.resolve()
    for src in sources:
        sp = Path(src).resolve()
        if sp == out_dir or out_dir in sp.parents:
            raise CoastError(f"--out {out_dir} holds the source {src}; the batch replaces its "
                             "folder as a whole, which would delete the frames: choose a folder "
                             "outside the sources")
    if out_dir.exists():
        if not out_dir.is_dir():
            raise CoastError(f"--out {out_dir} is a file; give a folder")
        if any(out_dir.iterdir()):
            why = _is_batch_folder(out_dir)
            if why is not None:
                raise CoastError(f"--out {out_dir} exists and is not a batch's folder ({why}); "
                                 "refusing to replace it: choose another folder or empty it")
    bad = next((q for q in [out_dir.parent, *out_dir.parent.parents]
                if q.exists() and not q.is_dir()), None)
    if bad is not None:
        raise CoastError(f"--out {out_dir}: {bad} is a file, not a folder; choose another place")
    try:
        out_dir.parent.mkdir(parents=True, exist_ok=True)
        return Path(tempfile.mkdtemp(prefix=_work_prefix(out_dir), suffix=".tmp",
                                     dir=out_dir.parent))
    except OSError as exc:
        raise CoastError(f"--out {out_dir}: cannot create a folder in {out_dir.parent} "
                         f"({exc.strerror or exc}); choose a writable place") from None


def _swap(tmp: Path, out_dir: Path) -> None:
    out_dir = out_dir.resolve()
    old = None
    if out_dir.exists():
        old = Path(tempfile.mkdtemp(prefix=_work_prefix(out_dir), suffix=".old",
                                    dir=out_dir.parent))
        os.rmdir(old)
        os.replace(out_dir, old)
    os.replace(tmp, out_dir)
    os.chmod(out_dir, 0o755)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _dask_client(scheduler: Any):
    try:
        import distributed  # noqa: F401
    except ImportError as exc:
        raise CoastError('--scheduler needs Dask distributed: pip install "coast-vision[dask]"'
                         ) from exc
    from distributed import Client

    if isinstance(scheduler, Client):
        return scheduler, False
    try:
        return Client(scheduler, timeout="10s"), True
    except (OSError, TimeoutError, ValueError, TypeError) as exc:  # ValueError: a bad address
        raise CoastError(f"cannot reach the Dask scheduler at {scheduler!r}: {exc}") from exc


def task_groups(n: int, workers: int, *, max_size: int = 8) -> list[list[int]]:
    """Task indices ``0..n-1`` in consecutive groups, one round trip to a worker each.

    Groups shrink as the run nears its end (guided scheduling): a group holds a
    ``4 * workers``-th of the tasks still to hand out, at most ``max_size`` and at least one.
    Large groups early keep the round trips few; small ones at the end leave little queued at a
    child when this process runs out of work (with equal groups of 8, 200 frames of 1024 px
    ended with this process idle for 0.1-0.33 s of a 2.6 s run, waiting for a child's two
    queued groups).
    """
    if n < 0 or workers < 1:
        raise ValueError(f"task_groups needs n >= 0 and workers >= 1 (got {n}, {workers})")
    groups: list[list[int]] = []
    i = 0
    while i < n:
        size = max(1, min(max_size, math.ceil((n - i) / (4 * workers))))
        groups.append(list(range(i, min(n, i + size))))
        i += size
    return groups


def _worker_init(parent_pid: int) -> None:
    """A pool worker's start: the worker ends with the batch. (The readers' spacing warnings
    are not printed raw: :func:`process_task` reads with ``frames.QUIET_SPACING`` set, the rows
    carry them, and the batch says each once.)"""
    _exit_with_parent(parent_pid)


def _exit_with_parent(parent_pid: int, poll_s: float = 0.5) -> None:
    """A pool child's initializer: end this process when the batch's process is gone.

    A batch killed outright (SIGKILL, the out-of-memory killer) cannot stop its children, and
    a child waiting for its next group never learns of it (its task queue's pipe stays open:
    the child holds both ends), so it lived on as an orphan, with its resource tracker, until
    killed by hand. A daemon thread polls the parent's pid (POSIX: an orphan's parent becomes
    another process) and ends the child at once; a group it was working on was lost with
    the batch anyway."""
    import threading

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(poll_s)
        os._exit(1)

    if os.name != "nt":  # (Windows does not re-parent orphans: no harmless way to tell)
        threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _run_local_pool(tasks: Sequence[Task], config: dict[str, Any], workers: int,
                    collect: Callable[[int, list[BatchRow]], None]) -> None:
    """Run the tasks in this process and ``workers - 1`` spawned child processes.

    Tasks go out in groups (one round trip per group, see :func:`task_groups`: up to 8 tasks,
    single ones at the end); each child has at most two groups queued, and this process takes
    the next group itself whenever it is free, so the children's start-up (importing numpy and
    OpenCV) overlaps useful work and nothing waits at the end for a long queue.
    """
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    import cv2

    n_child = workers - 1
    groups = task_groups(len(tasks), workers)
    n_threads = cv2.getNumThreads()
    ctx = mp.get_context("spawn")
    try:
        ex = ProcessPoolExecutor(max_workers=n_child, mp_context=ctx,
                                 initializer=_worker_init, initargs=(os.getpid(),))
        try:
            pending: dict[Any, list[int]] = {}
            nxt = 0
            while nxt < len(groups) or pending:
                for fut in [f for f in pending if f.done()]:
                    for i, rows in zip(pending.pop(fut), fut.result(), strict=True):
                        collect(i, rows)
                while len(pending) < 2 * n_child and nxt < len(groups):
                    g = groups[nxt]
                    nxt += 1
                    pending[ex.submit(process_tasks, [tasks[i] for i in g], config)] = g
                if nxt < len(groups):
                    g = groups[nxt]
                    nxt += 1
                    for i in g:
                        collect(i, process_task(tasks[i], {**config, "cv2_threads": 1}))
                elif pending:
                    wait(list(pending), return_when=FIRST_COMPLETED)
        except BaseException:
            ex.shutdown(wait=True, cancel_futures=True)
            raise
        # every result is in: the children end on their own (their interpreters' teardown
        # took 31-37 ms after the last frame of 200, which the batch waited for), and the
        # executor's thread reaps them (at this interpreter's exit at the latest)
        ex.shutdown(wait=False)
    finally:
        cv2.setNumThreads(n_threads)


def run_batch(sources: Sequence[str | os.PathLike], out_dir: str | os.PathLike, *,
              workers: int = 1, scheduler: Any = None, mm_per_px: float | None = None,
              settings: Any = None, start_px: tuple[float, float] | None = None,
              roi: tuple[int, int, int, int] | None = None, overlays: bool = True,
              overlay_min_px: int = 0, overlay_max_px: int = 320, overlay_format: str = "png",
              chunk_frames: int = 4, plot: bool = False,
              progress: Callable[[int, int, BatchRow], None] | None = None) -> BatchResult:
    """Extract the path from every frame of every source; write results, overlays, summary.

    Parameters
    ----------
    sources : sequence of path-like
        Files and folders (see :func:`expand_sources`).
    out_dir : path-like
        Output folder; replaced as a whole at the end (see the module docstring).
    workers : int
        Processes that work (1 = only this one): this process and ``workers - 1`` child
        processes, which receive groups of tasks; this process works while they start.
    scheduler : str or distributed.Client, optional
        A Dask scheduler address (or client); overrides ``workers``.
    mm_per_px : float, optional
        Pixel spacing for every frame (else each frame's own, e.g. DICOM PixelSpacing).
    settings : WallSettings or mapping, optional
    start_px, roi : optional
        Passed to :func:`~coast_vision.walls.extract_path` for every frame.
    overlays : bool
        Write ``overlays/`` (default True).
    overlay_min_px : int
        Overlays are scaled up to at least this width (0 = the frame's own size).
    overlay_max_px : int
        Overlays of wider frames are drawn scaled down to this width (default 320: a quick
        look whose PNG costs a quarter of a 640 px frame's to encode; 0 = the frame's size).
    overlay_format : {"png", "jpg"}
        Overlay file format (see :data:`OVERLAY_FORMATS`; default "png").
    chunk_frames : int
        Frames of a multi-frame file per task.
    plot : bool
        Also write ``summary.png`` (:func:`~coast_vision.plots.batch.plot_batch`; default
        False: matplotlib adds about a second to a batch).
    progress : callable(done, total, row), optional
        Called in this process after each frame. ``total`` is None while a file whose frames
        could not be counted beforehand (a truncated cine, a video that does not say its
        length) is still to come: how many rows it gives is known only when it is done.

    Returns
    -------
    BatchResult

    Raises
    ------
    CoastError
        No frames in the sources, a missing source, an output folder that is not a batch
        folder, or Dask not installed / not reachable with ``scheduler``.
    OutputWriteError
        A file of the output could not be written (a full disk, a file-size limit); the work
        folder is removed (a CoastError).
    """
    from .walls import WallSettings

    t0 = time.perf_counter()
    if mm_per_px is not None and not (math.isfinite(mm_per_px) and mm_per_px > 0):
        raise CoastError(f"mm_per_px must be a positive number (got {mm_per_px}); give "
                         "--mm-per-px F, or leave it out to use each frame's own spacing")
    if overlay_format not in OVERLAY_FORMATS:
        raise CoastError(f"unknown overlay format {overlay_format!r}; choose one of "
                         f"{', '.join(OVERLAY_FORMATS)}")
    if settings is None:
        smap: dict[str, Any] = {}
    elif isinstance(settings, WallSettings):
        smap = settings.to_dict()
    else:
        smap = dict(settings)
    tasks, skipped = expand_sources(sources, chunk_frames=chunk_frames)
    if not tasks:
        why = ""
        if skipped:
            more = f"; and {len(skipped) - 3} more" if len(skipped) > 3 else ""
            why = f" (left out: {'; '.join(skipped[:3])}{more})"
        raise CoastError(f"no frames in {', '.join(map(str, sources))}{why}; give image files "
                         "(PNG, JPEG, TIFF, ...), DICOM files or videos, or folders that hold "
                         "them")
    total = sum(len(t.frames) if t.frames else 1 for t in tasks)
    out = Path(out_dir)
    tmp = _prepare_out(out, sources)
    removed = []
    for old in stale_work_folders(out):  # a killed batch's, into the same folder
        shutil.rmtree(old, ignore_errors=True)
        if not old.exists():
            removed.append(old)
    try:
        if overlays:
            (tmp / "overlays").mkdir()
        config = {"mm_per_px": mm_per_px, "settings": smap,
                  "start_px": tuple(start_px) if start_px else None,
                  "roi": tuple(roi) if roi else None,
                  "overlay_dir": str(tmp / "overlays") if overlays else None,
                  "overlay_min_px": overlay_min_px, "overlay_max_px": overlay_max_px,
                  "overlay_format": overlay_format}
        results: dict[int, list[BatchRow]] = {}
        done = 0
        uncounted = {i for i, t in enumerate(tasks) if t.frames is None}  # one row counted

        def collect(i: int, rows: list[BatchRow]) -> None:
            nonlocal done, total
            results[i] = rows
            if i in uncounted:
                uncounted.discard(i)
                total += len(rows) - 1
            for r in rows:
                done += 1
                if progress is not None:
                    progress(done, None if uncounted else total, r)

        if scheduler is not None:
            client, own = _dask_client(scheduler)
            try:
                from distributed import as_completed

                futs = client.map(process_task, tasks, config=config, pure=False)
                index = {f.key: i for i, f in enumerate(futs)}
                for fut in as_completed(futs):
                    collect(index[fut.key], fut.result())
            finally:
                if own:
                    client.close()
        elif workers > 1:
            _run_local_pool(tasks, config, workers, collect)
        else:
            import cv2

            n_threads = cv2.getNumThreads()
            try:
                for i, t in enumerate(tasks):
                    collect(i, process_task(t, {**config, "cv2_threads": n_threads}))
            finally:
                cv2.setNumThreads(n_threads)

        rows = tuple(r for i in range(len(tasks)) for r in results[i])
        series = [tasks[i].series or tasks[i].label for i in range(len(tasks)) for _ in results[i]]
        summary = {"sources": _summary(rows, series), "frames": len(rows),
                   "ok": sum(r.status == "ok" for r in rows),
                   "errors": sum(r.status != "ok" for r in rows),
                   "skipped_files": skipped, "mm_per_px": mm_per_px,
                   "settings": {**WallSettings().to_dict(), **smap},
                   "start_px": list(start_px) if start_px else None,
                   "roi": list(roi) if roi else None}
        write_text_atomic(tmp / "results.csv", _csv_text(rows))
        write_json_atomic(tmp / "summary.json", summary)
        if plot:
            from .plots.batch import plot_batch

            plot_batch(rows, tmp / "summary.png")
        _swap(tmp, out)
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        if exc.errno not in _WRITE_ERRNOS:  # (a dropped connection is not a full disk)
            raise
        where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
        raise OutputWriteError(
            f"cannot write the batch's output: {exc.strerror or exc}{where}; free space on the "
            f"disk of {out}, or give another --out") from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return BatchResult(rows, summary, out.resolve(), time.perf_counter() - t0, tuple(removed))
