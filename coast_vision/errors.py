"""Exceptions a user can cause, one small hierarchy.

Every error a user can provoke (a bad file, no vessel in the frame, a path the mechanism cannot
follow, a parameter out of range) raises a subclass of :class:`CoastError` whose message says what
was seen and what to do. The CLI turns a ``CoastError`` into exit code 1 with that message, and
never prints a traceback for it; those that only a change of the command line fixes (a frame
without pixel spacing, :class:`SpacingMissing`; an ROI or a start point that misses the frame,
:class:`RoiError`, :class:`StartPointError`) are usage errors, exit code 2, as a bad option is.
"""

from __future__ import annotations


class CoastError(Exception):
    """Base class of every error a user can cause."""


class FrameReadError(CoastError):
    """A frame source could not be read (missing, corrupt, truncated, empty, or no decoder).

    ``index``: the frame index the error is of, when it is one frame's (a file of a folder
    that was skipped), else None.
    """

    def __init__(self, *args: object, index: int | None = None) -> None:
        super().__init__(*args)
        self.index = index


class DecoderMissingError(FrameReadError):
    """Compressed pixel data with no working decoder installed; the message names the package."""


class NoVesselFound(CoastError):
    """The wall stage found no vessel, only one wall, or two equally good candidates.

    ``seen``: what :func:`coast_vision.walls.extract_path` had found when it gave up (a
    :class:`coast_vision.walls.WallsSeen`: edges, outer-wall points, the walls chosen, their
    arcs, the rectangle analysed), for a failure overlay; None when it stopped before reading
    the frame (a pixel spacing that cannot be right, no field of view).
    """

    seen = None


class NoWireFound(CoastError):
    """The tip stage found no guidewire, or one too short to fit."""


class CalibrationError(CoastError):
    """Camera calibration failed (board not found, too few views, bad calibration file)."""


class PlanError(CoastError):
    """A path the mechanism cannot follow: names the axis, where, and by how much."""


class ParamsError(CoastError):
    """A model or mechanism parameter file has an unknown key or a value out of range."""


class DataError(CoastError):
    """A measurement file is malformed: the message lists the offending rows and columns."""


class SettingsError(CoastError):
    """A stage's settings (or a pipeline recipe's table) has an unknown key or a bad value."""


class SpacingMissing(SettingsError):
    """A frame without pixel spacing where millimetres are needed (a PNG, a DICOM without
    spacing tags): the message names the option or recipe key that gives one."""


class RoiError(CoastError, ValueError):
    """A region of interest that leaves too little of the frame (a ValueError too: a bad
    argument)."""


class StartPointError(CoastError, ValueError):
    """A start point that is not finite, or farther off the frame than its diagonal (a slip;
    a ValueError too: a bad argument)."""


__all__ = [
    "CoastError",
    "FrameReadError",
    "DecoderMissingError",
    "NoVesselFound",
    "NoWireFound",
    "CalibrationError",
    "PlanError",
    "ParamsError",
    "DataError",
    "SettingsError",
    "SpacingMissing",
    "RoiError",
    "StartPointError",
]


class OutputWriteError(CoastError):
    """An output file could not be written (a folder of its name, a parent that is a file, no
    permission, a full disk). :func:`write_outputs` leaves none of its set behind."""
