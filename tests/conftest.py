"""Frames and fixtures more than one test module uses."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from coast_vision.sim import carm

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.fixture(scope="session")
def load_benchmark():
    """A loader of the scripts in ``benchmarks/`` as modules (they are not a package):
    ``load_benchmark("path_stress")`` runs the script's top level and returns it, so a test
    uses the benchmark's own settings and functions rather than copies of them."""
    def load(name: str):
        spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod

    return load


@pytest.fixture(scope="session")
def soft_edged_frame():
    """The path_stress frame (seeded render, 'issue ranges', seed 17): a clean 11.9 mm vessel
    (4000 photons) with a 1 mm wall at 0.22 mm/px, whose projected edges fall over 8 px as a
    nearly linear ramp. At the default blur Canny's maxima wander across the flat gradient and
    break the walls into pieces under min_chain_px: the bend's edges were dropped.

    Returns (image, truth); treat both as read-only."""
    return carm.render(a_mm=51.43450525320197, delta_mm=66.42460247692325,
                       theta_deg=38.94636757466012, turn="left", mm_per_px=0.21757785570298918,
                       seed=5062, size_px=640, heading_deg=-91.33008881085455,
                       exit_mm=30.27863905727257, photons=4000.0, guidewire=True, text=True,
                       vessel_diameter_mm=11.929673129779285, wall_mm=1.0258856655686173,
                       require_in_view_mm=10.0)


@pytest.fixture(scope="session")
def fov_cut_frame():
    """A 90 deg bend at 0.35 mm/px that the field of view cuts at about 60 deg, before its exit
    straight (test_walls reads it: ``bend_cut``). Returns (image, truth); read-only."""
    return carm.render(a_mm=40, delta_mm=150, theta_deg=90, turn="right", mm_per_px=0.35,
                       size_px=640, seed=4, heading_deg=-90.0, start_px=(320, 600),
                       require_in_view_mm=0)


def _fading(seed: int):
    """A rendered frame whose vessel's contrast fades along it, as a diluted bolus does: full at
    the start point, 35 % at the far end (the frame blended with its vessel-free background,
    the vessel closed away with a 61 px disc)."""
    import cv2

    rng = np.random.default_rng(seed)
    img, t = carm.render(a_mm=float(rng.uniform(25, 55)), delta_mm=float(rng.uniform(60, 300)),
                         theta_deg=float(rng.uniform(20, 90)), turn=["left", "right"][seed % 2],
                         mm_per_px=0.3, seed=seed, size_px=800,
                         heading_deg=float(rng.uniform(-180, 180)), require_in_view_mm=20.0,
                         text=False, photons=1500.0)
    bg = cv2.morphologyEx(img, cv2.MORPH_CLOSE,
                          cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (61, 61))).astype(float)
    yy, xx = np.mgrid[:img.shape[0], :img.shape[1]]
    d = np.hypot(xx - t["start_px"][0], yy - t["start_px"][1])
    alpha = np.clip(1 - 0.65 * d / (0.8 * d[img > 0].max()), 0.35, 1)
    out = np.clip(bg + (img - bg) * alpha, 0, 255).astype(np.uint8)
    out[img == 0] = 0
    return out, t


@pytest.fixture
def fading_frame():
    """The maker of display-faded frames (:func:`_fading`): call it with a seed (1 and 2 fail
    at the default vessel_fraction and read with the faint one)."""
    return _fading


@pytest.fixture
def disk_full_at(monkeypatch):
    """``disk_full_at(suffix)``: from then on, renaming a temporary file onto a name that ends
    in ``suffix`` (coast_vision.pipeline's writes) fails as a full disk does (OSError 28)."""
    import os

    real = os.replace

    def arm(suffix: str) -> None:
        def replace(src, dst):
            if str(dst).endswith(suffix):
                raise OSError(28, "No space left on device")
            return real(src, dst)

        monkeypatch.setattr("coast_vision.pipeline.os.replace", replace)

    return arm


@pytest.fixture
def read_only_folder(tmp_path, monkeypatch):
    """A folder this process may not write in. Its mode is 0555; as root, which the mode
    does not stop, ``os.access`` answers for it as for another user, and making a temporary
    file or folder in it fails as it would then (PermissionError)."""
    import errno
    import os
    import tempfile
    from pathlib import Path

    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    if os.geteuid() == 0:
        real_access = os.access
        monkeypatch.setattr(os, "access", lambda p, mode, **kw: (
            False if Path(p) == ro and mode & os.W_OK else real_access(p, mode, **kw)))

        def refusing(real):
            def make(*a, **kw):
                if kw.get("dir") is not None and Path(kw["dir"]) == ro:
                    raise PermissionError(errno.EACCES, os.strerror(errno.EACCES))
                return real(*a, **kw)
            return make

        monkeypatch.setattr(tempfile, "mkstemp", refusing(tempfile.mkstemp))
        monkeypatch.setattr(tempfile, "mkdtemp", refusing(tempfile.mkdtemp))
    yield ro
    ro.chmod(0o755)


@pytest.fixture
def earlier_run():
    """``write(out)``: files of an earlier run (see :func:`write_earlier_run`)."""
    return write_earlier_run


def write_earlier_run(out):
    """Files of the five names an earlier ``coast run`` wrote into ``out`` (by their content,
    as :func:`coast_vision.pipeline.run_recipe` tells them from a user's), and a user's own
    ``notes.txt`` beside them."""
    import json

    import cv2
    import numpy as np

    from coast_vision.io import png_tagged

    out.mkdir(parents=True, exist_ok=True)
    png = png_tagged(cv2.imencode(".png", np.zeros((4, 4), np.uint8))[1].tobytes())
    (out / "path.json").write_text(json.dumps({"a_mm": 1.0, "delta_mm": 2.0, "theta_deg": 3.0,
                                               "walls": []}))
    (out / "plan.json").write_text(json.dumps({"software": {"name": "coast-vision"}}))
    (out / "plan.csv").write_text("t_s,x_t_mm,x_b_mm,x_d_mm,kappa_target_per_m,phase\n")
    for name in ("overlay.png", "plan.png"):
        (out / name).write_bytes(png)
    (out / "notes.txt").write_text("the user's own")
