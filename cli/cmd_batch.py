"""``coast batch SOURCE... --out DIR``: the wall stage over every frame of every source."""

from __future__ import annotations

import click

from coast_vision.cli._common import (
    FiniteFloatRange,
    echo_json,
    parse_roi,
    parse_xy,
    progress,
    walls_settings,
    walls_settings_option,
)

#: The narrowest batch overlay (--overlay-width) that still holds its text.
MIN_OVERLAY_PX = 64


@click.command("batch")
@click.argument("sources", nargs=-1, required=True)
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False),
              metavar="DIR", help="Output folder: results.csv, overlays/, summary.json "
                                  "(replaced as a whole when it holds a previous batch).")
@click.option("--workers", type=click.IntRange(min=1), default=1, show_default=True,
              help="Local worker processes.")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Run on a Dask distributed cluster (e.g. tcp://host:8786); needs the "
                   "optional extra coast-vision[dask].")
@click.option("--mm-per-px", type=FiniteFloatRange(min=0.0, min_open=True), default=None,
              help="Pixel spacing for every frame; default: each frame's own (DICOM).")
@click.option("--start", "start", default=None, metavar="X,Y",
              help="Start point (pixels) for every frame.")
@click.option("--roi", "roi", default=None, metavar="X0,Y0,X1,Y1",
              help="Only analyse this rectangle of every frame.")
@walls_settings_option
@click.option("--no-overlays", is_flag=True, help="Do not write overlays/.")
@click.option("--overlay-width", type=click.IntRange(min=0), default=320, show_default=True,
              metavar="PX", callback=lambda _c, _p, v: _overlay_width(v),
              help="Overlays are drawn at most this wide (0: at the frame's own size; at least "
                   f"{MIN_OVERLAY_PX}; larger costs time per frame).")
@click.option("--overlay-format", type=click.Choice(["png", "jpg"]), default="png",
              show_default=True, help="jpg: about 5x faster to encode and half the "
                                      "size, with faint ringing around the drawn lines.")
@click.option("--plot", is_flag=True,
              help="Also write DIR/summary.png: a, delta and theta of every frame against its "
                   "index, one row per multi-frame file or folder, failures and guessed entries "
                   "marked (about a second more).")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON on stdout.")
@click.option("--quiet", is_flag=True, help="No per-frame progress on stderr.")
def command(sources: tuple[str, ...], out_dir: str, workers: int, scheduler: str | None,
            mm_per_px: float | None, start: str | None, roi: str | None,
            settings_spec: str | None, no_overlays: bool, overlay_width: int,
            overlay_format: str, plot: bool, as_json: bool, quiet: bool) -> None:
    """Run the wall stage on every frame of every SOURCE (files or folders).

    Writes DIR/results.csv (one row per frame: source, frame, a_mm, delta_mm, theta_deg, their
    std, turn, bend_cut, entry_guessed, mm_per_px, mm_per_px_source, file_mm_per_px, blur_px,
    vessel_fraction, downsample, status, message, overlay), DIR/overlays/ and
    DIR/summary.json (per SOURCE, a folder being one: count, failures, mean and std of each
    parameter, delta's CV), and with --plot DIR/summary.png.
    A frame that fails is a row with status=error; the batch goes on. Exit 1 (after writing
    everything) when no frame gave a path. Progress goes to stderr.
    """
    from coast_vision.batch import run_batch
    from coast_vision.walls import WallSettings

    start_xy = parse_xy(start, "--start")
    roi_v = parse_roi(roi)
    # checked here, so that a typo is one error, not one per frame
    settings = walls_settings(settings_spec)
    base = settings or WallSettings()

    def report(done: int, total: int | None, row) -> None:
        if quiet:
            return
        what = (f"delta {row.delta_mm:.2f} mm theta {'>= ' if row.bend_cut else ''}"
                f"{row.theta_deg:.2f} deg a {row.a_mm:.2f} mm"
                + (" (entry a guess: no --start)" if row.entry_guessed else "")
                + (f" (read at blur {row.blur_px:g} px: soft wall edges)"
                   if row.blur_px != base.blur_sigma_px else "")
                + (f" (read with vessel_fraction {row.vessel_fraction:g}: faint walls)"
                   if row.vessel_fraction != base.vessel_fraction else "")
                + (f" (read at 1/{row.downsample:g} of the resolution: soft walls)"
                   if row.downsample > 1 else "")
                if row.status == "ok" else f"error: {row.message}")
        of = "?" if total is None else total  # a file whose frames could not be counted
        progress(f"[{done}/{of}] {row.source} #{row.frame}: {what}")

    res = run_batch(list(sources), out_dir, workers=workers, scheduler=scheduler,
                    mm_per_px=mm_per_px, settings=settings, start_px=start_xy,
                    roi=roi_v,
                    overlays=not no_overlays, overlay_max_px=overlay_width,
                    overlay_format=overlay_format, plot=plot, progress=report)
    over = [r for r in res.rows if r.spacing_overridden]
    if over:
        progress(f"warning: --mm-per-px {mm_per_px:g} overrode the spacing of "
                 f"{_count(len(over), 'frame')} whose files carry their own (first: "
                 f"{over[0].source}); each row's message says which")
    if res.removed_stale:
        names = ", ".join(q.name for q in res.removed_stale[:3])
        more = f" and {len(res.removed_stale) - 3} more" if len(res.removed_stale) > 3 else ""
        progress(f"removed {_count(len(res.removed_stale), 'work folder')} that a killed batch "
                 f"into the same --out had left beside it: {names}{more}")
    # what was left out is a warning, not progress: said with --quiet too
    skipped = res.summary.get("skipped_files") or []
    for what in skipped[:10]:
        progress(f"warning: skipped {what}")
    if len(skipped) > 10:
        progress(f"warning: skipped {len(skipped) - 10} more (summary.json lists them all)")
    # what reading the files warned of (a detector spacing, ...): once each, its rows say it too
    for said in dict.fromkeys(w for d in res.summary["sources"].values()
                              for w in d.get("warnings", ())):
        progress(f"warning: {said}")
    if as_json:
        echo_json(res.to_dict())
        _fail_if_nothing_read(res, with_reason=True)
        return
    click.echo(f"{_count(len(res.rows), 'frame')}, {res.n_ok} ok, {_count(res.n_error, 'error')}"
               f" in {res.elapsed_s:.1f} s -> {res.out_dir}")
    for src, d in res.summary["sources"].items():
        head = f"  {src}: {_count(d['count'], 'frame')}"
        if d["delta_mm_mean"] is None:  # what went wrong, so that nobody has to open the CSV
            msgs = d["messages"]
            click.echo(f"{head}, all failed: {msgs[0]}" + (
                f" (the most frequent of {len(msgs)}{'+' if len(msgs) == 5 else ''} messages; "
                "see results.csv)" if len(msgs) > 1 else ""))
            continue
        cv = d.get("delta_cv_percent")
        flags = [f"{n} with {what}" for n, what in (
            (d.get("bend_cut", 0), "theta only a lower bound (the bend runs off the view)"),
            (d.get("entry_guessed", 0), "the entry a guess (no --start)")) if n]
        click.echo(f"{head}, {d['failures']} failed; a {_mean_std(d, 'a_mm', ' mm')}, delta "
                   f"{_mean_std(d, 'delta_mm', ' mm')}"
                   + (f" (CV {cv:.2f} %)" if cv is not None else "")
                   + f", theta {_mean_std(d, 'theta_deg', ' deg')}"
                   + (f"; of the results, {', '.join(flags)}" if flags else ""))
    if plot:
        click.echo(f"figure: {res.out_dir / 'summary.png'}")
    _fail_if_nothing_read(res)


def _fail_if_nothing_read(res, with_reason: bool = False) -> None:
    """Exit 1 (after the files and the summary are written) when no frame gave a path: a
    script's ``coast batch ... && next-step`` should not go on from a run whose every frame
    failed (a wrong spacing, start, ROI or settings, most often). A run in which some frames
    fail (before the contrast arrives, say) exits 0. ``with_reason``: add the most frequent
    message (with --json, where no line per source is printed)."""
    from coast_vision.errors import CoastError

    if res.rows and res.n_ok == 0:
        msgs = [m for d in res.summary["sources"].values() for m in d["messages"]]
        why = f": {msgs[0]}" if with_reason and msgs else ""
        drawn = " and drawn in overlays/" if any(r.overlay for r in res.rows) else ""
        raise CoastError(f"no frame gave a path ({_count(len(res.rows), 'frame')}); the "
                         f"reasons are in results.csv{drawn} in {res.out_dir}" + why)


def _overlay_width(v: int) -> int:
    if 0 < v < MIN_OVERLAY_PX:  # a 5 px overlay was written without a word
        raise click.BadParameter(f"{v} px is too narrow to show anything; give at least "
                                 f"{MIN_OVERLAY_PX}, or 0 for the frame's own size",
                                 param_hint="--overlay-width")
    return v


def _count(n: int, word: str) -> str:
    return f"{n} {word}" + ("" if n == 1 else "s")


def _mean_std(d: dict, key: str, unit: str) -> str:
    """'mean+-std unit' of a summary entry; just 'mean unit' when there is no spread (one
    result: the std is None)."""
    sd = d[f"{key}_std"]
    return f"{d[f'{key}_mean']:.2f}" + (f"+-{sd:.2f}" if sd is not None else "") + unit
