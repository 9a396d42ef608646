"""The C-arm renderer: geometry of the truth, image formation options, the bundled samples."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pydicom
import pytest

from coast_vision.sample_images import sample_path
from coast_vision.sim import carm


def _angle_between(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return math.degrees(math.atan2(abs(a[0] * b[1] - a[1] * b[0]), float(a @ b)))


@pytest.mark.parametrize("turn", ["left", "right"])
@pytest.mark.parametrize("heading", [-90.0, 0.0, 35.0, 160.0])
def test_truth_geometry_matches_the_definition(turn, heading):
    kw = dict(a_mm=30.0, delta_mm=90.0, theta_deg=50.0, turn=turn, mm_per_px=0.3, seed=1,
              size_px=480, heading_deg=heading)
    _, t = carm.render(**kw)
    s = np.array(t["start_px"])
    t1, t2 = (np.array(p) for p in t["tangent_px"])
    c = np.array(t["center_px"])
    mm = t["mm_per_px"]
    u1 = np.array([math.cos(math.radians(heading)), math.sin(math.radians(heading))])
    assert np.linalg.norm(t1 - s) * mm == pytest.approx(30.0, abs=1e-9)
    assert np.dot(t1 - s, u1) > 0
    assert np.linalg.norm(c - t1) * mm == pytest.approx(90.0, abs=1e-9)
    assert np.linalg.norm(c - t2) * mm == pytest.approx(90.0, abs=1e-9)
    assert abs(np.dot(c - t1, u1)) < 1e-9  # T1 is the foot of C on the straight
    assert _angle_between(t1 - c, t2 - c) == pytest.approx(50.0, abs=1e-9)
    n_left = np.array([u1[1], -u1[0]])
    assert (np.dot(c - t1, n_left) > 0) == (turn == "left")


def test_left_on_screen_with_y_down():
    # moving right (+x) on screen, a left turn bends up the screen (toward -y)
    _, t = carm.render(a_mm=20, delta_mm=60, theta_deg=60, turn="left", mm_per_px=0.3, seed=0,
                       size_px=400, heading_deg=0.0)
    t1, t2 = (np.array(p) for p in t["tangent_px"])
    assert t2[1] < t1[1]
    assert t["center_px"][1] < t1[1]


def test_image_is_dark_along_the_centreline_and_black_outside_the_fov():
    img, t = carm.render(a_mm=30, delta_mm=100, theta_deg=45, turn="right", mm_per_px=0.3,
                         seed=3, size_px=480, heading_deg=20.0, text=False)
    assert img.dtype == np.uint8 and img.shape == (480, 480)
    assert img[0, 0] == 0 and img[-1, -1] == 0
    t1 = np.rint(t["tangent_px"][0]).astype(int)
    c0 = int(round(t["fov_center_px"][0]))
    assert img[t1[1], t1[0]] < 0.5 * np.median(img[c0 - 100:c0 + 100, c0 - 100:c0 + 100])


def test_inverted_display_makes_the_vessel_bright():
    kw = dict(a_mm=30, delta_mm=100, theta_deg=45, turn="right", mm_per_px=0.3, seed=3,
              size_px=400, heading_deg=20.0, text=False)
    dark, t = carm.render(**kw)
    bright, _ = carm.render(**kw, inverted=True)
    x, y = np.rint(t["tangent_px"][0]).astype(int)
    assert bright[y, x] > 150 > dark[y, x]


def test_seeded():
    kw = dict(a_mm=30, delta_mm=100, theta_deg=45, turn="left", mm_per_px=0.3, size_px=300,
              require_in_view_mm=0.0)
    a, _ = carm.render(**kw, seed=5)
    b, _ = carm.render(**kw, seed=5)
    c, _ = carm.render(**kw, seed=6)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_options_change_the_image():
    kw = dict(a_mm=30, delta_mm=100, theta_deg=45, turn="left", mm_per_px=0.3, size_px=300,
              seed=2, heading_deg=0.0, require_in_view_mm=0.0)
    base, _ = carm.render(**kw)
    for opt in ("guidewire", "branch", "table_edge"):
        img, t = carm.render(**kw, **{opt: True})
        assert np.abs(img.astype(int) - base).sum() > 1000, opt
        assert t["options"][opt] is True
    _, t = carm.render(**kw, branch=True)
    assert t["branch"]["length_mm"] > 0


def test_contrast_fades_along_the_vessel():
    """contrast_fade: the lumen's attenuation falls linearly with the distance from S to the
    given fraction at the exit's end (the projected attenuation -log(I / I0) along the
    centreline, noise-free: photons high, no background); 1 changes nothing."""
    kw = dict(a_mm=30, delta_mm=100, theta_deg=45, turn="right", mm_per_px=0.3, seed=3,
              size_px=480, heading_deg=20.0, text=False, fov=False, background=0.0,
              photons=1e9, blur_px=0.0, mu_lumen_per_mm=0.05, mu_wall_per_mm=0.0,
              exit_mm=20.0)
    full, t = carm.render(**kw)
    same, _ = carm.render(**kw, contrast_fade=1.0)
    faded, tf = carm.render(**kw, contrast_fade=0.4)
    assert np.array_equal(full, same) and tf["options"]["contrast_fade"] == 0.4
    bg = float(np.median(full[:20, :20]))
    s = np.array(t["start_px"])
    t2 = np.array(t["tangent_px"][1])
    th = np.radians(t["heading_deg"] + 45.0)  # a right turn of 45 deg, y down
    end = t2 + 20.0 / 0.3 * np.array([np.cos(th), np.sin(th)])
    left = 1 - 0.6 * np.linalg.norm(t2 - s) / np.linalg.norm(end - s)

    def att(img, p):
        x, y = np.rint(p).astype(int)
        return -np.log(img[y, x] / bg)

    assert att(faded, s) == pytest.approx(att(full, s), rel=0.03)  # at S nothing has faded
    assert att(faded, t2) / att(full, t2) == pytest.approx(left, rel=0.1)
    with pytest.raises(ValueError, match="contrast_fade"):
        carm.render(**kw, contrast_fade=0.0)


def test_the_fov_entry_counts_the_vessel_s_rounded_end():
    """A vessel that begins inside the field, its lead-in ending short of the rim but its
    rounded end (half the diameter beyond it) crossing the rim: the centreline enters the view
    there (it had no entry, as if the vessel began inside); a little farther in, none."""
    mm, lead, r = 0.3, 6.0, 5.0  # mm; the default 10 mm vessel's radius
    fr = 0.97 * 320.0  # the default field's radius on a 640 px frame
    rim_x = 319.5 - (fr - 0.5 * carm.FOV_RIM_PX)  # the rim's middle on the row y = 319.5
    kw = dict(a_mm=30, delta_mm=100, theta_deg=45, turn="left", mm_per_px=mm, seed=2,
              size_px=640, heading_deg=0.0, lead_in_mm=lead)
    for back_mm, crosses in ((lead + 0.5 * r, True), (lead + r + 1.0, False)):
        sx = rim_x + back_mm / mm
        _, t = carm.render(start_px=(sx, 319.5), **kw)
        if crosses:
            assert t["fov_entry_px"] == pytest.approx([rim_x, 319.5], abs=1e-6)
            assert t["a_from_fov_entry_mm"] == pytest.approx(30 + back_mm)
        else:
            assert t["fov_entry_px"] is None and t["a_from_fov_entry_mm"] is None


def test_a_path_that_does_not_fit_is_refused():
    with pytest.raises(ValueError, match="does not fit"):
        carm.render(a_mm=30, delta_mm=400, theta_deg=90, turn="left", mm_per_px=0.2,
                    size_px=400)


def test_bad_arguments():
    with pytest.raises(ValueError, match="turn"):
        carm.render(a_mm=1, delta_mm=50, theta_deg=30, turn="up", mm_per_px=0.3)
    with pytest.raises(ValueError, match="delta_mm"):
        carm.render(a_mm=1, delta_mm=3, theta_deg=30, turn="left", mm_per_px=0.3)


def test_bundled_samples():
    folder = sample_path("carm")
    frames = sorted(p for p in folder.iterdir() if p.suffix in (".png", ".dcm"))
    assert len(frames) >= 6
    total = sum(p.stat().st_size for p in folder.iterdir())
    assert total < 3.2e6
    seed = json.loads((folder / "seed_path.json").read_text())
    assert (seed["a_mm"], seed["delta_mm"], seed["theta_deg"], seed["turn"]) == (
        40.0, 159.6, 40.45, "left")
    assert len(seed["start_px"]) == 2 and seed["mm_per_px"] > 0
    ds = pydicom.dcmread(folder / "dicom_path.dcm")
    truth = json.loads((folder / "dicom_path.json").read_text())
    assert [float(v) for v in ds.PixelSpacing] == [truth["mm_per_px"]] * 2
    assert ds.Modality == "XA"
    assert ds.pixel_array.shape == (truth["size_px"], truth["size_px"])


def test_write_samples_reproduces_the_bundled_frames(tmp_path):
    written = carm.write_samples(tmp_path)
    assert {p.name for p in written} >= {"seed_path.png", "dicom_path.dcm"}
    for p in written:
        if p.suffix == ".png":
            a = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
            b = cv2.imread(str(sample_path("carm", p.name)), cv2.IMREAD_UNCHANGED)
            assert np.array_equal(a, b), p.name
    assert carm.main([str(tmp_path / "again")]) == 0
    assert (tmp_path / "again" / "seed_path.json").exists()
