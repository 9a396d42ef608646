"""Frame ingestion: every C-arm and camera source as one stream of :class:`Frame` objects.

Sources (``source`` argument of :func:`read_frames` and :func:`probe`):

* a single image file: PNG, JPEG, BMP, PGM/PPM/PBM/PNM, TIFF (multi-page stacks, 8- and 16-bit);
* a folder of such images and/or DICOM files, read in natural order ("f2" before "f10"); files
  that are not images are skipped with a :class:`FrameReadWarning`, hidden files silently;
* a DICOM file (single- or multi-frame; XA, RF, secondary capture or any other image storage
  class; uncompressed or compressed: RLE, JPEG baseline, JPEG lossless, JPEG-LS, JPEG 2000),
  decoded by pydicom with whichever decoder plugin is installed (python-gdcm is a dependency);
  with or without Part 10's 128-byte preamble and "DICM" (a file without them, its file meta
  first or a bare data set without file meta as older equipment writes, is told by its first
  element, with any name; a bare one's transfer syntax is the encoding its elements are in);
* a video file (anything the installed OpenCV/FFmpeg reads: AVI, MP4, MOV, MKV, ...);
* a live device written ``"camera:N"`` (``cv2.VideoCapture(N)``: frame grabbers, webcams).

Pixel values
------------
Frames are always 2-D (rows, columns). Colour input (RGB/BGR/BGRA images, colour video, RGB or
YBR DICOM, palette colour DICOM) is converted to gray with the ITU-R BT.601 luma weights
(0.299 R + 0.587 G + 0.114 B, as :func:`cv2.cvtColor`). The bit depth is kept: 16-bit images stay
``uint16`` (signed DICOM data ``int16``). DICOM values are the raw *stored* values: RescaleSlope /
RescaleIntercept are **not** applied (they are an affine map and change no edge), but the DICOM
window is converted to stored-value units so that ``to_uint8(frame.image, window=frame.window)``
is exactly the DICOM display window. Photometric ``MONOCHROME1`` data (where a higher stored value
is darker) are inverted on reading, ``v -> (2**BitsStored - 1) - v`` (``-1 - v`` for signed data),
so that in every frame from every source a higher value is brighter.

Pixel coordinates of every downstream stage are (x, y) with y down and the origin at the centre of
the top-left pixel, i.e. ``image[y, x]``.

Pixel spacing (``Frame.mm_per_px``, ``Frame.mm_per_px_source``)
----------------------------------------------------------------
A value given by the user wins (``"user"``); else DICOM PixelSpacing (``"PixelSpacing"``, also
found in the shared functional groups of enhanced multi-frame objects); else ImagerPixelSpacing
divided by EstimatedRadiographicMagnificationFactor, which is the spacing at the isocentre
(``"ImagerPixelSpacing/EstimatedRadiographicMagnificationFactor"``); else ImagerPixelSpacing alone
(``"ImagerPixelSpacing"``, with a :class:`PixelSpacingWarning` because that is the spacing at the
detector, larger than at the patient); else ``None`` (``"none"``) and stages that need millimetres
ask for ``--mm-per-px``. Non-square pixels give a warning and the mean of the two spacings.

Frame times (``Frame.time_s``, ``Frame.time_source``)
-----------------------------------------------------
DICOM FrameTime (``"FrameTime"``, ms per frame) or FrameTimeVector (``"FrameTimeVector"``, the
increments in ms, the first being 0) as pointed to by FrameIncrementPointer, else CineRate
(``"CineRate"``, frames per second), else RecommendedDisplayFrameRate
(``"RecommendedDisplayFrameRate"``); a video's frame rate (``"fps"``); a live device's monotonic
clock from its first frame (``"clock"``); otherwise the frame index itself (``"index"``, so
``time_s`` is then a frame number, not seconds). Frames of a folder are always timed by their
index in the folder (the files carry no common clock).
"""

from __future__ import annotations

import bisect
import contextlib
import contextvars
import itertools
import math
import os
import re
import struct
import time
import warnings
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from .errors import CoastError, DecoderMissingError, FrameReadError, SettingsError

__all__ = [
    "Frame",
    "SourceInfo",
    "FrameReadWarning",
    "PixelSpacingWarning",
    "read_frames",
    "probe",
    "to_uint8",
    "natural_key",
    "IMAGE_SUFFIXES",
    "DICOM_SUFFIXES",
    "VIDEO_SUFFIXES",
    "SPACING_SOURCES",
]

IMAGE_SUFFIXES = frozenset(
    {
        ".png",
        ".jpg",
        ".jpeg",
        ".jpe",
        ".bmp",
        ".dib",
        ".pgm",
        ".ppm",
        ".pbm",
        ".pnm",
        ".tif",
        ".tiff",
    }
)
DICOM_SUFFIXES = frozenset({".dcm", ".dicom", ".dic"})
VIDEO_SUFFIXES = frozenset(
    {".avi", ".mp4", ".mov", ".mkv", ".mpg", ".mpeg", ".m4v", ".wmv", ".webm", ".ogv", ".mjpeg"}
)
_TIFF_SUFFIXES = frozenset({".tif", ".tiff"})
_JPEG_SUFFIXES = frozenset({".jpg", ".jpeg", ".jpe"})

#: The values of ``Frame.mm_per_px_source`` (those set here in order of precedence).
SPACING_SOURCES = (
    "user",
    "PixelSpacing",
    "ImagerPixelSpacing/EstimatedRadiographicMagnificationFactor",
    "ImagerPixelSpacing",
    "none",
    "calibration",  # not set here: a camera calibration applied downstream (cli/cmd_tip.py)
)

_CAMERA_RE = re.compile(r"^camera:(.*)$")


# --------------------------------------------------------------------------------------------
# Public result types
# --------------------------------------------------------------------------------------------


class FrameReadWarning(UserWarning):
    """A file or frame was skipped (not an image, or unreadable) and reading went on.

    Attributes
    ----------
    path : str
        The file that was skipped.
    reason : str
        Why.
    index : int or None
        The frame index the file held in its folder (a frame skipped while reading one), or
        None (a file left out when the folder was listed: it holds no frame index).
    """

    def __init__(self, message: str, *, path: str = "", reason: str = "",
                 index: int | None = None) -> None:
        super().__init__(message)
        self.path = path
        self.reason = reason
        self.index = index


class PixelSpacingWarning(UserWarning):
    """The pixel spacing is usable but questionable (detector spacing, non-square pixels)."""


@dataclass(frozen=True, eq=False)
class Frame:
    """One frame of a source.

    Attributes
    ----------
    image : ndarray, shape (rows, columns)
        Always 2-D: colour input is converted to gray (BT.601 luma). The depth is kept (``uint8``,
        ``uint16``, ``int16``, ``float32``). DICOM: raw stored values (no rescale), MONOCHROME1
        inverted so that higher is brighter. Index as ``image[y, x]`` (y down, origin at the
        centre of the top-left pixel).
    index : int
        Index of the frame in its source (0-based; for a folder, across all its files in natural
        order, counting every frame of a multi-frame file).
    time_s : float
        Acquisition time relative to the first frame, in seconds; equal to ``index`` when the
        source has no timing (then ``time_source == "index"``).
    mm_per_px : float or None
        Millimetres per pixel in the image plane (at the isocentre for C-arm DICOM), or None.
    mm_per_px_source : str
        Where ``mm_per_px`` came from: "user", "PixelSpacing",
        "ImagerPixelSpacing/EstimatedRadiographicMagnificationFactor", "ImagerPixelSpacing"
        (detector spacing, a warning was given) or "none".
    source : str
        The file the frame came from (for a folder: the file inside it), or ``"camera:N"``.
    modality : str or None
        DICOM Modality (e.g. "XA", "RF", "OT") when known.
    window : tuple of float or None
        DICOM (WindowCenter, WindowWidth) in stored-value units of ``image`` when present, for
        :func:`to_uint8`.
    time_source : str
        "FrameTime", "FrameTimeVector", "CineRate", "RecommendedDisplayFrameRate", "fps",
        "clock" or "index".
    warnings : tuple of str
        What reading the frame's file warned of (its pixel spacing: only the detector's,
        non-square pixels, a bad tag), as :class:`PixelSpacingWarning` says it too (in a
        folder, once), so that who keeps the frame can keep that with it.
    """

    image: np.ndarray
    index: int
    time_s: float
    mm_per_px: float | None
    mm_per_px_source: str
    source: str
    modality: str | None = None
    window: tuple[float, float] | None = None
    time_source: str = "index"
    warnings: tuple[str, ...] = ()

    @property
    def height(self) -> int:
        """Number of rows."""
        return int(self.image.shape[0])

    @property
    def width(self) -> int:
        """Number of columns."""
        return int(self.image.shape[1])

    def to_dict(self) -> dict[str, Any]:
        """Everything but the pixels (plus width, height and dtype), for ``--json``."""
        return {
            "index": self.index,
            "time_s": self.time_s,
            "time_source": self.time_source,
            "mm_per_px": self.mm_per_px,
            "mm_per_px_source": self.mm_per_px_source,
            "source": self.source,
            "modality": self.modality,
            "window": list(self.window) if self.window is not None else None,
            "width": self.width,
            "height": self.height,
            "dtype": str(self.image.dtype),
        }


@dataclass(frozen=True)
class SourceInfo:
    """What a user needs to know about a source before processing it (``coast info``).

    Attributes
    ----------
    frames : int or None
        Number of frames (None for a live device; a video whose container does not say is
        counted by grabbing its frames, and the container's own count may be off).
    width, height : int
        Frame size in pixels (of the first readable frame for a folder).
    dtype : str
        NumPy dtype of ``Frame.image`` ("uint8", "uint16", ...).
    mm_per_px : float or None
        Pixel spacing as :func:`read_frames` will report it.
    mm_per_px_source : str
        Its origin (see :class:`Frame`).
    frame_time_s : float or None
        Seconds between frames (the mean increment for a FrameTimeVector), None if unknown.
    modality : str or None
        DICOM Modality when known.
    source : str
        The source as given.
    kind : str
        "image", "tiff", "dicom", "folder", "video" or "camera".
    details : tuple of (str, str)
        Further facts for the human table (transfer syntax, SOP class, photometric, ...).
    """

    frames: int | None
    width: int
    height: int
    dtype: str
    mm_per_px: float | None
    mm_per_px_source: str
    frame_time_s: float | None
    modality: str | None
    source: str = ""
    kind: str = ""
    details: tuple[tuple[str, str], ...] = field(default_factory=tuple)

    def to_dict(self) -> dict[str, Any]:
        """The interface keys of ``coast info --json``: frames, width, height, dtype, mm_per_px,
        mm_per_px_source, frame_time_s, modality (exactly these)."""
        return {
            "frames": self.frames,
            "width": self.width,
            "height": self.height,
            "dtype": self.dtype,
            "mm_per_px": self.mm_per_px,
            "mm_per_px_source": self.mm_per_px_source,
            "frame_time_s": self.frame_time_s,
            "modality": self.modality,
        }


# --------------------------------------------------------------------------------------------
# Public functions
# --------------------------------------------------------------------------------------------


def read_frames(
    source: str | os.PathLike,
    *,
    frames: int | slice | Iterable[int] | None = None,
    mm_per_px: float | None = None,
    on_error: str = "warn",
) -> Iterator[Frame]:
    """Read frames from a file, folder, video or live device.

    The source is opened, and the frame selection checked, when this function is called (so a
    missing file raises here, and so does an index past the end of a source whose length is
    known exactly; a video's container may miscount its frames, so there such an index raises
    when the iteration reaches it); the pixels are decoded lazily, one frame per step of the
    returned iterator.

    Parameters
    ----------
    source : str or path-like
        An image file, a folder of images/DICOM files, a DICOM file, a video file, or
        ``"camera:N"`` for live device N. See the module docstring.
    frames : None, int, slice or iterable of int, optional
        Which frames: None means all (for a live device: until it stops); an int one frame; a
        slice a range; an iterable the given indices in the given order. Negative indices count
        from the end when the source knows its length (not for a live device).
    mm_per_px : float, optional
        Pixel spacing given by the user; it wins over anything in the file
        (``mm_per_px_source == "user"``).
    on_error : {"warn", "raise", "yield"}, optional
        A frame that cannot be read once the source is open. "warn" (the default): of a
        folder, the file is reported with a :class:`FrameReadWarning` naming it and the reason,
        and the other frames still come; of a single file (a DICOM frame, a TIFF page, a video
        frame), it raises :class:`FrameReadError`. "raise": it raises, of a folder too.
        "yield": it is yielded in the frame's place as a :class:`FrameReadError` whose
        ``index`` is the frame's, and the frames after it still come where the source holds
        them (a DICOM's other frames, a folder's other files; each frame a truncated file
        does not hold is such an item). A video or a live device that stops cannot go on: its
        error is the last item (a video read to its end that ends before the frames its
        container announces is warned of, as with "warn"). A file of a folder that cannot be
        opened holds no frame index: it is warned of, as with "warn". Errors of the source
        itself, e.g. a missing file, raise here in every mode.

    Yields
    ------
    Frame, or FrameReadError (``on_error="yield"``)

    Raises
    ------
    FrameReadError
        Missing, empty, corrupt or truncated file (the message names the file and the reason),
        a folder with no images, a DICOM without pixel data, a device that cannot be opened, or a
        frame index out of range.
    DecoderMissingError
        Compressed DICOM pixel data with no working decoder; the message names the transfer
        syntax and the package to install.
    SettingsError
        ``mm_per_px`` not a positive finite number.
    """
    if on_error not in ("warn", "raise", "yield"):
        raise ValueError(f"on_error must be 'warn', 'raise' or 'yield', not {on_error!r}")
    user = _check_user_spacing(mm_per_px)
    reader = _open(source, user_mm_per_px=user, on_error=on_error)
    try:
        selection = _resolve_selection(frames, reader)
        reader.check(selection)
    except BaseException:
        reader.close()
        raise
    if on_error == "yield":
        return _errors_yielded(reader, selection)
    return reader.iterate(selection)


def _errors_yielded(reader: _Reader, selection: _Selection) -> Iterator[Frame | FrameReadError]:
    """``reader.iterate(selection)`` with each frame that cannot be read yielded in its place
    as its :class:`FrameReadError` (``index`` set); see :func:`read_frames`' ``on_error``."""
    if type(reader).iterate is not _Reader.iterate or selection.indices is None:
        # a sequential source (a video, a device): an error ends it
        k = 0  # frames given so far
        try:
            for frame in reader.iterate(selection):
                yield frame
                k += 1
        except FrameReadError as exc:
            if exc.index is None:  # the frame it was reading: the selection's next
                exc.index = (selection.indices[k] if selection.indices is not None
                             else selection.start + k * selection.step)
            yield exc
        return
    try:
        for i in selection.indices:
            try:
                frame = reader.read(i)
            except FrameReadError as exc:
                if exc.index is None:
                    exc.index = i
                yield exc
                continue
            if frame is not None:
                yield frame
    finally:
        reader.close()


def probe(source: str | os.PathLike, *, mm_per_px: float | None = None) -> SourceInfo:
    """Describe a source without reading all of it.

    A DICOM file is described from its header (NumberOfFrames, Rows, Columns, BitsAllocated,
    spacing and timing tags) without decoding any frame; a TIFF stack from its page count and
    first page; a folder from its listing and its first readable frame; a video from its
    container; a live device from one grabbed frame.

    Parameters
    ----------
    source : str or path-like
        As for :func:`read_frames`.
    mm_per_px : float, optional
        A user pixel spacing, reported with source "user".

    Returns
    -------
    SourceInfo

    Raises
    ------
    FrameReadError, DecoderMissingError, SettingsError
        As for :func:`read_frames`.
    """
    user = _check_user_spacing(mm_per_px)
    reader = _open(source, user_mm_per_px=user, on_error="warn")
    try:
        return reader.info()
    finally:
        reader.close()


def to_uint8(
    image: np.ndarray,
    *,
    window: tuple[float, float] | None = None,
    percentiles: tuple[float, float] = (0.5, 99.5),
) -> np.ndarray:
    """Window any frame to 8 bits, e.g. for Canny.

    ``uint8`` input is returned unchanged (the same array, no copy, ``window`` ignored): it is
    already 8-bit. Any other dtype is mapped linearly to 0..255 and clipped, with:

    * ``window=(center, width)`` given (e.g. ``frame.window``, the DICOM WindowCenter /
      WindowWidth): the DICOM linear VOI function (PS3.3 C.11.2.1.2),
      ``y = ((x - (c - 0.5)) / (w - 1) + 0.5) * 255``;
    * otherwise robust limits: the ``percentiles`` (default 0.5 and 99.5) of the finite pixel
      values map to 0 and 255, so that a few hot or dead pixels do not flatten the contrast.

    A constant image gives all zeros. NaN pixels give 0. Boolean input gives 0/255.

    Parameters
    ----------
    image : ndarray, shape (rows, columns) or (rows, columns, 3|4)
        A frame. Colour (BGR/BGRA) input is first converted to gray.
    window : (float, float), optional
        DICOM window (center, width) in the units of ``image``; width must be positive.
    percentiles : (float, float), optional
        Lower and upper percentiles (0-100) used when there is no window.

    Returns
    -------
    ndarray of uint8, same rows and columns

    Raises
    ------
    ValueError
        Not a 2-D (or colour) image, or a window width <= 0.
    FrameReadError
        A 3-D array whose last axis is not 1-4 channels (the message says when it looks like
        channels first), as the readers say it of a file's pixels.
    """
    img = np.asarray(image)
    if img.ndim == 3:
        img = _to_gray(img, order="bgr")
    if img.ndim != 2:
        raise ValueError(f"to_uint8 expects a 2-D image, got shape {img.shape}")
    if img.dtype == np.uint8:
        return img
    if img.dtype == np.bool_:
        return img.astype(np.uint8) * np.uint8(255)
    small_int = img.dtype in (np.uint16, np.int16, np.int8)
    if window is not None:
        center, width = (float(v) for v in window)
        if not (math.isfinite(center) and math.isfinite(width)) or width <= 0:
            raise ValueError(f"window width must be positive and finite, got {window!r}")

        def mapping(x: np.ndarray) -> np.ndarray:
            if width <= 1.0:
                return np.where(x > center - 0.5, 255.0, 0.0)
            return ((x - (center - 0.5)) / (width - 1.0) + 0.5) * 255.0

    else:
        lo_p, hi_p = percentiles
        if not 0.0 <= lo_p < hi_p <= 100.0:
            raise ValueError(
                f"percentiles must satisfy 0 <= low < high <= 100, got {percentiles!r}"
            )
        if small_int:
            lo, hi = _hist_percentiles(img, (lo_p, hi_p))
            if hi <= lo:
                lo, hi = float(img.min()), float(img.max())
        else:
            data = img.astype(np.float64, copy=False)
            values = data[np.isfinite(data)]
            if values.size == 0:
                return np.zeros(img.shape, np.uint8)
            lo, hi = (float(v) for v in np.percentile(values, [lo_p, hi_p]))
            if hi <= lo:  # nearly constant: fall back to the full range
                lo, hi = float(values.min()), float(values.max())
        if hi <= lo:
            return np.zeros(img.shape, np.uint8)
        scale = 255.0 / (hi - lo)

        def mapping(x: np.ndarray) -> np.ndarray:
            return (x - lo) * scale

    if small_int:
        # a look-up table over every possible value: same numbers, several times faster
        info = np.iinfo(img.dtype)
        levels = np.arange(info.min, info.max + 1, dtype=np.float64)
        lut = np.clip(np.rint(mapping(levels)), 0, 255).astype(np.uint8)
        if info.min == 0:
            return lut[img]
        return lut[img.astype(np.int32) - info.min]
    data = img.astype(np.float64, copy=False)
    finite = np.isfinite(data)
    out = mapping(data)
    if not finite.all():
        out = np.where(finite, out, 0.0)
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


def _hist_percentiles(img: np.ndarray, ps: tuple[float, float]) -> tuple[float, float]:
    """np.percentile (linear interpolation) of a 8/16-bit integer image, from its histogram."""
    info = np.iinfo(img.dtype)
    flat = img.ravel()
    idx = flat if info.min == 0 else flat.astype(np.int32) - info.min
    cum = np.cumsum(np.bincount(idx, minlength=info.max - info.min + 1))
    n = int(cum[-1])
    out = []
    for p in ps:
        r = p / 100.0 * (n - 1)
        k = int(math.floor(r))
        v0 = int(np.searchsorted(cum, k, side="right"))
        v1 = int(np.searchsorted(cum, min(k + 1, n - 1), side="right"))
        out.append(v0 + (r - k) * (v1 - v0) + info.min)
    return out[0], out[1]


def natural_key(name: str) -> tuple:
    """Sort key for natural order: digit runs compare as numbers ("f2" < "f10"), case-blind
    ("IMG2" after "img1"); names that differ only in case or in leading zeros come in their
    character order."""
    parts = re.split(r"(\d+)", name)
    # (the case and the zeros only at the end: kept in each part, "IMG" < "img" decided
    # before the numbers did, and IMG2 came before img1)
    key = tuple((0, int(p)) if p.isdigit() else (1, p.lower()) for p in parts if p != "")
    return (key, name)


# --------------------------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------------------------


def _check_user_spacing(mm_per_px: float | None) -> float | None:
    return None if mm_per_px is None else _positive_spacing(mm_per_px, SettingsError)


def _positive_spacing(mm_per_px: Any, error: type[Exception]) -> float:
    """``mm_per_px`` as a float, a finite number > 0, or ``error`` saying what it is (the
    stages' one check of a pixel spacing given to them)."""
    try:
        value = float(mm_per_px)
    except (TypeError, ValueError):
        raise error(f"mm_per_px must be a positive number, got {mm_per_px!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise error(f"mm_per_px must be a positive number, got {mm_per_px!r}")
    return value


@contextlib.contextmanager
def _quiet_opencv() -> Iterator[None]:
    """Silence OpenCV's own log lines during a decode (we raise our own, clearer errors)."""
    try:
        logging = cv2.utils.logging
        old = logging.getLogLevel()
        logging.setLogLevel(logging.LOG_LEVEL_SILENT)
    except Exception:  # pragma: no cover - very old OpenCV
        yield
        return
    try:
        yield
    finally:
        logging.setLogLevel(old)


def _image_array(image: Any, error: type[Exception], what: str = "") -> np.ndarray:
    """``image`` as an ndarray of real numbers (bool, integers or floats), or ``error`` saying
    what it is instead (None, a path, an array of strings or objects): the stages' one check
    of what they were given, before reading it as a frame. ``what`` prefixes the message."""
    try:
        img = np.asarray(image)
    except (TypeError, ValueError):
        img = None
    if img is None or img.dtype.kind not in "biuf":
        got = f"an array of {img.dtype}" if isinstance(image, np.ndarray) else \
            type(image).__name__
        raise error(f"{what + ': ' if what else ''}expected an image array (grey or colour), "
                    f"got {got}")
    return img


def _to_gray(img: np.ndarray, *, order: str) -> np.ndarray:
    """(rows, cols, channels) colour -> 2-D gray with BT.601 weights; depth kept."""
    if img.ndim == 2:
        return img
    channels = img.shape[2]
    if channels == 1:
        return img[:, :, 0]
    if channels == 2:  # gray + alpha
        return np.ascontiguousarray(img[:, :, 0])
    if channels not in (3, 4):
        first = (" (channels first? give (rows, cols, channels): np.moveaxis(img, 0, -1))"
                 if img.shape[0] in (1, 3, 4) else "")
        raise FrameReadError(f"unsupported number of colour channels: {channels} in an array "
                             f"of shape {img.shape}; expected (rows, cols) or (rows, cols, 1-4)"
                             f"{first}")
    if img.dtype in (np.uint8, np.uint16, np.float32):
        if channels == 3:
            code = cv2.COLOR_BGR2GRAY if order == "bgr" else cv2.COLOR_RGB2GRAY
        else:
            code = cv2.COLOR_BGRA2GRAY if order == "bgr" else cv2.COLOR_RGBA2GRAY
        return cv2.cvtColor(np.ascontiguousarray(img), code)
    rgb = img[:, :, :3].astype(np.float64)
    if order == "bgr":
        rgb = rgb[:, :, ::-1]
    gray = rgb @ np.array([0.299, 0.587, 0.114])
    if np.issubdtype(img.dtype, np.integer):
        info = np.iinfo(img.dtype)
        return np.clip(np.rint(gray), info.min, info.max).astype(img.dtype)
    return gray.astype(img.dtype)


def _file_head(path: Path, n: int = 132) -> bytes:
    """A file's first ``n`` bytes (empty when it cannot be read)."""
    try:
        with path.open("rb") as fh:
            return fh.read(n)
    except OSError:
        return b""


def _sniff(path: Path) -> str | None:
    """Guess a file's kind from its first bytes: "dicom", "image" or None."""
    return _sniff_head(_file_head(path))


#: Value representations of DICOM's explicit-VR encodings (PS3.5 6.2), for
#: :func:`_bare_dicom_head`.
_VRS = frozenset(
    b"AE AS AT CS DA DS DT FD FL IS LO LT OB OD OF OL OV OW PN SH SL SQ SS ST SV TM UC UI UL "
    b"UN UR US UT UV".split()
)


def _bare_dicom_head(head: bytes) -> bool:
    """Whether ``head`` (a file's first bytes) begins as a DICOM data set does when it is stored
    without the 128-byte preamble and ``DICM`` (Part 10's file header): with its file meta
    group (0002, always explicit VR little endian), or as a bare data set (ACR-NEMA style, no
    file meta) whose first element is of the identifying group (0008), in explicit VR (little
    or big endian: a known VR after the tag) or implicit VR little endian (a short even length,
    and a second element of the group after it, a higher one: eight bytes of a binary file
    that begin 02 00 or 08 00 are no DICOM). pydicom reads such files only when forced."""
    if len(head) < 8:
        return False
    for order, groups in (("<", (0x0002, 0x0008)), (">", (0x0008,))):
        group, elem = struct.unpack(order + "HH", head[:4])
        if group in groups and elem <= 0x0100 and head[4:6] in _VRS:
            return True
    group, elem, length = struct.unpack("<HHI", head[:8])
    if group != 0x0008 or elem > 0x0100 or length % 2 or 16 + length > len(head):
        return False
    group2, elem2, length2 = struct.unpack("<HHI", head[8 + length:16 + length])
    return group2 == 0x0008 and elem2 > elem and (length2 % 2 == 0 or length2 == 0xFFFFFFFF)


def _sniff_head(head: bytes) -> str | None:
    """:func:`_sniff` of a file's first 132 bytes."""
    if len(head) >= 132 and head[128:132] == b"DICM" or _bare_dicom_head(head):
        return "dicom"
    if head.startswith((b"\x89PNG", b"\xff\xd8\xff", b"BM", b"II*\x00", b"MM\x00*")):
        return "image"
    if len(head) >= 2 and head[0:1] == b"P" and head[1:2] in b"123456":
        return "image"
    return None


def _check_file(path: Path) -> None:
    if not path.exists():
        raise FrameReadError(f"{path}: no such file or folder")
    if path.is_file() and path.stat().st_size == 0:
        raise FrameReadError(f"{path}: the file is empty (0 bytes)")


def _image_decode_reason(path: Path, data: bytes) -> str:
    """Why OpenCV could not decode an image file: the most specific reason we can tell."""
    suffix = path.suffix.lower()
    if suffix == ".png":
        if not data.startswith(b"\x89PNG\r\n\x1a\n"):
            return "not a PNG file (no PNG signature at the start)"
        if b"IEND" not in data[-16:]:
            return f"truncated PNG ({len(data)} bytes, no IEND chunk at the end)"
        return "corrupt PNG data"
    if suffix in _JPEG_SUFFIXES:
        if not data.startswith(b"\xff\xd8"):
            return "not a JPEG file (no start-of-image marker)"
        if b"\xff\xd9" not in data[-16:]:
            return f"truncated JPEG ({len(data)} bytes, no end-of-image marker)"
        return "corrupt JPEG data"
    if suffix in _TIFF_SUFFIXES and not data.startswith((b"II*\x00", b"MM\x00*")):
        return "not a TIFF file (no TIFF header)"
    fmt = suffix.lstrip(".").upper() or "image"
    return f"truncated or corrupt {fmt} data (OpenCV could not decode it)"


def _check_image_ends(path: Path, decoded: np.ndarray | None = None) -> None:
    """Refuse a single image that cannot be a whole one, from its first and last bytes (no
    decoding), or from them and the pixels OpenCV ``decoded`` of it:

    - a PNG without its IEND chunk in its last 4 KB: cut short;
    - a JPEG without its end-of-image marker in its last 4 KB whose ``decoded`` last row
      holds a run of 16 pixels of exactly 128: cut short. OpenCV decodes a cut JPEG without
      an error, the rows it did not get a flat 128 (a third of a 512 px frame was read as a
      frame, and the wall stage ran on it). Data after the marker alone is no cut: a motion
      photo carries a video there, and vendors pad;
    - a DICOM file under an image's name;
    - without ``decoded``, a file with an image's suffix that holds no image signature (a
      text file named .png; decoded, it is what OpenCV found it to be, e.g. a WebP).

    Used after a JPEG decodes (``decoded``), and by a folder's :meth:`info`, which counts the
    files that will not give a frame without decoding them. (Not when a folder is opened: a
    file that fails there holds no frame index, and the indices after it would move.)
    """
    try:
        with path.open("rb") as fh:
            head = fh.read(132)
            size = fh.seek(0, os.SEEK_END)
            fh.seek(max(0, size - 4096))
            tail = fh.read()
    except OSError as exc:
        raise FrameReadError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    kind = _sniff_head(head)
    if kind == "dicom":
        raise FrameReadError(f"{path}: a DICOM file under an image's name ({path.suffix}); "
                             "rename it .dcm to read it as one")
    suffix = path.suffix.lower()
    reason = None
    if head.startswith(b"\x89PNG\r\n\x1a\n"):
        if b"IEND" not in tail:
            reason = f"truncated PNG ({size} bytes, no IEND chunk at the end)"
    elif head.startswith(b"\xff\xd8"):
        if b"\xff\xd9" not in tail and decoded is not None and _gray_filled(decoded):
            reason = (f"truncated JPEG ({size} bytes, no end-of-image marker, and the last rows "
                      "decoded as a flat 128: the part the file does not hold)")
    elif decoded is None and kind is None and suffix in (".png", *_JPEG_SUFFIXES, ".bmp", ".dib"):
        reason = _image_decode_reason(path, head)  # (not a PNG / JPEG file: its signature)
    if reason is not None:
        raise FrameReadError(f"{path}: cannot read: {reason}")


def _gray_filled(img: np.ndarray, run: int = 16) -> bool:
    """Whether the image's last row holds ``run`` pixels in a row of exactly 128 in every
    channel (libjpeg's fill of what a cut file does not hold)."""
    last = np.asarray(img)[-1]
    flat = (last == 128) if last.ndim == 1 else np.all(last == 128, axis=-1)
    if flat.sum() < run:
        return False
    edges = np.diff(np.concatenate([[0], flat.astype(np.int8), [0]]))
    return int((np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)).max()) >= run


# --------------------------------------------------------------------------------------------
# Selection of frames
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Selection:
    """Resolved frame selection: explicit indices, or "from start by step to the end"."""

    indices: tuple[int, ...] | None  # None: open-ended, from start by step until the source ends
    start: int = 0
    step: int = 1


def _as_index(value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise TypeError(f"frame indices must be integers, got {value!r}")
    return int(value)


def _resolve_selection(frames: Any, reader: _Reader) -> _Selection:
    count = reader.count if reader.count_exact else None
    name = reader.name

    def check(i: int) -> int:
        if count is not None:
            j = i + count if i < 0 else i
            if not 0 <= j < count:
                valid = f"0-{count - 1}" if count else "none"
                raise FrameReadError(
                    f"frame {i} requested but {name} has {count} frame(s) (valid indices: {valid})"
                )
            return j
        if i >= 0:
            return i
        hint = reader.count  # a video container's frame count: approximate, but usable here
        if hint and hint + i >= 0:
            return hint + i
        if hint:  # (it said that negative indices need a known length, which it has)
            raise FrameReadError(
                f"frame {i} requested but {name} has about {hint} frame(s) (its container's "
                f"count; valid indices: 0-{hint - 1}, or -1 to -{hint})")
        raise FrameReadError(
            f"frame {i} requested from {name}: negative indices need a source of known length"
        )

    if frames is None:
        if count is not None:
            return _Selection(indices=tuple(range(count)))
        return _Selection(indices=None)
    if isinstance(frames, slice):
        if count is not None:
            return _Selection(indices=tuple(range(*frames.indices(count))))
        start = 0 if frames.start is None else _as_index(frames.start)
        step = 1 if frames.step is None else _as_index(frames.step)
        stop = None if frames.stop is None else _as_index(frames.stop)
        if start < 0 or step <= 0 or (stop is not None and stop < 0):
            raise FrameReadError(
                f"frames {frames!r} from {name}: this source's length is not known, so only "
                "non-negative start/stop and a positive step can be used"
            )
        if stop is not None:
            return _Selection(indices=tuple(range(start, stop, step)))
        return _Selection(indices=None, start=start, step=step)
    if isinstance(frames, int | np.integer) and not isinstance(frames, bool):
        return _Selection(indices=(check(int(frames)),))
    if isinstance(frames, str | bytes):
        raise TypeError(f"frames must be None, an int, a slice or indices, not {frames!r}")
    try:
        items = list(frames)
    except TypeError:
        raise TypeError(
            f"frames must be None, an int, a slice or an iterable of ints, not {frames!r}"
        ) from None
    return _Selection(indices=tuple(check(_as_index(v)) for v in items))


# --------------------------------------------------------------------------------------------
# Readers
# --------------------------------------------------------------------------------------------


class _Reader:
    """A source. Random-access readers implement ``read(i)``; streams override ``iterate``."""

    name: str = ""
    kind: str = ""
    count: int | None = None
    count_exact: bool = True

    def read(self, index: int) -> Frame:  # pragma: no cover - abstract
        raise NotImplementedError

    def info(self) -> SourceInfo:  # pragma: no cover - abstract
        raise NotImplementedError

    def close(self) -> None:
        pass

    def check(self, selection: _Selection) -> None:
        """Reject, before any frame is read, a selection this source cannot serve."""

    def iterate(self, selection: _Selection) -> Iterator[Frame]:
        try:
            if selection.indices is not None:
                indices: Iterable[int] = selection.indices
            else:
                indices = itertools.count(selection.start, selection.step)
            for i in indices:
                frame = self.read(i)
                if frame is not None:
                    yield frame
        finally:
            self.close()


def _open(
    source: str | os.PathLike,
    *,
    user_mm_per_px: float | None,
    on_error: str,
) -> _Reader:
    text = os.fspath(source)
    if isinstance(text, bytes):
        text = os.fsdecode(text)
    m = _CAMERA_RE.match(text)
    if m and not Path(text).exists():
        return _CameraReader(m.group(1), user_mm_per_px=user_mm_per_px)
    path = Path(text)
    _check_file(path)
    if path.is_dir():
        return _FolderReader(path, user_mm_per_px=user_mm_per_px, on_error=on_error)
    kind = _file_kind(path)
    if kind == "dicom":
        return _DicomReader(path, user_mm_per_px=user_mm_per_px)
    if kind == "image":
        return _ImageReader(path, user_mm_per_px=user_mm_per_px)
    if kind == "video":
        return _VideoReader(path, user_mm_per_px=user_mm_per_px)
    raise FrameReadError(
        f"{path}: unknown file type {path.suffix or '(no suffix)'!r}; expected an image "
        f"({', '.join(sorted(IMAGE_SUFFIXES))}), DICOM ({', '.join(sorted(DICOM_SUFFIXES))}), "
        f"a video ({', '.join(sorted(VIDEO_SUFFIXES))}), a folder, or camera:N"
    )


def _file_kind(path: Path) -> str | None:
    suffix = path.suffix.lower()
    if suffix in DICOM_SUFFIXES:
        return "dicom"
    if suffix in IMAGE_SUFFIXES:
        return "image"
    if suffix in VIDEO_SUFFIXES:
        return "video"
    return _sniff(path)


# ---- single images and TIFF stacks ---------------------------------------------------------


_TIFF_TYPES = {3: "H", 4: "I", 16: "Q"}  # SHORT, LONG, LONG8: the types of strip/tile tags
_TIFF_DATA_TAGS = {273: "offsets", 324: "offsets", 279: "counts", 325: "counts"}


def _tiff_layout(path: Path) -> tuple[int, str | None] | None:
    """Walk a TIFF's page directories without decoding: (complete pages, why the next is broken).

    A page is complete when its directory and all its strips/tiles lie inside the file. Returns
    None when the file is not a TIFF this walker understands (OpenCV is then trusted alone).
    """
    size = path.stat().st_size
    try:
        with path.open("rb") as fh:
            head = fh.read(16)
            if head[:2] not in (b"II", b"MM"):
                return None
            bo = "<" if head[:2] == b"II" else ">"
            version = struct.unpack(bo + "H", head[2:4])[0]
            if version == 42:
                big, off = False, struct.unpack(bo + "I", head[4:8])[0]
            elif version == 43 and len(head) >= 16:
                big, off = True, struct.unpack(bo + "Q", head[8:16])[0]
            else:
                return None
            count_fmt, entry_len, ptr_fmt = ("Q", 20, "Q") if big else ("H", 12, "I")
            ptr_len = struct.calcsize(ptr_fmt)
            pages = 0
            seen: set[int] = set()
            while off:
                where = f"page {pages}"
                if off in seen:
                    return pages, f"{where}: the page directories loop"
                seen.add(off)
                fh.seek(off)
                raw = fh.read(struct.calcsize(count_fmt))
                if len(raw) < struct.calcsize(count_fmt):
                    return pages, (
                        f"{where}: its directory at byte {off} lies beyond the end of the file "
                        f"({size} bytes); the file is truncated"
                    )
                n = struct.unpack(bo + count_fmt, raw)[0]
                body = fh.read(n * entry_len + ptr_len)
                if len(body) < n * entry_len + ptr_len:
                    return pages, f"{where}: its directory is cut off; the file is truncated"
                found: dict[str, np.ndarray] = {}
                for e in range(n):
                    ent = body[e * entry_len : (e + 1) * entry_len]
                    tag, typ = struct.unpack(bo + "HH", ent[:4])
                    if tag not in _TIFF_DATA_TAGS or typ not in _TIFF_TYPES:
                        continue
                    cnt = struct.unpack(bo + ("Q" if big else "I"), ent[4 : 12 if big else 8])[0]
                    field_bytes = ent[12:20] if big else ent[8:12]
                    item = struct.calcsize(_TIFF_TYPES[typ])
                    if cnt * item <= len(field_bytes):
                        data = field_bytes[: cnt * item]
                    else:
                        at = struct.unpack(bo + ptr_fmt, field_bytes)[0]
                        here = fh.tell()
                        fh.seek(at)
                        data = fh.read(cnt * item)
                        fh.seek(here)
                        if len(data) < cnt * item:
                            return pages, f"{where}: its strip table is cut off; truncated file"
                    dtype = np.dtype(_TIFF_TYPES[typ]).newbyteorder(bo)
                    found[_TIFF_DATA_TAGS[tag]] = np.frombuffer(data, dtype).astype(np.int64)
                if "offsets" in found and "counts" in found and found["offsets"].size:
                    m = min(found["offsets"].size, found["counts"].size)
                    end = int((found["offsets"][:m] + found["counts"][:m]).max())
                    if end > size:
                        return pages, (
                            f"{where}: its image data end at byte {end} but the file has only "
                            f"{size} bytes; the file is truncated"
                        )
                pages += 1
                off = struct.unpack(bo + ptr_fmt, body[n * entry_len :])[0]
            return pages, None
    except (OSError, struct.error, ValueError):
        return None


class _ImageReader(_Reader):
    def __init__(self, path: Path, *, user_mm_per_px: float | None) -> None:
        self.path = path
        self.name = str(path)
        self.user = user_mm_per_px
        self.is_tiff = path.suffix.lower() in _TIFF_SUFFIXES or _is_tiff_bytes(path)
        self.kind = "tiff" if self.is_tiff else "image"
        self.truncation: str | None = None
        self.complete = 1
        if self.is_tiff:
            layout = _tiff_layout(path)
            if layout is not None and layout[1] is not None:
                complete, reason = layout
                if complete == 0:
                    raise FrameReadError(f"{path}: cannot read the TIFF: {reason}")
                # the broken page counts, so that asking for it (or for all) raises its reason
                self.complete, self.truncation, self.count = complete, reason, complete + 1
            else:
                with _quiet_opencv():
                    n = int(cv2.imcount(str(path), cv2.IMREAD_UNCHANGED))
                if layout is not None and layout[0] > 0:
                    n = layout[0]
                if n <= 0:
                    data = path.read_bytes()
                    raise FrameReadError(f"{path}: cannot read: {_image_decode_reason(path, data)}")
                self.count = self.complete = n
        else:
            self.count = 1
        self._chunk_start = 0
        self._chunk: list[np.ndarray] = []
        self._page_bytes = 0

    def _tiff_pages(self, start: int, count: int) -> list[np.ndarray] | None:
        with _quiet_opencv():
            ok, mats = cv2.imreadmulti(str(self.path), start, count, flags=cv2.IMREAD_UNCHANGED)
        if not ok or not mats or len(mats) != count or any(m is None for m in mats):
            return None
        return list(mats)

    def _tiff_page(self, index: int, *, ahead: bool) -> np.ndarray:
        """Page ``index``; with ``ahead`` a chunk of following pages is decoded in the same call
        (libtiff walks the page directory from the start on every open, so one page per call
        would make reading a stack quadratic). The chunk holds at most ~128 MB."""
        if index >= self.complete and self.truncation:
            raise FrameReadError(f"{self.path}: {self.truncation}")
        k = index - self._chunk_start
        if 0 <= k < len(self._chunk):
            return self._chunk[k]
        n = 1
        if ahead:
            per = self._page_bytes or 0
            n = max(1, min(64, self.complete - index, (128 << 20) // per if per else 8))
        pages = self._tiff_pages(index, n) if n > 1 else None
        if pages is None:  # one page only, or a bad page in the chunk: read just this one
            pages = self._tiff_pages(index, 1)
        if pages is None:
            self._chunk = []
            raise FrameReadError(
                f"{self.path}: page {index} of {self.count} cannot be decoded (truncated or "
                "corrupt TIFF)"
            )
        self._page_bytes = max(self._page_bytes, pages[0].nbytes)
        self._chunk_start, self._chunk = index, pages
        return pages[0]

    def _decode(self, index: int, *, ahead: bool = True) -> np.ndarray:
        if self.is_tiff:
            img = self._tiff_page(index, ahead=ahead)
        else:
            img = self._decode_single()
            if self.path.suffix.lower() in _JPEG_SUFFIXES:
                _check_image_ends(self.path, img)  # (a JPEG cut short decodes)
        return _to_gray(img, order="bgr")

    def _decode_single(self) -> np.ndarray:
        """The pixels of a single-image file as OpenCV decodes them (any channels, depth)."""
        img = None
        name = str(self.path)
        by_name = name.isascii()
        if by_name:  # OpenCV opens the file itself (not every platform takes other paths):
            # 0.2 ms less per 1024 px PNG than reading the bytes first
            with _quiet_opencv():
                img = cv2.imread(name, cv2.IMREAD_UNCHANGED)
        if img is not None:
            return img
        try:  # the bytes, decoded in memory; on failure they tell what is wrong
            data = self.path.read_bytes()
        except OSError as exc:
            raise FrameReadError(f"{self.path}: cannot read: {exc.strerror or exc}") from exc
        if not data:
            raise FrameReadError(f"{self.path}: the file is empty (0 bytes)")
        if not by_name:  # (decoding the same bytes again would fail again, and libpng prints
            # its error on stderr once more)
            with _quiet_opencv():
                img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise FrameReadError(
                f"{self.path}: cannot read: {_image_decode_reason(self.path, data)}"
            )
        return img

    def read(self, index: int) -> Frame:
        img = self._decode(index)
        return Frame(
            image=img,
            index=index,
            time_s=float(index),
            mm_per_px=self.user,
            mm_per_px_source="user" if self.user is not None else "none",
            source=self.name,
            time_source="index",
        )

    def close(self) -> None:
        self._chunk = []

    def info(self) -> SourceInfo:
        if self.truncation:
            raise FrameReadError(
                f"{self.path}: {self.truncation} (pages 0-{self.complete - 1} are readable)"
            )
        img = self._decode(0, ahead=False)
        return SourceInfo(
            frames=self.count,
            width=int(img.shape[1]),
            height=int(img.shape[0]),
            dtype=str(img.dtype),
            mm_per_px=self.user,
            mm_per_px_source="user" if self.user is not None else "none",
            frame_time_s=None,
            modality=None,
            source=self.name,
            kind=self.kind,
            details=(("format", self.path.suffix.lstrip(".").upper() or "?"),),
        )


def _is_tiff_bytes(path: Path) -> bool:
    try:
        with path.open("rb") as fh:
            return fh.read(4) in (b"II*\x00", b"MM\x00*")
    except OSError:
        return False


# ---- DICOM -----------------------------------------------------------------------------------

_PIXEL_TAGS = (0x7FE00010, 0x7FE00008, 0x7FE00009)  # PixelData, FloatPixelData, DoubleFloat...


def _install_hint(uid: Any) -> str:
    name = getattr(uid, "name", str(uid))
    if "High-Throughput" in name:
        return "pip install pylibjpeg pylibjpeg-openjpeg"
    if "JPEG-LS" in name:
        return "pip install python-gdcm  (or: pip install pyjpegls)"
    if "JPEG 2000" in name:
        return "pip install python-gdcm  (or: pip install pylibjpeg pylibjpeg-openjpeg)"
    if "Deflate" in name:
        return "a Python with zlib"
    return (
        "pip install python-gdcm  (or: pip install pylibjpeg pylibjpeg-libjpeg pylibjpeg-openjpeg)"
    )


def _floats(value: Any) -> list[float] | None:
    """A DICOM numeric value (single or multi-valued) as a list of floats, None if unusable."""
    if value is None or isinstance(value, str | bytes):
        if isinstance(value, str) and value.strip():
            try:
                return [float(v) for v in value.split("\\")]
            except ValueError:
                return None
        return None
    seq = value if isinstance(value, Iterable) else [value]
    try:
        out = [float(v) for v in seq]
    except (TypeError, ValueError):
        return None
    return out or None


#: True while the caller collects the spacing warnings from :attr:`Frame.warnings` and the
#: reader is not to warn as Python does too (the batch's tasks: their rows carry them). A
#: context variable, so that it holds for one thread's reads only: a Dask worker runs tasks in
#: threads, where a warnings filter is the process's, and each catch_warnings undoes another's.
QUIET_SPACING: contextvars.ContextVar[bool] = contextvars.ContextVar("quiet_spacing",
                                                                     default=False)


def _spacing_warning(text: str, kind: str, warned: set[str] | None, stacklevel: int,
                     said: list[str] | None = None) -> None:
    """Warn once per ``kind`` when ``warned`` is a set (a folder), else every time; ``said``
    (a list) receives the text every time (the frames of the file carry it). No Python
    warning while :data:`QUIET_SPACING` is set."""
    if said is not None:
        said.append(text)
    if QUIET_SPACING.get():
        return
    if warned is not None:
        if kind in warned:
            return
        warned.add(kind)
        text += " (said once for the folder)"
    warnings.warn(text, PixelSpacingWarning, stacklevel=stacklevel + 1)


def _square_spacing(
    values: list[float] | None, tag: str, name: str, warned: set[str] | None,
    said: list[str] | None = None
) -> float | None:
    if not values:
        return None
    vals = values[:2] if len(values) >= 2 else values * 2
    if not all(math.isfinite(v) and v > 0 for v in vals):
        _spacing_warning(
            f"{name}: {tag} {values!r} is not a positive spacing; ignored", "bad", warned, 6,
            said)
        return None
    row, col = vals
    if abs(row - col) > 0.01 * max(row, col):
        _spacing_warning(
            f"{name}: non-square pixels ({tag} row {row:g} mm, column {col:g} mm); using the "
            f"mean {0.5 * (row + col):g} mm/px",
            "non-square",
            warned,
            6,
            said,
        )
    return 0.5 * (row + col)


def _dicom_spacing(
    ds: Any, name: str, user: float | None, warned: set[str] | None = None,
    said: list[str] | None = None
) -> tuple[float | None, str]:
    """(mm_per_px, source) by the precedence of the module docstring; ``said`` (a list)
    receives what it warns of."""
    if user is not None:
        return user, "user"
    ps = _floats(ds.get("PixelSpacing"))
    if ps is None:
        with contextlib.suppress(Exception):
            shared = ds.get("SharedFunctionalGroupsSequence")
            if shared:
                measures = shared[0].get("PixelMeasuresSequence")
                if measures:
                    ps = _floats(measures[0].get("PixelSpacing"))
    value = _square_spacing(ps, "PixelSpacing", name, warned, said)
    if value is not None:
        return value, "PixelSpacing"
    ips = _floats(ds.get("ImagerPixelSpacing"))
    value = _square_spacing(ips, "ImagerPixelSpacing", name, warned, said)
    if value is not None:
        mag = _floats(ds.get("EstimatedRadiographicMagnificationFactor"))
        if mag and math.isfinite(mag[0]) and mag[0] > 0:
            return value / mag[0], "ImagerPixelSpacing/EstimatedRadiographicMagnificationFactor"
        no_mag = ("no EstimatedRadiographicMagnificationFactor" if not mag else
                  f"an EstimatedRadiographicMagnificationFactor of {mag[0]:g}, which cannot be "
                  "right")
        _spacing_warning(
            f"{name}: only ImagerPixelSpacing ({value:g} mm) is known and {no_mag}: this is "
            "the spacing at the detector, "
            "larger than in the patient by the geometric magnification; give --mm-per-px "
            "for true millimetres",
            "detector",
            warned,
            5,
            said,
        )
        return value, "ImagerPixelSpacing"
    return None, "none"


def _dicom_times(ds: Any, count: int) -> tuple[np.ndarray | None, float | None, str]:
    """(time of each frame in s or None, seconds per frame or None, source name)."""
    pointer = ds.get("FrameIncrementPointer")
    pointers: list[int] = []
    if pointer is not None:
        with contextlib.suppress(TypeError, ValueError):
            seq = pointer if isinstance(pointer, Iterable) else [pointer]
            pointers = [int(p) for p in seq]
    ft = _floats(ds.get("FrameTime"))
    ftv = _floats(ds.get("FrameTimeVector"))
    use_vector = ftv is not None and (0x00181065 in pointers or not ft)
    if use_vector and ftv is not None and len(ftv) >= count and all(math.isfinite(v) for v in ftv):
        incr = np.asarray(ftv[:count], float) / 1000.0
        incr[0] = 0.0
        times = np.cumsum(incr)
        mean = float(np.mean(incr[1:])) if count > 1 else None
        return times, mean, "FrameTimeVector"
    if ft and math.isfinite(ft[0]) and ft[0] > 0:
        dt = ft[0] / 1000.0
        return np.arange(count) * dt, dt, "FrameTime"
    for tag in ("CineRate", "RecommendedDisplayFrameRate"):  # (the second was said CineRate)
        rate = _floats(ds.get(tag))
        if rate and math.isfinite(rate[0]) and rate[0] > 0:
            dt = 1.0 / rate[0]
            return np.arange(count) * dt, dt, tag
    return None, None, "index"


def _dcmread(path: Path, *, defer_size: str | None, force: bool = False) -> Any:
    """pydicom.dcmread, turning its end-of-file warnings into a FrameReadError (truncation)."""
    import pydicom

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")  # pydicom reports truncation only as a warning
        ds = pydicom.dcmread(str(path), defer_size=defer_size, force=force)
    for w in caught:
        text = str(w.message)
        if re.search(r"end of file|EOF|unexpected end|truncat", text, re.IGNORECASE):
            raise FrameReadError(
                f"{path}: the DICOM file is truncated ({path.stat().st_size} bytes; pydicom: "
                f"{text})"
            )
    if len(ds) == 0:
        raise FrameReadError(f"{path}: no DICOM data elements could be read (truncated or corrupt)")
    return ds


#: Explicit VR little endian header of an encapsulated Pixel Data element of undefined length
_ENCAPSULATED_PIXELS = b"\xe0\x7f\x10\x00OB\x00\x00\xff\xff\xff\xff"
_ITEM = b"\xfe\xff\x00\xe0"
#: what a frame's first fragment begins with, by codec: JPEG (SOI), JPEG 2000 (SOC, or a JP2
#: box), RLE (a 64-byte header whose first word is its 1-15 segments)
_FRAME_STARTS = (b"\xff\xd8", b"\xff\x4f\xff\x51", b"\x00\x00\x00\x0cjP")


def _salvage_encapsulated(path: Path, *, force: bool = False) -> tuple[Any, int, int] | None:
    """The frames that are whole in a truncated file of encapsulated (compressed) pixel data.

    pydicom gives up on such a file as a whole (the fragments' sequence has no end), so a
    cine cut short by a copy lost every frame. The fragments are read here up to the first
    incomplete one; the frames they make are those the Basic Offset Table ends before it, or,
    without a table, one a fragment when every whole fragment begins as a frame does
    (:data:`_FRAME_STARTS`: the usual layout of an X-ray cine).

    Returns
    -------
    (dataset, whole frames, frames in the header), or None
        The header with pixel data of the whole frames only (decoded as any file is), or None
        when nothing can be salvaged: not encapsulated, no whole frame, or frames that span
        fragments without a table to tell where.
    """
    import pydicom
    from pydicom.encaps import encapsulate

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ds = pydicom.dcmread(str(path), stop_before_pixels=True, force=force)
        ts = ds.file_meta.TransferSyntaxUID
        count = int(ds.get("NumberOfFrames") or 1)
        if not ts.is_encapsulated or count < 1:
            return None
        data = path.read_bytes()
    except Exception:  # a header that does not parse: nothing to salvage
        return None
    at = data.rfind(_ENCAPSULATED_PIXELS)
    if at < 0:
        return None
    pos, items = at + len(_ENCAPSULATED_PIXELS), []
    while pos + 8 <= len(data) and data[pos:pos + 4] == _ITEM:
        n = int.from_bytes(data[pos + 4:pos + 8], "little")
        if pos + 8 + n > len(data):
            break  # the item the file is cut in
        items.append((pos - (at + len(_ENCAPSULATED_PIXELS)), data[pos + 8:pos + 8 + n]))
        pos += 8 + n
    if len(items) < 2:  # the offset table and at least one fragment
        return None
    bot, frags = items[0][1], items[1:]
    first = frags[0][0]  # offsets in the table count from the first fragment's item
    if bot and len(bot) % 4 == 0 and len(bot) // 4 == count:
        starts = [int.from_bytes(bot[4 * k:4 * k + 4], "little") for k in range(count)]
        whole_end = frags[-1][0] + 8 + len(frags[-1][1]) - first  # after the last whole item
        bounds = {off - first for off, _ in frags} | {whole_end}
        # a table that does not mark fragments' starts, from the first, in order, is not
        # trusted (offsets shifted by 8 bytes salvaged frame 1's pixels as frame 0's)
        if starts[0] != 0 or any(b <= a for a, b in zip(starts, starts[1:], strict=False)) \
                or any(st not in bounds for st in starts if st <= whole_end):
            return None
        frames = []
        for k in range(count):
            end = starts[k + 1] if k + 1 < count else None
            if end is None or end > whole_end:
                break  # (the last frame's end is the sequence's, which was cut off)
            frames.append(b"".join(f for off, f in frags if starts[k] <= off - first < end))
    elif all(f.startswith(_FRAME_STARTS) or (len(f) >= 64 and 0 < int.from_bytes(f[:4], "little")
                                             <= 15) for _, f in frags):
        frames = [f for _, f in frags[:count]]  # (a frame per fragment)
    else:
        return None
    if not frames:
        return None
    ds.NumberOfFrames = len(frames)
    ds.PixelData = encapsulate(frames)
    ds["PixelData"].VR = "OB"
    ds["PixelData"].is_undefined_length = True
    return ds, len(frames), count


class _DicomReader(_Reader):
    kind = "dicom"

    def __init__(
        self,
        path: Path,
        *,
        user_mm_per_px: float | None,
        spacing_warned: set[str] | None = None,
        time_from_index: bool = False,
    ) -> None:
        self.path = path
        self.name = str(path)
        self._loaded = False  # the header is parsed now, the pixel data on the first decode
        self.forced = False  # read without Part 10's preamble (see _bare_dicom_head)
        salvaged = None
        try:
            self.ds = self._dataset(path)
        except FrameReadError:  # (both of _dcmread's own errors: truncation)
            salvaged = _salvage_encapsulated(path, force=self.forced)
            if salvaged is None:
                raise
            self.ds, self._loaded = salvaged[0], True  # (the pixels of its whole frames)
        except Exception as exc:  # pydicom raises many kinds on broken files
            raise FrameReadError(
                f"{path}: cannot parse the DICOM file{', which has no preamble,' * self.forced} "
                f"({type(exc).__name__}: {exc}); it may be truncated or corrupt"
            ) from exc
        if self.ds is None:
            raise FrameReadError(
                f"{path}: not a DICOM file (no 'DICM' marker at byte 128, and it does not begin "
                "with a DICOM data element either); is it another format with a .dcm name?")
        try:
            self._read_header(user_mm_per_px, spacing_warned, time_from_index, salvaged)
        except CoastError:
            raise
        except Exception as exc:  # a header element that does not parse (a corrupt VR, ...)
            raise FrameReadError(
                f"{path}: cannot read the DICOM file's header ({type(exc).__name__}: {exc}); it "
                "may be corrupt"
            ) from exc

    def _dataset(self, path: Path) -> Any:
        """The file's data set, read as Part 10 says, or forced when it has no preamble and
        "DICM" but begins as a data set does (:func:`_bare_dicom_head`: a bare data set, or one
        that begins with its file meta, as old equipment and some exports write; they were
        refused as "not a DICOM file"); None when it is no DICOM file."""
        from pydicom.errors import InvalidDicomError

        try:
            return _dcmread(path, defer_size="64 KB")
        except InvalidDicomError:
            if not _bare_dicom_head(_file_head(path)):
                return None
        self.forced = True
        return _dcmread(path, defer_size="64 KB", force=True)

    def _read_header(self, user_mm_per_px: float | None, spacing_warned: set[str] | None,
                     time_from_index: bool, salvaged: tuple[Any, int, int] | None) -> None:
        """What the reader needs from the data set's header (pixel data, transfer syntax,
        geometry, spacing, times, window), checked."""
        path, ds = self.path, self.ds
        self.pixel_tag = next((t for t in _PIXEL_TAGS if t in ds), None)
        size = path.stat().st_size
        if self.pixel_tag is None:
            sop = getattr(ds.get("SOPClassUID"), "name", None) or "unknown SOP class"
            looks_image = "Rows" in ds or "Image" in sop
            hint = (
                f"; the file ({size} bytes) may be truncated before its pixel data"
                if looks_image
                else " (it has no Part 10 preamble either: it may not be a DICOM file at all, or "
                "be corrupt)" if self.forced
                else " (it may be a report, presentation state, DICOMDIR or other non-image object)"
            )
            raise FrameReadError(f"{path}: the DICOM file has no pixel data ({sop}){hint}")
        meta = getattr(ds, "file_meta", None)
        ts = meta.get("TransferSyntaxUID") if meta is not None else None
        #: the transfer syntax is not in the file: the one its elements were read in
        self.ts_inferred = ts is None
        if ts is None:
            ts = self._inferred_syntax(ds)
        self.ts = ts
        self._check_decoder()
        try:
            self.rows = int(ds.Rows)
            self.cols = int(ds.Columns)
        except Exception:
            raise FrameReadError(
                f"{path}: the DICOM file has pixel data but no Rows/Columns"
            ) from None
        try:
            self.count = int(ds.get("NumberOfFrames") or 1)
        except (TypeError, ValueError):
            self.count = 1
        if salvaged is not None:
            self.count = salvaged[2]  # the header's (ds now holds the whole frames only)
        if self.count < 1:
            raise FrameReadError(f"{path}: NumberOfFrames is {self.count}; no frames to read")
        self.samples = int(ds.get("SamplesPerPixel") or 1)
        self.bits_allocated = int(ds.get("BitsAllocated") or 8)
        self.bits_stored = int(ds.get("BitsStored") or self.bits_allocated)
        self.signed = int(ds.get("PixelRepresentation") or 0) == 1
        self.photometric = str(ds.get("PhotometricInterpretation") or "MONOCHROME2").strip()
        self.modality = str(ds.get("Modality")).strip() if ds.get("Modality") else None
        self.spacing_said: list[str] = []  # what the spacing warned of: on every frame
        self.mm_per_px, self.mm_per_px_source = _dicom_spacing(
            ds, self.name, user_mm_per_px, warned=spacing_warned, said=self.spacing_said
        )
        if time_from_index:
            self.times, self.frame_time_s, self.time_source = None, None, "index"
        else:
            self.times, self.frame_time_s, self.time_source = _dicom_times(ds, self.count)
        self.window = self._window()
        self.complete_frames = self._check_length(size)
        if salvaged is not None and salvaged[1] < self.count:
            self.complete_frames = salvaged[1]
            self.truncation = (
                f"the DICOM file is truncated ({size} bytes): its compressed pixel data end in "
                f"frame {salvaged[1]} of {self.count} ({salvaged[1]} complete)")

    def _inferred_syntax(self, ds: Any) -> Any:
        """The transfer syntax of a file that does not say it (no file meta, or none in it):
        the encoding pydicom read its elements in, when its pixel data are native. Set in the
        data set's file meta, where pydicom's pixel decoding looks for it."""
        from pydicom.dataset import FileMetaDataset
        from pydicom.uid import ExplicitVRBigEndian, ExplicitVRLittleEndian, ImplicitVRLittleEndian

        elem = ds.get_item(self.pixel_tag, keep_deferred=True)  # (a raw element: no parsing)
        if getattr(elem, "is_undefined_length", False) or getattr(elem, "length", 0) == 0xFFFFFFFF:
            raise FrameReadError(
                f"{self.path}: the DICOM file does not say its transfer syntax (no (0002,0010) "
                "Transfer Syntax UID) and its pixel data are compressed, so their codec cannot "
                "be told; have the file exported again with its file meta information"
            )
        implicit, little = getattr(ds, "original_encoding", (None, None))
        if implicit is None:  # (pydicom < 3)
            implicit, little = ds.is_implicit_VR, ds.is_little_endian
        uid = (ImplicitVRLittleEndian if implicit else
               ExplicitVRLittleEndian if little else ExplicitVRBigEndian)
        if getattr(ds, "file_meta", None) is None:
            ds.file_meta = FileMetaDataset()
        ds.file_meta.TransferSyntaxUID = uid
        return uid

    # -- checks -------------------------------------------------------------------------------
    def _check_decoder(self) -> None:
        from pydicom.pixels import get_decoder

        ts = self.ts
        try:
            self.decoder = get_decoder(ts)
        except NotImplementedError:
            raise DecoderMissingError(
                f"{self.path}: pixel data use transfer syntax {ts.name} ({ts}), for which pydicom "
                "has no decoder; convert the file first, e.g. `gdcmconv --raw in.dcm out.dcm`"
            ) from None
        if not self.decoder.is_available:
            missing = "; ".join(self.decoder.missing_dependencies) or "no plugin"
            raise DecoderMissingError(
                f"{self.path}: pixel data are compressed as {ts.name} ({ts}) and no installed "
                f"decoder can read them ({missing}); install one: {_install_hint(ts)}"
            )

    def _frame_bytes(self) -> int | None:
        if self.bits_allocated == 1:
            return None  # bit-packed: frames need not end on byte boundaries
        return self.rows * self.cols * self.samples * self.bits_allocated // 8

    def _check_length(self, file_size: int) -> int:
        """Number of frames fully present for native data (== count if nothing is missing)."""
        if self.ts.is_encapsulated:
            return self.count
        per = self._frame_bytes()
        if per is None or per == 0:
            return self.count
        elem = self.ds.get_item(self.pixel_tag, keep_deferred=True)
        value = getattr(elem, "value", None)
        if isinstance(value, bytes | bytearray):
            have = len(value)
        else:
            tell = getattr(elem, "value_tell", None)
            length = getattr(elem, "length", None)
            if tell is None or length is None or length == 0xFFFFFFFF:
                return self.count
            have = max(0, min(int(length), file_size - int(tell)))
        need = per * self.count
        if have >= need:
            return self.count
        self.truncation = (
            f"the pixel data are truncated: the file holds {have} of the {need} bytes of "
            f"{self.count} frame(s) ({have // per} complete)"
        )
        return have // per

    def _window(self) -> tuple[float, float] | None:
        ds = self.ds
        c = _floats(ds.get("WindowCenter"))
        w = _floats(ds.get("WindowWidth"))
        if not c or not w or not math.isfinite(c[0]) or not math.isfinite(w[0]) or w[0] <= 0:
            return None
        center, width = c[0], w[0]
        slope = _floats(ds.get("RescaleSlope"))
        intercept = _floats(ds.get("RescaleIntercept"))
        m = slope[0] if slope and math.isfinite(slope[0]) and slope[0] != 0 else 1.0
        b = intercept[0] if intercept and math.isfinite(intercept[0]) else 0.0
        center = (center - b) / m
        width = width / abs(m)
        if self.photometric == "MONOCHROME1":
            center = self._invert_value(center)
        return (float(center), float(width))

    def _invert_value(self, v: float) -> float:
        if self.pixel_tag != 0x7FE00010:
            return -v
        if self.signed:
            return -1.0 - v
        return float(2**self.bits_stored - 1) - v

    # -- decoding -----------------------------------------------------------------------------
    def _ensure_loaded(self) -> None:
        if not self._loaded:
            try:
                self.ds = _dcmread(self.path, defer_size=None, force=self.forced)
            except FrameReadError:
                raise
            except Exception as exc:
                raise FrameReadError(
                    f"{self.path}: cannot parse the DICOM file ({type(exc).__name__}: {exc}); it "
                    "may be truncated or corrupt"
                ) from exc
            if self.ts_inferred:
                self._inferred_syntax(self.ds)
            self._loaded = True

    def _decode(self, index: int) -> np.ndarray:
        self._ensure_loaded()
        if index >= self.complete_frames:
            raise FrameReadError(f"{self.path}: frame {index}: {self.truncation}")
        validate = self.complete_frames == self.count
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                arr, meta = self.decoder.as_array(
                    self.ds, index=index, validate=validate, as_rgb=True
                )
        except Exception as exc:
            reason = f"{type(exc).__name__}: {exc}"
            if (
                self.ts.is_compressed
                and re.search(
                    r"not (be )?supported|unsupported|missing|no (available|pixel data) decoder",
                    str(exc),
                    re.IGNORECASE,
                )
                and not re.search(r"truncat|insufficient|corrupt|invalid|premature", str(exc), re.I)
            ):
                raise DecoderMissingError(
                    f"{self.path}: frame {index} (transfer syntax {self.ts.name}) could not be "
                    f"decoded by the installed plugins ({reason}); install a decoder: "
                    f"{_install_hint(self.ts)}"
                ) from exc
            hint = (
                f"; if the file is intact, try another decoder: {_install_hint(self.ts)}"
                if self.ts.is_compressed
                else ""
            )
            raise FrameReadError(
                f"{self.path}: frame {index} cannot be decoded ({reason}); the file may be "
                f"truncated or corrupt{hint}"
            ) from exc
        arr = np.asarray(arr)
        photometric = str(meta.get("photometric_interpretation", self.photometric))
        if photometric == "PALETTE COLOR":
            from pydicom.pixels import apply_color_lut

            arr = apply_color_lut(arr, self.ds)
            arr = _to_gray(arr, order="rgb")
        elif arr.ndim == 3:
            arr = _to_gray(arr, order="rgb")
        elif photometric == "MONOCHROME1":
            arr = self._invert(arr)
        if arr.ndim != 2:
            raise FrameReadError(
                f"{self.path}: frame {index} decoded to shape {arr.shape}, not 2-D"
            )
        return np.ascontiguousarray(arr)

    def _invert(self, arr: np.ndarray) -> np.ndarray:
        if np.issubdtype(arr.dtype, np.floating):
            return -arr
        if self.signed:
            return (-1 - arr.astype(np.int64)).astype(arr.dtype)
        top = 2**self.bits_stored - 1
        return (top - arr.astype(np.int64)).astype(arr.dtype)

    def time_of(self, index: int) -> float:
        if self.times is None:
            return float(index)
        return float(self.times[index])

    def read(self, index: int) -> Frame:
        return self.frame_from(self._decode(index), index)

    def frame_from(self, img: np.ndarray, index: int, *, source_index: int | None = None) -> Frame:
        return Frame(
            image=img,
            index=index if source_index is None else source_index,
            time_s=self.time_of(index) if source_index is None else float(source_index),
            mm_per_px=self.mm_per_px,
            mm_per_px_source=self.mm_per_px_source,
            source=self.name,
            modality=self.modality,
            window=self.window,
            time_source=self.time_source if source_index is None else "index",
            warnings=tuple(self.spacing_said),
        )

    def dtype(self) -> str:
        if self.pixel_tag == 0x7FE00008:
            return "float32"
        if self.pixel_tag == 0x7FE00009:
            return "float64"
        if self.photometric == "PALETTE COLOR":
            return (
                "uint16"
                if self.ds.get("RedPaletteColorLookupTableDescriptor", [0, 0, 8])[2] > 8
                else "uint8"
            )
        bits = (
            8
            if self.bits_allocated <= 8
            else 16
            if self.bits_allocated <= 16
            else 32
            if self.bits_allocated <= 32
            else 64
        )
        return f"{'int' if self.signed else 'uint'}{bits}"

    def info(self) -> SourceInfo:
        if self.complete_frames < self.count:
            raise FrameReadError(f"{self.path}: {self.truncation}")
        sop = getattr(self.ds.get("SOPClassUID"), "name", None) or "?"
        details = (
            ("SOP class", str(sop)),
            ("transfer syntax", f"{self.ts.name}" + (
                " (not in the file: the encoding of its elements)" if self.ts_inferred else "")),
            ("photometric", self.photometric),
            ("bits stored", f"{self.bits_stored} of {self.bits_allocated}"),
            ("frame times from", self.time_source),
        )
        if self.window is not None:
            details += (
                ("window (stored units)", f"center {self.window[0]:g}, width {self.window[1]:g}"),
            )
        return SourceInfo(
            frames=self.count,
            width=self.cols,
            height=self.rows,
            dtype=self.dtype(),
            mm_per_px=self.mm_per_px,
            mm_per_px_source=self.mm_per_px_source,
            frame_time_s=self.frame_time_s,
            modality=self.modality,
            source=self.name,
            kind="dicom",
            details=details,
        )


# ---- folders ---------------------------------------------------------------------------------


@dataclass
class _Entry:
    path: Path
    kind: str  # "image" | "tiff" | "dicom"
    count: int
    offset: int
    #: the file's spacing and its origin as its frames will carry them (a DICOM's from its
    #: header; an image's only a user's)
    mm_per_px: float | None = None
    mm_per_px_source: str = "none"


class _FolderReader(_Reader):
    kind = "folder"

    def __init__(self, path: Path, *, user_mm_per_px: float | None, on_error: str) -> None:
        self.path = path
        self.name = str(path)
        self.user = user_mm_per_px
        self.on_error = on_error
        self._current: tuple[Path, _Reader] | None = None
        self._spacing_warned: set[str] = set()  # spacing warnings are given once per folder
        names = sorted((p.name for p in path.iterdir()), key=natural_key)
        entries: list[_Entry] = []
        skipped: list[str] = []
        failed: list[str] = []
        offset = 0
        for n in names:
            p = path / n
            if n.startswith("."):
                continue
            if p.is_dir():
                skipped.append(n)
                self._warn(p, "a sub-folder (sub-folders are not read)", "skipped")
                continue
            kind = _file_kind(p)
            if kind not in ("image", "dicom"):
                skipped.append(n)
                what = "a video (read it on its own)" if kind == "video" else "not an image file"
                self._warn(p, what, "skipped")
                continue
            try:
                if p.stat().st_size == 0:
                    raise FrameReadError(f"{p}: the file is empty (0 bytes)")
                if kind == "dicom":
                    reader: _Reader = self._dicom(p)
                    count = reader.count or 0
                    sub = "dicom"
                    spacing = (reader.mm_per_px, reader.mm_per_px_source)
                else:
                    reader = _ImageReader(p, user_mm_per_px=self.user)
                    count = reader.count or 0
                    sub = reader.kind
                    spacing = (self.user, "user" if self.user is not None else "none")
            except FrameReadError as exc:
                failed.append(n)
                self._fail(p, exc)
                continue
            entries.append(_Entry(p, sub, count, offset, *spacing))
            offset += count
        self.entries = entries
        self.offsets = [e.offset for e in entries]
        self.count = offset
        if not entries:
            if failed:
                raise FrameReadError(
                    f"{path}: no readable image in the folder: {len(failed)} file(s) could not be "
                    f"read ({', '.join(failed[:5])}{', ...' if len(failed) > 5 else ''})"
                )
            if skipped:
                raise FrameReadError(
                    f"{path}: the folder has no image files (skipped {len(skipped)} other "
                    f"entr{'y' if len(skipped) == 1 else 'ies'}: {', '.join(skipped[:5])}"
                    f"{', ...' if len(skipped) > 5 else ''}); expected "
                    f"{', '.join(sorted(IMAGE_SUFFIXES | DICOM_SUFFIXES))}"
                )
            raise FrameReadError(f"{path}: the folder is empty; no images to read")

    def _dicom(self, p: Path) -> _DicomReader:
        reader = _DicomReader(
            p,
            user_mm_per_px=self.user,
            spacing_warned=self._spacing_warned,
            time_from_index=True,
        )
        return reader

    def _warn(self, p: Path, reason: str, verb: str) -> None:
        warnings.warn(
            FrameReadWarning(f"{p}: {verb}: {reason}", path=str(p), reason=reason), stacklevel=5
        )

    def _fail(self, p: Path, exc: FrameReadError, index: int | None = None,
              several: bool = False) -> None:
        if self.on_error == "raise" or (self.on_error == "yield" and index is not None):
            if several:  # a frame of a multi-frame file, which the error numbers in the file
                exc = FrameReadError(f"{exc} (frame {index} of {self.path})", index=index)
            exc.index = index
            raise exc  # ("yield": read_frames yields it in the frame's place)
        msg = str(exc)
        reason = msg[len(str(p)) + 2 :] if msg.startswith(f"{p}: ") else msg
        warnings.warn(
            FrameReadWarning(f"{p}: skipped, cannot be read: {reason}", path=str(p), reason=reason,
                             index=index),
            stacklevel=4,
        )

    def _reader_for(self, entry: _Entry) -> _Reader:
        if self._current is not None and self._current[0] == entry.path:
            return self._current[1]
        if entry.kind == "dicom":
            reader: _Reader = self._dicom(entry.path)
        else:
            reader = _ImageReader(entry.path, user_mm_per_px=self.user)
        self._current = (entry.path, reader)
        return reader

    def read(self, index: int) -> Frame | None:
        k = bisect.bisect_right(self.offsets, index) - 1
        entry = self.entries[k]
        local = index - entry.offset
        try:
            reader = self._reader_for(entry)
            if isinstance(reader, _DicomReader):
                return reader.frame_from(reader._decode(local), local, source_index=index)
            frame = reader.read(local)
        except FrameReadError as exc:
            self._fail(entry.path, exc, index, several=entry.count > 1)
            return None
        return Frame(
            image=frame.image,
            index=index,
            time_s=float(index),
            mm_per_px=frame.mm_per_px,
            mm_per_px_source=frame.mm_per_px_source,
            source=frame.source,
            modality=frame.modality,
            window=frame.window,
            time_source="index",
        )

    def close(self) -> None:
        self._current = None

    def info(self) -> SourceInfo:
        first: Frame | None = None
        for entry in self.entries:
            first = self.read(entry.offset)
            if first is not None:
                break
        if first is None:
            raise FrameReadError(f"{self.path}: no file in the folder could be decoded")
        kinds = sorted({e.kind for e in self.entries})
        details = [
            ("files", f"{len(self.entries)} ({', '.join(kinds)})"),
            ("first file", Path(first.source).name),
            ("size from", "the first readable frame"),
        ]
        # files that will not give a frame, told from their ends (a cut PNG, a DICOM named
        # .png): the count holds their indices, reading skips them (it said 19 frames of a
        # folder that gave 17, with nothing about the two)
        bad = []
        for e in self.entries:
            if e.kind == "image":
                try:
                    _check_image_ends(e.path)
                except FrameReadError:
                    bad.append(e.path.name)
        if bad:
            details.append(("will not read", f"{len(bad)} file(s), skipped when read: "
                            f"{', '.join(bad[:5])}{', ...' if len(bad) > 5 else ''}"))
        spacings = _spacing_groups(self.entries)
        if len(spacings) > 1:  # the first frame's spacing is not the folder's
            details.append(("mm/px varies", "; ".join(spacings)))
        return SourceInfo(
            frames=self.count,
            width=first.width,
            height=first.height,
            dtype=str(first.image.dtype),
            mm_per_px=first.mm_per_px,
            mm_per_px_source=first.mm_per_px_source,
            frame_time_s=None,
            modality=first.modality,
            source=self.name,
            kind="folder",
            details=tuple(details),
        )


def _spacing_groups(entries: list[_Entry]) -> list[str]:
    """The folder's files grouped by the spacing their frames carry, as words: one item per
    spacing (agreeing within 0.1 %), in the order first seen, e.g. ``"0.2000 mm/px (DICOM
    PixelSpacing): 3 files, first a.dcm"`` or ``"none: 12 files, first f01.png"``."""
    groups: list[tuple[float | None, str, list[_Entry]]] = []
    for e in entries:
        for mm, _src, members in groups:
            same = (mm is None and e.mm_per_px is None) or (
                mm is not None and e.mm_per_px is not None
                and abs(e.mm_per_px / mm - 1.0) <= 1e-3)
            if same:
                members.append(e)
                break
        else:
            groups.append((e.mm_per_px, e.mm_per_px_source, [e]))
    out = []
    for mm, src, members in groups:
        what = "none" if mm is None else f"{mm:.4f} mm/px (from {src})"
        n = len(members)
        out.append(f"{what}: {n} file{'s' if n != 1 else ''}, first {members[0].path.name}")
    return out


# ---- video and live devices -----------------------------------------------------------------


class _CaptureReader(_Reader):
    """Shared logic of sequential OpenCV captures."""

    cap: Any
    fps: float | None
    user: float | None

    def _open_capture(self) -> Any:  # pragma: no cover - abstract
        raise NotImplementedError

    def _grab_image(self) -> np.ndarray | None:
        ok, img = self.cap.read()
        if not ok or img is None:
            return None
        return (
            _to_gray(np.asarray(img), order="bgr") if np.asarray(img).ndim == 3 else np.asarray(img)
        )

    def close(self) -> None:
        cap = getattr(self, "cap", None)
        if cap is not None:
            with contextlib.suppress(Exception):
                cap.release()
            self.cap = None

    def _make(self, img: np.ndarray, index: int, t: float, time_source: str) -> Frame:
        return Frame(
            image=img,
            index=index,
            time_s=t,
            mm_per_px=self.user,
            mm_per_px_source="user" if self.user is not None else "none",
            source=self.name,
            time_source=time_source,
        )


class _VideoReader(_CaptureReader):
    kind = "video"
    count_exact = False

    def __init__(self, path: Path, *, user_mm_per_px: float | None) -> None:
        self.path = path
        self.name = str(path)
        self.user = user_mm_per_px
        self.cap = self._open_capture()
        fps = float(self.cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self.fps = fps if math.isfinite(fps) and fps > 0 else None
        n = int(self.cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        self.count = n if n > 0 else None
        self.width = int(self.cap.get(cv2.CAP_PROP_FRAME_WIDTH) or 0)
        self.height = int(self.cap.get(cv2.CAP_PROP_FRAME_HEIGHT) or 0)

    def _open_capture(self) -> Any:
        with _quiet_opencv():
            cap = cv2.VideoCapture(str(self.path))
        if cap is None or not cap.isOpened():
            raise FrameReadError(
                f"{self.path}: OpenCV cannot open this video (corrupt or truncated file, or a "
                "codec/container this OpenCV build does not read)"
            )
        return cap

    def _time(self, index: int) -> tuple[float, str]:
        if self.fps:
            return index / self.fps, "fps"
        return float(index), "index"

    def iterate(self, selection: _Selection) -> Iterator[Frame]:
        try:
            pos = 0  # index of the next frame cap.read() returns
            open_ended = selection.indices is None
            wanted: Iterable[int] = (
                itertools.count(selection.start, selection.step)
                if open_ended
                else selection.indices
            )
            for i in wanted:
                if i < pos:  # going back: reopen and read again from the start
                    self.close()
                    self.cap = self._open_capture()
                    pos = 0
                ended = False
                with _quiet_opencv():
                    while pos < i:
                        if not self.cap.grab():
                            ended = True
                            break
                        pos += 1
                    img = None if ended else self._grab_image()
                if img is None:
                    if open_ended:
                        if self.count is not None and pos < self.count - 1:
                            reason = (
                                f"the video ended after {pos} of the {self.count} frames its "
                                "container announces (truncated or damaged file?)"
                            )
                            warnings.warn(
                                FrameReadWarning(
                                    f"{self.path}: {reason}", path=str(self.path), reason=reason
                                ),
                                stacklevel=2,
                            )
                        return
                    raise FrameReadError(
                        f"{self.path}: frame {i} requested but the video ended after {pos} frame(s)"
                    )
                pos += 1
                t, src = self._time(i)
                yield self._make(img, i, t, src)
        finally:
            self.close()

    def read(self, index: int) -> Frame:  # pragma: no cover - not used (sequential source)
        raise NotImplementedError

    def info(self) -> SourceInfo:
        width, height, dtype = self.width, self.height, "uint8"
        img = self._grab_image()
        if img is None:
            raise FrameReadError(f"{self.path}: the video opens but has no readable frame")
        height, width = img.shape[:2]
        dtype = str(img.dtype)
        count = self.count
        if count is None:  # the container does not say: count by grabbing
            count = 1
            with _quiet_opencv():
                while self.cap.grab():
                    count += 1
        codec = int(self.cap.get(cv2.CAP_PROP_FOURCC) or 0)
        fourcc = "".join(chr((codec >> (8 * k)) & 0xFF) for k in range(4)) if codec else "?"
        return SourceInfo(
            frames=count,
            width=int(width),
            height=int(height),
            dtype=dtype,
            mm_per_px=self.user,
            mm_per_px_source="user" if self.user is not None else "none",
            frame_time_s=(1.0 / self.fps) if self.fps else None,
            modality=None,
            source=self.name,
            kind="video",
            details=(
                ("codec", fourcc.strip("\x00") or "?"),
                ("frame rate", f"{self.fps:g} fps" if self.fps else "unknown"),
            ),
        )


class _CameraReader(_CaptureReader):
    kind = "camera"
    count_exact = False

    def __init__(self, spec: str, *, user_mm_per_px: float | None) -> None:
        spec = spec.strip()
        if not spec.isdigit():
            raise FrameReadError(
                f"camera:{spec}: expected camera:N with N a device number (0, 1, ...), "
                f"e.g. camera:0"
            )
        self.device = int(spec)
        self.name = f"camera:{self.device}"
        self.user = user_mm_per_px
        self.count = None
        self.cap = self._open_capture()
        fps = float(self.cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self.fps = fps if math.isfinite(fps) and fps > 0 else None

    def check(self, selection: _Selection) -> None:
        if selection.indices is not None and any(
            b <= a for a, b in itertools.pairwise(selection.indices)
        ):
            raise FrameReadError(
                f"{self.name}: a live device is read forward only; give increasing frame "
                f"indices, not {list(selection.indices)}"
            )

    def _open_capture(self) -> Any:
        with _quiet_opencv():
            cap = cv2.VideoCapture(self.device)
        if cap is None or not cap.isOpened():
            raise FrameReadError(
                f"camera:{self.device}: cannot open video device {self.device} (no such device, "
                "in use by another program, or no permission; list devices with "
                "`v4l2-ctl --list-devices` on Linux)"
            )
        return cap

    def iterate(self, selection: _Selection) -> Iterator[Frame]:
        try:
            if selection.indices is not None:
                wanted: Iterable[int] = selection.indices
            else:
                wanted = itertools.count(selection.start, selection.step)
            pos = 0
            t0: float | None = None
            for i in wanted:
                img = None
                while pos <= i:
                    img = self._grab_image()
                    now = time.monotonic()
                    if t0 is None:
                        t0 = now
                    if img is None:
                        raise FrameReadError(
                            f"{self.name}: the device stopped delivering frames after {pos} "
                            "frame(s)"
                        )
                    pos += 1
                assert img is not None and t0 is not None
                yield self._make(img, i, now - t0, "clock")
        finally:
            self.close()

    def read(self, index: int) -> Frame:  # pragma: no cover - not used (sequential source)
        raise NotImplementedError

    def info(self) -> SourceInfo:
        img = self._grab_image()
        if img is None:
            raise FrameReadError(f"{self.name}: the device opened but delivered no frame")
        return SourceInfo(
            frames=None,
            width=int(img.shape[1]),
            height=int(img.shape[0]),
            dtype=str(img.dtype),
            mm_per_px=self.user,
            mm_per_px_source="user" if self.user is not None else "none",
            frame_time_s=(1.0 / self.fps) if self.fps else None,
            modality=None,
            source=self.name,
            kind="camera",
            details=(("frames", "live (until stopped)"),),
        )
