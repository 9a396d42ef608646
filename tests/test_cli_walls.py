"""``coast walls`` and ``coast batch`` from the command line: output, JSON keys, exit codes."""

from __future__ import annotations

import csv
import json
import re

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from coast_vision.cli.main import cli
from coast_vision.sample_images import sample_path

SEED = sample_path("carm", "seed_path.png")
TRUTH = json.loads(sample_path("carm", "seed_path.json").read_text())
START = f"{TRUTH['start_px'][0]},{TRUTH['start_px'][1]}"


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def test_walls_json_has_the_documented_keys(tmp_path):
    ov = tmp_path / "ov.png"
    r = run("walls", SEED, "--mm-per-px", TRUTH["mm_per_px"], "--start", START, "--json",
            "--overlay", ov)
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    for key in ("a_mm", "delta_mm", "theta_deg", "turn", "start_px", "mm_per_px", "a_std_mm",
                "delta_std_mm", "theta_std_deg", "walls"):
        assert key in d
    assert d["delta_mm"] == pytest.approx(159.6, rel=0.01)
    assert d["theta_deg"] == pytest.approx(40.45, abs=0.5)
    assert d["a_mm"] == pytest.approx(40.0, abs=1.0)
    assert d["turn"] == "left" and d["mm_per_px"] == TRUTH["mm_per_px"]
    assert [set(w) >= {"radius_mm", "center_px", "rms_px", "n_points"} for w in d["walls"]] == [
        True, True]
    assert ov.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_walls_table_and_dicom_spacing():
    r = run("walls", sample_path("carm", "dicom_path.dcm"))
    assert r.exit_code == 0, r.output
    assert "PixelSpacing" in r.stdout
    for word in ("delta", "theta", "turn", "left wall", "right wall"):
        assert word in r.stdout


def test_walls_table_says_when_soft_edges_took_a_wider_blur(tmp_path, soft_edged_frame):
    import cv2

    img, t = soft_edged_frame
    png = tmp_path / "soft.png"
    cv2.imwrite(str(png), img)
    args = ("walls", png, "--mm-per-px", t["mm_per_px"], "--start",
            f"{t['start_px'][0]},{t['start_px'][1]}")
    r = run(*args)
    assert r.exit_code == 0, r.output
    assert re.search(r"^blur +2 px \(soft wall edges: not readable at 1\.5 px\)$", r.stdout,
                     re.M)
    assert json.loads(run(*args, "--json").stdout)["blur_sigma_px"] == 2.0
    assert "blur" not in run("walls", SEED, "--mm-per-px", TRUTH["mm_per_px"]).stdout


def test_walls_roi_option(tmp_path):
    r = run("walls", SEED, "--mm-per-px", "0.35", "--roi", "200,60,560,630", "--json",
            "--overlay", tmp_path / "ov.png")
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["delta_mm"] == pytest.approx(159.6, rel=0.01)
    # the overlay shows the ROI and a margin (15 %: 54 and 86 px; x 146-614, y cut to the
    # 640 px frame) at the integer scale that makes it at least 900 px wide, not the frame
    ov = cv2.imread(str(tmp_path / "ov.png"))
    assert ov.shape[:2] == (2 * 640, 2 * 468)


def test_walls_errors():
    r = run("walls", sample_path("carm", "empty_fov.png"), "--mm-per-px", "0.3")
    assert r.exit_code == 1
    assert "error: no vessel" in r.stderr and "Traceback" not in r.output
    assert r.stderr.rstrip().endswith("; --overlay PNG draws what the stage found")
    r = run("walls", SEED)  # a PNG has no pixel spacing
    assert r.exit_code == 2 and "--mm-per-px" in r.output
    r = run("walls", SEED, "--mm-per-px", "0.35", "--start", "12")
    assert r.exit_code == 2
    r = run("walls", SEED, "--mm-per-px", "0.35", "--roi", "1,2,3")
    assert r.exit_code == 2
    r = run("walls", SEED, "--mm-per-px", "0.35", "--start", "99999,5")  # off the frame
    assert r.exit_code == 2 and "--start" in r.output and "outside the 640x640 px frame" in r.output
    r = run("walls", SEED, "--mm-per-px", "0.35", "--roi", "700,700,900,900")
    assert r.exit_code == 2 and "--roi" in r.output and "16x16" in r.output
    r = run("walls", "/nonexistent/frame.png", "--mm-per-px", "0.35")
    assert r.exit_code == 1 and "error:" in r.stderr
    # nan and inf pass a range check (every comparison with nan is false): refused by name
    for bad in ("nan", "inf"):
        r = run("walls", SEED, "--mm-per-px", bad)
        assert r.exit_code == 2 and f"'{bad}' is not a finite number" in r.output
    r = run("walls", SEED, "--mm-per-px", "0.35", "--start", "nan,nan")
    assert r.exit_code == 2 and "expected finite X,Y" in r.output
    r = run("walls", SEED, "--mm-per-px", "0.35", "--roi", "nan,0,640,640")
    assert r.exit_code == 2 and "expected finite numbers" in r.output


def test_walls_on_a_folder_whose_frame_is_unreadable_says_which_and_what_else(tmp_path):
    """Frame 0 of a folder is a text file named .png: the warning names it, the error says the
    frame gave no image and which --frame values there are (it said only 'no frame 0')."""
    d = tmp_path / "mix"
    d.mkdir()
    (d / "a.png").write_text("not a png")
    for name in ("b.png", "c.png"):
        (d / name).write_bytes(SEED.read_bytes())
    r = run("walls", d, "--mm-per-px", "0.35")
    assert r.exit_code == 1 and "Traceback" not in r.output
    assert "a.png: skipped, cannot be read" in r.stderr
    assert "frame 0 gave no image" in r.stderr and "give --frame 0 to 2" in r.stderr
    assert r.stderr.count("a.png: skipped") == 1
    r = run("walls", d, "--mm-per-px", "0.35", "--frame", "1", "--start", START, "--json")
    assert r.exit_code == 0 and json.loads(r.stdout)["delta_mm"] == pytest.approx(159.6, rel=0.01)


def test_walls_overlay_name_is_checked_before_the_work(tmp_path):
    """An overlay suffix OpenCV cannot write was a cv2.error traceback after the work, with
    the result lost; an empty name wrote nothing and said nothing."""
    for name, said in (("ov.txt", "OpenCV cannot write '.txt' files"),
                       ("", "an empty file name")):
        r = run("walls", SEED, "--mm-per-px", "0.35", "--overlay", str(tmp_path / name)
                if name else "")
        assert r.exit_code == 2 and said in r.output and "Traceback" not in r.output
    assert list(tmp_path.iterdir()) == []
    r = run("walls", SEED, "--mm-per-px", "0.35", "--start", START, "--overlay",
            tmp_path / "ov")  # no suffix: PNG
    assert r.exit_code == 0 and (tmp_path / "ov").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_walls_overlay_of_a_failure(tmp_path):
    """With --overlay, a frame that gives no path still writes the overlay (the reason and what
    the stage had found) and says so; exit 1."""
    ov = tmp_path / "fail.png"
    r = run("walls", SEED, "--mm-per-px", "0.35", "--roi", "200,60,330,630", "--overlay", ov)
    assert r.exit_code == 1 and "Traceback" not in r.output
    assert "no curved part" in r.stderr and f"{ov} shows what the wall stage found" in r.stderr
    img = cv2.imread(str(ov))
    assert img is not None and img.shape[1] >= 900
    # zoomed on the ROI as a reading's overlay is: the ROI and a margin, 170 x 640 px of the
    # 640 px frame, scaled up by a whole factor
    from coast_vision.plots.walls import zoom_box

    x0, y0, x1, y1 = zoom_box((200, 60, 330, 630), (640, 640))
    k = img.shape[1] // (x1 - x0)
    assert k >= 2 and img.shape[:2] == (k * (y1 - y0), k * (x1 - x0))


def test_walls_settings_file(tmp_path):
    toml = tmp_path / "recipe.toml"
    toml.write_text("[walls]\ncanny_low = 15.0\nransac_threshold_px = 2.5\n")
    r = run("walls", SEED, "--mm-per-px", "0.35", "--settings", toml, "--json")
    assert r.exit_code == 0, r.output
    toml.write_text("[walls]\ncanny_lo = 15.0\n")
    r = run("walls", SEED, "--mm-per-px", "0.35", "--settings", toml)
    assert r.exit_code == 1 and "canny_lo" in r.stderr


def test_walls_settings_by_recipe_name(tmp_path):
    """--settings takes an installed recipe's [walls] table by name: the thin-tube recipe on a
    rendered 2 mm tube bent at 13 mm (the renderer's truth), and a name that is neither a
    file nor a recipe is exit 1 with the installed names."""
    from coast_vision.sim.carm import render

    img, t = render(a_mm=12, delta_mm=13, theta_deg=75, turn="right", mm_per_px=0.3,
                    size_px=256, seed=1, vessel_diameter_mm=2.0, wall_mm=0.3,
                    mu_lumen_per_mm=1.5, mu_wall_per_mm=0.3, exit_mm=8, text=False,
                    require_in_view_mm=5)
    png = tmp_path / "tube.png"
    assert cv2.imwrite(str(png), img)
    start = f"{t['start_px'][0]},{t['start_px'][1]}"
    r = run("walls", png, "--mm-per-px", "0.3", "--start", start, "--settings", "tube_phantom",
            "--json")
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["delta_mm"] == pytest.approx(13.0, rel=0.02)
    assert d["theta_deg"] == pytest.approx(75.0, abs=1.0)
    r = run("batch", png, "--out", tmp_path / "b", "--mm-per-px", "0.3", "--start", start,
            "--settings", "tube_phantom", "--quiet")
    assert r.exit_code == 0, r.output
    assert json.loads((tmp_path / "b" / "summary.json").read_text())["settings"][
        "max_width_mm"] == 6.0
    for cmd in (("walls", png, "--mm-per-px", "0.3"), ("batch", png, "--out", tmp_path / "c")):
        r = run(*cmd, "--settings", "tubes")
        assert r.exit_code == 1 and "no recipe named 'tubes'" in r.stderr
        assert "tube_phantom" in r.stderr


def test_batch_cli(tmp_path):
    out = tmp_path / "out"
    r = run("batch", sample_path("carm", "seed_path.png"), sample_path("carm", "empty_fov.png"),
            "--out", out, "--mm-per-px", "0.35")
    assert r.exit_code == 0, r.output
    assert "[2/2]" in r.stderr and "error: no vessel" in r.stderr
    rows = list(csv.DictReader((out / "results.csv").open()))
    assert [row["status"] for row in rows] == ["ok", "error"]
    assert float(rows[0]["delta_mm"]) == pytest.approx(159.6, rel=0.01)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["ok"] == 1 and summary["errors"] == 1
    # one frame per source: a mean without a spread
    line = next(ln for ln in r.stdout.splitlines() if "seed_path.png" in ln)
    line = line.split("seed_path.png: ", 1)[1]  # (the path's own letters: a clone in
    # /tmp/tmp.r7QYuCTBCV failed "CV not in line")
    assert "delta 159." in line and "+-" not in line and "CV" not in line
    # a source whose every frame failed says why on its line
    line = next(ln for ln in r.stdout.splitlines() if "empty_fov.png" in ln)
    assert "1 frame, all failed: " in line and "no vessel" in line
    # a folder of frames: the spread, and delta's coefficient of variation (issue 3's figure)
    d = tmp_path / "series"
    d.mkdir()
    for i in range(2):
        (d / f"f{i}.png").write_bytes(SEED.read_bytes())
    r = run("batch", d, "--out", tmp_path / "out2", "--mm-per-px", "0.35", "--quiet")
    assert r.exit_code == 0, r.output
    (line,) = [ln for ln in r.stdout.splitlines() if "series" in ln]  # the folder is one
    assert "2 frames, 0 failed" in line and "+-0.00 mm (CV 0.00 %)" in line
    # a folder whose every frame failed: the most frequent message on its line
    bad = tmp_path / "bad"
    bad.mkdir()
    for i in range(3):
        (bad / f"f{i}.png").write_bytes(sample_path("carm", "empty_fov.png").read_bytes())
    (bad / "f9.png").write_bytes(b"not a png")
    # (no frame of the run gave a path: exit 1 after the files and the summary are written,
    # so that `coast batch ... && next-step` stops; a run with some frames read exits 0, above)
    r = run("batch", bad, "--out", tmp_path / "out3", "--mm-per-px", "0.35", "--quiet")
    assert r.exit_code == 1, r.output
    (line,) = [ln for ln in r.stdout.splitlines() if "bad" in ln]
    assert "4 frames, all failed: " in line and "no vessel" in line
    assert "the most frequent of 2 messages" in line
    assert r.stderr.startswith("error: no frame gave a path (4 frames); the reasons are in "
                               "results.csv and drawn in overlays/ in ")
    assert "Traceback" not in r.output and (tmp_path / "out3" / "results.csv").is_file()
    r = run("batch", bad, "--out", tmp_path / "out3", "--mm-per-px", "0.35", "--json",
            "--quiet")
    assert r.exit_code == 1 and json.loads(r.stdout)["ok"] == 0
    assert "out3: no vessel" in r.stderr  # no line per source: the reason in the error
    assert sorted(p.name for p in (out / "overlays").iterdir()) == [
        "empty_fov_f0000.png", "seed_path_f0000.png"]
    r = run("batch", sample_path("carm", "seed_path.png"), "--out", out, "--mm-per-px", "0.35",
            "--no-overlays", "--json", "--quiet")
    assert r.exit_code == 0 and r.stderr == ""
    assert json.loads(r.stdout)["frames"] == 1
    assert not (out / "overlays" / "empty_fov_f0000.png").exists()


def test_batch_cli_overlay_width(tmp_path):
    import cv2

    src = sample_path("carm", "seed_path.png")
    width = cv2.imread(str(src), cv2.IMREAD_UNCHANGED).shape[1]
    widths = {}
    for opt in ("200", "0"):
        out = tmp_path / f"w{opt}"
        r = run("batch", src, "--out", out, "--mm-per-px", "0.35", "--overlay-width", opt,
                "--quiet")
        assert r.exit_code == 0, r.output
        widths[opt] = cv2.imread(str(out / "overlays" / "seed_path_f0000.png")).shape[1]
    assert widths["200"] == 200
    assert widths["0"] >= width  # the frame's own size (and any side panel)


def test_batch_cli_overlay_format_jpg(tmp_path):
    import cv2

    src = sample_path("carm", "seed_path.png")
    pngs = tmp_path / "png"
    r = run("batch", src, "--out", pngs, "--mm-per-px", "0.35", "--quiet")
    assert r.exit_code == 0, r.output
    out = tmp_path / "jpg"
    r = run("batch", src, "--out", out, "--mm-per-px", "0.35", "--overlay-format", "jpg",
            "--quiet")
    assert r.exit_code == 0, r.output
    assert [p.name for p in (out / "overlays").iterdir()] == ["seed_path_f0000.jpg"]
    row = next(csv.DictReader((out / "results.csv").open()))
    assert row["overlay"] == "overlays/seed_path_f0000.jpg"
    jpg = cv2.imread(str(out / "overlays" / "seed_path_f0000.jpg"))
    png = cv2.imread(str(pngs / "overlays" / "seed_path_f0000.png"))
    assert jpg.shape == png.shape  # the same drawing, lossy: within a few gray levels
    assert np.median(np.abs(jpg.astype(int) - png)) <= 3
    assert (out / "overlays" / "seed_path_f0000.jpg").stat().st_size \
        < (pngs / "overlays" / "seed_path_f0000.png").stat().st_size
    r = run("batch", src, "--out", tmp_path / "x", "--overlay-format", "gif")
    assert r.exit_code == 2


def test_batch_cli_plot(tmp_path):
    import cv2

    out = tmp_path / "out"
    r = run("batch", SEED, sample_path("carm", "empty_fov.png"), "--out", out,
            "--mm-per-px", "0.35", "--no-overlays", "--plot", "--quiet")
    assert r.exit_code == 0, r.output
    assert cv2.imread(str(out / "summary.png")) is not None
    assert str(out / "summary.png") in r.stdout


def test_batch_cli_errors(tmp_path):
    r = run("batch", "--out", tmp_path / "o")
    assert r.exit_code == 2
    r = run("batch", tmp_path / "missing", "--out", tmp_path / "o")
    assert r.exit_code == 1 and "no such file" in r.stderr
    r = run("batch", SEED, "--mm-per-px", "nan", "--out", tmp_path / "o")
    assert r.exit_code == 2 and "not a finite number" in r.output
    assert not (tmp_path / "o").exists()
    r = run("batch", SEED, "--mm-per-px", "0.35", "--out", tmp_path / "o", "--scheduler",
            "garbage")
    assert r.exit_code == 1 and "cannot reach the Dask scheduler" in r.stderr
    # a --mm-per-px that overrides a file's own different spacing is said, on the row and once
    r = run("batch", sample_path("carm", "dicom_path.dcm"), SEED, "--mm-per-px", "0.35",
            "--out", tmp_path / "sp", "--quiet")
    assert r.exit_code == 0
    assert "overrode the spacing of 1 frame whose files carry their own" in r.stderr
    rows = list(csv.DictReader((tmp_path / "sp" / "results.csv").open()))
    assert "--mm-per-px 0.35 overrides the file's 0.3 mm/px" in rows[0]["message"]
    assert "overrides" not in rows[1]["message"]  # the PNG has none of its own
    # and the columns say where each row's spacing came from, and the file's own
    assert [(rw["mm_per_px"], rw["mm_per_px_source"], rw["file_mm_per_px"]) for rw in rows] == \
        [("0.35", "user", "0.3"), ("0.35", "user", "")]
    r = run("batch", sample_path("carm", "dicom_path.dcm"), SEED, "--out", tmp_path / "own",
            "--quiet")  # without --mm-per-px: the DICOM's own, and the PNG has none
    rows = list(csv.DictReader((tmp_path / "own" / "results.csv").open()))
    assert r.exit_code == 0 and "overrode" not in r.stderr
    assert [(rw["status"], rw["mm_per_px"], rw["mm_per_px_source"]) for rw in rows] == \
        [("ok", "0.3", "PixelSpacing"), ("error", "", "none")]
    # what was left out is said, and a file given twice is read once
    d = tmp_path / "mixd"
    (d / "deeper").mkdir(parents=True)
    (d / "deeper" / "f.png").write_bytes(SEED.read_bytes())
    (d / "f.png").write_bytes(SEED.read_bytes())
    (d / "notes.txt").write_text("x")
    r = run("batch", d, d / "f.png", "--mm-per-px", "0.35", "--out", tmp_path / "o", "--quiet")
    assert r.exit_code == 0 and r.stdout.startswith("1 frame, 1 ok")
    for said in ("deeper: a folder inside", "notes.txt: not an image", "f.png: given twice"):
        assert f"warning: skipped {d}" in r.stderr and said in r.stderr
    r = run("batch", d / "deeper" / "..", "--mm-per-px", "0.35", "--out", tmp_path / "o2")
    assert r.exit_code == 0  # the same folder by another name
    r = run("batch", tmp_path / "mixd" / "deeper" / "f.png", tmp_path / "mixd" / "f.png",
            "--mm-per-px", "0.35", "--out", tmp_path / "o3", "--quiet")
    assert r.exit_code == 0 and r.stdout.startswith("2 frames, 2 ok")
    (tmp_path / "only_sub" / "inner").mkdir(parents=True)
    r = run("batch", tmp_path / "only_sub", "--out", tmp_path / "o4")
    assert r.exit_code == 1 and "no frames in" in r.stderr and "inner: a folder inside" in r.stderr
    assert "give image files (PNG, JPEG, TIFF, ...), DICOM files or videos" in r.stderr
    r = run("batch", SEED, "--mm-per-px", "0.35", "--out", tmp_path / "o5", "--overlay-width",
            "5")
    assert r.exit_code == 2 and "too narrow" in r.output and not (tmp_path / "o5").exists()
    # every frame failing without overlays: the message does not point at overlays/
    r = run("batch", sample_path("carm", "empty_fov.png"), "--mm-per-px", "0.3", "--out",
            tmp_path / "o", "--no-overlays", "--quiet")
    assert r.exit_code == 1 and "reasons are in results.csv in" in r.stderr
    assert not (tmp_path / "o" / "overlays").exists()


def test_walls_says_when_theta_is_a_lower_bound(tmp_path, fov_cut_frame):
    """A bend that runs off the field of view: the table marks theta as a lower bound, stderr
    warns, the JSON has bend_cut; the whole seed path does not."""
    img, t = fov_cut_frame
    frame = tmp_path / "cut.png"
    cv2.imwrite(str(frame), img)
    start = f"{t['start_px'][0]},{t['start_px'][1]}"
    r = run("walls", frame, "--mm-per-px", 0.35, "--start", start)
    assert r.exit_code == 0
    assert re.search(r"theta .* deg  \(at least: the bend runs off the view\)", r.stdout)
    assert "warning: the bend runs off the edge of the view" in r.stderr
    r = run("walls", frame, "--mm-per-px", 0.35, "--start", start, "--json")
    assert json.loads(r.stdout)["bend_cut"] is True
    seed = sample_path("carm", "seed_path.png")
    r = run("walls", seed, "--mm-per-px", 0.35, "--json")
    assert r.exit_code == 0 and json.loads(r.stdout)["bend_cut"] is False
    assert "runs off" not in r.stderr


def test_walls_warns_when_the_entry_is_a_guess():
    """right_wire's vessel runs out of the view at both straights: without --start the CLI
    says the direction of travel is a guess (on stderr), with it nothing."""
    frame = sample_path("carm", "right_wire.png")
    t = json.loads(sample_path("carm", "right_wire.json").read_text())
    r = run("walls", frame, "--mm-per-px", t["mm_per_px"], "--json")
    assert r.exit_code == 0
    assert "warning: no start point given" in r.stderr and "--start" in r.stderr
    assert json.loads(r.stdout)["entry_guessed"] is True
    r = run("walls", frame, "--mm-per-px", t["mm_per_px"], "--start",
            f"{t['start_px'][0]},{t['start_px'][1]}")
    assert r.exit_code == 0 and "warning" not in r.stderr


def test_batch_says_lower_bounds_and_guessed_entries_on_its_lines(tmp_path, fov_cut_frame):
    """coast batch's progress line marks a theta that is a lower bound (">=") and a guessed
    entry, and the per-source line counts them (they were only in summary.json)."""
    img, _ = fov_cut_frame
    d = tmp_path / "in"
    d.mkdir()
    cv2.imwrite(str(d / "a_cut.png"), img)
    r = run("batch", d, "--mm-per-px", 0.35, "--out", tmp_path / "o", "--no-overlays")
    assert r.exit_code == 0
    assert re.search(r"\[1/1\] .*a_cut.png #0: delta [\d.]+ mm theta >= [\d.]+ deg", r.stderr)
    assert "with theta only a lower bound (the bend runs off the view)" in r.stdout
    t = json.loads(sample_path("carm", "right_wire.json").read_text())
    r = run("batch", sample_path("carm", "right_wire.png"), "--mm-per-px", t["mm_per_px"],
            "--out", tmp_path / "g", "--no-overlays")
    assert r.exit_code == 0 and "(entry a guess: no --start)" in r.stderr
    assert "1 with the entry a guess (no --start)" in r.stdout and "lower bound" not in r.stdout


def test_walls_says_when_mm_per_px_overrides_the_files_own(tmp_path):
    """--mm-per-px that differs from a DICOM's own spacing is said once on stderr (coast batch
    says it on the row); the same value, or a PNG without one, says nothing."""
    dcm = sample_path("carm", "dicom_path.dcm")
    t = json.loads(sample_path("carm", "dicom_path.json").read_text())
    r = run("walls", dcm, "--mm-per-px", "0.35", "--json")
    assert r.exit_code == 0
    assert r.stderr.count("warning: --mm-per-px 0.35 overrides the file's 0.3 mm/px (its "
                          "PixelSpacing)") == 1
    r = run("walls", dcm, "--mm-per-px", t["mm_per_px"], "--json")
    assert r.exit_code == 0 and "overrides" not in r.stderr
    r = run("walls", SEED, "--mm-per-px", "0.35", "--json")
    assert r.exit_code == 0 and "overrides" not in r.stderr



def test_walls_and_batch_say_a_frame_was_read_at_a_coarser_resolution(tmp_path):
    """The seed frame scaled up 3x (walls 85 px apart, falling over some 10 px) is read at half
    its resolution: the table's scale row, the JSON's downsample, the batch's column, count and
    progress line say so."""
    img = cv2.resize(cv2.imread(str(SEED), cv2.IMREAD_UNCHANGED), None, fx=3, fy=3,
                     interpolation=cv2.INTER_CUBIC)
    big = tmp_path / "frames" / "seed_x3.png"
    big.parent.mkdir()
    cv2.imwrite(str(big), img)
    mm = TRUTH["mm_per_px"] / 3
    start = ",".join(f"{3 * v + 1:.2f}" for v in TRUTH["start_px"])  # resize: u -> 3 u + 1
    r = run("walls", big, "--mm-per-px", mm, "--start", start)
    assert r.exit_code == 0, r.output
    assert re.search(r"^scale\s+read at 1/2 of the frame's resolution", r.stdout, re.M)
    assert re.search(r"^delta\s+159\.\d", r.stdout, re.M)
    d = json.loads(run("walls", big, "--mm-per-px", mm, "--start", start, "--json").stdout)
    assert d["downsample"] == 2 and d["mm_per_px"] == pytest.approx(mm)
    assert d["a_mm"] == pytest.approx(TRUTH["a_mm"], abs=0.5)
    # the seed frame itself: read at its own resolution, no scale row
    r = run("walls", SEED, "--mm-per-px", TRUTH["mm_per_px"], "--start", START)
    assert "scale" not in r.stdout and json.loads(
        run("walls", SEED, "--mm-per-px", TRUTH["mm_per_px"], "--json").stdout)["downsample"] == 1
    out = tmp_path / "out"
    r = run("batch", big.parent, "--out", out, "--mm-per-px", mm, "--start", start,
            "--no-overlays")
    assert r.exit_code == 0, r.output
    assert "(read at 1/2 of the resolution: soft walls)" in r.stderr
    with (out / "results.csv").open() as fh:
        row = next(csv.DictReader(fh))
    assert row["status"] == "ok" and row["downsample"] == "2"
    summary = json.loads((out / "summary.json").read_text())
    assert next(iter(summary["sources"].values()))["coarser"] == 1
