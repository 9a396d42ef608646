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


def test_load_refuses_a_camera_matrix_that_cannot_undistort(calib, tmp_path):
    """A NaN in camera_matrix was taken (undistort then gave an all-black frame); a zero or
    negative focal length, a last row other than 0 0 1, a NaN distortion or an infinite
    mm_per_px too."""
    p = tmp_path / "camera.toml"
    cal.save_calibration(p, calib)
    good = p.read_text()
    fx = repr(calib.camera_matrix[0][0])
    k_line = next(line for line in good.splitlines() if line.startswith("camera_matrix"))
    d_line = next(line for line in good.splitlines() if line.startswith("dist_coeffs"))
    for old, new, said in (
        (fx, "nan", "camera_matrix must be"),
        (fx, "0.0", "focal lengths fx, fy > 0"),
        (fx, "-500.0", "focal lengths fx, fy > 0"),
        (k_line, "camera_matrix = [[500.0, 0.0, 320.0], [0.0, 500.0, 240.0], [0.0, 0.0, 0.0]]",
         r"\[0, 0, 1\]"),
        (d_line, "dist_coeffs = [nan, 0.0, 0.0, 0.0, 0.0]", "dist_coeffs must be finite"),
        (f"mm_per_px = {calib.mm_per_px!r}", "mm_per_px = inf", "mm_per_px must be finite"),
    ):
        p.write_text(good.replace(old, new, 1))
        with pytest.raises(CalibrationError, match=rf"camera.toml: \[camera\] .*{said}"):
            cal.load_calibration(p)


def test_find_corners_takes_what_converts_and_refuses_the_rest_clearly(views):
    """(H, W, 1), float RGB (0..1 or 0..255), bool and 16-bit views find the same corners;
    a 2-channel view is grey + alpha. A 5 x 5 or 4 x 4000 image, a 1-D array, None, and a
    pattern (2, 2), (9.5, 6) or '9x6' were raw cv2 errors (or a TypeError): CalibrationError."""
    img = views[0][0]
    ref = cal.find_corners(img, (9, 6))
    assert ref is not None
    bgr = np.dstack([img] * 3)
    for same in (img[:, :, None], bgr.astype(np.float64) / 255.0, bgr.astype(np.float32),
                 img.astype(np.uint16) * 257, np.dstack([img, np.full_like(img, 255)])):
        c = cal.find_corners(same, (9, 6))
        assert c is not None and np.max(np.abs(c - ref)) < 0.05
    for bad, said in ((np.zeros((5, 5), np.uint8), "too small"),
                      (np.zeros((4, 4000), np.uint8), "too small"),
                      (np.zeros(100, np.uint8), "got shape"),
                      (np.zeros((48, 64, 5), np.uint8), "colour channels"),
                      (None, "expected an image array")):
        with pytest.raises(CalibrationError, match=said):
            cal.find_corners(bad, (9, 6))
    for bad in ((2, 2), (9.5, 6), "9x6", (9,), None):
        with pytest.raises(CalibrationError, match="pattern must"):
            cal.find_corners(img, bad)
    with pytest.raises(CalibrationError, match="pattern must"):
        cal.calibrate_checkerboard([img] * 3, square_mm=5.0, pattern=(9.5, 6))


def test_calibrate_takes_a_generator_and_undistort_any_image_dtype(views, calib):
    """A generator of views was a TypeError (no len()); undistort of a bool or int64 frame a
    cv2 error, of a 1-D array an IndexError."""
    gen = cal.calibrate_checkerboard((v for v, _ in views), square_mm=5.0, pattern=(9, 6))
    assert gen == calib
    with pytest.raises(CalibrationError, match="sequence of views"):
        cal.calibrate_checkerboard(5, square_mm=5.0)
    img = views[0][0]
    und = cal.undistort(img, calib)
    as64 = cal.undistort(img.astype(np.int64), calib)
    assert as64.dtype == np.int64 and as64.shape == img.shape
    assert np.max(np.abs(as64 - und.astype(np.int64))) <= 1
    mask = img > 128
    und_mask = cal.undistort(mask, calib)
    assert und_mask.dtype == np.bool_ and und_mask.shape == mask.shape
    assert np.mean(und_mask == (und > 128)) > 0.98
    for bad, said in ((np.zeros(640), "got shape"), (None, "expected an image array")):
        with pytest.raises(CalibrationError, match=said):
            cal.undistort(bad, calib)


def test_views_of_one_pose_are_refused_and_too_few_views_say_so(views, calib):
    """Three copies of one view (a file given thrice): refused, the copies named (it
    calibrated to rms 0.03 px with a focal length 2.6x the truth); two copies among three
    other poses are taken; one or two views that all show the board are not told to check
    the pattern."""
    one = views[0][0]
    with pytest.raises(CalibrationError, match=r"found in 3 views, but they show only 1 "
                                               r"different pose.*views 0 and 1, 0 and 2"):
        cal.calibrate_checkerboard([one, one, one], square_mm=5.0)
    c = cal.calibrate_checkerboard([one, one] + [v for v, _ in views[1:5]], square_mm=5.0)
    assert c.n_views >= 4 and c.mm_per_px == pytest.approx(calib.mm_per_px, rel=0.01)
    with pytest.raises(CalibrationError, match=r"found in all 2 view\(s\) given; at least 3") as ei:
        cal.calibrate_checkerboard([one, views[1][0]], square_mm=5.0)
    assert "--pattern" not in str(ei.value)


def test_flat_views_leave_the_focal_length_open_but_map_the_board_plane():
    """Views of a board lying flat on the table (fronto-parallel, shifted and turned in its
    plane: what a top-view camera over a table gets) do not fix the focal length: it comes out
    far off, with a distortion to match. The calibration is still right where the wire is, in
    the board's plane: every pixel of the frame maps to that plane within about a pixel."""
    import cv2

    rng = np.random.default_rng(1)
    w, h, cols, rows, sq = 720, 540, 9, 6, 5.0
    imgs, truths = [], []
    for i in range(8):
        z = 1.1 * w * (cols + 1) * sq / (rng.uniform(0.55, 0.75) * w)
        tv = (-(cols - 1) * sq / 2 + rng.uniform(-0.12, 0.12) * z / 1.1,
              -(rows - 1) * sq / 2 + rng.uniform(-0.12, 0.12) * z * h / (1.1 * w), z)
        img, tr = camera.render_checkerboard(rvec=(0.0, 0.0, float(rng.uniform(-0.3, 0.3))),
                                             tvec=tv, seed=100 + i)
        imgs.append(img)
        truths.append(tr)
    c = cal.calibrate_checkerboard(imgs, square_mm=sq)
    kt, dt = np.array(truths[0]["camera_matrix"]), np.array(truths[0]["dist_coeffs"])
    # (the focal length came out 1620 px for 792, k1 -0.75 for -0.18, when this was written)
    # where each pixel of a grid over the whole frame sees the reference board's plane: truth
    # (the renderer's camera) against the calibration (undistort, then the reference view's
    # homography to board millimetres)
    rv, tv = np.array(truths[0]["rvec"], float), np.array(truths[0]["tvec"], float)
    rot, _ = cv2.Rodrigues(rv)
    gx, gy = np.meshgrid(np.linspace(20, w - 20, 18), np.linspace(20, h - 20, 14))
    pix = np.stack([gx.ravel(), gy.ravel()], 1)
    ray = np.column_stack([cv2.undistortPoints(pix.reshape(-1, 1, 2), kt, dt).reshape(-1, 2),
                           np.ones(pix.shape[0])])
    nrm = rot[:, 2]
    world = ray * ((nrm @ tv) / (ray @ nrm))[:, None]
    board = (rot.T @ (world - tv).T).T[:, :2]
    ref = cal.find_corners(imgs[0], (cols, rows)).astype(np.float64)
    hom, _ = cv2.findHomography(cv2.undistortPoints(ref.reshape(-1, 1, 2), c.K, c.dist, None,
                                                    c.K).reshape(-1, 2),
                                cal._board_points((cols, rows), sq)[:, :2], 0)
    und = cv2.undistortPoints(pix.reshape(-1, 1, 2), c.K, c.dist, None, c.K).reshape(-1, 2)
    q = hom @ np.column_stack([und, np.ones(len(und))]).T
    err_px = np.hypot(*((q[:2] / q[2]).T - board).T) / c.mm_per_px
    assert np.median(err_px) < 0.1 and err_px.max() < 2.0  # (0.012 and 0.21 px when written)
