"""Renderers and a plant with known ground truth.

For tests, samples and demos; the stages never import it.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path


def finish_samples(out: Path, written: list[Path], readme: Sequence[str]) -> list[Path]:
    """End a ``write_samples``: ``out/README.md`` from the lines ``readme``, then every file
    written made readable by everyone (they are package data). Returns ``written`` and the
    README."""
    from ..io import write_text_atomic

    write_text_atomic(out / "README.md", "\n".join(readme))
    written = [*written, out / "README.md"]
    for p in written:
        os.chmod(p, 0o644)
    return written


def samples_main(module: str, write: Callable[[str], list[Path]],
                 argv: list[str] | None = None) -> int:
    """``python -m coast_vision.sim.MODULE OUT_DIR``: ``write(OUT_DIR)`` and name what it
    wrote (the samples' regeneration command of ``carm``, ``camera`` and ``plant``)."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print(f"usage: python -m coast_vision.sim.{module} OUT_DIR", file=sys.stderr)
        return 2
    files = write(args[0])
    print(f"wrote {len(files)} files to {args[0]}")
    return 0
