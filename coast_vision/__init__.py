"""coast-vision: C-arm path extraction, follow-the-leader planning and bending-joint modelling
for the COAST tendon-driven guidewire robot.

Stages (one module each): :mod:`~coast_vision.frames` (read every source),
:mod:`~coast_vision.fitting` (circle and line fits), :mod:`~coast_vision.walls` (C-arm path
extraction), :mod:`~coast_vision.tip` (bending-tip curvature from the camera),
:mod:`~coast_vision.model` (bending-joint kinematics, statics and friction),
:mod:`~coast_vision.planner` (follow-the-leader plans), :mod:`~coast_vision.discrepancy`
(model-discrepancy workflow). :mod:`~coast_vision.sim` holds the renderers and plant used for
tests, samples and demos.

Pixel coordinates everywhere are (x, y) with y pointing down and the origin at the centre of the
top-left pixel.
"""

from __future__ import annotations

from .errors import CoastError
from .fitting import CircleFit, LineFit, fit_circle, fit_circle_ransac, fit_line


def __getattr__(name: str):
    # __version__ on first use: importlib.metadata costs about 25 ms, which every process
    # (the CLI, each batch worker) would pay on import
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version

        try:
            v = version("coast-vision")
        except PackageNotFoundError:  # running from a source tree that is not installed
            v = "0.0.0+unknown"
        globals()["__version__"] = v
        return v
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "CoastError",
    "CircleFit",
    "LineFit",
    "fit_circle",
    "fit_circle_ransac",
    "fit_line",
    "__version__",
]
