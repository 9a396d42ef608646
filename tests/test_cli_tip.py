"""Tests of ``coast tip`` and ``coast calibrate checkerboard`` on rendered frames and samples."""

from __future__ import annotations

import csv
import json

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from coast_vision.cli.main import cli
from coast_vision.io import write_image_atomic
from coast_vision.sample_images import sample_path
from coast_vision.sim import camera

KEYS = [
    "kappa_per_m",
    "radius_mm",
    "kappa_std_per_m",
    "bend_angle_deg",
    "junction_px",
    "tip_px",
    "tip_heading_deg",
    "rms_px",
    "n_points",
    "tip_in_view",
]


def run(args):
    return CliRunner().invoke(cli, args, catch_exceptions=False)


def test_json_on_a_bundled_sample_matches_its_truth():
    png = sample_path("camera", "tip_k25_xb40_right.png")
    truth = json.loads(png.with_suffix(".json").read_text())
    res = run(
        ["tip", str(png), "--mm-per-px", str(truth["mm_per_px"]), "--notch-side", "right", "--json"]
    )
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    assert all(k in d for k in KEYS)
    assert d["kappa_per_m"] == pytest.approx(truth["kappa_per_m"], abs=0.3)
    assert np.hypot(*(np.array(d["tip_px"]) - truth["tip_px"])) < 2.0


def test_bending_length_and_text_output_and_overlay(tmp_path):
    png = sample_path("camera", "tip_k10_xb50.png")
    out = tmp_path / "overlay.png"
    res = run(
        ["tip", str(png), "--mm-per-px", "0.06", "--bending-length", "50", "--overlay", str(out)]
    )
    assert res.exit_code == 0, res.output
    assert "kappa" in res.stdout and "bending-length" in res.stdout
    img = cv2.imread(str(out))
    assert img is not None and img.shape[0] > 500 and img.shape[1] > 500


def test_csv_on_the_ramp_folder_has_one_row_per_frame_and_low_rmse(tmp_path):
    ramp = sample_path("camera", "ramp")
    out = tmp_path / "ramp.csv"
    res = run(["tip", str(ramp), "--mm-per-px", str(camera.RAMP["mm_per_px"]), "--csv", str(out)])
    assert res.exit_code == 0, res.output
    rows = list(csv.DictReader(out.open()))
    truth = list(csv.DictReader((ramp / "truth.csv").open()))
    assert len(rows) == len(truth) == camera.RAMP["n_frames"]
    assert list(rows[0])[:6] == [
        "frame",
        "t_s",
        "kappa_per_m",
        "kappa_std_per_m",
        "status",
        "message",
    ]
    err = np.array(
        [
            float(r["kappa_per_m"]) - float(t["kappa_per_m"])
            for r, t in zip(rows, truth, strict=True)
        ]
    )
    assert np.sqrt(np.mean(err**2)) <= 0.2
    assert "frame 3: kappa" in res.stderr  # progress on stderr
    # a folder of PNGs has no timing: t_s is empty (it held the frame indices as seconds)
    assert {r["t_s"] for r in rows} == {""}


def test_csv_keeps_failed_frames_as_error_rows(tmp_path):
    folder = tmp_path / "seq"
    folder.mkdir()
    for i, k in enumerate((5.0, None, 12.0)):
        if k is None:
            img = np.full((480, 640), 175, np.uint8)
        else:
            img, _ = camera.render(
                kappa_per_m=k, x_b_mm=30.0, mm_per_px=0.1, seed=i, width=640, height=480
            )
        cv2.imwrite(str(folder / f"f{i}.png"), img)
    out = tmp_path / "seq.csv"
    res = run(["tip", str(folder), "--mm-per-px", "0.1", "--csv", str(out)])
    assert res.exit_code == 0, res.output
    rows = list(csv.DictReader(out.open()))
    assert [r["status"] for r in rows] == ["ok", "error", "ok"]
    assert "no wire" in rows[1]["message"] and rows[1]["kappa_per_m"] == ""
    assert "frame 1: error" in res.stderr


def test_csv_keeps_a_file_that_cannot_be_read_as_an_error_row(tmp_path):
    """A truncated PNG in the folder is its frame's error row with the reader's reason, and
    the count is of every frame (it was left out of the CSV: '2 of 2 frames' for 3 files)."""
    folder = tmp_path / "seq"
    folder.mkdir()
    for i in range(3):
        img, _ = camera.render(kappa_per_m=8.0, x_b_mm=30.0, mm_per_px=0.1, seed=i, width=640,
                               height=480)
        cv2.imwrite(str(folder / f"f{i}.png"), img)
    data = (folder / "f1.png").read_bytes()
    (folder / "f1.png").write_bytes(data[: len(data) // 3])
    out = tmp_path / "seq.csv"
    res = run(["tip", str(folder), "--mm-per-px", "0.1", "--csv", str(out)])
    assert res.exit_code == 0, res.output
    rows = list(csv.DictReader(out.open()))
    assert [(r["frame"], r["status"]) for r in rows] == [("0", "ok"), ("1", "error"), ("2", "ok")]
    assert rows[1]["message"].endswith("f1.png: cannot read: truncated PNG "
                                       f"({len(data) // 3} bytes, no IEND chunk at the end)")
    assert "2 of 3 frames measured" in res.stderr and "frame 1: error" in res.stderr


def test_csv_of_a_truncated_dicom_keeps_its_frames_and_an_error_row_for_the_missing_one(
        tmp_path):
    """A three-frame DICOM cut in its last frame: the CSV has the two measured frames and an
    error row for the third (the run ended with exit 1 at the third frame and wrote no CSV,
    losing the two measured); asked for alone, that frame is the reader's error (exit 1)."""
    import pydicom

    from coast_vision.sim.carm import write_dicom

    imgs = [camera.render(kappa_per_m=k, x_b_mm=30.0, mm_per_px=0.1, seed=i, width=640,
                          height=480)[0] for i, k in enumerate((8.0, 12.0, 16.0))]
    path = tmp_path / "tip.dcm"
    write_dicom(path, imgs[0], mm_per_px=0.1)  # (a camera's frames, in a DICOM cine)
    ds = pydicom.dcmread(path)
    ds.NumberOfFrames = 3
    ds.PixelData = np.stack(imgs).tobytes()
    ds.save_as(path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) - 640 * 240])  # half of frame 2 gone
    out = tmp_path / "tip.csv"
    res = run(["tip", str(path), "--mm-per-px", "0.1", "--csv", str(out)])
    assert res.exit_code == 0, res.output
    rows = list(csv.DictReader(out.open()))
    assert [(r["frame"], r["status"]) for r in rows] == [("0", "ok"), ("1", "ok"), ("2", "error")]
    assert [float(r["kappa_per_m"]) for r in rows[:2]] == pytest.approx([8.0, 12.0], abs=0.3)
    assert "frame 2: the pixel data are truncated" in rows[2]["message"]
    assert "2 of 3 frames measured" in res.stderr
    res = run(["tip", str(path), "--mm-per-px", "0.1", "--frame", "2"])
    assert res.exit_code == 1
    assert "tip.dcm: frame 2: the pixel data are truncated" in res.stderr


def test_errors_exit_1_with_a_message_and_bad_options_exit_2(tmp_path):
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((480, 640), 175, np.uint8))
    res = run(["tip", str(blank), "--mm-per-px", "0.1"])
    assert res.exit_code == 1 and "error:" in res.stderr and "no wire" in res.stderr
    png = sample_path("camera", "tip_k10_xb50.png")
    res = run(["tip", str(png)])  # a PNG has no pixel spacing: the command line must give it
    assert res.exit_code == 2 and "--mm-per-px" in res.stderr and "--calibration" in res.stderr
    res = run(["tip", str(png), "--mm-per-px", "0.06", "--calibration", "x.toml"])
    assert res.exit_code == 2
    res = run(["tip", str(png), "--mm-per-px", "-1"])
    assert res.exit_code == 2
    res = run(["tip", str(png), "--mm-per-px", "0.06", "--roi", "1,2,3"])
    assert res.exit_code == 2


def test_a_guessed_base_is_warned_and_base_makes_it_certain(tmp_path):
    """Both ends of this wire read as blocked (the clamp, and a tip fading into the bright
    background): the base is guessed, wrongly here, and said; --base gives it."""
    # (frame 170 of benchmarks/tip_stress.py's seed 3, as in test_tip)
    img, truth = camera.render(**camera.cluttered_sweep(3, 171)[170])
    png = tmp_path / "f.png"
    write_image_atomic(png, img)
    args = ["tip", str(png), "--mm-per-px", str(truth["mm_per_px"]), "--polarity", "bright",
            "--notch-side", truth["notch_side"], "--json"]
    res = run(args)
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    assert d["kappa_per_m"] * truth["kappa_per_m"] < 0
    assert any("guessed" in w and "--base X,Y" in w for w in d["warnings"])
    assert "guessed" in res.stderr
    bx, by = truth["start_px"]
    res = run(args + ["--base", f"{bx:.0f},{by:.0f}"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    assert d["kappa_per_m"] == pytest.approx(truth["kappa_per_m"], abs=3 * d["kappa_std_per_m"]
                                             + 0.3)
    assert not any("guessed" in w for w in d["warnings"])
    res = run(args + ["--base", "1,2,3"])
    assert res.exit_code == 2 and "--base" in res.stderr


def test_an_roi_off_the_frame_is_a_usage_error(tmp_path):
    """An --roi that leaves less than 16 x 16 px of the frame is the command line's error (exit
    2, naming --roi), as in coast walls: for one frame (it was exit 1, a failed measurement)
    and for a sequence, at its first frame, before any is measured and with no CSV written."""
    png = sample_path("camera", "tip_k10_xb50.png")
    res = run(["tip", str(png), "--mm-per-px", "0.06", "--roi", "5000,5000,100,100"])
    assert res.exit_code == 2 and "--roi" in res.stderr
    assert "leaves less than 16 x 16 pixels" in res.stderr and "Traceback" not in res.output
    seq = tmp_path / "seq"
    seq.mkdir()
    for i in range(2):
        cv2.imwrite(str(seq / f"f{i}.png"), cv2.imread(str(png)))
    out = tmp_path / "k.csv"
    res = run(["tip", str(seq), "--mm-per-px", "0.06", "--roi", "5000,5000,100,100", "--csv",
               str(out)])
    assert res.exit_code == 2 and "--roi" in res.stderr and not out.exists()
    assert "frame 0: error" not in res.stderr  # refused before the first measurement
    # an ROI inside the frame is measured as before
    res = run(["tip", str(png), "--mm-per-px", "0.06", "--roi", "0,0,5000,5000", "--json"])
    assert res.exit_code == 0, res.output


def test_calibrate_then_measure_through_the_calibration(tmp_path):
    k = np.array([[900.0, 0, 322.0], [0, 900.0, 236.0], [0, 0, 1]])
    d = np.array([-0.25, 0.08, 0.0, 0.0, 0.0])
    views = camera.checkerboard_views(
        6, seed=8, image_size=(640, 480), camera_matrix=k, dist_coeffs=d, noise=1.0
    )
    names = []
    for i, (img, _) in enumerate(views):
        p = tmp_path / f"board_{i}.png"
        cv2.imwrite(str(p), img)
        names.append(str(p))
    toml = tmp_path / "camera.toml"
    res = run(
        [
            "calibrate",
            "checkerboard",
            *names,
            "--square-mm",
            "5",
            "--pattern",
            "9x6",
            "--out",
            str(toml),
            "--json",
        ]
    )
    assert res.exit_code == 0, res.output
    info = json.loads(res.stdout)
    assert info["mm_per_px"] == pytest.approx(views[0][1]["mm_per_px_center"], rel=0.01)
    # a tip frame through the same lens: distort an ideal render with the true camera
    mmpp = info["mm_per_px"]
    ideal, truth = camera.render(
        kappa_per_m=15.0,
        x_b_mm=25.0,
        mm_per_px=mmpp,
        seed=3,
        width=640,
        height=480,
        start_px=(60.0, 400.0),
        straight_length_mm=5.0,
        noise=0.5,
    )
    xs, ys = np.meshgrid(np.arange(640, dtype=np.float64), np.arange(480, dtype=np.float64))
    und = (
        cv2.undistortPoints(np.stack([xs.ravel(), ys.ravel()], 1).reshape(-1, 1, 2), k, d, None, k)
        .reshape(480, 640, 2)
        .astype(np.float32)
    )
    distorted = cv2.remap(ideal, und[..., 0], und[..., 1], cv2.INTER_LINEAR)
    frame = tmp_path / "tip.png"
    cv2.imwrite(str(frame), distorted)
    res = run(["tip", str(frame), "--calibration", str(toml), "--json"])
    assert res.exit_code == 0, res.output
    through = json.loads(res.stdout)["kappa_per_m"]
    res = run(["tip", str(frame), "--mm-per-px", str(mmpp), "--json"])
    raw = json.loads(res.stdout)["kappa_per_m"]
    assert abs(through - 15.0) < 0.45  # 3 %
    assert abs(through - 15.0) < abs(raw - 15.0)
    bad = run(["calibrate", "checkerboard", names[0], "--square-mm", "5", "--out", str(toml)])
    assert bad.exit_code == 1 and "at least 3" in bad.stderr
    bad = run(
        [
            "calibrate",
            "checkerboard",
            names[0],
            "--square-mm",
            "5",
            "--pattern",
            "9by6",
            "--out",
            str(toml),
        ]
    )
    assert bad.exit_code == 2


def test_csv_on_a_video_uses_its_frame_times(tmp_path):
    path = tmp_path / "ramp.avi"
    writer = cv2.VideoWriter(
        str(path),
        cv2.VideoWriter_fourcc(*"MJPG"),
        camera.RAMP["fps"],
        (camera.RAMP["width"], camera.RAMP["height"]),
        False,
    )
    if not writer.isOpened():
        pytest.skip("this OpenCV build cannot write MJPG video")
    truth = camera.ramp_truth()[::3]
    for row in truth:
        img, _ = camera.ramp_render(row["frame"], row["kappa_per_m"])
        writer.write(img)
    writer.release()
    out = tmp_path / "video.csv"
    res = run(["tip", str(path), "--mm-per-px", str(camera.RAMP["mm_per_px"]), "--csv", str(out)])
    assert res.exit_code == 0, res.output
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == len(truth)
    assert [float(r["t_s"]) for r in rows] == pytest.approx(
        [i / camera.RAMP["fps"] for i in range(len(truth))]
    )
    err = [float(r["kappa_per_m"]) - t["kappa_per_m"] for r, t in zip(rows, truth, strict=True)]
    assert np.sqrt(np.mean(np.square(err))) <= 0.2  # through JPEG compression


def test_outputs_that_cannot_be_written_are_refused_before_any_work(tmp_path):
    png = str(sample_path("camera", "tip_k10_xb50.png"))
    ramp = str(sample_path("camera", "ramp"))
    blocked = tmp_path / "afile"  # a parent that is a file (as root, a read-only folder is not)
    blocked.write_text("")
    res = run(["tip", png, "--mm-per-px", "0.06", "--overlay", str(blocked / "x.png")])
    assert res.exit_code == 1 and "afile is a file" in res.stderr
    # --csv: refused before the first frame is measured (all results were lost after)
    good = tmp_path / "ok.png"
    res = run(["tip", ramp, "--mm-per-px", "0.1", "--csv", str(blocked / "x.csv"),
               "--overlay", str(good)])
    assert res.exit_code == 1 and "afile is a file" in res.stderr
    assert "frame 0" not in res.stderr and not good.exists()
    res = run(["tip", ramp, "--mm-per-px", "0.1", "--csv", str(tmp_path / "ok.csv"),
               "--overlay", str(blocked / "x.png")])
    assert res.exit_code == 1 and "frame 0" not in res.stderr
    assert not (tmp_path / "ok.csv").exists()  # all the files, or none
    # a format the overlay cannot be drawn in, an empty name, one file for both: usage errors
    for args in (["--overlay", str(tmp_path / "x.xyz")], ["--overlay", str(tmp_path / "x.bmp")],
                 ["--overlay", ""], ["--overlay", " "], ["--csv", ""],
                 ["--csv", str(good), "--overlay", str(good)]):
        res = run(["tip", png, "--mm-per-px", "0.06", *args])
        assert res.exit_code == 2, (args, res.output)
        assert "kappa" not in res.stdout and "frame 0" not in res.stderr
    assert list(tmp_path.iterdir()) == [blocked]


def test_overlay_as_pdf_and_csv_written_together(tmp_path):
    folder = tmp_path / "seq"
    for i, k in enumerate((5.0, 12.0)):
        img, _ = camera.render(
            kappa_per_m=k, x_b_mm=30.0, mm_per_px=0.1, seed=40 + i, width=640, height=480
        )
        write_image_atomic(folder / f"f{i}.png", img)
    out, pdf = tmp_path / "seq.csv", tmp_path / "last.pdf"
    res = run(["tip", str(folder), "--mm-per-px", "0.1", "--csv", str(out), "--overlay", str(pdf)])
    assert res.exit_code == 0, res.output
    assert len(list(csv.DictReader(out.open()))) == 2
    assert pdf.read_bytes().startswith(b"%PDF")


def test_a_bending_length_longer_than_the_wire_in_view_is_said(tmp_path):
    png = str(sample_path("camera", "tip_k10_xb50.png"))  # X_b 50 mm of about 65 mm in view
    res = run(["tip", png, "--mm-per-px", "0.06", "--bending-length", "50", "--json"])
    assert res.exit_code == 0 and json.loads(res.stdout)["warnings"] == []
    assert "warning" not in res.stderr
    res = run(["tip", png, "--mm-per-px", "0.06", "--bending-length", "1e9", "--json"])
    assert res.exit_code == 0, res.output
    (note,) = json.loads(res.stdout)["warnings"]
    assert "longer than the wire in view" in note and "1e+09 mm" in note
    assert f"warning: {note}" in res.stderr
    res = run(["tip", png, "--mm-per-px", "0.06", "--bending-length", "1e9"])
    assert res.exit_code == 0 and "longer than the wire in view" in res.stderr
    # with --csv: on the frame's progress line and in its message column
    out = tmp_path / "one.csv"
    res = run(["tip", png, "--mm-per-px", "0.06", "--bending-length", "1e9", "--csv", str(out)])
    assert res.exit_code == 0, res.output
    (row,) = csv.DictReader(out.open())
    assert row["status"] == "ok" and "longer than the wire in view" in row["message"]
    assert "frame 0: warning: the bending length" in res.stderr
    for bad in ("0", "-5", "nan", "inf"):
        res = run(["tip", png, "--mm-per-px", "0.06", "--bending-length", bad])
        assert res.exit_code == 2 and "--bending-length" in res.stderr


def test_help_gives_the_roi_s_form_and_tells_it_from_the_walls():
    res = run(["tip", "--help"])
    assert res.exit_code == 0 and "--roi X,Y,W,H" in res.stdout and "--roi TEXT" not in res.stdout
    assert "X0,Y0,X1,Y1" in res.stdout
