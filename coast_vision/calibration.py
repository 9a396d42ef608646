"""Camera calibration from checkerboard views: lens distortion, and mm/px in the board's plane.

:func:`calibrate_checkerboard` finds the inner corners of a checkerboard in several views
(``cv2.findChessboardCorners`` + ``cv2.cornerSubPix``), calibrates the camera
(``cv2.calibrateCamera``: intrinsics K and the distortion k1, k2, p1, p2, k3), and measures the
pixel spacing in the plane of the *reference* view (the first image by default): lay the board
where the wire bends, in the wire's plane, for that view. The spacing is that of the undistorted
image (:func:`undistort` keeps K), taken at the image point of the board's centre.

A :class:`CameraCalibration` is saved to and loaded from TOML (:func:`save_calibration`,
:func:`load_calibration`). Pixel coordinates are (x, y) with y down, origin at the centre of the
top-left pixel.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from .errors import CalibrationError, OutputWriteError, SettingsError
from .io import write_text_atomic
from .settings import did_you_mean, load_toml, unknown_names

__all__ = [
    "SQUARE_MM_RANGE",
    "CameraCalibration",
    "find_corners",
    "calibrate_checkerboard",
    "save_calibration",
    "load_calibration",
    "undistort",
    "undistort_points",
]


# The square sizes taken (mm). The board's corners go to OpenCV as float32 millimetres: 1e300
# overflows them to inf (and a tiny size underflows to 0), and OpenCV fails on an assertion.
# Printed or etched boards have squares from about a tenth of a millimetre to some centimetres;
# a square under 1 um or over 1 m is a slip (the size in other units, a lost decimal point).
SQUARE_MM_RANGE = (1e-3, 1e3)


@dataclass(frozen=True)
class CameraCalibration:
    """A calibrated camera.

    Attributes
    ----------
    camera_matrix : 3 x 3 tuple
        Intrinsics K (pixels).
    dist_coeffs : tuple
        OpenCV distortion (k1, k2, p1, p2, k3).
    image_size : (width, height)
        Frame size the calibration applies to.
    mm_per_px : float
        Pixel spacing in the reference view's board plane, in the undistorted image.
    mm_per_px_anisotropy : float
        Relative difference of the spacing along x and y there (0 for a fronto-parallel board);
        above a few percent the reference board was tilted.
    rms_px : float
        RMS reprojection error of the calibration.
    n_views : int
        Views with the board found and used.
    square_mm : float
        Side of one square.
    pattern : (cols, rows)
        Inner corners per row and per column.
    skipped : tuple of int
        Indices of the views where the board was not found.
    """

    camera_matrix: tuple
    dist_coeffs: tuple
    image_size: tuple
    mm_per_px: float
    mm_per_px_anisotropy: float
    rms_px: float
    n_views: int
    square_mm: float
    pattern: tuple
    skipped: tuple = ()

    @property
    def K(self) -> np.ndarray:  # noqa: N802 - the usual name
        return np.array(self.camera_matrix, dtype=np.float64)

    @property
    def dist(self) -> np.ndarray:
        return np.array(self.dist_coeffs, dtype=np.float64)

    def to_dict(self) -> dict[str, Any]:
        return {
            "camera_matrix": [list(r) for r in self.camera_matrix],
            "dist_coeffs": list(self.dist_coeffs),
            "image_size": list(self.image_size),
            "mm_per_px": self.mm_per_px,
            "mm_per_px_anisotropy": self.mm_per_px_anisotropy,
            "rms_px": self.rms_px,
            "n_views": self.n_views,
            "square_mm": self.square_mm,
            "pattern": list(self.pattern),
            "skipped": list(self.skipped),
        }


def _gray_u8(image: Any, what: str = "image") -> np.ndarray:
    """A view as 2-D uint8 (the corner finder's input), or CalibrationError saying what it is.

    Grey (H, W) or (H, W, 1), colour (H, W, 3|4, BGR) or grey + alpha (H, W, 2), any real
    dtype: uint8 as is, others windowed to 8 bits by :func:`coast_vision.frames.to_uint8`
    (floats in 0..1 or 0..255 alike: robust percentiles, as the rest of the project does).
    """
    from .errors import FrameReadError
    from .frames import _image_array, _to_gray, to_uint8

    img = _image_array(image, CalibrationError, what)
    if img.ndim == 3:
        try:
            img = _to_gray(img, order="bgr")
        except FrameReadError as exc:
            raise CalibrationError(f"{what}: {exc} (shape {img.shape})") from None
    if img.ndim != 2:
        raise CalibrationError(
            f"{what}: expected a grey (H, W) or colour (H, W, 3) image, got shape {img.shape}"
        )
    if min(img.shape) < 16:
        raise CalibrationError(
            f"{what}: a {img.shape[1]} x {img.shape[0]} px image is too small to show a "
            "checkerboard (at least 16 px a side)"
        )
    return np.ascontiguousarray(to_uint8(img))


def _pattern(pattern: Any) -> tuple[int, int]:
    """(cols, rows) inner corners as ints, at least 3 x 3; CalibrationError otherwise."""
    try:
        cols, rows = pattern
        ok = all(float(v) == int(v) and not isinstance(v, (str, bytes)) for v in (cols, rows))
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise CalibrationError(
            f"pattern must be two whole numbers (inner corners per row, per column), e.g. "
            f"(9, 6), got {pattern!r}"
        )
    cols, rows = int(cols), int(rows)
    if min(cols, rows) < 3:
        # OpenCV's corner finder asserts on fewer than 3 a side (a 2 x 2 pattern)
        raise CalibrationError(
            f"pattern must be at least 3x3 inner corners (squares minus one per row and per "
            f"column), got {cols}x{rows}"
        )
    return cols, rows


def find_corners(image: np.ndarray, pattern: tuple[int, int]) -> np.ndarray | None:
    """Inner corners of a checkerboard, sub-pixel, in OpenCV's order; None if not found.

    Parameters
    ----------
    image : ndarray
        Grey (H, W) or (H, W, 1), or colour (H, W, 3) view, any real dtype (not uint8:
        windowed to 8 bits by :func:`coast_vision.frames.to_uint8`).
    pattern : (cols, rows)
        Inner corners per row and per column, whole numbers, at least 3 each.

    Returns
    -------
    (cols * rows, 2) float array of (x, y) pixels, or None.

    Raises
    ------
    CalibrationError
        Not an image array, a shape that is not an image, an image smaller than 16 px a side,
        or a pattern that is not two whole numbers of at least 3.
    """
    pattern = _pattern(pattern)
    g = _gray_u8(image)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    ok, corners = cv2.findChessboardCorners(g, pattern, flags=flags)
    if not ok:
        return None
    win = max(3, int(0.2 * _corner_spacing(corners.reshape(-1, 2), pattern)))
    win = min(win, 11)
    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_MAX_ITER, 60, 1e-4)
    corners = cv2.cornerSubPix(g, corners, (win, win), (-1, -1), crit)
    return corners.reshape(-1, 2).astype(np.float64)


def _corner_spacing(c: np.ndarray, pattern: tuple[int, int]) -> float:
    cols = pattern[0]
    d = np.hypot(*(c[1:cols] - c[: cols - 1]).T)
    return float(np.median(d)) if len(d) else 10.0


def _board_points(pattern: tuple[int, int], square_mm: float) -> np.ndarray:
    cols, rows = pattern
    obj = np.zeros((rows * cols, 3), np.float32)
    obj[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square_mm
    return obj


#: Two views whose board corners lie within this RMS distance (px) of each other are one pose.
SAME_POSE_PX = 1.0


def calibrate_checkerboard(
    images: Iterable[np.ndarray],
    *,
    square_mm: float,
    pattern: tuple[int, int] = (9, 6),
    reference: int = 0,
) -> CameraCalibration:
    """Calibrate a camera from checkerboard views.

    Parameters
    ----------
    images : iterable of ndarray
        Views of one board by one camera, all the same size (any iterable, a generator too;
        each as :func:`find_corners` takes it). Use views tilted in different
        directions and covering the frame, so that focal length and distortion separate.
        Views of a board lying flat on the table (shifted and turned in its plane only) do
        not: the camera matrix saved is then not the camera's (a rendered set gave fx 1620 px
        for 792, k1 -0.75 for -0.18), but the mapping of the board's plane, where the wire
        lies, still holds (0.2 px at worst over the frame in that set; the tests check it).
    square_mm : float
        Side of one square.
    pattern : (cols, rows)
        Inner corners per row and per column (a board of 10 x 7 squares has 9 x 6).
    reference : int
        Index (0 to ``len(images) - 1``) of the view whose board lies in the working (wire)
        plane; mm_per_px is measured there.

    Returns
    -------
    CameraCalibration

    Raises
    ------
    CalibrationError
        A square size outside :data:`SQUARE_MM_RANGE`, a bad pattern or view (as in
        :func:`find_corners`), fewer than 3 views with the board found, or fewer than 3
        different poses among them (:data:`SAME_POSE_PX`),
        a reference index out of range or a reference view without a board, images of different
        sizes, or a failed calibration.
    """
    lo, hi = SQUARE_MM_RANGE
    if not lo <= square_mm <= hi:
        raise CalibrationError(f"square size must be {lo:g} to {hi:g} mm, got {square_mm}")
    pattern = _pattern(pattern)
    if isinstance(images, np.ndarray) and images.ndim == 2:
        raise CalibrationError("images must be a sequence of views, got one 2-D image")
    try:
        images = list(images)  # a generator or any iterable: read once
    except TypeError:
        raise CalibrationError(
            f"images must be a sequence of views, got {type(images).__name__}"
        ) from None
    if not images:
        raise CalibrationError("no images given")
    images = [_gray_u8(im, f"view {i}") for i, im in enumerate(images)]
    if not 0 <= reference < len(images):
        raise CalibrationError(
            f"the reference view {reference} is out of range: {len(images)} views were given, "
            f"numbered 0..{len(images) - 1}"
        )
    sizes = {(im.shape[1], im.shape[0]) for im in images}
    if len(sizes) != 1:
        raise CalibrationError(
            f"the views have different sizes: {sorted(sizes)}; use one camera mode"
        )
    size = sizes.pop()
    found, skipped = [], []
    for i, im in enumerate(images):
        c = find_corners(im, pattern)
        if c is None:
            skipped.append(i)
        else:
            found.append((i, c))
    if len(found) < 3:
        if len(found) == len(images):  # (the pattern is right: it was found in every view)
            raise CalibrationError(
                f"the {pattern[0]}x{pattern[1]} checkerboard was found in all {len(images)} "
                "view(s) given; at least 3 are needed: take more views of it, tilted different "
                "ways and covering the frame")
        raise CalibrationError(
            f"the {pattern[0]}x{pattern[1]} checkerboard was found in {len(found)} of "
            f"{len(images)} views; at least 3 are needed (check --pattern: it counts inner "
            "corners, i.e. squares minus one, per row and per column)"
        )
    # views of one pose (a file given twice, a camera that did not move) add nothing: three
    # copies of one view calibrated "fine" (rms 0.03 px) to a focal length 2.6x the truth and a
    # k3 of 12570, which left 15 % of an undistorted frame black
    poses: list[tuple[int, np.ndarray]] = []
    same: list[tuple[int, int]] = []
    for i, c in found:
        twin = next((j for j, q in poses
                     if float(np.sqrt(np.mean(np.sum((c - q) ** 2, axis=1)))) < SAME_POSE_PX),
                    None)
        if twin is None:
            poses.append((i, c))
        else:
            same.append((twin, i))
    if len(poses) < 3:
        pairs = ", ".join(f"{a} and {b}" for a, b in same[:3])
        raise CalibrationError(
            f"the checkerboard was found in {len(found)} views, but they show only {len(poses)} "
            f"different pose(s) (views {pairs} are the same to within {SAME_POSE_PX:g} px); at "
            "least 3 different ones are needed: move or tilt the board between views")
    if reference in skipped:
        raise CalibrationError(
            f"the reference view {reference} has no detected board; the first view (or "
            "--reference) must show the board lying in the wire's plane"
        )
    obj = _board_points(pattern, square_mm)
    obj_pts = [obj for _ in found]
    img_pts = [c.astype(np.float32).reshape(-1, 1, 2) for _, c in found]
    try:
        rms, k, d, _, _ = cv2.calibrateCamera(obj_pts, img_pts, size, None, None)
    except cv2.error as exc:  # pragma: no cover - OpenCV's own failure
        raise CalibrationError(f"OpenCV calibration failed: {exc}") from exc
    d = np.asarray(d, np.float64).ravel()[:5]
    ref = dict(found)[reference]
    mmpp, aniso = _plane_scale(ref, obj[:, :2].astype(np.float64), k, d)
    return CameraCalibration(
        camera_matrix=tuple(tuple(float(v) for v in row) for row in k),
        dist_coeffs=tuple(float(v) for v in d),
        image_size=(int(size[0]), int(size[1])),
        mm_per_px=float(mmpp),
        mm_per_px_anisotropy=float(aniso),
        rms_px=float(rms),
        n_views=len(found),
        square_mm=float(square_mm),
        pattern=pattern,
        skipped=tuple(skipped),
    )


def _plane_scale(
    corners: np.ndarray, board_mm: np.ndarray, k: np.ndarray, d: np.ndarray
) -> tuple[float, float]:
    """mm per undistorted pixel at the image of the board's centre, and its anisotropy."""
    und = cv2.undistortPoints(corners.reshape(-1, 1, 2), k, d, None, k).reshape(-1, 2)
    h, _ = cv2.findHomography(und, board_mm, 0)
    c = und.mean(axis=0)

    def apply(p):
        q = h @ np.array([p[0], p[1], 1.0])
        return q[:2] / q[2]

    e = 1.0
    jx = (apply(c + [e, 0]) - apply(c - [e, 0])) / (2 * e)
    jy = (apply(c + [0, e]) - apply(c - [0, e])) / (2 * e)
    sx, sy = float(np.hypot(*jx)), float(np.hypot(*jy))
    return math.sqrt(abs(jx[0] * jy[1] - jx[1] * jy[0])), abs(sx - sy) / (0.5 * (sx + sy))


def _fmt(v: float) -> str:
    return repr(float(v))


def save_calibration(path: str | Path, calib: CameraCalibration) -> None:
    """Write ``calib`` as TOML (atomically).

    Raises
    ------
    OutputWriteError
        The file cannot be written (a parent that is a file, no permission, a full disk); no
        part of it is left.
    """
    k = calib.camera_matrix
    lines = [
        "# coast-vision camera calibration (coast calibrate checkerboard)",
        "# Pixel coordinates (x, y), y down. mm_per_px holds in the undistorted image, in the",
        "# plane of the reference view's board.",
        "[camera]",
        f"image_size = [{calib.image_size[0]}, {calib.image_size[1]}]",
        "camera_matrix = ["
        + ", ".join("[" + ", ".join(_fmt(v) for v in row) + "]" for row in k)
        + "]",
        "dist_coeffs = [" + ", ".join(_fmt(v) for v in calib.dist_coeffs) + "]",
        f"mm_per_px = {_fmt(calib.mm_per_px)}",
        f"mm_per_px_anisotropy = {_fmt(calib.mm_per_px_anisotropy)}",
        f"rms_px = {_fmt(calib.rms_px)}",
        "",
        "[board]",
        f"square_mm = {_fmt(calib.square_mm)}",
        f"pattern = [{calib.pattern[0]}, {calib.pattern[1]}]",
        f"n_views = {calib.n_views}",
        "skipped = [" + ", ".join(str(i) for i in calib.skipped) + "]",
        "",
    ]
    try:
        write_text_atomic(path, "\n".join(lines))
    except OSError as exc:
        raise OutputWriteError(f"cannot write {path}: {exc.strerror or exc}") from None


# The tables and keys save_calibration writes, the only ones load_calibration reads.
_CALIB_KEYS = {
    "camera": ("image_size", "camera_matrix", "dist_coeffs", "mm_per_px", "mm_per_px_anisotropy",
               "rms_px"),
    "board": ("square_mm", "pattern", "n_views", "skipped"),
}


def load_calibration(path: str | Path) -> CameraCalibration:
    """Read a calibration written by :func:`save_calibration`.

    Raises
    ------
    CalibrationError
        Missing or unreadable file, invalid TOML, a table or key that is not read (a misspelt
        ``mm_per_pix`` was silently left out), or missing / malformed keys (named in the
        message).
    """
    try:
        data = load_toml(path)
    except SettingsError as exc:
        raise CalibrationError(f"camera calibration {exc}") from exc
    for name, value in data.items():
        if not isinstance(value, dict) or name not in _CALIB_KEYS:
            what = (f"unknown table [{name}]{did_you_mean(name, _CALIB_KEYS)}"
                    if isinstance(value, dict) else f"the key {name} is outside any table")
            raise CalibrationError(
                f"{path}: {what}; a calibration has the tables [camera] and [board] (as "
                "'coast calibrate checkerboard' writes them)"
            )
        bad = sorted(set(value) - set(_CALIB_KEYS[name]))
        if bad:
            raise CalibrationError(
                f"{path}: unknown key(s) in [{name}]: {unknown_names(bad, _CALIB_KEYS[name])}; "
                f"valid keys are: {', '.join(_CALIB_KEYS[name])}"
            )
    cam = data.get("camera")
    board = data.get("board", {})
    if not isinstance(cam, dict):
        raise CalibrationError(
            f"{path}: no [camera] table; write one with 'coast calibrate checkerboard'"
        )
    try:
        k = np.array(cam["camera_matrix"], dtype=np.float64)
        d = np.array(cam["dist_coeffs"], dtype=np.float64).ravel()
        size = tuple(int(v) for v in cam["image_size"])
        mmpp = float(cam["mm_per_px"])
    except KeyError as exc:
        raise CalibrationError(f"{path}: [camera] lacks the key {exc.args[0]!r}") from exc
    except (TypeError, ValueError) as exc:
        raise CalibrationError(f"{path}: malformed [camera] value ({exc})") from exc
    if k.shape != (3, 3) or d.size not in (4, 5, 8, 12, 14) or len(size) != 2 or not mmpp > 0:
        raise CalibrationError(
            f"{path}: camera_matrix must be 3x3, dist_coeffs 4/5/8/12/14 numbers, image_size "
            f"[width, height] and mm_per_px > 0 (got shapes {k.shape}, {d.size}, {size}, {mmpp})"
        )
    # a NaN in K undistorted every frame to black; a zero focal length divides by zero
    if not (np.all(np.isfinite(k)) and k[0, 0] > 0 and k[1, 1] > 0
            and np.allclose(k[2], (0.0, 0.0, 1.0)) and k[1, 0] == 0):
        raise CalibrationError(
            f"{path}: [camera] camera_matrix must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] "
            f"with finite numbers and focal lengths fx, fy > 0, got {k.tolist()}; calibrate "
            "again ('coast calibrate checkerboard')"
        )
    for key, v in (("dist_coeffs", d), ("mm_per_px", np.array([mmpp]))):
        if not np.all(np.isfinite(v)):
            raise CalibrationError(
                f"{path}: [camera] {key} must be finite numbers, got {v.tolist()}"
            )
    if min(size) < 1:
        raise CalibrationError(
            f"{path}: [camera] image_size must be [width, height] > 0 pixels, got {list(size)}"
        )
    return CameraCalibration(
        camera_matrix=tuple(tuple(float(v) for v in row) for row in k),
        dist_coeffs=tuple(float(v) for v in d),
        image_size=size,
        mm_per_px=mmpp,
        mm_per_px_anisotropy=float(cam.get("mm_per_px_anisotropy", 0.0)),
        rms_px=float(cam.get("rms_px", math.nan)),
        n_views=int(board.get("n_views", 0)),
        square_mm=float(board.get("square_mm", math.nan)),
        pattern=tuple(int(v) for v in board.get("pattern", (0, 0))),
        skipped=tuple(int(v) for v in board.get("skipped", ())),
    )


def _check_size(shape: tuple[int, ...], calib: CameraCalibration) -> None:
    w, h = calib.image_size
    if (shape[1], shape[0]) != (w, h):
        raise CalibrationError(
            f"frame is {shape[1]} x {shape[0]} px but the calibration is for {w} x {h}; "
            "calibrate this camera mode"
        )


def undistort(image: np.ndarray, calib: CameraCalibration) -> np.ndarray:
    """Remove the lens distortion; the result keeps K, so ``calib.mm_per_px`` applies to it.

    The result has the frame's shape and dtype: bool and integer dtypes OpenCV does not
    remap (int32, int64, ...) are undistorted as float64 and rounded back (bool: as 0/1,
    then > 0.5).

    Raises
    ------
    CalibrationError
        Not an image array (grey (H, W), or (H, W, C) with 1 to 4 channels, real dtype), or
        a frame size that differs from the calibration's.
    """
    from .frames import _image_array

    img = _image_array(image, CalibrationError, "undistort")
    if not (img.ndim == 2 or (img.ndim == 3 and 1 <= img.shape[2] <= 4)):
        raise CalibrationError(
            f"undistort: expected a grey (H, W) or colour (H, W, 3) frame, got shape {img.shape}"
        )
    _check_size(img.shape, calib)
    if img.dtype in (np.uint8, np.uint16, np.int16, np.float32, np.float64):
        return cv2.undistort(img, calib.K, calib.dist)
    out = cv2.undistort(img.astype(np.float64), calib.K, calib.dist)
    if img.dtype == np.bool_:
        return out > 0.5
    if img.dtype.kind in "iu":
        info = np.iinfo(img.dtype)
        return np.clip(np.rint(out), info.min, info.max).astype(img.dtype)
    return out.astype(img.dtype)  # float16, longdouble


def undistort_points(points: np.ndarray, calib: CameraCalibration) -> np.ndarray:
    """Pixel points (N, 2) of the distorted frame to the undistorted frame (same K)."""
    p = np.asarray(points, np.float64).reshape(-1, 1, 2)
    return cv2.undistortPoints(p, calib.K, calib.dist, None, calib.K).reshape(-1, 2)
