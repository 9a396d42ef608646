"""Batch runner: rows and summary, failures as rows, atomic re-runs, process pool, Dask."""

from __future__ import annotations

import builtins
import csv
import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pydicom
import pytest

from coast_vision.batch import (
    COLUMNS,
    BatchRow,
    expand_sources,
    read_results,
    run_batch,
    task_groups,
)
from coast_vision.errors import CoastError, FrameReadError
from coast_vision.sample_images import sample_path
from coast_vision.sim.carm import write_dicom

TRUTH = json.loads(sample_path("carm", "seed_path.json").read_text())


@pytest.fixture()
def folder(tmp_path):
    """Three frames of the seed path (one copied twice), a vessel-less frame and a text file."""
    d = tmp_path / "frames"
    d.mkdir()
    for name in ("f1.png", "f2.png", "f10.png"):
        shutil.copy(sample_path("carm", "seed_path.png"), d / name)
    shutil.copy(sample_path("carm", "empty_fov.png"), d / "f3.png")
    (d / "notes.txt").write_text("not a frame")
    return d


def _rows(out):
    return list(csv.DictReader((out / "results.csv").open()))


def _seed_cine(path, n):
    """A dataset of ``n`` copies of the seed frame (uncompressed, its spacing tags), written to
    ``path`` as it is; the seed frame too, for the tests that change the dataset further."""
    img = cv2.imread(str(sample_path("carm", "seed_path.png")), 0)
    write_dicom(path, img, mm_per_px=TRUTH["mm_per_px"])
    ds = pydicom.dcmread(path)
    ds.NumberOfFrames = n
    ds.PixelData = np.stack([img] * n).tobytes()
    ds.save_as(path)
    return ds, img


def test_rows_summary_and_failures(folder, tmp_path):
    out = tmp_path / "out"
    seen = []
    res = run_batch([folder], out, mm_per_px=TRUTH["mm_per_px"], start_px=TRUTH["start_px"],
                    progress=lambda done, total, row: seen.append((done, total, row.status)))
    rows = _rows(out)
    assert list(rows[0]) == list(COLUMNS)
    # natural order: f1, f2, f3, f10; the vessel-less frame is an error row, the batch goes on
    assert [r["source"].rsplit("/", 1)[1] for r in rows] == ["f1.png", "f2.png", "f3.png",
                                                             "f10.png"]
    assert [r["status"] for r in rows] == ["ok", "ok", "error", "ok"]
    assert "no vessel" in rows[2]["message"] and rows[2]["delta_mm"] == ""
    for r in (rows[0], rows[1], rows[3]):
        assert float(r["delta_mm"]) == pytest.approx(159.6, rel=0.01)
        assert float(r["a_mm"]) == pytest.approx(40.0, abs=1.0)
    assert seen[-1] == (4, 4, "ok") and len(seen) == 4
    s = json.loads((out / "summary.json").read_text())
    assert s["frames"] == 4 and s["errors"] == 1
    assert any("notes.txt" in x for x in s["skipped_files"])
    # the folder is one source (a series, as a multi-frame file is), its frames its count
    assert list(s["sources"]) == [str(folder)]
    per = s["sources"][str(folder)]
    assert per["count"] == 4 and per["failures"] == 1
    assert per["delta_mm_mean"] == pytest.approx(np.mean([float(rows[i]["delta_mm"])
                                                          for i in (0, 1, 3)]), rel=1e-5)
    assert per["delta_cv_percent"] < 1.0 and "no vessel" in per["messages"][0]
    assert len(list((out / "overlays").iterdir())) == 4
    assert res.n_ok == 3 and res.n_error == 1


def test_rows_say_which_blur_read_the_frame(tmp_path, soft_edged_frame):
    """A frame with soft wall edges is read at a wider blur: its row and results.csv say which,
    summary.json counts the frames per blur, and the CLI's progress line says so."""
    img, t = soft_edged_frame
    d = tmp_path / "frames"
    d.mkdir()
    cv2.imwrite(str(d / "a_soft.png"), img)
    shutil.copy(sample_path("carm", "seed_path.png"), d / "b_seed.png")
    rows = []  # one batch per frame: each at its own spacing
    for name, mm in (("a_soft.png", t["mm_per_px"]), ("b_seed.png", TRUTH["mm_per_px"])):
        res = run_batch([d / name], tmp_path / name, mm_per_px=mm, overlays=False)
        rows += res.rows
        per = next(iter(res.summary["sources"].values()))
        assert per["blur_px"] == ({"2": 1} if name == "a_soft.png" else {"1.5": 1})
    assert [r.status for r in rows] == ["ok", "ok"]
    assert [r.blur_px for r in rows] == [2.0, 1.5]
    assert rows[0].delta_mm == pytest.approx(t["delta_mm"], rel=0.03)
    assert _rows(tmp_path / "a_soft.png")[0]["blur_px"] == "2"
    from click.testing import CliRunner

    from coast_vision.cli.main import cli

    r = CliRunner().invoke(cli, ["batch", str(d / "a_soft.png"), "--out", str(tmp_path / "c"),
                                 "--mm-per-px", str(t["mm_per_px"]), "--no-overlays"])
    assert r.exit_code == 0, r.output
    assert "(read at blur 2 px: soft wall edges)" in r.stderr


def test_rows_say_when_faint_walls_were_read(tmp_path, fading_frame):
    """A frame whose vessel fades is read with faint_vessel_fraction: its row, results.csv and
    the CLI's progress line say so; a frame read at the defaults has the settings' 0.3."""
    img, t = fading_frame(1)
    d = tmp_path / "frames"
    d.mkdir()
    cv2.imwrite(str(d / "faded.png"), img)
    res = run_batch([d], tmp_path / "out", mm_per_px=t["mm_per_px"], start_px=t["start_px"],
                    overlays=False)
    (row,) = res.rows
    assert row.status == "ok" and row.vessel_fraction == 0.15 and row.blur_px == 1.5
    assert row.delta_mm == pytest.approx(t["delta_mm"], rel=0.015)
    assert _rows(tmp_path / "out")[0]["vessel_fraction"] == "0.15"
    assert read_results(tmp_path / "out")[0].vessel_fraction == 0.15
    from click.testing import CliRunner

    from coast_vision.cli.main import cli

    r = CliRunner().invoke(cli, ["batch", str(d), "--out", str(tmp_path / "c"), "--mm-per-px",
                                 str(t["mm_per_px"]), "--start",
                                 f"{t['start_px'][0]},{t['start_px'][1]}", "--no-overlays"])
    assert r.exit_code == 0, r.output
    assert "(read with vessel_fraction 0.15: faint walls)" in r.stderr
    seed = run_batch([sample_path("carm", "seed_path.png")], tmp_path / "s",
                     mm_per_px=TRUTH["mm_per_px"], overlays=False)
    assert seed.rows[0].vessel_fraction == 0.3


def test_a_failed_frame_overlay_draws_what_the_stage_had_found(tmp_path):
    """The overlay of a frame that raised draws the exception's ``seen`` (here the two walls of
    the straight an ROI left, in green), not only the message."""
    from coast_vision.errors import NoVesselFound
    from coast_vision.plots.walls import _ARC_PTS
    from coast_vision.walls import extract_path

    src = sample_path("carm", "seed_path.png")
    roi = (200, 60, 330, 630)
    run_batch([src], tmp_path / "out", mm_per_px=0.35, roi=roi, overlay_max_px=0)
    (row,) = _rows(tmp_path / "out")
    assert row["status"] == "error" and "no curved part" in row["message"]
    ov = cv2.imread(str(tmp_path / "out" / row["overlay"]))
    with pytest.raises(NoVesselFound) as ei:
        extract_path(cv2.imread(str(src), cv2.IMREAD_UNCHANGED), mm_per_px=0.35, roi=roi)
    from coast_vision.plots.walls import zoom_box

    # the overlay shows the ROI and a margin, scaled to about the frame's width (full size)
    x0, y0, x1, y1 = zoom_box(roi, (640, 640))
    k = round(640 / (x1 - x0))
    assert ov.shape[:2] == (k * (y1 - y0), k * (x1 - x0))
    w = ei.value.seen.walls_px[1]
    w = w[w[:, 1] > 110]  # below the message (its backing dims what is under it)
    assert len(w) > 20
    q = np.rint((w - (x0, y0) + 0.5) * k - 0.5).astype(int)
    green = np.abs(ov[q[:, 1], q[:, 0]].astype(int) - _ARC_PTS).sum(axis=1) < 30
    assert green.mean() > 0.9


def test_multiframe_dicom_and_its_spacing(tmp_path):
    img = cv2.imread(str(sample_path("carm", "seed_path.png")), 0)
    # two frames of a static phantom: the same frame with fresh noise
    rng = np.random.default_rng(0)
    frames = [np.clip(img + rng.normal(0, 2, img.shape), 0, 254).astype(np.uint8)
              for _ in range(2)]
    p = tmp_path / "cine.dcm"
    write_dicom(p, frames[0], mm_per_px=TRUTH["mm_per_px"])
    ds = pydicom.dcmread(p)
    ds.NumberOfFrames = 2
    ds.PixelData = np.stack(frames).tobytes()
    ds.save_as(p)
    tasks, _ = expand_sources([p], chunk_frames=1)
    assert [t.frames for t in tasks] == [(0,), (1,)]
    res = run_batch([p], tmp_path / "out", start_px=TRUTH["start_px"], overlays=False)
    assert [r.frame for r in res.rows] == [0, 1]
    assert all(r.status == "ok" and r.mm_per_px == TRUTH["mm_per_px"] for r in res.rows)
    d = res.summary["sources"][str(p)]
    assert d["count"] == 2 and d["delta_cv_percent"] < 1.0


def test_missing_spacing_is_an_error_row(tmp_path):
    res = run_batch([sample_path("carm", "seed_path.png")], tmp_path / "out", overlays=False)
    assert res.rows[0].status == "error" and "--mm-per-px" in res.rows[0].message


def test_rerun_replaces_the_folder(folder, tmp_path):
    out = tmp_path / "out"
    run_batch([folder], out, mm_per_px=0.35)
    assert len(list((out / "overlays").iterdir())) == 4
    run_batch([folder / "f1.png"], out, mm_per_px=0.35)
    assert [p.name for p in (out / "overlays").iterdir()] == ["f1_f0000.png"]
    assert len(_rows(out)) == 1
    # no temporary folders left beside it
    assert sorted(p.name for p in tmp_path.iterdir()) == ["frames", "out"]


def test_refuses_to_replace_a_foreign_folder(folder, tmp_path):
    other = tmp_path / "precious"
    other.mkdir()
    (other / "thesis.tex").write_text("keep me")
    with pytest.raises(CoastError, match="not a batch's folder.*thesis.tex"):
        run_batch([folder], other, mm_per_px=0.35)
    assert (other / "thesis.tex").read_text() == "keep me"
    # a file named like a batch's is not enough: everything in it must be a batch's
    (other / "results.csv").write_text("x,y\n")
    with pytest.raises(CoastError, match="thesis.tex, which a batch does not write"):
        run_batch([folder], other, mm_per_px=0.35)
    (other / "thesis.tex").unlink()
    (other / "summary.json").write_text("{}")
    with pytest.raises(CoastError, match="results.csv is not a batch's"):
        run_batch([folder], other, mm_per_px=0.35)
    assert sorted(q.name for q in other.iterdir()) == ["results.csv", "summary.json"]
    with pytest.raises(FrameReadError, match="no such file"):
        run_batch([tmp_path / "nope"], tmp_path / "o2")
    with pytest.raises(CoastError, match="no frames"):
        empty = tmp_path / "empty"
        empty.mkdir()
        run_batch([empty], tmp_path / "o3")


def test_refuses_an_out_folder_that_holds_a_source(folder, tmp_path):
    """Replacing --out as a whole would delete the frames in it: the folder of the sources,
    or one above them, even one that already holds a batch's files, is refused."""
    before = sorted(q.name for q in folder.iterdir())
    for out in (folder, tmp_path):
        with pytest.raises(CoastError, match="holds the source .*choose a folder outside"):
            run_batch([folder], out, mm_per_px=0.35)
        with pytest.raises(CoastError, match="holds the source"):
            run_batch([folder / "f2.png"], out, mm_per_px=0.35)
    assert sorted(q.name for q in folder.iterdir()) == before
    # an --out below a regular file, or where nothing can be created: a message, no traceback
    (tmp_path / "reg").write_text("")
    with pytest.raises(CoastError, match="reg is a file, not a folder"):
        run_batch([folder], tmp_path / "reg" / "sub", mm_per_px=0.35)
    with pytest.raises(CoastError, match="mm_per_px must be a positive number"):
        run_batch([folder], tmp_path / "o", mm_per_px=float("nan"))


def test_an_out_folder_in_a_place_without_write_permission_is_refused_before_any_work(
        folder, read_only_folder):
    ro = read_only_folder
    with pytest.raises(CoastError) as ei:
        run_batch([folder], ro / "o", mm_per_px=0.35)
    assert str(ei.value) == (f"--out {ro / 'o'}: cannot create a folder in {ro} (Permission "
                             "denied); choose a writable place")
    assert list(ro.iterdir()) == []


def test_overlay_names_are_unique_and_no_overlays_writes_no_folder(tmp_path):
    """a.png, a.tif and a-1.png: three overlays (a-1.png's own name is taken first by the
    second 'a', so it gets the next free one); --no-overlays leaves no overlays/ behind."""
    d = tmp_path / "coll"
    d.mkdir()
    img = cv2.imread(str(sample_path("carm", "seed_path.png")), 0)
    for name in ("a.png", "a.tif", "a-1.png"):
        cv2.imwrite(str(d / name), img)
    run_batch([d], tmp_path / "out", mm_per_px=0.35)
    rows = _rows(tmp_path / "out")
    names = [r["overlay"] for r in rows]
    assert len(set(names)) == 3
    assert sorted(q.name for q in (tmp_path / "out" / "overlays").iterdir()) == sorted(
        n.split("/")[1] for n in names)
    run_batch([d], tmp_path / "out", mm_per_px=0.35, overlays=False)
    assert sorted(q.name for q in (tmp_path / "out").iterdir()) == ["results.csv",
                                                                   "summary.json"]
    assert all(r["overlay"] == "" for r in _rows(tmp_path / "out"))


def test_a_truncated_multiframe_file_gives_its_frames_and_an_error_row_for_each_missing_one(
        tmp_path):
    """A cine cut after two of its four frames: rows for the two and an error row for each of
    the other two, saying how much is there (it was one row for frame 0 and nothing else;
    then one error row for the third frame, and the fourth was not in the results)."""
    p = tmp_path / "cine.dcm"
    _, img = _seed_cine(p, 4)
    data = p.read_bytes()
    p.write_bytes(data[:len(data) - 2 * img.size])  # the last two frames cut off
    seen = []
    res = run_batch([sample_path("carm", "seed_path.png"), p], tmp_path / "out",
                    start_px=TRUTH["start_px"], mm_per_px=TRUTH["mm_per_px"],
                    progress=lambda done, total, row: seen.append((done, total)))
    assert [(r.frame, r.status) for r in res.rows[1:]] == [(0, "ok"), (1, "ok"), (2, "error"),
                                                            (3, "error")]
    # the total is unknown until the cine is done (its rows were counted as one: "[2/2]",
    # "[3/3]", "[4/4]"), then exact
    assert seen == [(1, None), (2, 5), (3, 5), (4, 5), (5, 5)]
    for r in res.rows[3:]:
        assert f"frame {r.frame}: the pixel data are truncated" in r.message
        assert "(2 complete)" in r.message
    cine = res.summary["sources"][str(p)]
    assert (cine["count"], cine["failures"]) == (4, 2)
    assert [r.overlay for r in res.rows[1:3]] == ["overlays/cine_f0000.png",
                                                  "overlays/cine_f0001.png"]


def test_a_frame_that_cannot_be_decoded_is_one_error_row_and_the_frames_after_it_are_read(
        tmp_path):
    """An RLE cine whose frame 1 is damaged, four frames a task: frame 1 is an error row that
    says why, and frames 2 and 3 of its task are read (they were error rows with frame 1's
    message, the good frames of the rest of the task lost)."""
    from pydicom.encaps import encapsulate, generate_frames
    from pydicom.uid import RLELossless

    p = tmp_path / "cine.dcm"
    ds, _ = _seed_cine(p, 6)
    ds.compress(RLELossless)
    frags = [bytearray(f) for f in generate_frames(ds.PixelData, number_of_frames=6)]
    frags[1][0:4] = (99).to_bytes(4, "little")  # an RLE header of 99 segments: undecodable
    ds.PixelData = encapsulate([bytes(f) for f in frags])
    ds.save_as(p)
    res = run_batch([p], tmp_path / "out", start_px=TRUTH["start_px"], chunk_frames=4)
    assert [(r.frame, r.status) for r in res.rows] == [
        (0, "ok"), (1, "error"), (2, "ok"), (3, "ok"), (4, "ok"), (5, "ok")]
    assert "frame 1" in res.rows[1].message
    assert all(abs(r.delta_mm - TRUTH["delta_mm"]) < 0.02 * TRUTH["delta_mm"]
               for r in res.rows if r.status == "ok")


def test_a_write_that_fails_ends_the_batch_with_an_output_error(folder, tmp_path, monkeypatch):
    """An overlay that cannot be written (a full disk, a file-size limit: errno 27) ends the
    batch with an OutputWriteError that says what to do, and leaves no work folder (it was an
    OSError and a traceback)."""
    import errno

    import coast_vision.batch as B
    from coast_vision.errors import OutputWriteError

    def full(path, image):
        raise OSError(errno.EFBIG, "File too large", str(path))

    monkeypatch.setattr(B, "_write_overlay", full)
    out = tmp_path / "out"
    with pytest.raises(OutputWriteError, match=r"File too large.*free space on the disk of"):
        run_batch([folder], out, mm_per_px=TRUTH["mm_per_px"], start_px=TRUTH["start_px"])
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir() if p.name != folder.name] == []


def test_what_reading_a_file_warns_of_is_on_its_rows_and_said_once(tmp_path):
    """A cine with only ImagerPixelSpacing (the detector's spacing): every row's message ends
    with the reader's warning, summary.json lists it once for the source, and coast batch
    says it once, with --quiet too (it went to stderr as a Python warning with a source line,
    once a task, and the rows said nothing)."""
    from click.testing import CliRunner

    from coast_vision.cli.main import cli

    p = tmp_path / "det.dcm"
    ds, _ = _seed_cine(p, 5)
    del ds.PixelSpacing
    del ds.EstimatedRadiographicMagnificationFactor
    ds.save_as(p)
    res = run_batch([p], tmp_path / "out", start_px=TRUTH["start_px"], overlays=False)
    assert [r.status for r in res.rows] == ["ok"] * 5
    for r in res.rows:
        assert r.message.endswith("give --mm-per-px for true millimetres")
        assert len(r.warnings) == 1 and "only ImagerPixelSpacing" in r.warnings[0]
    assert res.summary["sources"][str(p)]["warnings"] == list(res.rows[0].warnings)
    assert all(row["message"].endswith("true millimetres") for row in _rows(tmp_path / "out"))
    r = CliRunner().invoke(cli, ["batch", str(p), "--out", str(tmp_path / "c"), "--quiet",
                                 "--start", ",".join(map(str, TRUTH["start_px"])),
                                 "--no-overlays"])
    assert r.exit_code == 0, r.output
    assert r.stderr.count("only ImagerPixelSpacing") == 1
    assert "warning: " in r.stderr and "PixelSpacingWarning" not in r.stderr


def test_a_folder_s_files_are_taken_as_the_readers_take_them(tmp_path):
    """A README without a suffix is left out (it was a frame that failed and counted as a
    failure), a .jpe is read (it was left out), and so is a video in the folder, each of its
    frames a row (the batch refused a folder of videos)."""
    d = tmp_path / "mixed"
    d.mkdir()
    img = cv2.imread(str(sample_path("carm", "seed_path.png")), 0)
    assert cv2.imwrite(str(d / "a.jpg"), img, [cv2.IMWRITE_JPEG_QUALITY, 98])
    (d / "a.jpg").rename(d / "b.jpe")
    (d / "README").write_text("frames of the phantom\n")
    writer = cv2.VideoWriter(str(d / "clip.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 10,
                             (img.shape[1], img.shape[0]), False)
    if not writer.isOpened():
        pytest.skip("OpenCV cannot write MJPG video here")
    for _ in range(3):
        writer.write(img)
    writer.release()
    tasks, skipped = expand_sources([d])
    assert sorted({Path(t.source).name for t in tasks}) == ["b.jpe", "clip.avi"]
    assert any("README: not an image, DICOM or video file" in m for m in skipped)
    res = run_batch([d], tmp_path / "out", mm_per_px=TRUTH["mm_per_px"],
                    start_px=TRUTH["start_px"], overlays=False)
    assert [(Path(r.source).name, r.frame) for r in res.rows] == [
        ("b.jpe", 0), ("clip.avi", 0), ("clip.avi", 1), ("clip.avi", 2)]
    ok = [r for r in res.rows if r.status == "ok"]
    assert ok and all(abs(r.delta_mm - TRUTH["delta_mm"]) < 0.05 * TRUTH["delta_mm"] for r in ok)


def test_a_video_cut_short_is_a_row_for_every_frame_its_container_announces(tmp_path):
    """A video whose last frames are cut off: the frames it holds are rows, and so is each
    announced frame after them, with the reader's error (a video cannot skip the frame it could
    not read; its task's later frames were left out of the results, and the summary said
    nothing was missing)."""
    img = cv2.resize(cv2.imread(str(sample_path("carm", "seed_path.png")), 0), (320, 320))
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (320, 320), False)
    if not writer.isOpened():
        pytest.skip("OpenCV cannot write MJPG video here")
    for _ in range(12):
        writer.write(img)
    writer.release()
    data = path.read_bytes()
    path.write_bytes(data[: int(0.6 * len(data))])
    announced = int(cv2.VideoCapture(str(path)).get(cv2.CAP_PROP_FRAME_COUNT))
    res = run_batch([path], tmp_path / "out", mm_per_px=2 * TRUTH["mm_per_px"],
                    overlays=False, chunk_frames=4)
    assert [r.frame for r in res.rows] == list(range(announced))
    bad = [r for r in res.rows if "the video ended" in r.message]
    assert bad and all(r.status == "error" for r in bad)
    assert bad[-1].frame == announced - 1
    assert res.summary["sources"][str(path)]["failures"] >= len(bad)


def test_the_readers_warnings_stay_on_their_own_task_s_rows_across_threads(tmp_path):
    """process_task in eight threads at once (as a Dask worker runs tasks): every row of the
    detector-spacing cine carries its warning and no row of the clean one does (capturing the
    warnings themselves lost it from 5 of 48 rows and could move it to another task's), and
    none is printed raw as a Python warning (a Dask worker's stderr showed them)."""
    import warnings
    from concurrent.futures import ThreadPoolExecutor

    from coast_vision.batch import Task, process_task
    from coast_vision.frames import PixelSpacingWarning

    det = tmp_path / "det.dcm"
    ds, _ = _seed_cine(det, 3)
    del ds.PixelSpacing
    del ds.EstimatedRadiographicMagnificationFactor
    ds.save_as(det)
    clean = tmp_path / "clean.dcm"
    _seed_cine(clean, 3)
    tasks = [Task(str(p), (0, 1, 2), None, str(p)) for p in (det, clean) * 8]
    config = {"start_px": tuple(TRUTH["start_px"]), "overlay_dir": None}
    with warnings.catch_warnings(record=True) as raw:
        warnings.simplefilter("always")
        with ThreadPoolExecutor(8) as ex:
            results = list(ex.map(lambda t: process_task(t, config), tasks))
    assert not [w for w in raw if issubclass(w.category, PixelSpacingWarning)]
    for t, rows in zip(tasks, results, strict=True):
        assert len(rows) == 3
        for r in rows:
            if t.source == str(det):
                assert len(r.warnings) == 1 and "only ImagerPixelSpacing" in r.warnings[0]
            else:
                assert r.warnings == () and "ImagerPixelSpacing" not in r.message


def test_an_unreadable_file_is_an_error_row_and_the_batch_goes_on(tmp_path):
    """A truncated DICOM, given by name or inside a folder, is a row with status=error and the
    reader's message (it stopped the whole batch, or was left out of a folder as 'skipped');
    the other sources are read."""
    good = sample_path("carm", "dicom_path.dcm")
    bad = tmp_path / "trunc.dcm"
    bad.write_bytes(good.read_bytes()[:3000])
    d = tmp_path / "series"
    d.mkdir()
    shutil.copy(good, d / "a.dcm")
    shutil.copy(bad, d / "b.dcm")
    res = run_batch([bad, good, d], tmp_path / "out", overlays=False)
    rows = _rows(tmp_path / "out")
    assert [(r["source"].rsplit("/", 1)[-1], r["status"]) for r in rows] == [
        ("trunc.dcm", "error"), ("dicom_path.dcm", "ok"), ("a.dcm", "ok"), ("b.dcm", "error")]
    assert all("truncated" in rows[i]["message"] for i in (0, 3))
    assert res.n_ok == 2 and res.summary["skipped_files"] == []
    assert res.summary["sources"][str(d)]["failures"] == 1


def test_process_pool_gives_the_same_rows(folder, tmp_path):
    a = run_batch([folder], tmp_path / "a", mm_per_px=0.35, overlays=False)
    b = run_batch([folder], tmp_path / "b", mm_per_px=0.35, workers=2, overlays=False)
    assert [(r.source, r.frame, r.status) for r in a.rows] == [
        (r.source, r.frame, r.status) for r in b.rows]
    for ra, rb in zip(a.rows, b.rows, strict=False):
        if ra.status == "ok":
            assert ra.delta_mm == pytest.approx(rb.delta_mm, rel=1e-9)
            assert ra.theta_deg == pytest.approx(rb.theta_deg, rel=1e-9)


@pytest.mark.parametrize("n, workers", [(0, 2), (1, 2), (7, 3), (200, 2), (1000, 4)])
def test_task_groups_cover_every_task_once_and_shrink_toward_the_end(n, workers):
    groups = task_groups(n, workers)
    assert [i for g in groups for i in g] == list(range(n))
    sizes = [len(g) for g in groups]
    assert all(1 <= s <= 8 for s in sizes)
    assert sizes == sorted(sizes, reverse=True)
    if n >= 8 * 4 * workers:  # a long run starts with full groups (few round trips)
        assert sizes[0] == 8
    # and ends with single tasks: what a child still has queued when this process runs out
    # of work is a task or two, not two full groups
    assert sizes[-3:] == [1] * min(n, 3)


def test_task_groups_refuse_nonsense():
    with pytest.raises(ValueError, match="workers >= 1"):
        task_groups(10, 0)


def test_overlay_files_give_back_the_drawn_image(tmp_path):
    """A PNG overlay is written at the batch's fast settings and reads back pixel for pixel; a
    JPEG one (quality 92) within a few levels but for the drawn lines' edges."""
    from coast_vision.batch import _write_overlay
    from coast_vision.plots.walls import render_overlay
    from coast_vision.walls import extract_path

    img = cv2.imread(str(sample_path("carm", "seed_path.png")), cv2.IMREAD_UNCHANGED)
    est = extract_path(img, mm_per_px=0.35)
    ov = render_overlay(img, est, title="seed", min_size_px=0, max_size_px=320)
    _write_overlay(tmp_path / "o.png", ov)
    assert np.array_equal(cv2.imread(str(tmp_path / "o.png"), cv2.IMREAD_UNCHANGED), ov)
    _write_overlay(tmp_path / "o.jpg", ov)
    back = cv2.imread(str(tmp_path / "o.jpg"), cv2.IMREAD_UNCHANGED).astype(int)
    assert back.shape == ov.shape and np.median(np.abs(back - ov)) <= 2


def test_batch_overlays_draw_on_a_frame_of_fewer_gray_levels(folder, tmp_path):
    """The batch's overlays: the dimmed frame in OVERLAY_LEVELS (64) levels, the middles of
    bins of 4 of the 256-level overlay's (at most 2 levels off it), the drawing the same
    colours; the overlay render_overlay gives by default keeps every level."""
    from coast_vision.batch import OVERLAY_LEVELS
    from coast_vision.plots.walls import _EDGE, _base, _dim_lut, render_overlay
    from coast_vision.walls import extract_path

    assert OVERLAY_LEVELS == 64
    ramp = np.arange(256, dtype=np.uint8)
    assert np.array_equal(_dim_lut(256), cv2.convertScaleAbs(ramp, alpha=0.75).ravel())
    lut = _dim_lut(64).astype(int)
    assert set(np.unique(lut) % 4) == {2} and np.abs(lut - _dim_lut(256)).max() <= 2
    run_batch([folder], tmp_path / "b", mm_per_px=0.35, start_px=TRUTH["start_px"])
    ov = cv2.imread(str(tmp_path / "b" / "overlays" / "f1_f0000.png"), cv2.IMREAD_UNCHANGED)
    img = cv2.imread(str(folder / "f1.png"), cv2.IMREAD_UNCHANGED)
    est = extract_path(img, mm_per_px=0.35, start_px=TRUTH["start_px"])
    full = render_overlay(img, est, title="f1.png #0", min_size_px=0, max_size_px=320)
    assert ov.shape == full.shape
    b256, b64 = (_base(img, 0, 320, lv)[0] for lv in (256, 64))
    assert set(np.unique(b64) % 4) == {2} and np.abs(b64.astype(int) - b256).max() <= 2
    assert len(np.unique(b256 % 4)) == 4
    # where nothing is drawn on the dimmed frame (but for the black the text's translucent
    # backing leaves black: 2 levels darken to 1 in the batch's)
    frame = (full == b256).all(axis=2) & (b256[..., 0] > 2)
    assert frame.mean() > 0.5
    assert (ov[frame] == b64[frame]).all(axis=1).mean() > 0.99
    edge = (full == _EDGE).all(axis=2)  # a drawn colour stays as drawn
    assert edge.sum() > 20 and (ov[edge] == _EDGE).all()


def test_dask_local_cluster(folder, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster:
        res = run_batch([folder], tmp_path / "d", mm_per_px=0.35,
                        scheduler=cluster.scheduler_address,
                        start_px=TRUTH["start_px"])
    assert [r.status for r in res.rows] == ["ok", "ok", "error", "ok"]
    assert res.rows[0].delta_mm == pytest.approx(159.6, rel=0.01)
    assert len(list((tmp_path / "d" / "overlays").iterdir())) == 4


def test_dask_missing_names_the_extra(folder, tmp_path, monkeypatch):
    real_import = builtins.__import__

    def fake_import(name, *args, **kwargs):
        if name == "distributed" or name.startswith("distributed."):
            raise ImportError("No module named 'distributed'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", fake_import)
    with pytest.raises(CoastError, match=r'pip install "coast-vision\[dask\]"'):
        run_batch([folder], tmp_path / "d", mm_per_px=0.35, scheduler="tcp://127.0.0.1:1")
    assert not (tmp_path / "d").exists()


def test_a_guessed_entry_is_an_ok_row_with_a_message(tmp_path):
    """Frames whose vessel leaves the view at both straights, without a start point: status
    ok, the message says the entry is a guess, and summary.json counts them; with a start,
    no message."""
    d = tmp_path / "frames"
    d.mkdir()
    shutil.copy(sample_path("carm", "right_wire.png"), d / "a.png")
    shutil.copy(sample_path("carm", "right_wire.png"), d / "b.png")
    t = json.loads(sample_path("carm", "right_wire.json").read_text())
    run_batch([d], tmp_path / "out", mm_per_px=t["mm_per_px"], overlays=False)
    rows = _rows(tmp_path / "out")
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert all("is a guess" in r["message"] and "--start" in r["message"] for r in rows)
    assert [(r["entry_guessed"], r["bend_cut"]) for r in rows] == [("true", "false")] * 2
    per = json.loads((tmp_path / "out" / "summary.json").read_text())["sources"]
    assert [v["entry_guessed"] for v in per.values()] == [2]  # the folder: both its frames
    run_batch([d], tmp_path / "out", mm_per_px=t["mm_per_px"], start_px=t["start_px"],
              overlays=False)
    assert [r["message"] for r in _rows(tmp_path / "out")] == ["", ""]


def test_a_bend_cut_by_the_view_is_an_ok_row_that_says_theta_is_a_lower_bound(tmp_path,
                                                                             fov_cut_frame):
    """The row of a frame whose bend runs off the field of view: status ok, delta read, the
    message says theta is a lower bound, and summary.json counts it apart from guessed
    entries; the whole seed path beside it carries no message. The figure draws it."""
    from coast_vision.walls import BEND_CUT_NOTE

    d = tmp_path / "frames"
    d.mkdir()
    img, t = fov_cut_frame
    cv2.imwrite(str(d / "a_cut.png"), img)
    shutil.copy(sample_path("carm", "seed_path.png"), d / "b_seed.png")
    run_batch([d], tmp_path / "out", mm_per_px=0.35, overlays=False, plot=True)
    rows = _rows(tmp_path / "out")
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert BEND_CUT_NOTE in rows[0]["message"] and "lower bound" in rows[0]["message"]
    assert float(rows[0]["delta_mm"]) == pytest.approx(150, rel=0.01)
    assert float(rows[0]["theta_deg"]) < 65
    assert BEND_CUT_NOTE not in rows[1]["message"]
    assert [r["bend_cut"] for r in rows] == ["true", "false"]
    assert [r.bend_cut for r in read_results(tmp_path / "out")] == [True, False]
    old = tmp_path / "old.csv"  # written before the flag columns: read from the message
    with old.open("w", newline="") as fh:
        keep = [c for c in rows[0] if c not in ("bend_cut", "entry_guessed")]
        w = csv.DictWriter(fh, keep, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    assert [r.bend_cut for r in read_results(old)] == [True, False]
    per = next(iter(json.loads((tmp_path / "out" / "summary.json").read_text())
                    ["sources"].values()))
    assert per["bend_cut"] == 1
    assert per["entry_guessed"] == sum("is a guess" in r["message"] for r in rows)
    assert (tmp_path / "out" / "summary.png").stat().st_size > 0


def test_read_results_gives_back_the_rows(folder, tmp_path):
    """results.csv read back: the same rows (numbers to the 6 digits written, NaN where a frame
    failed), from the folder or the file; a file that is not a batch's names what is missing."""
    out = tmp_path / "out"
    res = run_batch([folder], out, mm_per_px=TRUTH["mm_per_px"], overlays=False)
    back = read_results(out)
    assert back == read_results(out / "results.csv")
    assert [(r.source, r.frame, r.status, r.message, r.turn, r.mm_per_px_source)
            for r in back] == \
        [(r.source, r.frame, r.status, r.message, r.turn, r.mm_per_px_source) for r in res.rows]
    assert {r.mm_per_px_source for r in back} == {"user"}
    for a, b in zip(back, res.rows, strict=True):
        for key in ("a_mm", "delta_mm", "theta_deg", "a_std_mm", "delta_std_mm",
                    "theta_std_deg", "mm_per_px", "file_mm_per_px", "blur_px",
                    "vessel_fraction"):
            x, y = getattr(a, key), getattr(b, key)
            assert (np.isnan(x) and np.isnan(y)) or x == pytest.approx(y, rel=1e-5), key
    assert sum(np.isnan(r.delta_mm) for r in back) == 1  # the vessel-less frame
    # a results.csv written before the blur_px and spacing-source columns: read, those NaN
    # and empty
    old = tmp_path / "old.csv"
    lines = (out / "results.csv").read_text().splitlines()
    ks = {lines[0].split(",").index(c) for c in ("blur_px", "vessel_fraction",
                                                 "mm_per_px_source", "file_mm_per_px",
                                                 "bend_cut", "entry_guessed")}
    old.write_text("\n".join(",".join(v for i, v in enumerate(ln.split(",")) if i not in ks)
                             for ln in lines[:3]) + "\n")  # the first rows have no commas inside
    b2 = read_results(old)
    assert [r.delta_mm for r in b2] == [r.delta_mm for r in back[:2]]
    assert all(np.isnan(r.blur_px) and np.isnan(r.vessel_fraction) for r in b2)
    assert all(r.mm_per_px_source == "" and not r.spacing_overridden for r in b2)
    bad = tmp_path / "other.csv"
    bad.write_text("source,frame\nx,1\n")
    with pytest.raises(CoastError, match="no column a_mm"):
        read_results(bad)
    with pytest.raises(CoastError, match="no such file"):
        read_results(tmp_path / "nothing")


def _rows_for_plot(n_bad):
    """Nine frames of one source: results around delta 12 mm, frame 4 a guessed entry, the last
    ``n_bad`` failed."""
    rng = np.random.default_rng(3)
    rows = []
    for i in range(9):
        if i >= 9 - n_bad:
            rows.append(BatchRow("IM6.dcm", i, *[np.nan] * 6, "", 0.3, "error", "no vessel", ""))
            continue
        rows.append(BatchRow("IM6.dcm", i, 6.7 + rng.normal(0, 0.1), 11.8 + rng.normal(0, 0.1),
                             74 + rng.normal(0, 1), 0.3, 0.2, 5.0, "left", 0.3, "ok",
                             "a guess" if i == 4 else "", "", entry_guessed=i == 4))
    return rows


def _red_pixels(png):
    img = cv2.imread(str(png))
    b, g, r = (img[:, :, k].astype(int) for k in range(3))
    return int(np.count_nonzero((r > 180) & (g < 90) & (b < 90)))


def test_plot_batch_marks_the_failed_frames(tmp_path):
    """The batch figure: one row of three panels; failed frames are red crosses (none drawn
    when every frame gave a result), a source with no result still gets its row."""
    from coast_vision.plots.batch import plot_batch

    ok = plot_batch(_rows_for_plot(0), tmp_path / "ok.png")
    two = plot_batch(_rows_for_plot(2), tmp_path / "two.png")
    assert ok == tmp_path / "ok.png"
    assert _red_pixels(ok) == 0
    assert _red_pixels(two) > 50  # two crosses in each of three panels (and the legend's)
    all_bad = [BatchRow("x.png", 0, *[np.nan] * 6, "", 0.3, "error", "no vessel", "")]
    img_one = cv2.imread(str(plot_batch(_rows_for_plot(0) + all_bad, tmp_path / "2src.png")))
    assert img_one.shape[0] > cv2.imread(str(ok)).shape[0]  # a second row of panels
    with pytest.raises(ValueError, match="no batch rows"):
        plot_batch([], tmp_path / "none.png")


def test_plot_batch_names_a_folders_files_on_the_x_axis(tmp_path, monkeypatch):
    """A folder of single-frame files is one series whose x ticks carry the files' names (all
    of them up to MAX_FILE_TICKS files; beyond, the ticks the axis picks, still by name); a
    multi-frame source keeps its frame numbers."""
    import coast_vision.plots.batch as pb

    figs = []
    monkeypatch.setattr(pb, "save_figure_atomic", lambda fig, dest, **kw: figs.append(fig))

    def rows(n):
        return [BatchRow(f"/data/run/shot_{i:03d}.png", 0, 6.7, 11.8, 74.0, 0.3, 0.2, 5.0,
                         "left", 0.3, "ok", "", "") for i in range(n)]

    def labels(fig, col=1):  # the tick labels inside the panel's x range
        fig.canvas.draw()
        ax = fig.axes[col]
        lo, hi = ax.get_xlim()
        return [t.get_text() for x, t in zip(ax.get_xticks(), ax.get_xticklabels(), strict=True)
                if lo <= x <= hi and t.get_text()]

    pb.plot_batch(rows(5) + [BatchRow("/data/run/shot_005.png", 0, *[np.nan] * 6, "", 0.3,
                                      "error", "no vessel", "")], tmp_path / "f.png")
    assert labels(figs[-1]) == [f"shot_{i:03d}" for i in range(6)]  # the failed one too
    assert figs[-1].axes[1].get_xlabel() == "file"
    n = pb.MAX_FILE_TICKS + 24
    pb.plot_batch(rows(n), tmp_path / "g.png")
    got = labels(figs[-1])
    assert 2 <= len(got) < n and set(got) <= {f"shot_{i:03d}" for i in range(n)}
    pb.plot_batch(_rows_for_plot(0), tmp_path / "h.png")
    got = labels(figs[-1])
    assert got and all(t.isdigit() for t in got) and figs[-1].axes[1].get_xlabel() == "frame"


def test_run_batch_writes_the_figure_only_when_asked(folder, tmp_path):
    run_batch([folder], tmp_path / "a", mm_per_px=TRUTH["mm_per_px"], overlays=False)
    assert not (tmp_path / "a" / "summary.png").exists()
    run_batch([folder], tmp_path / "b", mm_per_px=TRUTH["mm_per_px"], overlays=False, plot=True)
    assert cv2.imread(str(tmp_path / "b" / "summary.png")) is not None
    assert _red_pixels(tmp_path / "b" / "summary.png") > 0  # the vessel-less frame failed


def _start_batch(tmp_path, n: int, workers: int):
    """``coast batch`` over ``n`` copies of the seed frame in ``tmp_path/in`` into
    ``tmp_path/out``, started in its own session; its stderr (the progress lines) piped."""
    import subprocess
    import sys

    src = tmp_path / "in"
    src.mkdir()
    data = sample_path("carm", "seed_path.png").read_bytes()
    for i in range(n):
        (src / f"f{i:03d}.png").write_bytes(data)
    return subprocess.Popen([sys.executable, "-m", "coast_vision.cli.main", "batch", str(src),
                             "--mm-per-px", "0.35", "--out", str(tmp_path / "out"),
                             "--workers", str(workers)], stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


@pytest.mark.parametrize("workers", [1, 2])
def test_sigterm_ends_a_batch_without_leaving_its_temporary_folder(tmp_path, workers):
    """``kill`` (SIGTERM) of a running ``coast batch`` unwinds it as Ctrl-C does: exit 143 and
    neither --out nor the hidden temporary folder beside it is left (it left the temporary
    folder, which later runs kept)."""
    import os
    import signal

    p = _start_batch(tmp_path, 80, workers)
    try:
        for line in p.stderr:  # some frames done: the temporary folder exists
            if line.startswith("[5/"):
                break
        p.send_signal(signal.SIGTERM)
        # (without the handler a killed batch's worker lived on, holding stderr open)
        p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert p.returncode == 128 + signal.SIGTERM
    assert sorted(e.name for e in tmp_path.iterdir()) == ["in"]


def test_the_next_batch_removes_what_a_killed_one_left(tmp_path):
    """A batch killed outright (SIGKILL: no handler runs) leaves its hidden work folder of
    overlays beside --out; the next batch into the same folder removes it and says so (it
    stayed for good)."""
    import os
    import signal
    import subprocess
    import sys

    from click.testing import CliRunner

    from coast_vision.cli.main import cli

    src = tmp_path / "in"
    src.mkdir()
    data = sample_path("carm", "seed_path.png").read_bytes()
    for i in range(40):
        (src / f"f{i:03d}.png").write_bytes(data)
    out = tmp_path / "out"
    p = subprocess.Popen([sys.executable, "-m", "coast_vision.cli.main", "batch", str(src),
                          "--mm-per-px", "0.35", "--out", str(out)], stderr=subprocess.PIPE,
                         text=True, start_new_session=True)
    try:
        for line in p.stderr:
            if line.startswith("[3/"):
                break
        os.killpg(p.pid, signal.SIGKILL)
        p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    left = [e for e in tmp_path.iterdir() if e.name not in ("in", "out")]
    assert len(left) == 1 and left[0].name.startswith(".out.") and left[0].suffix == ".tmp"
    assert any((left[0] / "overlays").iterdir())  # the frames it had done
    r = CliRunner().invoke(cli, ["batch", str(src / "f000.png"), "--mm-per-px", "0.35",
                                 "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert f"removed 1 work folder that a killed batch into the same --out had left beside " \
           f"it: {left[0].name}" in r.stderr
    assert sorted(e.name for e in tmp_path.iterdir()) == ["in", "out"]


def _children(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (Linux /proc)."""
    from pathlib import Path

    out = []
    for st in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = st.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(st.parent.name))
    return out


def _running(pid: int) -> bool:
    """Whether ``pid`` exists and has not exited (a zombie has: nobody reaped it yet)."""
    from pathlib import Path

    try:
        return (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0] \
            != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not __import__("os").path.isdir("/proc/self"), reason="needs Linux /proc")
def test_a_killed_batch_s_pool_children_end_with_it(tmp_path):
    """SIGKILL of a batch with --workers 2 (no handler runs, nothing can stop the children):
    its pool child ends on its own within seconds (it lived on as an orphan, waiting for work
    that never came, until killed by hand)."""
    import os
    import signal
    import time

    p = _start_batch(tmp_path, 80, 2)
    kids: list[int] = []
    try:
        for line in p.stderr:
            if line.startswith("[3/"):
                kids = [k for k in _children(p.pid) if _running(k)]
                if kids:
                    break
        assert kids, "the pool child did not start"
        os.kill(p.pid, signal.SIGKILL)  # the batch only, not its process group
        p.communicate(timeout=60)
        t_end = time.monotonic() + 30.0  # a liveness bound, not a speed figure (0.5 s polls)
        while any(_running(k) for k in kids) and time.monotonic() < t_end:
            time.sleep(0.2)
        assert not any(_running(k) for k in kids)
    finally:
        for k in kids:
            if _running(k):
                os.kill(k, signal.SIGKILL)
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)


def test_stale_work_folders_are_only_a_dead_process_s_on_this_machine(tmp_path, folder):
    """A running batch's work folders, another machine's (a shared file system), other
    batches' (another --out) and look-alikes are left alone."""
    import os
    import subprocess
    import sys

    from coast_vision.batch import _host, stale_work_folders

    done = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    dead = int(done.stdout)  # a process that has ended (its pid is not reused this soon)
    alive = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        h = _host()
        names = {
            f".out.{h}-{dead}.ab12_x9z.tmp": True,  # a killed batch's work folder
            f".out.{h}-{dead}.q1w2e3r4.old": True,  # ... and the results it had swapped out
            f".out.{h}-{alive.pid}.ab12_x9z.tmp": False,  # a batch still running
            f".out.{h}-{os.getpid()}.ab12_x9z.tmp": False,  # this process's
            f".out.otherhost-{dead}.ab12_x9z.tmp": False,  # another machine's
            f".other.{h}-{dead}.ab12_x9z.tmp": False,  # a batch into another folder
            f".out.{h}-{dead}.ab12_x9z.tmp.bak": False,  # not a work folder's name
            ".out.ab12_x9z.tmp": False,  # an older version's (no owner in the name)
        }
        for n in names:
            (tmp_path / n).mkdir()
            (tmp_path / n / "x.png").write_bytes(b"")
        (tmp_path / f".out.{h}-{dead}.zz99zz99.tmp.file").write_text("")
        want = sorted(tmp_path / n for n, stale in names.items() if stale)
        assert stale_work_folders(tmp_path / "out") == want
        res = run_batch([folder / "f1.png"], tmp_path / "out", mm_per_px=0.35)
        assert sorted(res.removed_stale) == want
        assert res.to_dict()["removed_stale"] == [str(q) for q in sorted(res.removed_stale)]
        for n, stale in names.items():
            assert (tmp_path / n).exists() is not stale, n
        assert stale_work_folders(tmp_path / "out") == []
    finally:
        alive.kill()
        alive.wait()


def test_batch_overlays_show_the_roi_zoomed(tmp_path):
    """With an ROI, a batch overlay (a reading's and a failure's) shows the ROI and a margin
    (zoom_box, as coast walls --overlay does), scaled by the whole factor nearest the 320 px
    quick-look width; without one, the whole frame at 320 px."""
    from coast_vision.plots.walls import zoom_box

    seed = sample_path("carm", "seed_path.png")
    for roi, status in (((250, 250, 640, 640), "ok"), ((200, 60, 330, 630), "error")):
        out = tmp_path / f"o{roi[0]}"
        res = run_batch([seed], out, mm_per_px=TRUTH["mm_per_px"], roi=roi,
                        start_px=TRUTH["start_px"] if status == "ok" else None)
        assert res.rows[0].status == status, res.rows[0].message
        x0, y0, x1, y1 = zoom_box(roi, (640, 640))
        k = max(1, round(320 / (x1 - x0))) if x1 - x0 < 320 else 320 / (x1 - x0)
        img = cv2.imread(str(out / res.rows[0].overlay))
        assert img.shape[:2] == (round(k * (y1 - y0)), round(k * (x1 - x0)))
        assert img.shape[1] < 320 * 1.5 and (k < 1) == (roi[0] == 250)  # one of each kind
    res = run_batch([seed], tmp_path / "whole", mm_per_px=TRUTH["mm_per_px"])
    assert cv2.imread(str(tmp_path / "whole" / res.rows[0].overlay)).shape[:2] == (320, 320)
