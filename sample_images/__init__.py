"""Bundled sample frames with their ground truth (rendered by :mod:`coast_vision.sim`).

``carm/`` holds C-arm frames of vessel phantoms, ``camera/`` top-view frames of the bending tip.
Each frame ``NAME.png`` (or ``.dcm``) has a ``NAME.json`` beside it with the renderer's truth.
``bending/`` holds measurement CSVs of the bending joint from the simulated plant
(:mod:`coast_vision.sim.plant`), their truth in ``truth.json``.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path


def sample_path(*parts: str) -> Path:
    """Path of a bundled sample, e.g. ``sample_path("carm", "seed_path.png")``."""
    return Path(str(files(__name__).joinpath(*parts)))
