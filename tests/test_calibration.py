"""Tests of checkerboard calibration (coast_vision.calibration) on boards rendered through a lens
with known distortion (coast_vision.sim.camera.render_checkerboard)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from coast_vision import calibration as cal
from coast_vision.errors import CalibrationError
from coast_vision.sim import camera


@pytest.fixture(scope="module")
def views():
    return camera.checkerboard_views(7, seed=5, image_size=(640, 480), noise=1.0)


@pytest.fixture(scope="module")
def calib(views):
    return cal.calibrate_checkerboard([v for v, _ in views], square_mm=5.0, pattern=(9, 6))


def test_recovers_intrinsics_distortion_and_mm_per_px(views, calib):
    truth = views[0][1]
    k_true = np.array(truth["camera_matrix"])
    assert np.allclose(calib.K[[0, 1], [0, 1]], k_true[[0, 1], [0, 1]], rtol=0.01)
    assert np.allclose(calib.K[:2, 2], k_true[:2, 2], atol=3.0)
    assert calib.rms_px < 0.2
    # the distortion field itself: undistorting the true distorted corners of a tilted view
    # lands them where the ideal pinhole camera projects them
    import cv2

    img_t = views[2][1]
    obj = np.zeros((54, 3))
    obj[:, :2] = np.mgrid[0:9, 0:6].T.reshape(-1, 2) * 5.0
    ideal, _ = cv2.projectPoints(
        obj, np.array(img_t["rvec"]), np.array(img_t["tvec"]), k_true, None
    )
    und = cal.undistort_points(np.array(img_t["corners_px"]), calib)
    assert np.max(np.hypot(*(und - ideal.reshape(-1, 2)).T)) < 0.5
    # mm/px in the reference (fronto-parallel) board plane
    assert calib.mm_per_px == pytest.approx(truth["mm_per_px_center"], rel=0.005)
    assert calib.mm_per_px_anisotropy < 0.01


def test_toml_round_trip(calib, tmp_path):
    p = tmp_path / "camera.toml"
    cal.save_calibration(p, calib)
    back = cal.load_calibration(p)
    assert back == calib


def test_undistort_straightens_a_distorted_view(views, calib):
    img, truth = views[0]
    und = cal.undistort(img, calib)
    c = cal.find_corners(und, (9, 6))
    assert c is not None

    # after undistortion, each row of corners lies on a straight line
    def row_deviation(corners):
        out = []
        for r in corners.reshape(6, 9, 2):
            a, b = r[0], r[-1]
            u = (b - a) / np.hypot(*(b - a))
            out.append(np.max(np.abs(u[0] * (r[:, 1] - a[1]) - u[1] * (r[:, 0] - a[0]))))
        return max(out)

    dev = row_deviation(c)
    dev_raw = row_deviation(cal.find_corners(img, (9, 6)))
    assert dev < 0.3 < dev_raw


def test_errors_name_the_problem(views, calib, tmp_path):
    blank = np.full((480, 640), 128, np.uint8)
    with pytest.raises(CalibrationError, match="found in 1 of 3 views"):
        cal.calibrate_checkerboard([views[0][0], blank, blank], square_mm=5.0)
    with pytest.raises(CalibrationError, match="reference view"):
        cal.calibrate_checkerboard([blank] + [v for v, _ in views[:4]], square_mm=5.0, reference=0)
    with pytest.raises(CalibrationError, match="different sizes"):
        cal.calibrate_checkerboard([views[0][0], blank[:100]], square_mm=5.0)
    with pytest.raises(CalibrationError, match="calibration is for 640 x 480"):
        cal.undistort(np.zeros((100, 100), np.uint8), calib)
    bad = tmp_path / "bad.toml"
    bad.write_text("[camera]\nmm_per_px = 0.1\n")
    with pytest.raises(CalibrationError, match="lacks the key"):
        cal.load_calibration(bad)
    with pytest.raises(CalibrationError, match="no such file"):
        cal.load_calibration(tmp_path / "missing.toml")


def test_load_refuses_tables_and_keys_it_does_not_read(calib, tmp_path):
    """A misspelt key (mm_per_pix) or table ([boardd]) was silently left out; a file that is not
    UTF-8 text raised a UnicodeDecodeError. What save_calibration writes still loads."""
    p = tmp_path / "camera.toml"
    cal.save_calibration(p, calib)
    good = p.read_text()
    for old, new, said in (
        ("rms_px =", "mm_per_pix = 0.5\nrms_px =",
         r"unknown key\(s\) in \[camera\]: mm_per_pix \(did you mean 'mm_per_px'\?\)"),
        ("[board]", "[boardd]", r"unknown table \[boardd\] \(did you mean 'board'\?\)"),
        ("[camera]", "units = 'mm'\n[camera]", r"the key units is outside any table"),
    ):
        p.write_text(good.replace(old, new, 1))
        with pytest.raises(CalibrationError, match=rf"camera.toml: {said}"):
            cal.load_calibration(p)
    p.write_bytes("# étalonnage\n".encode("latin-1") + good.encode())
    with pytest.raises(CalibrationError, match=r"cannot read .*camera.toml: not UTF-8 text"):
        cal.load_calibration(p)


def test_reference_and_square_size_out_of_range_and_an_unwritable_file(views, calib, tmp_path):
    images = [v for v, _ in views[:4]]
    with pytest.raises(CalibrationError, match=r"reference view 99 is out of range: 4 views "
                                               r"were given, numbered 0..3"):
        cal.calibrate_checkerboard(images, square_mm=5.0, reference=99)
    for bad in (1e300, 0.0, 1e-300):
        with pytest.raises(CalibrationError, match="square size must be 0.001 to 1000 mm"):
            cal.calibrate_checkerboard(images, square_mm=bad)
    (tmp_path / "afile").write_text("")
    from coast_vision.errors import OutputWriteError

    with pytest.raises(OutputWriteError, match="cannot write .*afile is a file, not a folder"):
        cal.save_calibration(tmp_path / "afile" / "camera.toml", calib)


BOARD = Path(__file__).resolve().parents[1] / "sample_images" / "camera" / "checkerboard"


def _calibrate(*args):
    from click.testing import CliRunner

    from coast_vision.cli.main import cli

    return CliRunner().invoke(cli, ["calibrate", "checkerboard", str(BOARD), *map(str, args)])


def test_cli_refuses_bad_options_before_the_work(tmp_path):
    """An out-of-range --reference said 'has no detected board'; --square-mm 1e300 leaked a
    RuntimeWarning and an OpenCV assertion; an unwritable or empty --out was a traceback after
    the calibration. All are now refused with the reason, the --out ones before any work."""
    out = tmp_path / "c.toml"
    r = _calibrate("--square-mm", 5, "--reference", 99, "--out", out)
    assert r.exit_code == 2 and "view 99 is out of range: 5 views were read, numbered 0..4" \
        in r.output
    r = _calibrate("--square-mm", "1e300", "--out", out)
    assert r.exit_code == 2 and "--square-mm" in r.output and "RuntimeWarning" not in r.output
    (tmp_path / "afile").write_text("")
    r = _calibrate("--square-mm", 5, "--out", tmp_path / "afile" / "x.toml")
    assert r.exit_code == 1 and isinstance(r.exception, SystemExit)
    assert "afile is a file, not a folder" in r.output and "views read" not in r.output
    r = _calibrate("--square-mm", 5, "--out", "")
    assert r.exit_code == 2 and "an empty file name" in r.output
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


def test_cli_writes_a_calibration_that_loads_back(tmp_path):
    """The file `coast calibrate checkerboard --out` writes loads with load_calibration (the
    sample board: 9x6 inner corners, 5 mm squares, 5 views)."""
    out = tmp_path / "c.toml"
    r = _calibrate("--square-mm", 5, "--out", out)
    assert r.exit_code == 0, r.output
    back = cal.load_calibration(out)
    assert back.n_views == 5 and back.pattern == (9, 6) and back.square_mm == 5.0
    assert back.rms_px < 0.2
    assert back.mm_per_px == pytest.approx(0.130208, rel=0.005)  # truth.json mm_per_px_center
