"""The wall stage: known answers on rendered frames, symmetry, ROI, errors, settings."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pydicom
import pytest

from coast_vision.errors import (
    CoastError,
    NoVesselFound,
    RoiError,
    SettingsError,
    SpacingMissing,
    StartPointError,
)
from coast_vision.sample_images import sample_path
from coast_vision.settings import settings_from_mapping
from coast_vision.sim import carm
from coast_vision.walls import PathEstimate, WallSettings, extract_path

PNG_SAMPLES = ["seed_path", "right_wire", "branch", "inverted", "noisy_table"]


def _load(name):
    truth = json.loads(sample_path("carm", f"{name}.json").read_text())
    p = sample_path("carm", truth["file"])
    img = pydicom.dcmread(p).pixel_array if p.suffix == ".dcm" else cv2.imread(str(p), 0)
    return img, truth


def _check(e: PathEstimate, t, *, a_key="a_mm", a_tol=1.0, delta_rel=0.015, theta_tol=1.0):
    assert e.turn == t["turn"]
    assert e.delta_mm == pytest.approx(t["delta_mm"], rel=delta_rel)
    assert e.theta_deg == pytest.approx(t["theta_deg"], abs=theta_tol)
    assert e.a_mm == pytest.approx(t[a_key], abs=a_tol)


@pytest.mark.parametrize("name", PNG_SAMPLES + ["dicom_path"])
def test_bundled_samples_give_their_truth(name):
    img, t = _load(name)
    e = extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"])
    _check(e, t)
    # the two outer walls straddle the centreline: radii delta -+ outer radius
    radii = sorted(w.radius_mm for w in e.walls)
    r_o = t["vessel_diameter_mm"] / 2
    assert radii[0] < t["delta_mm"] < radii[1]
    assert radii[1] - radii[0] == pytest.approx(2 * r_o, abs=2.0)
    # the uncertainties are finite and not absurd
    assert 0 < e.delta_std_mm < 0.05 * e.delta_mm
    assert 0 < e.theta_std_deg < 5 and 0 < e.a_std_mm < 5
    assert np.linalg.norm(np.array(e.start_px) - t["start_px"]) < 3.0
    assert np.linalg.norm(np.array(e.tangent_px[0]) - t["tangent_px"][0]) < 1.5 / t["mm_per_px"]


def test_seed_path_is_the_seeds_path():
    img, t = _load("seed_path")
    e = extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"])
    assert e.delta_mm == pytest.approx(159.6, rel=0.01)
    assert e.theta_deg == pytest.approx(40.45, abs=0.5)
    assert e.a_mm == pytest.approx(40.0, abs=1.0)
    d = e.to_dict()
    for key in ("a_mm", "delta_mm", "theta_deg", "turn", "start_px", "mm_per_px", "a_std_mm",
                "delta_std_mm", "theta_std_deg", "walls"):
        assert key in d
    assert len(d["walls"]) == 2
    assert set(d["walls"][0]) >= {"radius_mm", "center_px", "rms_px", "n_points"}
    json.dumps(d)  # plain types only


@pytest.mark.parametrize("name", ["seed_path", "branch", "inverted", "noisy_table",
                                  "right_wire", "dicom_path"])
def test_default_start_is_where_the_centreline_enters_the_fov(name):
    """The entry at the middle of the field of view's rim, to a fraction of a pixel (it was the
    field mask's edge, on its 4 px grid: 1-4 px off, noisy_table's a 1.6 mm short against a
    stated 0.1 mm), and a within its stated error. right_wire and dicom_path start outside
    the field: the entry lies after S (their truth had none)."""
    img, t = _load(name)
    e = extract_path(img, mm_per_px=t["mm_per_px"])
    assert e.start_source == "fov_entry"
    assert np.linalg.norm(np.array(e.start_px) - t["fov_entry_px"]) < 0.5
    _check(e, t, a_key="a_from_fov_entry_mm", a_tol=0.3)
    assert abs(e.a_mm - t["a_from_fov_entry_mm"]) < 3.0 * e.a_std_mm


@pytest.mark.parametrize("kw", [  # path_stress "issue ranges", seed 11, #15, #66 and #98
    dict(a_mm=45.17, delta_mm=68.52, theta_deg=78.35, turn="right", mm_per_px=0.29, seed=5015,
         heading_deg=-112.93, exit_mm=30.5, branch=True, vessel_diameter_mm=10.05,
         wall_mm=1.06),
    dict(a_mm=49.64, delta_mm=81.1, theta_deg=45.85, turn="left", mm_per_px=0.31, seed=5066,
         heading_deg=97.13, exit_mm=24.38, branch=True, guidewire=True, text=False,
         vessel_diameter_mm=7.08, wall_mm=0.69),
    dict(a_mm=43.42, delta_mm=61.79, theta_deg=67.14, turn="left", mm_per_px=0.37, seed=5098,
         heading_deg=-160.03, exit_mm=24.93, guidewire=True, vessel_diameter_mm=5.87,
         wall_mm=0.6),
])
def test_the_fov_entry_is_the_rim_also_where_the_rim_is_near_the_frame_s_edge(kw):
    """On a 512 px frame the field's rim lies 7 px from the frame's edge: the rim search's
    window ends at the edge instead of giving up (the mask's edge stood, 1.2-3.3 px off, at 8-36
    times a_std), and a is within 3 of its standard errors."""
    img, t = carm.render(size_px=512, photons=4000.0, require_in_view_mm=10.0, **kw)
    e = extract_path(img, mm_per_px=kw["mm_per_px"])
    assert e.start_source == "fov_entry"
    assert np.linalg.norm(np.array(e.start_px) - t["fov_entry_px"]) < 0.5
    assert abs(e.a_mm - t["a_from_fov_entry_mm"]) < 3.0 * e.a_std_mm


def test_a_tiny_flat_frame_says_it_is_too_small():
    """An 8x8 gray frame (no black anywhere) was said to be 'all black or text'."""
    with pytest.raises(NoVesselFound, match=r"64 px of the 8x8 px frame.*or too small"):
        extract_path(np.full((8, 8), 128, np.uint8), mm_per_px=0.35)


def test_fov_rim_is_the_middle_of_the_ramp_and_none_without_one():
    """_rim_start on a synthetic field: black beyond radius R, a linear ramp over 3 px inside it,
    noise; the crossing is found at R - 1.5 along a line at any angle to the rim, and where the
    frame's edge lies a few px beyond the rim. A line that ends at a crop's edge inside the
    field (no black outside) gives None."""
    from coast_vision.walls import _rim_start

    rng = np.random.default_rng(5)
    yy, xx = np.mgrid[0:400, 0:400].astype(float)
    R, c = 150.0, np.array([200.0, 200.0])
    rad = np.hypot(xx - c[0], yy - c[1])
    img = (120.0 * np.clip((R - rad) / 3.0, 0, 1) + rng.normal(0, 2.0, rad.shape)).clip(0, 254)
    img = img.astype(np.uint8)
    for ang in (10.0, 100.0, 200.0):
        a = math.radians(ang)
        p_true = c + (R - 1.5) * np.array([math.cos(a), math.sin(a)])  # the ramp's middle
        for tilt in (0.0, 30.0):  # the line's angle to the radius
            b = a + math.radians(tilt)
            u = -np.array([math.cos(b), math.sin(b)])  # into the view
            # the mask's edge 2.7 px inside the rim on that line (its 4 px grid)
            got = _rim_start(img, p_true + 2.7 * u, u, 4, 8.0)
            assert got is not None
            got = got[0]
            assert float(np.linalg.norm(got - p_true)) < 0.15, (ang, tilt, got, p_true)
    # a crop inside the field: bright on both sides of the line's window
    inside = img[100:300, 100:300].copy()
    assert _rim_start(inside, np.array([100.0, 100.0]), np.array([1.0, 0.0]), 4, 8.0) is None
    # the frame's edge a few px beyond the rim (a field that fills the frame): the window
    # ends at the edge. The rim's middle 5.5 px or more from the edge: found; under 2 px (no
    # black beyond the ramp): None; in between, found right or None, never wrong
    u = np.array([1.0, 0.0])
    for x0 in range(38, 52):
        crop = img[:, x0:].copy()
        p_true = np.array([c[0] - (R - 1.5) - x0, 200.0])
        got = _rim_start(crop, p_true + 2.7 * u, u, 4, 8.0)
        got = None if got is None else got[0]
        if p_true[0] >= 5.5:
            assert got is not None, x0
        elif p_true[0] < 2.0:
            assert got is None, (x0, got)
        if got is not None:
            assert abs(got[0] - p_true[0]) < 0.15 and abs(got[1] - 200.0) < 1e-9, (x0, got)


def test_fov_rim_is_found_beside_a_vessel_that_ends_in_the_rim():
    """A dark vessel (24 px wide) whose rounded end lies in the field's rim: on its centreline
    the field between its end and the rim is brighter than the vessel, so the halfway level
    between black and the vessel lay low on the rim's ramp, 0.8-2.0 px outward of its middle.
    Given the vessel's width, the rim is found on lines beside the vessel (within 0.1 px); a
    vessel that runs on through the rim reads as before, to the last digit. One whose end lies
    inside the rim's middle ends in the view: the start is where the vessel reaches 0.3 of its
    opacity (vessel_fraction; within 1.5 px of the tip, blurred), and says so."""
    from coast_vision.walls import _rim_start

    rng = np.random.default_rng(6)
    yy, xx = np.mgrid[0:400, 0:400].astype(float)
    R, c, r = 150.0, np.array([200.0, 200.0]), 12.0
    vign = np.clip((R - np.hypot(xx - c[0], yy - c[1])) / 3.0, 0, 1)
    mid_x = c[0] - R + 1.5  # the rim's middle on the vessel's centreline, y = 200
    u = np.array([1.0, 0.0])
    p = np.array([mid_x + 2.7, 200.0])  # the mask's edge, 2.7 px inside the rim on the line
    for tip_out in (3.0, 1.0, 40.0, -2.0, -4.0):  # the vessel's tip, outward of the middle
        x_cap = mid_x - tip_out + r
        d2 = (yy - 200.0) ** 2 + np.where(xx < x_cap, (xx - x_cap) ** 2, 0.0)
        thick = 2.0 * np.sqrt(np.clip(r * r - d2, 0, None))
        img = cv2.GaussianBlur(200.0 * vign * np.exp(-0.08 * thick), (0, 0), 1.0)
        img = (img + rng.normal(0, 2.0, img.shape)).clip(0, 254).astype(np.uint8)
        old, _ = _rim_start(img, p, u, 4, 8.0)
        new, ended = _rim_start(img, p, u, 4, 8.0, width_px=2 * r)
        assert abs(new[1] - 200.0) < 1e-9
        if tip_out > 0:
            assert not ended and abs(new[0] - mid_x) < 0.1, (tip_out, new)
        else:
            tip = mid_x - tip_out
            assert ended and tip < new[0] < tip + 1.5, (tip_out, new, tip)
        if tip_out < 20.0:  # the end in the rim: the centreline's own reading is outward
            assert old[0] - mid_x < -0.8, (tip_out, old)
        else:
            assert np.array_equal(old, new)


@pytest.mark.parametrize("kw", [  # path_stress "begins in view", seed 13 #98 and #100
    dict(a_mm=27.880534307079685, delta_mm=81.30802318896143, theta_deg=73.67021938414929,
         turn="left", mm_per_px=0.25562151868463306, seed=5098, size_px=640,
         heading_deg=-87.92202751277487, exit_mm=22.936196176432933, photons=600.0,
         vessel_diameter_mm=12.336533726819408, wall_mm=0.5355951105231287,
         lead_in_mm=6.459822873343965),
    dict(a_mm=41.654422620324176, delta_mm=121.89433197552944, theta_deg=55.52606833938497,
         turn="left", mm_per_px=0.377629619970724, seed=5100, size_px=640,
         heading_deg=-147.01336739826263, exit_mm=35.78882523708335, photons=4000.0,
         vessel_diameter_mm=14.496661794396374, wall_mm=1.5604864425792255,
         lead_in_mm=18.332812450519697),
])
def test_a_vessel_that_ends_in_the_rim_starts_at_the_rim_s_middle(kw):
    """Rendered vessels whose rounded end lies in the field's rim, past its middle: the entry
    was found 1.9 and 1.5 px outward of the rim's middle (a 0.6 mm long, at 20 and 5 of its
    standard errors); the rim is now found beside the vessel."""
    img, t = carm.render(require_in_view_mm=10.0, **kw)
    assert t["a_from_fov_entry_mm"] is not None  # the vessel reaches the rim's middle
    e = extract_path(img, mm_per_px=kw["mm_per_px"])
    assert e.start_source == "fov_entry" and e.turn == kw["turn"]
    assert np.linalg.norm(np.array(e.start_px) - t["fov_entry_px"]) < 0.5
    assert abs(e.a_mm - t["a_from_fov_entry_mm"]) < 0.25


@pytest.mark.parametrize("kw", [  # path_stress "begins in view", seed 7 #58 and seed 13 #91
    dict(a_mm=38.33459042464857, delta_mm=220.38532814559272, theta_deg=72.64965677790283,
         turn="left", mm_per_px=0.3622648750339835, seed=5058, size_px=1024,
         heading_deg=60.845482791018696, exit_mm=34.4225868757509, photons=4000.0,
         branch=True, table_edge=True, vessel_diameter_mm=8.76290831545926,
         wall_mm=0.5298165207728768, lead_in_mm=14.854693033371717),
    dict(a_mm=59.98175559836479, delta_mm=123.1495169807045, theta_deg=71.2612858008217,
         turn="right", mm_per_px=0.3979531185951479, seed=5091, size_px=640,
         heading_deg=-155.73198852106265, exit_mm=28.567092983978615, photons=4000.0,
         branch=True, guidewire=True, table_edge=True, vessel_diameter_mm=10.741139268802621,
         wall_mm=1.6872156235332283, lead_in_mm=9.203493005008593),
])
def test_a_vessel_that_ends_just_inside_the_rim_s_middle_begins_in_the_view(kw):
    """Rounded ends 1.5 and 2.5 px inside the rim's middle: the start was taken at the rim (a
    0.8 and 1.1 mm long, at 20 and 17 of its standard errors). Now the vessel is seen to end
    there (its opacity against the field beside it), and a is measured from its end."""
    img, t = carm.render(require_in_view_mm=10.0, **kw)
    assert t["a_from_fov_entry_mm"] is None  # the vessel does not reach the rim's middle
    e = extract_path(img, mm_per_px=kw["mm_per_px"])
    assert e.start_source == "vessel_start" and e.turn == kw["turn"]
    a_tip = kw["a_mm"] + kw["lead_in_mm"] + kw["vessel_diameter_mm"] / 2
    assert abs(e.a_mm - a_tip) < min(2.0 * e.a_std_mm, 0.3)


@pytest.mark.parametrize("name", ["seed_path", "right_wire"])
def test_mirrored_frame_turns_the_other_way(name):
    img, t = _load(name)
    w = img.shape[1]
    sx, sy = t["start_px"]
    e = extract_path(img[:, ::-1], mm_per_px=t["mm_per_px"], start_px=(w - 1 - sx, sy))
    assert e.turn == ("right" if t["turn"] == "left" else "left")
    assert e.delta_mm == pytest.approx(t["delta_mm"], rel=0.015)
    assert e.theta_deg == pytest.approx(t["theta_deg"], abs=1.0)
    assert e.a_mm == pytest.approx(t["a_mm"], abs=1.0)


def test_roi_keeps_full_frame_coordinates_and_16_bit_input():
    img, t = _load("seed_path")
    full = extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"])
    roi = (200, 60, 560, 630)
    e = extract_path(img.astype(np.uint16) * 257, mm_per_px=t["mm_per_px"],
                     start_px=t["start_px"], roi=roi)
    assert e.delta_mm == pytest.approx(full.delta_mm, rel=0.01)
    assert np.allclose(e.tangent_px[0], full.tangent_px[0], atol=3.0)
    assert np.allclose(e.center_px, full.center_px, rtol=0.02, atol=3.0)
    # the result says which rectangle was analysed (clipped to the frame), the JSON too
    assert full.roi_px is None and full.to_dict()["roi_px"] is None
    assert e.roi_px == roi and e.to_dict()["roi_px"] == list(roi)
    h, w = img.shape
    e2 = extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"],
                      roi=(200, 60, w + 50, h + 9))
    assert e2.roi_px == (200, 60, w, h)


@pytest.mark.parametrize("spoil", ["hot pixel", "annotation at 65535"])
def test_a_few_pixels_far_above_a_12_bit_frame_do_not_flatten_it(spoil):
    """12-bit data in a 16-bit frame with a hot pixel or a burned-in annotation at 65535: the
    linear map of the full range squeezed the image into 16 gray levels and the stage raised
    "no vessel ... 1.0 gray levels of contrast". Now those few pixels saturate (as text does)
    and the frame reads as its 12-bit self; a frame that fills its range maps as before."""
    from coast_vision.walls import _to_gray8

    img, t = _load("seed_path")
    u12 = img.astype(np.uint16) * 16
    spoilt = u12.copy()
    if spoil == "hot pixel":
        spoilt[100, 300] = 65535
    else:
        spoilt[20:40, 20:200] = 65535  # 0.9 % of the frame
    ref = extract_path(u12, mm_per_px=t["mm_per_px"], start_px=t["start_px"])
    e = extract_path(spoilt, mm_per_px=t["mm_per_px"], start_px=t["start_px"])
    assert e.delta_mm == pytest.approx(ref.delta_mm, rel=1e-3)
    assert e.theta_deg == pytest.approx(ref.theta_deg, abs=0.05)
    assert ref.delta_mm == pytest.approx(t["delta_mm"], rel=0.01)
    assert np.array_equal(_to_gray8(img.astype(np.uint16) * 257), img)
    assert np.array_equal(_to_gray8(u12), _to_gray8(img.astype(np.uint16) * 257))


@pytest.mark.parametrize("spoil", ["dead pixel at 0", "NaN patch", "one pixel at -1000"])
def test_a_few_pixels_far_below_a_frame_s_black_do_not_lift_it(spoil):
    """16-bit data on a pedestal of 1,000 (or float data) with a dead pixel, a NaN patch or one
    pixel far below the rest: the linear map from the frame's minimum lifted the field's black
    surround to gray 72, no rim was found and a was read from the frame's edge, 68.4 mm for
    60.5 with nothing said (a float frame with one pixel at -1000 read the path reversed).
    Those few pixels now go to black with the pedestal, and the frame reads as its 8-bit self
    (whose field of view starts the path at the rim, a = 60.5 mm here)."""
    from coast_vision.walls import _to_gray8

    img, t = _load("seed_path")
    ref = extract_path(img, mm_per_px=t["mm_per_px"])
    if spoil == "dead pixel at 0":
        x = img.astype(np.uint16) * 10 + 1000
        x[5, 5] = 0
    else:
        x = img.astype(np.float64)
        if spoil == "NaN patch":
            x[3:6, 3:6] = np.nan
        else:
            x[0, 0] = -1000.0
    e = extract_path(x, mm_per_px=t["mm_per_px"])
    assert (e.turn, e.start_source) == (ref.turn, ref.start_source) == ("left", "fov_entry")
    assert e.a_mm == pytest.approx(ref.a_mm, abs=0.1)
    assert e.delta_mm == pytest.approx(ref.delta_mm, rel=1e-3)
    assert e.theta_deg == pytest.approx(ref.theta_deg, abs=0.05)
    assert _to_gray8(x)[5, 5] == 0 and _to_gray8(x)[0, 0] == 0


@pytest.mark.parametrize("kw, error, said", [
    ({"mm_per_px": "0.35"}, ValueError, r"positive number, got '0\.35' \(a str\)"),
    ({"mm_per_px": None}, SpacingMissing, "no pixel spacing: pass mm_per_px"),
    ({"mm_per_px": float("nan")}, ValueError, "positive number, got nan"),
    ({"roi": (float("nan"), 0, 640, 640)}, RoiError, "is not finite"),
    ({"roi": (0, 0, 640)}, RoiError, r"\(4 numbers\), got 3"),
    ({"start_px": (3,)}, StartPointError, r"\(2 numbers\), got 1"),
    ({"start_px": (float("nan"), 558)}, StartPointError, "is not finite"),
])
def test_bad_arguments_say_which_and_what_to_give(kw, error, said):
    """Each was a TypeError, an unpacking ValueError, "cannot convert float NaN to integer" or
    "lies nan px outside the frame"."""
    img, t = _load("seed_path")
    args = {"mm_per_px": t["mm_per_px"], **kw}
    with pytest.raises(error, match=said):
        extract_path(img, **args)


@pytest.mark.parametrize("form", ["gray and alpha", "float RGB in 0..1", "(H, W, 1)",
                                  "a float32 scalar spacing"])
def test_frames_of_other_forms_read_as_the_gray_frame(form):
    """A (H, W, 2) frame and a float colour frame were raw cv2 errors."""
    img, t = _load("seed_path")
    ref = extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"])
    x, mm = img, t["mm_per_px"]
    if form == "gray and alpha":
        x = np.dstack([img, np.full_like(img, 255)])
    elif form == "float RGB in 0..1":
        x = np.dstack([img] * 3).astype(np.float64) / 255.0
    elif form == "(H, W, 1)":
        x = img[:, :, None]
    else:
        mm = np.float32(mm)
    e = extract_path(x, mm_per_px=mm, start_px=t["start_px"])
    assert e.delta_mm == pytest.approx(ref.delta_mm, rel=1e-4)
    assert e.theta_deg == pytest.approx(ref.theta_deg, abs=0.01)
    with pytest.raises(NoVesselFound, match=r"got an array of shape \(0, 640\)"):
        extract_path(np.zeros((0, 640), np.uint8), mm_per_px=mm)


def test_the_public_mask_and_contrast_steps_take_what_extract_path_takes():
    """field_of_view_mask and normalise_contrast: settings default, a colour or 16-bit frame
    mapped as extract_path maps it, masks of another shape and a bad spacing refused (a
    missing settings was an AttributeError, mm_per_px 0 a ZeroDivisionError)."""
    from coast_vision.walls import field_of_view_mask, normalise_contrast

    img, t = _load("seed_path")
    fov, text = field_of_view_mask(img)
    fov3, text3 = field_of_view_mask(np.dstack([img] * 3))
    assert np.array_equal(fov, fov3) and np.array_equal(text, text3) and fov.mean() > 0.5
    op, contrast, polarity = normalise_contrast(img.astype(np.uint16) * 257, fov, text,
                                                mm_per_px=t["mm_per_px"])
    assert op.shape == img.shape and contrast > 25 and polarity == "dark"
    with pytest.raises(ValueError, match="fov must be a mask of the frame's shape"):
        normalise_contrast(img, fov[:10], text, mm_per_px=t["mm_per_px"])
    with pytest.raises(ValueError, match="positive number, got 0"):
        normalise_contrast(img, fov, text, mm_per_px=0)


def test_the_overlay_draws_the_roi():
    """The overlay of a reading with an ROI draws the rectangle on the outer edges of its
    pixels (and has a legend entry for it); without an ROI nothing is drawn there."""
    from coast_vision.plots.walls import _ROI, render_overlay

    img, t = _load("seed_path")
    roi = (200, 60, 560, 630)
    e = extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"], roi=roi)
    full = extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"])
    ov = render_overlay(img, e, min_size_px=2 * img.shape[1])  # k = 2
    ov0 = render_overlay(img, full, min_size_px=2 * img.shape[1])
    # the left edge of the box: overlay column 2 * 200 - 0.5 -> 399/400, rows between its ends
    col = ov[2 * 300:2 * 500, 399:401].reshape(-1, 3).astype(int)
    near = np.abs(col - np.array(_ROI)).sum(axis=1) < 60
    assert near.mean() > 0.8
    col0 = ov0[2 * 300:2 * 500, 399:401].reshape(-1, 3).astype(int)
    assert (np.abs(col0 - np.array(_ROI)).sum(axis=1) < 60).mean() < 0.2


def test_overlay_dots_are_frame_pixels_drawn_layer_over_layer():
    """_dot_layers against a point-by-point reference: each frame point (x, y) is the k x k
    block of overlay pixels around round((x + 0.5) k - 0.5) (one pixel when k < 1), cut at the
    overlay's border, points off it dropped, and a later layer's colour over an earlier one's
    where they meet, for integer and fractional scales and float and int32 points."""
    from coast_vision.plots.walls import _dot_layers

    rng = np.random.default_rng(5)
    for k, shape in ((1, (40, 50)), (2, (80, 100)), (3, (120, 150)), (0.3125, (13, 16))):
        layers = [(rng.uniform(-3, 53, (300, 2)), (10, 20, 30)),
                  (rng.integers(-2, 52, (200, 2)).astype(np.int32), (200, 100, 0)),
                  (np.zeros((0, 2)), (1, 2, 3)),
                  (rng.uniform(0, 40, (100, 2)), (0, 255, 0))]
        ref = np.zeros(shape + (3,), np.uint8)
        h, w = shape
        n = max(1, int(k))
        for pts, col in layers:
            for x, y in np.asarray(pts, float):
                cx, cy = int(np.rint((x + 0.5) * k - 0.5)), int(np.rint((y + 0.5) * k - 0.5))
                if not (0 <= cx < w and 0 <= cy < h):
                    continue
                for dy in range(-(n // 2), n - n // 2):
                    for dx in range(-(n // 2), n - n // 2):
                        ref[min(max(cy + dy, 0), h - 1), min(max(cx + dx, 0), w - 1)] = col
        got = np.zeros_like(ref)
        _dot_layers(got, layers, k)
        assert np.array_equal(got, ref), k
        assert (got == (0, 255, 0)).all(axis=2).any()  # the last layer shows
    _dot_layers(got, [(None, (1, 1, 1)), (np.zeros((0, 2)), (1, 1, 1))], 1)  # nothing to draw


def test_a_failure_carries_what_the_stage_had_found_and_the_overlay_draws_it():
    """NoVesselFound.seen: an ROI that cuts the seed path's bend off stops at "no curved part"
    with both walls of its exit straight chosen (on the full reading's wall points, inside the
    box analysed) and no arc yet; the failure overlay draws the
    chosen walls (green, at k = 2) and the text. A frame without contrast has only the box, and a
    spacing that cannot be right stops before any reading (seen None)."""
    from coast_vision.plots.walls import _ARC_PTS, render_failure

    img, t = _load("seed_path")
    roi = (200, 60, 330, 630)
    with pytest.raises(NoVesselFound, match="no curved part") as ei:
        extract_path(img, mm_per_px=t["mm_per_px"], roi=roi)
    seen = ei.value.seen
    x0, y0, x1, y1 = seen.box_px
    assert roi[0] <= x0 < x1 <= roi[2] and roi[1] <= y0 < y1 <= roi[3]
    assert seen.blur_sigma_px == 1.5 and seen.arcs_px == ()
    assert len(seen.edges_px) >= len(seen.outer_px) > 0 and len(seen.walls_px) == 2
    full = extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"])
    on_walls = np.concatenate([q for f in full.walls
                               for q in (f.line_points_px, f.arc_points_px, f.exit_points_px)])
    for w in seen.walls_px:
        assert len(w) >= 50
        assert (w[:, 0] >= x0).all() and (w[:, 0] < x1).all()
        d = np.hypot(*(w[:, None, :] - on_walls[None, :, :]).transpose(2, 0, 1)).min(axis=1)
        assert np.median(d) < 1.0
    ov = render_failure(img, str(ei.value), seen=seen, min_size_px=2 * img.shape[1])
    bare = render_failure(img, str(ei.value), min_size_px=2 * img.shape[1])
    p = seen.walls_px[0][len(seen.walls_px[0]) // 2]
    assert np.abs(ov[2 * p[1], 2 * p[0]].astype(int) - _ARC_PTS).sum() < 30
    assert np.abs(bare[2 * p[1], 2 * p[0]].astype(int) - _ARC_PTS).sum() > 100

    empty = cv2.imread(str(sample_path("carm", "empty_fov.png")), cv2.IMREAD_UNCHANGED)
    with pytest.raises(NoVesselFound) as ei:
        extract_path(empty, mm_per_px=0.3)
    assert ei.value.seen.box_px == (0, 0) + empty.shape[::-1] and len(ei.value.seen.edges_px) == 0
    with pytest.raises(NoVesselFound, match="check the pixel spacing") as ei:
        extract_path(img, mm_per_px=1e-9)
    assert ei.value.seen is None


def test_a_failure_after_the_arcs_were_fitted_carries_them():
    """An ROI that keeps the seed path's bend but cuts its entry straight off (x from 300 px)
    fails after the walls were split ("bend opposite ways"): the circles fitted to both walls
    are in seen.arcs_px, about the renderer's centre a vessel width apart, and the overlay
    draws them in red."""
    from coast_vision.plots.walls import _FIT, render_failure

    img, t = _load("seed_path")
    with pytest.raises(NoVesselFound, match="bend opposite ways") as ei:
        extract_path(img, mm_per_px=t["mm_per_px"], roi=(300, 0, 640, 440))
    arcs = ei.value.seen.arcs_px
    r_true = t["delta_mm"] / t["mm_per_px"]
    assert len(arcs) == 2
    for cx, cy, r in arcs:
        assert np.hypot(cx - t["center_px"][0], cy - t["center_px"][1]) < 5.0
        assert abs(r - r_true) < 20.0
    ov = render_failure(img, str(ei.value), seen=ei.value.seen, min_size_px=2 * img.shape[1])
    cx, cy, r = arcs[0]
    a = np.arctan2(320 - cy, 450 - cx)  # where the circle crosses the frame's middle row
    q = np.rint(2 * (np.array([cx, cy]) + r * np.array([np.cos(a), np.sin(a)])) + 0.5).astype(int)
    patch = ov[q[1] - 3:q[1] + 4, q[0] - 3:q[0] + 4].reshape(-1, 3).astype(int)
    assert (np.abs(patch - _FIT).sum(axis=1) < 60).any()


def _short_bend_walls(rng, centre, radii, span_deg=25.0, noise_px=0.3, n=150):
    """Two walls of a short bend: arc points (seeded noise) with their own geometric circles,
    as the wall split gives them to the concentric refit."""
    from coast_vision.fitting import LineFit, fit_circle
    from coast_vision.walls import _Wall

    walls_ = []
    for c, r in zip(centre, radii, strict=True):
        ang = np.radians(np.linspace(10.0, 10.0 + span_deg, n))
        p = np.column_stack([c[0] + r * np.cos(ang), c[1] + r * np.sin(ang)])
        p += rng.normal(0.0, noise_px, p.shape)
        line = LineFit(float(p[0, 0]), float(p[0, 1]), 0.0, 1.0, 0.1, 10)
        walls_.append(_Wall(line, p[:5], fit_circle(p), p, None, np.zeros((0, 2)), 0.0, 0.0))
    return walls_


def test_two_walls_of_a_short_bend_refit_as_concentric_circles():
    """25 deg arcs of two concentric circles (R 300 and 320 px, 0.3 px noise, seeded): the
    walls' own circles are ill-determined (their radii trade against their centres); the
    concentric refit has one centre, radii within a pixel or two and standard errors that
    cover them. Arcs of circles 60 px apart are not refitted (the joint RMS is far worse)."""
    from coast_vision.walls import _concentric

    rng = np.random.default_rng(5)
    fits = _short_bend_walls(rng, [(0.0, 0.0), (0.0, 0.0)], (300.0, 320.0))
    joint = _concentric(fits)
    assert joint is not None
    c = [(w.circle.center_x, w.circle.center_y) for w in joint]
    assert c[0] == c[1] and np.hypot(*c[0]) < 15.0
    for w, r in zip(joint, (300.0, 320.0), strict=True):
        assert w.circle.method == "concentric" and w.circle.n_points == 150
        assert abs(w.circle.radius - r) < max(2.0, 3 * w.circle.radius_std)
        assert w.circle.arc_span_deg == pytest.approx(25.0, abs=1.0)
    assert abs((joint[1].circle.radius - joint[0].circle.radius) - 20.0) < 1.0
    assert _concentric(_short_bend_walls(rng, [(0.0, 0.0), (60.0, 0.0)], (300.0, 320.0))) is None


def test_a_bend_under_20_deg_whose_arcs_disagree_still_raises():
    """A path_stress frame ('beyond', seed 17, #12: a 13.6 deg bend, no start point): its
    walls' arcs disagree at every blur; the concentric refit would read it 70 % off in delta
    at 29 of its standard errors (its arc points are off the bend's circle), so under
    CONCENTRIC_MIN_THETA_DEG it is refused as before."""
    from coast_vision.walls import CONCENTRIC_MIN_THETA_DEG

    assert CONCENTRIC_MIN_THETA_DEG == 20.0
    img, t = carm.render(a_mm=78.11914449957037, delta_mm=69.18180514525655,
                         theta_deg=13.629864409211219, turn="left",
                         mm_per_px=0.29461976770496756, seed=5012, size_px=640,
                         heading_deg=42.86077989490971, exit_mm=27.971172771135528,
                         photons=3000.0, guidewire=True, table_edge=True, text=False,
                         vessel_diameter_mm=6.94263387795239, require_in_view_mm=10.0,
                         wall_mm=1.3400473564235726)
    with pytest.raises(NoVesselFound, match="arcs disagree"):
        extract_path(img, mm_per_px=t["mm_per_px"])


def test_the_concentric_refit_waits_for_every_other_try(monkeypatch):
    """A path_stress frame ('issue ranges', seed 7, #100: 600 photons, a guidewire) whose
    walls' arcs disagree at the default blur and which the 2 px blur reads: it is read as
    before, without the concentric refit (which runs only when every try has failed)."""
    import coast_vision.walls as walls

    def no_refit(fits):
        raise AssertionError("the concentric refit ran")

    monkeypatch.setattr(walls, "_concentric", no_refit)
    img, t = carm.render(a_mm=22.807733504053548, delta_mm=120.83031143033926,
                         theta_deg=36.1077908527035, turn="left",
                         mm_per_px=0.3654436645706527, seed=5100, size_px=1024,
                         heading_deg=-42.93866087635061, exit_mm=36.04058635872034,
                         photons=600.0, guidewire=True, table_edge=True, text=True,
                         vessel_diameter_mm=6.97974948327407, require_in_view_mm=10.0,
                         wall_mm=1.4344018215366399)
    e = extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"])
    assert e.blur_sigma_px == 2.0
    _check(e, t, a_tol=2.5)


def test_walls_whose_arcs_disagree_on_a_short_bend_are_read_as_concentric():
    """A path_stress frame ('issue ranges', seed 7, #147: a 30 deg bend of a thin lumen in
    thick walls, 0.29 mm/px): the two walls' own circles came out 25 px apart in radius for a
    lumen 6 px wide and the stage raised "arcs disagree"; refitted as concentric circles the
    path reads within 0.5 % of delta and 0.2 deg of theta."""
    img, t = carm.render(a_mm=39.00701207858619, delta_mm=170.11259994667694,
                         theta_deg=29.90254267498564, turn="right",
                         mm_per_px=0.2858985757076479, seed=5147, size_px=512,
                         heading_deg=83.89500064012782, exit_mm=24.486906298743474,
                         photons=4000.0, guidewire=True, text=False,
                         vessel_diameter_mm=4.1607070807709245, require_in_view_mm=10.0,
                         wall_mm=1.2482121242312774)
    e = extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"])
    _check(e, t, delta_rel=0.005, theta_tol=0.2, a_tol=0.5)
    assert e.walls[0].center_px == e.walls[1].center_px  # one centre


def random_frame(seed: int, size_px: int = 640):
    """A seeded random path that fits the frame (re-drawn until it does)."""
    rng = np.random.default_rng(100 + seed)
    while True:
        mm = float(rng.uniform(0.2, 0.4))
        kw = dict(a_mm=float(rng.uniform(20, 50)), delta_mm=float(rng.uniform(60, 250)),
                  theta_deg=float(rng.uniform(25, 80)), turn=["left", "right"][seed % 2],
                  mm_per_px=mm, seed=seed, size_px=size_px,
                  heading_deg=float(rng.uniform(-180, 180)), exit_mm=25.0,
                  photons=float(rng.uniform(800, 4000)), guidewire=bool(seed % 3 == 0),
                  branch=bool(seed % 3 == 1), require_in_view_mm=20.0)
        try:
            img, t = carm.render(**kw)
        except ValueError:
            continue
        return img, t


@pytest.mark.parametrize("seed", range(6))
def test_seeded_random_paths(seed):
    img, t = random_frame(seed)
    e = extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"])
    _check(e, t, a_tol=2.5)


def test_no_vessel_is_an_error_that_says_so():
    img, t = _load("empty_fov")
    with pytest.raises(NoVesselFound, match="no vessel"):
        extract_path(img, mm_per_px=t["mm_per_px"])
    with pytest.raises(NoVesselFound, match="field of view"):
        extract_path(np.zeros((300, 300), np.uint8), mm_per_px=0.3)


def test_an_roi_outside_the_field_of_view_is_said_to_be_the_roi():
    """An ROI in the black corner outside the field of view, partly off the frame: the
    message names the ROI and what of it lies in the frame (it said "the 40x40 px frame")."""
    img, t = _load("seed_path")
    with pytest.raises(NoVesselFound, match=r"0 px of the ROI \(600, 600, 900, 900\) \(its "
                                            r"40x40 px inside the 640x640 px frame\) lie in one"):
        extract_path(img, mm_per_px=t["mm_per_px"], roi=(600, 600, 900, 900))
    with pytest.raises(NoVesselFound, match=r"px of the 640x640 px frame lie in one"):
        extract_path(np.zeros((640, 640), np.uint8), mm_per_px=0.35)


def test_a_failure_says_when_the_start_given_lies_outside_the_roi_or_the_frame():
    """A start the reading could not have used (outside the ROI, or off the frame but within
    its diagonal) is named in the failure's message; a start inside both is not."""
    img, t = _load("seed_path")
    kw = dict(mm_per_px=t["mm_per_px"])
    with pytest.raises(NoVesselFound, match=r"start point given lies outside the ROI "
                                            r"\(0, 0, 300, 300\)"):
        extract_path(img, **kw, start_px=t["start_px"], roi=(0, 0, 300, 300))
    with pytest.raises(NoVesselFound, match=r"start point given lies outside the 640x640 px "
                                            r"frame"):
        extract_path(img, **kw, start_px=(700, 700))
    with pytest.raises(NoVesselFound) as ei:
        extract_path(img, **kw, start_px=(100, 100), roi=(0, 0, 300, 300))
    assert "start point given lies" not in str(ei.value)


def test_only_one_wall_in_view_is_an_error():
    img, t = _load("seed_path")
    # a thin ROI along the right outer wall of the straight part only
    x = int(round(t["start_px"][0])) + 3
    with pytest.raises(NoVesselFound, match="one wall"):
        extract_path(img, mm_per_px=t["mm_per_px"], roi=(x, 420, x + 60, 600))


def test_a_straight_vessel_is_an_error_that_says_what_to_do():
    """A vessel with no bend in view (0.5 deg): no curved part, and the message says to give an
    ROI around a bend; a wrong pixel size (10x) gives no pair of walls and says to check it."""
    img, t = carm.render(a_mm=40, delta_mm=150, theta_deg=0.5, turn="left", mm_per_px=0.35,
                         seed=1, size_px=640)
    with pytest.raises(NoVesselFound, match=r"no curved part.*give --roi around the bend"):
        extract_path(img, mm_per_px=0.35)
    img, t = carm.render(a_mm=40, delta_mm=150, theta_deg=40, turn="left", mm_per_px=0.35,
                         seed=3, size_px=640)
    with pytest.raises(NoVesselFound, match=r"one wall.*check mm/px"):
        extract_path(img, mm_per_px=3.5)


def test_two_equally_good_vessels_is_an_error(monkeypatch):
    kw = dict(a_mm=30, delta_mm=100, theta_deg=40, turn="left", mm_per_px=0.3, size_px=640,
              heading_deg=-90.0, exit_mm=20.0, text=False)
    a, _ = carm.render(**kw, seed=1, start_px=(230, 560))
    b, _ = carm.render(**kw, seed=2, start_px=(470, 560))
    img = np.minimum(a, b)
    with pytest.raises(NoVesselFound, match="two equally good"):
        extract_path(img, mm_per_px=0.3)
    # what the frame holds, not how its edges came out: not tried again at wider blurs, where
    # the balance could tip either way
    sigmas = _record_blurs(monkeypatch)
    with pytest.raises(NoVesselFound, match="two equally good"):
        extract_path(img, mm_per_px=0.3)
    assert sigmas == [1.5]
    monkeypatch.undo()
    # an ROI around one of them resolves it
    e = extract_path(img, mm_per_px=0.3, roi=(330, 0, 640, 640), start_px=(470, 560))
    assert e.delta_mm == pytest.approx(100, rel=0.02)


def test_one_vessel_in_pieces_is_not_two_vessels(monkeypatch):
    """path_stress "issue ranges", seed 11 #123: a 7.8 mm vessel whose faint outer walls Canny
    broke at the default blur into pieces farther apart than a gap the walls are grown over;
    two of them had 55 votes each and the frame was refused as two equally good vessels,
    without the wider blur that reads it. They are one vessel (as wide, and a centreline of
    vessel opacity runs from one to the other along both): taken together, the reading goes on,
    and at the wider blur gives the path."""
    kw = dict(a_mm=36.48140471805918, delta_mm=299.10491766190324,
              theta_deg=46.91803868129048, turn="right", mm_per_px=0.30592457789812055,
              seed=5123, size_px=1024, heading_deg=4.816107115875383,
              exit_mm=38.3638880593206, photons=1500.0, text=True,
              vessel_diameter_mm=7.796934762873032, wall_mm=1.4144352216307043)
    img, t = carm.render(require_in_view_mm=10.0, **kw)
    asked = _record_relations(monkeypatch)
    sigmas = _record_blurs(monkeypatch)
    e = extract_path(img, mm_per_px=kw["mm_per_px"], start_px=t["start_px"])
    assert asked and asked[0] == "same"
    assert sigmas[0] == WallSettings().blur_sigma_px and len(sigmas) > 1
    assert e.turn == "right"
    assert e.delta_mm == pytest.approx(t["delta_mm"], rel=0.01)
    assert e.theta_deg == pytest.approx(t["theta_deg"], abs=0.5)
    assert e.a_mm == pytest.approx(t["a_mm"], abs=1.0)


def test_a_side_branch_that_outvotes_the_vessel_gives_way_to_it(monkeypatch):
    """path_stress "begins in view", seed 11 #140: a side branch's two unbroken walls had 96
    votes, the best of the vessel's broken ones 89, and the frame was refused as two equally
    good vessels, with an ROI suggested around the branch. The branch is narrower and joins
    the vessel: the vessel is read."""
    kw = dict(a_mm=43.571526806932326, delta_mm=107.06338110745538, theta_deg=36.101025207099,
              turn="left", mm_per_px=0.36223798070575824, seed=5140, size_px=640,
              heading_deg=-67.92686919085224, exit_mm=30.123366312439057, photons=4000.0,
              branch=True, text=False, vessel_diameter_mm=5.561406734513687,
              wall_mm=1.668422020354106, lead_in_mm=13.928456363241658)
    img, t = carm.render(require_in_view_mm=10.0, **kw)
    asked = _record_relations(monkeypatch)
    e = extract_path(img, mm_per_px=kw["mm_per_px"])
    assert asked == ["a_branch"]
    assert e.turn == "left"
    assert e.delta_mm == pytest.approx(t["delta_mm"], rel=0.01)
    assert e.theta_deg == pytest.approx(t["theta_deg"], abs=0.5)
    assert e.width_mm == pytest.approx(t["vessel_diameter_mm"], rel=0.15)


def test_vessel_relation_tells_pieces_and_branches_from_other_vessels():
    """_vessel_relation on drawn opacity (a 20 px band of vessel level along y = 100 and another
    along y = 200; an annulus of radius 100): two pieces of one band, 120 px apart, are one
    vessel, and so are two pieces 13 deg apart on the annulus; a piece of the other band, two
    pieces a third of a circle apart on the annulus (whose chord leaves the vessel) and pieces
    of two vessels that cross are not related; a narrower candidate joined to the vessel is a
    branch of it, whichever of the two is given first, and one apart from it is not."""
    from coast_vision.walls import OP_BASE, OP_CORE, _vessel_relation

    level = OP_BASE + 0.3 * OP_CORE
    opac = np.full((300, 400), OP_BASE, np.float32)
    opac[90:111] = opac[190:211] = OP_BASE + OP_CORE
    rng = np.random.default_rng(3)

    def piece(x0, x1, y):
        x = np.arange(x0, x1, 2.0)
        return np.column_stack([x, y + rng.normal(0, 0.5, x.size)])

    w = np.full(30, 20.0)
    a = piece(20, 80, 100)
    assert _vessel_relation(a, w, piece(200, 260, 100), w, opac, level) == "same"
    assert _vessel_relation(a, w, piece(20, 80, 200), w, opac, level) is None  # side by side
    assert _vessel_relation(a, w, piece(200, 260, 200), w, opac, level) is None  # off its line
    yy, xx = np.mgrid[0:300, 0:400]
    ring = np.where(np.abs(np.hypot(xx - 200, yy - 150) - 100) <= 10, OP_BASE + OP_CORE,
                    OP_BASE).astype(np.float32)
    phi = np.radians(np.arange(0, 30, 1.0))
    arc1 = np.column_stack([200 + 100 * np.cos(phi), 150 + 100 * np.sin(phi)])
    arc2 = np.column_stack([200 + 100 * np.cos(phi + 2.1), 150 + 100 * np.sin(phi + 2.1)])
    assert _vessel_relation(arc1, w, arc2, w, ring, level) is None
    arc3 = np.column_stack([200 + 100 * np.cos(phi + 0.75), 150 + 100 * np.sin(phi + 0.75)])
    assert _vessel_relation(arc1, w, arc3, w, ring, level) == "same"  # 13 deg along the ring
    # two vessels that cross (a band along y = 100 and one along x = 200): their pieces meet
    # at the crossing, on vessel opacity, but run different ways
    cross = opac.copy()
    cross[:, 190:211] = OP_BASE + OP_CORE
    down = np.column_stack([200 + rng.normal(0, 0.5, 30), np.arange(110, 170, 2.0)])
    assert _vessel_relation(piece(140, 200, 100), w, down, w, cross, level) is None
    # a side branch, 12 px wide, leaving the band along y = 100 at x = 200 downward
    branch = opac.copy()
    branch[100:180, 194:207] = OP_BASE + OP_CORE
    stem = np.column_stack([200 + rng.normal(0, 0.5, 30), np.arange(116, 176, 2.0)])
    thin = np.full(30, 12.0)
    assert _vessel_relation(piece(140, 260, 100), w, stem, thin, branch, level) == "b_branch"
    assert _vessel_relation(stem, thin, piece(140, 260, 100), w, branch, level) == "a_branch"
    # the same width along the vessel's own line, apart from it across background: unrelated
    assert _vessel_relation(a, w, piece(20, 80, 200), thin, opac, level) is None


def test_two_equally_good_vessels_are_shown_and_an_roi_is_suggested_for_each():
    """The ambiguity error names an ROI around each candidate, and each ROI reads its vessel
    (both are the renderer's 100 mm, 40 deg path); exc.seen holds the two candidates' wall
    points (one vessel each, at x 230 and 470) and the failure overlay draws them in their
    colours."""
    import re

    from coast_vision.plots.walls import _CANDIDATES, render_failure

    kw = dict(a_mm=30, delta_mm=100, theta_deg=40, turn="left", mm_per_px=0.3, size_px=640,
              heading_deg=-90.0, exit_mm=20.0, text=False)
    img = np.minimum(carm.render(**kw, seed=1, start_px=(230, 560))[0],
                     carm.render(**kw, seed=2, start_px=(470, 560))[0])
    with pytest.raises(NoVesselFound, match="two equally good") as ei:
        extract_path(img, mm_per_px=0.3)
    said = re.findall(r"--roi (\d+),(\d+),(\d+),(\d+) \(candidate (\d)\)", str(ei.value))
    assert [c[-1] for c in said] == ["1", "2"]
    seen = ei.value.seen
    rois = [tuple(int(v) for v in c[:4]) for c in said]
    assert tuple(rois) == seen.candidate_rois_px
    xs = sorted(float(np.median(c[:, 0])) for c in seen.candidates_px)
    assert len(xs) == 2 and xs[0] < 320 < xs[1]
    for roi in rois:
        e = extract_path(img, mm_per_px=0.3, roi=roi)
        assert e.delta_mm == pytest.approx(100, rel=0.02)
        assert e.theta_deg == pytest.approx(40, abs=0.5)
    ov = render_failure(img, str(ei.value), seen=seen, min_size_px=img.shape[1])
    for c, col in zip(seen.candidates_px, _CANDIDATES, strict=True):
        x, y = c[len(c) // 2]
        assert np.abs(ov[y, x].astype(int) - col).sum() < 30


def test_candidates_an_roi_cannot_part_get_none():
    """Two candidates side by side closer than a rectangle can part (the first's box takes in
    the second's points): no ROI for either, and the message says to draw one by hand."""
    from coast_vision.walls import _candidate_rois, _roi_suggestion

    rng = np.random.default_rng(5)
    a = np.column_stack([rng.integers(100, 200, 300), rng.integers(0, 400, 300)])
    b = np.column_stack([rng.integers(150, 260, 300), rng.integers(0, 400, 300)])
    far = np.column_stack([rng.integers(400, 500, 300), rng.integers(0, 400, 300)])
    assert _candidate_rois([a, b], (0, 0, 640, 640), 20.0) == (None, None)
    assert "draw the ROI by hand" in _roi_suggestion((None, None))
    rois = _candidate_rois([a, far], (0, 0, 640, 640), 20.0)
    assert rois[0] == (max(0, int(a[:, 0].min()) - 24), 0, int(a[:, 0].max()) + 25,
                       int(a[:, 1].max()) + 25)
    assert rois[1] == (int(far[:, 0].min()) - 24, 0, int(far[:, 0].max()) + 25,
                       int(far[:, 1].max()) + 25)
    only = _roi_suggestion((rois[0], None))
    assert "(candidate 1)" in only and "candidate 2" not in only and "too close" in only


def test_settings_from_a_recipe_table():
    s = settings_from_mapping(WallSettings, {"canny_low": 15, "ransac_threshold_px": 2.5,
                                             "polarity": "dark"}, where="[walls]")
    assert s.canny_low == 15.0 and s.polarity == "dark"
    with pytest.raises(SettingsError, match="canny_lo"):
        settings_from_mapping(WallSettings, {"canny_lo": 15})
    with pytest.raises(SettingsError, match="polarity"):
        WallSettings(polarity="grey")
    img, t = _load("seed_path")
    with pytest.raises(NoVesselFound):
        extract_path(img, mm_per_px=t["mm_per_px"], settings=WallSettings(min_contrast=250.0))


def test_soft_wall_edges_are_read_at_a_wider_blur(soft_edged_frame):
    img, t = soft_edged_frame
    kw = dict(mm_per_px=t["mm_per_px"], start_px=t["start_px"])
    with pytest.raises(NoVesselFound, match="no curved part"):
        extract_path(img, **kw, settings=WallSettings(soft_edge_blur_px=(), coarser_levels=0))
    e = extract_path(img, **kw)
    _check(e, t)
    assert e.blur_sigma_px == 2.0 and e.to_dict()["blur_sigma_px"] == 2.0
    assert e.downsample == 1
    # without the wider blurs, the frame at half its resolution reads it (as soft there)
    e2 = extract_path(img, **kw, settings=WallSettings(soft_edge_blur_px=()))
    _check(e2, t)
    assert e2.downsample == 2 and e2.blur_sigma_px == 1.5
    # the first sigma that reads the walls is taken; sigmas at or below the settings' own are
    # not tried again
    assert extract_path(img, **kw, settings=WallSettings(soft_edge_blur_px=(1.0, 3.0))
                        ).blur_sigma_px == 3.0
    # a frame readable at the settings' blur is read there
    img2, t2 = _load("seed_path")
    assert extract_path(img2, mm_per_px=t2["mm_per_px"]).blur_sigma_px == 1.5
    with pytest.raises(SettingsError, match="soft_edge_blur_px"):
        WallSettings(soft_edge_blur_px=(2.0, 0.0))
    s = settings_from_mapping(WallSettings, {"soft_edge_blur_px": [2, 4.5]})
    assert s.soft_edge_blur_px == (2.0, 4.5)


def _record_relations(monkeypatch) -> list[str | None]:
    """Patch the stage's candidate relation test to record each answer; returns the record."""
    import coast_vision.walls as W

    asked: list[str | None] = []
    real = W._vessel_relation

    def recording(*a):
        asked.append(real(*a))
        return asked[-1]

    monkeypatch.setattr(W, "_vessel_relation", recording)
    return asked


def _record_blurs(monkeypatch) -> list[float]:
    """Patch the stage's opacity step to record the blur of each call; returns the record."""
    import coast_vision.walls as W

    calls: list[float] = []
    real = W._opacity

    def counting(*a, **k):
        calls.append(a[-1].blur_sigma_px)
        return real(*a, **k)

    monkeypatch.setattr(W, "_opacity", counting)
    return calls


def test_an_arc_behind_its_tangent_point_is_refused():
    """The path_stress frame (seeded render, 'beyond', seed 11): a 13 deg bend of radius 364 mm
    (2,950 px) whose entry straight is mostly outside the frame, the start given there. Read at
    a 2 px blur (the second try of the default settings) a nearly straight stretch in the middle
    of the arc was taken for the straight, the arc with the real straight behind it for the arc:
    a = 105 mm for 40 with a stated std of 0.6 mm. The arc's points then lie behind T1."""
    img, t = carm.render(a_mm=40.48800478203363, delta_mm=364.5042457485293,
                         theta_deg=13.291603079967668, turn="right",
                         mm_per_px=0.12340189058074512, seed=5033, size_px=1024,
                         heading_deg=9.91466950344477, exit_mm=42.119679574141074,
                         photons=800.0, branch=True, guidewire=True, text=True,
                         vessel_diameter_mm=11.29032102566125, wall_mm=1.9926509024484909,
                         require_in_view_mm=10.0)
    with pytest.raises(NoVesselFound, match=r"arc lies \d+ mm behind .* give --roi"):
        extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"],
                     settings=WallSettings(blur_sigma_px=2.0, soft_edge_blur_px=()))
    with pytest.raises(NoVesselFound):  # with the default settings too (first error: 1.5 px)
        extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"])


def test_an_exit_the_vessel_does_not_leave_by_is_refused():
    """The path_stress frame (seeded render, 'beyond', seed 11): a 65 deg bend at 300 photons
    whose walls' edges break off for a stretch near its end. Read at a 2 px blur, 13 edge points
    past the gap on one wall were taken for the exit straight: theta 47 deg with a stated std of
    1.8. The vessel does not run on along that exit but 8-26 deg further turned: refused. The
    default settings go on to 3 px, which reads the whole bend."""
    img, t = carm.render(a_mm=75.14040860505735, delta_mm=58.15673536853113,
                         theta_deg=65.16863142853813, turn="right",
                         mm_per_px=0.3167448643922548, seed=5041, size_px=640,
                         heading_deg=-1.8353052496028113, exit_mm=29.872285266376487,
                         photons=300.0, branch=True, inverted=True, text=False,
                         vessel_diameter_mm=6.0189134043782735, wall_mm=1.5911757116826908,
                         require_in_view_mm=10.0)
    kw = dict(mm_per_px=t["mm_per_px"], start_px=t["start_px"])
    with pytest.raises(NoVesselFound, match=r"leaves the bend \d+ deg further turned than the "
                                            r"exit straight read"):
        extract_path(img, **kw, settings=WallSettings(blur_sigma_px=2.0, soft_edge_blur_px=()))
    e = extract_path(img, **kw)
    assert e.blur_sigma_px == 3.0
    _check(e, t, theta_tol=1.0)


def test_without_a_start_pieces_out_of_order_send_the_stage_to_the_other_straight(monkeypatch):
    """The path_stress frame (seeded render, 'thin walls', seed 11), no start point: read from
    the straight the stage guessed first, a wall's arc lies 41 mm behind T1. That reading is
    refused and the other straight gives the path (as it did before the check existed: then the
    first reading began inside the view and the other was preferred for running out of it)."""
    import coast_vision.walls as W

    img, t = carm.render(a_mm=51.39065918082558, delta_mm=261.3740425916161,
                         theta_deg=28.16830597675129, turn="right",
                         mm_per_px=0.18199338403081114, seed=5115, size_px=1024,
                         heading_deg=42.024426240946696, exit_mm=26.429203073113854,
                         photons=4000.0, branch=True, guidewire=True, text=False,
                         vessel_diameter_mm=4.179686489914806, wall_mm=1.1308719579375743,
                         require_in_view_mm=10.0)
    raised = []
    real = W._combine

    def combine(*a, **k):
        try:
            return real(*a, **k)
        except NoVesselFound as exc:
            raised.append(type(exc).__name__)
            raise

    monkeypatch.setattr(W, "_combine", combine)
    e = extract_path(img, mm_per_px=t["mm_per_px"])
    assert raised == ["_PiecesOutOfOrder"]
    assert e.turn == t["turn"] and e.blur_sigma_px == 1.5
    assert e.delta_mm == pytest.approx(t["delta_mm"], rel=0.015)
    assert e.theta_deg == pytest.approx(t["theta_deg"], abs=1.0)


@pytest.mark.parametrize("seed", [1, 2])
def test_a_vessel_whose_contrast_fades_is_read_with_the_faint_fraction(seed, fading_frame):
    """Where the contrast has faded to 35-50 % of the strongest part's, the bend's walls have
    less than vessel_fraction (0.3) of its opacity inside them and were not outer walls: the
    stage raised "the vessel runs on ... past the last wall edges". Read again with
    faint_vessel_fraction (0.15), the path is the renderer's."""
    img, t = fading_frame(seed)
    kw = dict(mm_per_px=t["mm_per_px"], start_px=t["start_px"])
    with pytest.raises(NoVesselFound, match="past the last wall edges"):
        extract_path(img, **kw, settings=WallSettings(faint_vessel_fraction=0.0))
    e = extract_path(img, **kw)
    _check(e, t, theta_tol=0.5)
    assert e.vessel_fraction == 0.15 and e.to_dict()["vessel_fraction"] == 0.15
    from coast_vision.plots.walls import _VF, render_overlay  # the overlay says so

    assert _VF == WallSettings().vessel_fraction
    assert render_overlay(img, e).shape[1] >= 900
    assert extract_path(*_load("seed_path")[:1], mm_per_px=0.35).vessel_fraction == 0.3
    with pytest.raises(SettingsError, match="faint_vessel_fraction"):
        WallSettings(faint_vessel_fraction=1.5)


@pytest.mark.parametrize("bad", ["no", "false", 0, None])
def test_subpixel_must_be_a_bool(bad):
    # ("no" was taken as true; a recipe's TOML was already refused)
    with pytest.raises(SettingsError, match="subpixel must be True or False"):
        WallSettings(subpixel=bad)


def test_a_frame_without_contrast_is_not_tried_at_wider_blurs(monkeypatch, soft_edged_frame):
    calls = _record_blurs(monkeypatch)
    img, t = _load("seed_path")
    with pytest.raises(NoVesselFound, match="gray levels of contrast"):
        extract_path(img, mm_per_px=t["mm_per_px"], settings=WallSettings(min_contrast=250.0))
    assert calls == [1.5]
    # another error after the contrast check is tried at each wider sigma, then at the
    # settings' blur with faint_vessel_fraction, then all of that on the frame at half its
    # resolution (the 640 px frame: one halving leaves 320 px, a second would leave fewer
    # than coarser_min_px), and the first error (about the settings given) is the one raised
    # (on the soft-edged frame, asking for 300 arc points: 1.5 finds too few outer-wall
    # pixels, 2 and 3 too few on one arc); a sigma below the settings' own is skipped
    calls.clear()
    img, t = soft_edged_frame
    with pytest.raises(NoVesselFound, match=r"look like an outer wall.*\(at blur 1\.5 px; not "
                                             r"read at 2, 3 px or with vessel_fraction 0\.15 "
                                             r"or at 1/2 of the resolution either\)$"):
        extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"],
                     settings=WallSettings(soft_edge_blur_px=(0.5, 2.0, 3.0, 2.0),
                                           min_arc_points=300))
    # each sigma once, in the order given; then faint; then the same at half the resolution
    assert calls == [1.5, 2.0, 3.0, 1.5] * 2
    calls.clear()
    with pytest.raises(NoVesselFound, match=r"\(at blur 1\.5 px; not read at 2 px either\)$"):
        extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"],
                     settings=WallSettings(soft_edge_blur_px=(2.0,), min_arc_points=300,
                                           faint_vessel_fraction=0.0, coarser_levels=0))
    assert calls == [1.5, 2.0]


def test_bad_mm_per_px():
    with pytest.raises(ValueError, match="mm_per_px"):
        extract_path(np.zeros((50, 50), np.uint8), mm_per_px=0.0)


@pytest.mark.parametrize("mm", [1e-9, 0.35e-3, 50.0])
def test_a_spacing_in_the_wrong_unit_says_so(mm):
    """A spacing in metres (or nanometres, or cm) per pixel makes every vessel searched wider
    than the frame, or narrower than 3 px: a NoVesselFound that says to check it, at once (it
    searched rays billions of pixels long and ran out of memory); the seed frame reads at the
    right spacing with the same settings."""
    img, t = _load("seed_path")
    with pytest.raises(NoVesselFound, match=r"check the pixel spacing \(millimetres per pixel"):
        extract_path(img, mm_per_px=mm)
    e = extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"])
    assert e.delta_mm == pytest.approx(t["delta_mm"], rel=0.01)


@pytest.mark.parametrize("name, polarity", [("seed_path", "dark"), ("inverted", "bright")])
def test_masks_and_contrast_normalisation(name, polarity):
    from coast_vision.walls import field_of_view_mask, normalise_contrast

    img, t = _load(name)
    s = WallSettings()
    fov, text = field_of_view_mask(img, s)
    c = np.rint(t["fov_center_px"]).astype(int)
    assert fov[c[1], c[0]] and not fov[0, 0] and not fov[-1, -1]
    assert text.any() and (img[text] >= 250).any()
    opac, contrast, pol = normalise_contrast(img, fov, text, mm_per_px=t["mm_per_px"], settings=s)
    assert pol == polarity and contrast > s.min_contrast
    x, y = np.rint(t["tangent_px"][0]).astype(int)  # on the centreline
    assert opac[y, x] > 150
    off = np.rint(np.array(t["tangent_px"][0]) + 60 * (np.array(t["tangent_px"][0])
                                                      - t["center_px"]) / np.linalg.norm(
        np.array(t["tangent_px"][0]) - t["center_px"])).astype(int)
    assert opac[off[1], off[0]] < 60  # background beside the vessel


def test_median_is_numpys_to_the_last_bit():
    """walls._median (np.median without its numpy.ma import) on odd and even counts, ties
    and wide ranges of magnitude."""
    from coast_vision.walls import _median

    rng = np.random.default_rng(11)
    for i in range(2000):
        x = rng.normal(size=int(rng.integers(1, 300))) * 10.0 ** rng.uniform(-3, 3)
        if i % 3 == 0:
            x = np.round(x, 1)  # ties
        assert _median(x) == float(np.median(x))


def test_edge_chains_with_more_chains_than_16_bit_labels_hold():
    """_edge_chains labels with 16 bits and falls back to 32 when a frame has more than
    65535 chains: over 100,000 single-pixel specks and one 300 px line give the line alone,
    as a frame with a few hundred specks does."""
    from coast_vision.walls import _edge_chains

    s = WallSettings()
    for step in (3, 40):  # 116,964 specks; 676
        e = np.zeros((1024, 1024), np.uint8)
        e[::step, ::step] = 255
        e[495:506] = 0
        e[500, 100:400] = 255
        xs, ys, lbl, n, _ = _edge_chains(e, s)
        assert n == 1 and set(ys.tolist()) == {500} and np.unique(lbl).size == 1
        assert xs.min() == 100 and xs.max() == 399 and xs.size == 300


def test_the_field_of_view_is_the_largest_bright_region_with_its_holes_filled():
    """Two bright discs on black: the field is the larger one, not the smaller (however close
    in area), and a dark blob inside it is filled; at the quarter resolution the mask is
    made at, its edge is within a few pixels of the disc's."""
    from coast_vision.walls import field_of_view_mask

    img = np.zeros((400, 520), np.uint8)
    cv2.circle(img, (150, 200), 120, 150, -1)
    cv2.circle(img, (410, 200), 108, 150, -1)  # 81 % of the larger one's area
    cv2.circle(img, (150, 200), 30, 0, -1)  # a dark structure inside the field
    fov, _ = field_of_view_mask(img, WallSettings())
    assert fov[200, 150] and not fov[200, 410] and not fov[0, 0]
    yy, xx = np.mgrid[:400, :520]
    r = np.hypot(xx - 150, yy - 200)
    assert fov[r < 115].all() and not fov[r > 126].any()
    img2 = img.copy()
    cv2.circle(img2, (410, 200), 125, 150, -1)  # now the right one is larger
    fov2, _ = field_of_view_mask(img2, WallSettings())
    assert fov2[200, 410] and not fov2[200, 150]


def test_default_start_where_the_vessel_begins_inside_the_view():
    # the vessel starts 10 mm before S, well inside the field of view; its rounded end adds
    # up to one outer radius (5 mm)
    img, t = carm.render(a_mm=30, delta_mm=100, theta_deg=45, turn="left", mm_per_px=0.3,
                         seed=4, size_px=640, heading_deg=-90, lead_in_mm=10)
    e = extract_path(img, mm_per_px=0.3)
    assert e.start_source == "vessel_start"
    assert 40.0 <= e.a_mm <= 40.0 + t["vessel_diameter_mm"] / 2
    assert e.delta_mm == pytest.approx(100, rel=0.015)



@pytest.mark.parametrize("kw", [
    dict(a_mm=33.6, delta_mm=138.3, theta_deg=39.1, turn="left", mm_per_px=0.384, seed=3004,
         heading_deg=134.0, lead_in_mm=5.2, photons=1500.0),
    dict(a_mm=24.7, delta_mm=88.8, theta_deg=62.0, turn="right", mm_per_px=0.326, seed=3007,
         heading_deg=2.3, lead_in_mm=7.4, photons=1500.0, guidewire=True),
    dict(a_mm=37.2, delta_mm=90.4, theta_deg=61.7, turn="left", mm_per_px=0.31, seed=3020,
         heading_deg=33.9, lead_in_mm=12.4, photons=4000.0),
    dict(a_mm=27.0, delta_mm=93.0, theta_deg=46.7, turn="right", mm_per_px=0.352, seed=3023,
         heading_deg=102.7, lead_in_mm=14.4, photons=4000.0, guidewire=True),
])
def test_a_start_where_the_vessel_begins_counts_where_its_end_lies_in_a_std(kw):
    """The vessel ends somewhere along the opacity's fall beyond the start taken; a_std_mm
    counts that (it claimed 0.03-0.1 mm, 4-9 of them short of the rounded end's tip)."""
    img, t = carm.render(size_px=640, **kw)
    e = extract_path(img, mm_per_px=kw["mm_per_px"])
    assert e.start_source == "vessel_start" and e.turn == kw["turn"]
    tip = kw["a_mm"] + kw["lead_in_mm"] + t["vessel_diameter_mm"] / 2
    assert abs(e.a_mm - tip) <= 2.5 * e.a_std_mm
    assert e.a_std_mm <= 0.5  # mm: a few pixels at most, not the vessel's width


@pytest.mark.parametrize("kw", [  # path_stress "begins in view", seed 17, #81 and #101
    dict(a_mm=59.9775928536358, delta_mm=170.34822527061036, theta_deg=22.952362312942785,
         turn="right", mm_per_px=0.15377637552227075, seed=5081,
         heading_deg=-39.25534008157419, exit_mm=23.171809880864792, guidewire=True,
         inverted=True, text=True, vessel_diameter_mm=15.756561136072387,
         wall_mm=1.9906750073578598, lead_in_mm=13.437805298545925),
    dict(a_mm=47.094964210137775, delta_mm=149.86080148351783, theta_deg=56.4005691916377,
         turn="right", mm_per_px=0.23948454058439034, seed=5101,
         heading_deg=25.14012472939058, exit_mm=39.468971085599414, branch=True,
         guidewire=True, inverted=True, text=False, vessel_diameter_mm=11.998323298290565,
         wall_mm=1.1843151367024225, lead_in_mm=17.553457283870273),
])
def test_a_vessel_whose_opacity_fades_at_the_rim_starts_at_the_rim(kw):
    """A wide vessel that reaches the field's rim, where the dim rim takes its opacity below
    the vessel level 3 px before the field mask's edge: it comes in from outside the view
    (it said "vessel_start", a 13 and 20 mm short of where the centreline enters the view)."""
    img, t = carm.render(size_px=1024, photons=4000.0, require_in_view_mm=10.0, **kw)
    assert t["a_from_fov_entry_mm"] is not None  # the vessel reaches the rim
    e = extract_path(img, mm_per_px=kw["mm_per_px"])
    assert e.start_source == "fov_entry" and e.turn == kw["turn"]
    assert np.linalg.norm(np.array(e.start_px) - t["fov_entry_px"]) < 0.5
    assert abs(e.a_mm - t["a_from_fov_entry_mm"]) < 3.0 * e.a_std_mm


def test_tip_fall_is_the_level_s_height_over_the_opacity_s_slope():
    """A ramp falling 20 levels a pixel through the vessel level (80, 60 over the background's
    20) at x = 50: the vessel ends within 3 px beyond; no fall at all: half the width (the
    radius of a rounded end); a step of 210 levels reads, through the 7 samples of the fit
    (s = -3..3 px), as a slope of 210 * 6 / 28 = 45 a pixel, 1.33 px; at least 1 px."""
    from coast_vision.walls import OP_BASE, _tip_fall_px

    x = np.arange(100, dtype=float)
    ramp = np.clip(80.0 - 20.0 * (x - 50.0), OP_BASE, 230.0)
    img = np.tile(ramp, (40, 1))
    p, u = np.array([50.0, 20.0]), np.array([-1.0, 0.0])  # the search went along -u: +x
    assert _tip_fall_px(p, u, img, 80.0, 30.0) == pytest.approx(3.0)
    assert _tip_fall_px(p, u, np.full((40, 100), 150.0), 80.0, 30.0) == 15.0
    step = np.tile(np.where(x <= 50, 230.0, OP_BASE), (40, 1))
    assert _tip_fall_px(p, u, step, 80.0, 30.0) == pytest.approx(60.0 / 45.0)
    assert _tip_fall_px(p, u, step, 30.0, 30.0) == 1.0  # 10 / 45 px: the floor


@pytest.mark.parametrize("kw", [  # path_stress "begins in view", seed 7: #128 and #36
    dict(a_mm=30.95244954447075, delta_mm=226.534910953545, theta_deg=25.879359804195726,
         turn="left", mm_per_px=0.230785379636623, seed=5128, size_px=1024,
         heading_deg=-87.10104501728493, exit_mm=36.79755833273377, photons=1500.0,
         branch=True, guidewire=True, text=True, vessel_diameter_mm=13.945544393033174,
         wall_mm=1.922561343432293, lead_in_mm=8.99053149587655),
    dict(a_mm=44.10406685027033, delta_mm=342.8564679784571, theta_deg=23.802734977002768,
         turn="left", mm_per_px=0.3518136569106892, seed=5036, size_px=1024,
         heading_deg=-43.53565305984267, exit_mm=27.005509142495143, photons=1500.0,
         branch=True, guidewire=True, inverted=True, text=True,
         vessel_diameter_mm=15.547040069648109, wall_mm=1.9711641553222865,
         lead_in_mm=18.33861826151736),
])
def test_a_wall_s_straight_is_not_tilted_by_the_vessel_s_rounded_end(kw):
    """Start given. Ten edge points of the vessel's rounded end, where it begins in the view,
    2.7-3.6 px inside the wall's line and 20-60 px before the rest of its straight, tilted
    that wall's straight by 0.4-0.8 deg (a refit kept every point within 2 px of the line);
    T1, the foot of the bend's centre on it, moved 3-6 px, at 3.4 and 6.1 stated errors of a.
    Each refit is now trimmed as the first fit is."""
    img, t = carm.render(require_in_view_mm=10.0, **kw)
    e = extract_path(img, mm_per_px=kw["mm_per_px"], start_px=t["start_px"])
    assert e.turn == kw["turn"]
    assert abs(e.a_mm - kw["a_mm"]) <= 2.5 * e.a_std_mm
    assert abs(e.a_mm - kw["a_mm"]) < 2.0 * kw["mm_per_px"]
    u = np.subtract(t["tangent_px"][0], t["start_px"])
    truth = math.atan2(u[1], u[0])
    for w in e.walls:
        ang = math.degrees(math.atan2(w.line_direction[1], w.line_direction[0]) - truth)
        assert abs((ang + 90.0) % 180.0 - 90.0) < 0.5


def test_without_a_start_the_other_straight_is_tried_when_the_first_cannot_be_split(
        monkeypatch):
    """Two straights in view and no start point: the entry is the longer straight; when the
    walls cannot be split from it, the path is read from the other straight (travelled the
    other way: the same bend, the opposite turn), not refused."""
    import coast_vision.walls as walls

    img, t = carm.render(a_mm=50, delta_mm=120, theta_deg=60, turn="left", mm_per_px=0.3,
                         seed=5, exit_mm=30.0, heading_deg=-90.0)
    normal = extract_path(img, mm_per_px=0.3)
    assert normal.turn == "left"
    assert normal.delta_mm == pytest.approx(120, rel=0.015)
    orig = walls._split_wall
    tried = []

    def split(p, psi, peaks, entry, settings, center_hint=None, **kw):
        tried.append(entry)
        if len(tried) == 1:  # the first wall, from the first entry tried
            raise NoVesselFound("made to fail by the test")
        return orig(p, psi, peaks, entry, settings, center_hint, **kw)

    monkeypatch.setattr(walls, "_split_wall", split)
    other = extract_path(img, mm_per_px=0.3)
    assert len(set(tried)) == 2  # both straights were tried
    assert other.turn == "right"
    assert other.delta_mm == pytest.approx(120, rel=0.015)
    assert other.theta_deg == pytest.approx(60, abs=1.0)
    # with a start point given the entry is not guessed, and the failure is the answer (no
    # other tries here: a second reading would split the walls, the fault being the test's)
    tried.clear()
    with pytest.raises(NoVesselFound, match="made to fail"):
        extract_path(img, mm_per_px=0.3, start_px=t["start_px"],
                     settings=WallSettings(soft_edge_blur_px=(), faint_vessel_fraction=0.0))
    assert tried == [0]


@pytest.mark.parametrize("size, mm, max_points", [(2048, 0.125, 1500), (1024, 0.25, 1000)])
def test_walls_with_more_points_than_max_points_per_wall_are_read(size, mm, max_points):
    """More outer-wall pixels than 2 max_points_per_wall (a 2048 px frame, or a smaller
    setting): the two walls, which the raster order interleaves row by row, are thinned each on
    its own. Every second point of the raster order had been one wall's every pixel and none of
    the other's, and this clean frame raised ("the start point lies 72 mm from the straight")."""
    img, t = carm.render(a_mm=40, delta_mm=150, theta_deg=45, turn="left", mm_per_px=mm,
                         size_px=size, seed=3, heading_deg=-80.0, guidewire=True)
    e = extract_path(img, mm_per_px=mm, start_px=t["start_px"],
                     settings=WallSettings(max_points_per_wall=max_points))
    assert e.delta_mm == pytest.approx(150.0, rel=0.005)
    assert e.theta_deg == pytest.approx(45.0, abs=0.2)
    assert e.a_mm == pytest.approx(40.0, abs=0.5)
    # both walls kept points; none holds more than the setting allows
    assert all(0 < w.n_points + w.n_line_points <= max_points for w in e.walls)


def test_downsample_is_the_4x4_block_mean_to_one_gray_level():
    import coast_vision.walls as walls

    rng = np.random.default_rng(11)
    g = rng.integers(0, 256, size=(403, 517), dtype=np.uint8)  # not multiples of 4
    small, f = walls._downsample(g)
    assert f == 4 and small.shape == (100, 129)
    ref = g[:400, :516].reshape(100, 4, 129, 4).astype(float).mean(axis=(1, 3))
    assert np.abs(small - ref).max() <= 1.0


def test_edge_chains_keep_chains_by_their_pixel_count():
    import coast_vision.walls as walls

    edges = np.zeros((60, 80), np.uint8)
    edges[10, 5:35] = 255        # 30 px: kept
    edges[30, 5:15] = 255        # 10 px: dropped
    edges[40:59, 60] = 255       # 19 px: dropped
    edges[45, 61:63] = 255       # ... joined (8-connected) to the last one: 21 px, kept
    xs, ys, lbl, n, _ = walls._edge_chains(edges, WallSettings(min_chain_px=20))
    assert n == 2
    assert xs.size == 30 + 21
    assert set(np.unique(ys[xs >= 60])) == set(range(40, 59))


def test_longest_run_ignores_stray_points_far_along_the_line():
    import coast_vision.walls as walls

    t = np.concatenate([np.arange(0.0, 120.0, 1.0), [300.0, 301.0, 302.0, 303.0]])
    assert walls._longest_run(t, 8.0) == pytest.approx(119.0)
    assert walls._longest_run(np.array([5.0, 1.0, 3.0]), 8.0) == pytest.approx(4.0)


def test_first_hit_finds_what_a_one_pixel_march_finds():
    """Every ray from the outer walls of a rendered frame, against the label image of those
    walls: the two-pixel march with a look back gives the one-pixel march's first hit and its
    value, except on grazing rays (here: below 0.5 %)."""
    import coast_vision.walls as walls

    img, t = carm.render(a_mm=40, delta_mm=90, theta_deg=60, turn="right", mm_per_px=0.3,
                         seed=12, size_px=640, guidewire=True, branch=True)
    e = extract_path(img, mm_per_px=0.3, start_px=t["start_px"])
    pts = np.rint(np.concatenate([np.concatenate([w.arc_points_px, w.line_points_px])
                                  for w in e.walls])).astype(np.intp)
    lab = walls._stamp(img.shape, pts[:, 0], pts[:, 1], 7, np.uint16)
    rng = np.random.default_rng(3)
    x = rng.uniform(0, img.shape[1], 12000)
    y = rng.uniform(0, img.shape[0], 12000)
    ang = rng.uniform(0, 2 * np.pi, 12000)
    nx, ny = np.cos(ang), np.sin(ang)
    has, j, val = walls._first_hit(lab, x, y, nx, ny, 3, 200)
    js = np.arange(3, 201)
    v = walls._ray_sample(lab, x, y, nx, ny, js, outside_zero=True)
    ref_has = (v > 0).any(axis=1)
    ref_j = js[np.argmax(v > 0, axis=1)]
    assert ref_has.sum() > 1500  # the rays do meet the walls
    same = (has == ref_has) & (~ref_has | ((j == ref_j) & (val == 7)))
    assert (~same).mean() < 0.005
    assert np.all(j[has] >= 3) and np.all(j[has] <= 200)


def test_masked_percentiles_are_numpy_percentiles_of_the_masked_pixels():
    import coast_vision.walls as walls

    rng = np.random.default_rng(5)
    img = rng.integers(0, 256, size=(37, 53), dtype=np.uint8)
    mask = (rng.random((37, 53)) < 0.3).astype(np.uint8)
    got = walls._masked_percentiles(img, mask, [1, 50, 99.5])
    assert got == pytest.approx(np.percentile(img[mask > 0], [1, 50, 99.5]))
    # an empty mask: all pixels
    got = walls._masked_percentiles(img, np.zeros_like(mask), [50])
    assert got == pytest.approx([np.percentile(img, 50)])


def test_grid_is_numpy_linspace_to_the_last_bit():
    import coast_vision.walls as walls

    rng = np.random.default_rng(8)
    for _ in range(500):
        lo, hi = rng.normal(0.0, 2.0, 2)
        n = int(rng.integers(2, 60))
        assert np.array_equal(walls._grid(lo, hi, n), np.linspace(lo, hi, n))


def test_robust_circle_quick_result_is_the_hyper_fit_of_the_kept_points():
    """The trimmed fit skips the standard errors but gives the circle (and rms) that a Hyper
    fit of the kept points gives; 20 % outliers are dropped."""
    import coast_vision.walls as walls
    from coast_vision.fitting import fit_circle

    rng = np.random.default_rng(4)
    t = rng.uniform(0.0, 1.2, 200)
    p = np.column_stack([50 + 300 * np.cos(t), 80 + 300 * np.sin(t)]) + rng.normal(0, 0.2, (200, 2))
    p[:40] += rng.uniform(5, 30, (40, 2))
    quick, keep = walls._robust_circle(p, 1.5, 15)
    assert not keep[:40].any() and keep[40:].all()
    ref = fit_circle(p[keep], method="hyper")
    assert quick.radius == pytest.approx(ref.radius, rel=1e-9)
    assert (quick.center_x, quick.center_y) == pytest.approx((ref.center_x, ref.center_y),
                                                              rel=1e-9)
    assert quick.rms == pytest.approx(ref.rms, rel=1e-6) and quick.n_points == 160


def _arc_end_reference(rho, ang_t, R, mr, thr):
    """The arc-end search by its definition: every point in every cost, the residual to the
    tangent line with the cosine clipped at a quarter turn (the same grids as the stage)."""
    sel = (ang_t > mr) & (ang_t < np.pi) & (np.abs(rho - R) < 10.0 * thr + 0.5 * R)
    r, a = rho[sel], ang_t[sel]
    if r.size > 300:
        keep = np.linspace(0, r.size - 1, 300).astype(np.intp)
        r, a = r[keep], a[keep]

    def cost(phi):
        line = (r * np.cos(np.clip(a - phi, 0.0, 0.5 * np.pi)) - R) ** 2
        res = np.where(a <= phi, (r - R) ** 2, line)
        return np.minimum(res, thr * thr).sum()

    coarse = np.linspace(np.percentile(a, 5), a.max(), 48)
    cc = np.array([cost(g) for g in coarse])
    j = int(np.flatnonzero(cc <= cc.min() + 1e-9)[0])
    step = coarse[1] - coarse[0]
    fine = np.linspace(coarse[j] - step, coarse[j] + step, 25)
    cf = np.array([cost(g) for g in fine])
    return fine[int(np.flatnonzero(cf <= cf.min() + 1e-9)[0])]


@pytest.mark.parametrize("seed", range(6))
def test_arc_end_search_is_its_definition_and_finds_the_end(seed):
    """Points on an arc of radius R up to angle phi_end, then on its tangent line (an exit
    straight), with noise and a few strays: the stage's search (which leaves constant terms
    out of its fine grid) picks the end the definition picks, within a grid step of the
    truth."""
    import coast_vision.walls as walls

    rng = np.random.default_rng(seed)
    R = float(rng.uniform(60, 400))
    end = float(rng.uniform(0.4, 1.4))
    n_arc, n_exit = int(rng.integers(150, 500)), int(rng.integers(0, 200))
    a_arc = rng.uniform(0.0, end, n_arc)
    s = rng.uniform(0.0, 0.6 * R, n_exit)  # distance along the exit tangent
    rho = np.concatenate([np.full(n_arc, R), np.hypot(R, s)]) + rng.normal(0, 0.3, n_arc + n_exit)
    ang = np.concatenate([a_arc, end + np.arctan2(s, R)])
    rho[:5] += 20.0  # strays off the wall
    o = rng.permutation(rho.size)
    rho, ang = rho[o], ang[o]
    mr = 4.0 / R
    got = walls._arc_end_search(rho, ang, R, mr, 1.5)
    assert got == _arc_end_reference(rho, ang, R, mr, 1.5)
    if n_exit > 20:
        assert abs(got - end) < 0.05


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
@pytest.mark.parametrize("outside_zero", [False, True])
def test_ray_sample_is_the_rounded_clipped_gather(dtype, outside_zero):
    """The rays' samples (OpenCV's nearest remap) are the pixels at the positions rounded half
    to even and clipped to the image (or 0 off it), including positions on exact halves and
    far outside the frame."""
    import coast_vision.walls as walls

    rng = np.random.default_rng(9)
    h, w = 41, 57
    img = rng.integers(1, 250, size=(h, w)).astype(dtype)
    if outside_zero:  # the stage's label images: nothing on the border
        img[0], img[-1], img[:, 0], img[:, -1] = 0, 0, 0, 0
    n = 400
    x = rng.integers(-20, w + 20, n).astype(float)
    y = rng.integers(-20, h + 20, n).astype(float)
    ang = rng.choice([0.0, np.pi / 3, np.pi / 2, 2.0], n)
    ang += rng.normal(0, 1, n) * (rng.random(n) < 0.5)
    nx, ny = np.cos(ang), np.sin(ang)
    js = np.arange(0, 30, 0.5)  # half steps: positions on exact halves
    got = walls._ray_sample(img, x, y, nx, ny, js, outside_zero=outside_zero)
    px = (x.astype(np.float32)[:, None] - js.astype(np.float32) * nx.astype(np.float32)[:, None])
    py = (y.astype(np.float32)[:, None] - js.astype(np.float32) * ny.astype(np.float32)[:, None])
    xi, yi = np.rint(px), np.rint(py)
    ref = img[np.clip(yi, 0, h - 1).astype(int), np.clip(xi, 0, w - 1).astype(int)]
    if outside_zero:
        ref = np.where((px >= 0) & (px <= w - 1) & (py >= 0) & (py <= h - 1), ref, 0)
    assert np.mean(px == np.floor(px) + 0.5) > 0.01  # the halves are there
    assert got.dtype == img.dtype and np.array_equal(got, ref)


#: a rendered 60 deg bend with a 30 mm exit, for the tests that alter what the stage reads of it
_SIXTY_DEG_BEND = dict(a_mm=35, delta_mm=120, theta_deg=60, turn="left", mm_per_px=0.3,
                       seed=21, size_px=640, exit_mm=30)


def _fits_of_a_60_deg_bend(monkeypatch):
    """The estimate of a rendered 60 deg bend with a 30 mm exit, the two walls' fits and the
    other arguments the stage passed to ``_combine``, and ``_combine`` itself (to call again
    with altered fits)."""
    import coast_vision.walls as walls

    img, t = carm.render(**_SIXTY_DEG_BEND)
    seen = {}
    orig = walls._combine

    def spy(fits, **kw):
        seen["fits"], seen["kw"] = list(fits), kw
        return orig(fits, **kw)

    monkeypatch.setattr(walls, "_combine", spy)
    est = extract_path(img, mm_per_px=0.3, start_px=t["start_px"])
    return est, seen["fits"], seen["kw"], orig


def test_an_exit_straight_that_does_not_continue_its_arc_is_not_used(monkeypatch):
    """A wall's 'exit straight' that turns through a very different angle than its own arc
    ends at (a few points of another structure beyond the bend, as on IM6 with a larger ROI,
    where it gave theta 5 deg for arcs that end at 105 deg) is dropped: theta comes from the
    arcs' ends, and it no longer decides the other wall's theta unchecked."""
    import dataclasses

    from coast_vision.fitting import LineFit

    good, fits, kw, orig = _fits_of_a_60_deg_bend(monkeypatch)
    assert good.exit_seen and good.theta_deg == pytest.approx(60, abs=1.0)
    assert all(f.exit is not None for f in fits)
    # wall 0 keeps its arc but its exit points now run 8 deg off the entry direction, toward
    # the turn (an exit that turns 8 deg where the arc ends at 60); wall 1 has no exit
    f0 = fits[0]
    ux, uy = f0.line.direction_x, f0.line.direction_y
    to_c = (f0.circle.center_x - f0.line.point_x, f0.circle.center_y - f0.line.point_y)
    if to_c[0] * ux + to_c[1] * uy < 0:
        ux, uy = -ux, -uy  # along travel: toward the arc, as the stage orients it
    ca, sa = np.cos(np.radians(-8.0)), np.sin(np.radians(-8.0))  # image sense of a left turn
    u = (ca * ux - sa * uy, sa * ux + ca * uy)
    bogus = LineFit(fits[0].exit.point_x, fits[0].exit.point_y, u[0], u[1], 0.2, 12)
    p0 = np.array([fits[0].exit.point_x, fits[0].exit.point_y])
    pts = p0 + np.outer(np.linspace(-6, 6, 12), u)
    tampered = [dataclasses.replace(fits[0], exit=bogus, exit_pts=pts),
                dataclasses.replace(fits[1], exit=None, exit_pts=np.zeros((0, 2)))]
    e = orig(tampered, **kw)
    assert not e.exit_seen
    assert e.theta_deg == pytest.approx(60, abs=2.0)
    assert {w.n_exit_points for w in e.walls} == {0}


def test_a_bend_whose_walls_fade_out_is_an_error_not_a_short_theta(monkeypatch):
    """Without an exit straight theta is read at the arcs' last wall points. When the vessel
    runs on along the circle past them (as when the walls of the rest of a bend are too faint
    for Canny: path_stress found theta 10.8 for 30.2 deg that way), the stage says so. Here
    both walls' arcs are cut at half the bend, with no wall point past the cut."""
    import dataclasses

    _, fits, kw, orig = _fits_of_a_60_deg_bend(monkeypatch)
    cut = [dataclasses.replace(f, exit=None, exit_pts=np.zeros((0, 2)),
                               arc_end_angle=0.5 * f.arc_end_angle, beyond_px=0.0)
           for f in fits]
    with pytest.raises(NoVesselFound, match="runs on for .* past the last wall edges"):
        orig(cut, **kw)
    # the same walls with their exits: the bend's end is seen, theta as rendered
    assert orig(fits, **kw).theta_deg == pytest.approx(60, abs=1.0)
    # cut as before but with wall points far past the cut (the edges go on, off the circle):
    # the end of the arc is where they leave it, which the stage reads as the end of the bend
    kept = [dataclasses.replace(f, beyond_px=200.0) for f in cut]
    assert orig(kept, **kw).theta_deg == pytest.approx(30, abs=1.5)


def test_a_short_exit_where_the_walls_stop_mid_bend_is_an_error(monkeypatch):
    """A wall whose edges stop part way round a bend ends in a few points that fit a line as
    well as the arc: read as a short exit straight, they gave theta at the cut (path_stress:
    27.1 deg for 35.9, thin walls that broke up). When the vessel runs on along the circle past
    the wall points, and not along that line, the stage says so. Here both arcs are cut at a
    third of the 60 deg bend and one wall gets a 12-point exit on the tangent at the cut."""
    import dataclasses

    from coast_vision.fitting import LineFit

    _, fits, kw, orig = _fits_of_a_60_deg_bend(monkeypatch)
    cut = [dataclasses.replace(f, exit=None, exit_pts=np.zeros((0, 2)),
                               arc_end_angle=f.arc_end_angle / 3.0, beyond_px=0.0)
           for f in fits]
    f0 = cut[0]
    cx, cy = f0.circle.center_x, f0.circle.center_y
    ux, uy = f0.line.direction_x, f0.line.direction_y
    if (cx - f0.line.point_x) * ux + (cy - f0.line.point_y) * uy < 0:
        ux, uy = -ux, -uy
    t1 = np.array([f0.line.point_x, f0.line.point_y])
    t1 = t1 + ((cx - t1[0]) * ux + (cy - t1[1]) * uy) * np.array([ux, uy])  # tangent point
    phi = f0.arc_end_angle  # signed, image sense
    rot = np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
    end = np.array([cx, cy]) + rot @ (t1 - np.array([cx, cy]))  # the wall's point at the cut
    u = rot @ np.array([ux, uy])  # the tangent there, along travel
    pts = end + np.outer(np.linspace(0.0, 10.0, 12), u)
    short = LineFit(float(pts[:, 0].mean()), float(pts[:, 1].mean()), float(u[0]), float(u[1]),
                    0.2, 12)
    tampered = [dataclasses.replace(f0, exit=short, exit_pts=pts, beyond_px=10.0), cut[1]]
    with pytest.raises(NoVesselFound, match="runs on along the same circle"):
        orig(tampered, **kw)
    # the uncut walls with their real exits read the bend as rendered
    assert orig(fits, **kw).theta_deg == pytest.approx(60, abs=1.0)


@pytest.mark.parametrize("delta_mm, theta_deg, cut_deg", [(150.0, 90.0, 60.1),
                                                          (200.0, 70.0, 45.0),
                                                          (120.0, 80.0, 72.9)])
def test_a_bend_that_runs_out_of_the_field_of_view_says_theta_is_a_lower_bound(
        delta_mm, theta_deg, cut_deg):
    """A bend that leaves the image intensifier's circle before its exit straight: the wall
    points in view end where the field does, and theta read there is only a lower bound (60.1
    +- 2.0 deg for 90, 45.0 +- 1.7 for 70, with nothing said). The reading says so; delta and
    a are read as usual."""
    img, t = carm.render(a_mm=40, delta_mm=delta_mm, theta_deg=theta_deg, turn="right",
                         mm_per_px=0.35, size_px=640, seed=4, heading_deg=-90.0,
                         start_px=(320, 600), require_in_view_mm=0)
    e = extract_path(img, mm_per_px=0.35, start_px=t["start_px"])
    assert e.bend_cut and not e.exit_seen and e.to_dict()["bend_cut"] is True
    assert e.theta_deg == pytest.approx(cut_deg, abs=1.0) and e.theta_deg < theta_deg
    assert e.delta_mm == pytest.approx(delta_mm, rel=0.01)
    assert e.a_mm == pytest.approx(40, abs=1.0) and e.turn == "right"
    assert extract_path(img, mm_per_px=0.35).bend_cut  # without the start point too
    # the same bend drawn at 0.5 mm/px, where it fits in the field, reads as rendered
    img, t = carm.render(a_mm=40, delta_mm=delta_mm, theta_deg=theta_deg, turn="right",
                         mm_per_px=0.5, size_px=640, seed=4, heading_deg=-90.0)
    e = extract_path(img, mm_per_px=0.5, start_px=t["start_px"])
    assert not e.bend_cut and e.exit_seen
    assert e.theta_deg == pytest.approx(theta_deg, abs=0.5)


@pytest.mark.parametrize("roi", [(200, 60, 640, 420), (0, 0, 640, 380)])
def test_a_bend_cut_by_the_roi_says_theta_is_a_lower_bound(roi):
    """The seed path with an ROI that cuts its bend (and its entry straight) read theta 34.1
    +- 2.1 deg for 40.45 with nothing said (the walls from the exit side, the bend running off
    the ROI's lower edge); an ROI that ends past the bend's exit reads the bend as before."""
    img, t = _load("seed_path")
    e = extract_path(img, mm_per_px=t["mm_per_px"], roi=roi)
    assert e.bend_cut and e.theta_deg < t["theta_deg"] - 5
    assert e.delta_mm == pytest.approx(t["delta_mm"], rel=0.01)
    e = extract_path(img, mm_per_px=t["mm_per_px"], roi=(0, 0, 450, 640))
    assert e.exit_seen and not e.bend_cut
    assert e.theta_deg == pytest.approx(t["theta_deg"], abs=0.5)


def test_short_exits_at_the_view_edge_say_theta_is_a_lower_bound():
    """A bend that runs off the field of view, whose last edges before the edge were read as
    short exit straights (12 and 10 points, fewer than a straight needs): theta 58.3 deg for
    83.3, which the exits' directions gave with nothing said. Exits that run into the view's
    edge prove no end of the bend: the reading says theta is a lower bound, and reads those
    edges as the bend's last points (no exit seen; 59.0 deg). (A seeded scan of such frames;
    the draw to the last digit, rounded it reads no exit.)"""
    d = 4.963912052650761
    img, t = carm.render(a_mm=30, delta_mm=197.7100887469714, theta_deg=83.29814844379473,
                         turn="right", mm_per_px=0.3954888119824199, size_px=640, seed=5,
                         heading_deg=-90.0, start_px=(266.453888970889, 600),
                         require_in_view_mm=0, vessel_diameter_mm=d, wall_mm=0.3 * d)
    e = extract_path(img, mm_per_px=0.3954888119824199, start_px=t["start_px"])
    assert not e.exit_seen and max(w.n_exit_points for w in e.walls) == 0
    assert e.bend_cut and e.theta_deg < t["theta_deg"] - 10
    assert e.delta_mm == pytest.approx(t["delta_mm"], rel=0.01)


_SLANTED_RIM_FRAMES = [  # path_stress "small field": seed 7 #121 (start given), #39, seed 11 #89
    (True, dict(a_mm=55.17868279769176, delta_mm=84.11792983397832, theta_deg=72.19215169377453,
         turn="right", mm_per_px=0.3087482553261829, seed=5121, size_px=640,
         heading_deg=99.37507157242328, exit_mm=37.950387444595265, photons=1500.0,
         branch=False, guidewire=False, table_edge=True, inverted=True, text=False,
         vessel_diameter_mm=7.666620232766235, require_in_view_mm=0.0,
         wall_mm=1.3780487752798718, fov_radius_frac=0.6239748873743871)),
    (False, dict(a_mm=48.09623512175426, delta_mm=65.45883084800145, theta_deg=77.05251084454827,
         turn="right", mm_per_px=0.17939750280441083, seed=5039, size_px=1024,
         heading_deg=-167.3216544357973, exit_mm=31.001570911946875, photons=1500.0,
         branch=False, guidewire=True, table_edge=True, inverted=False, text=True,
         vessel_diameter_mm=7.753562878564816, require_in_view_mm=0.0,
         wall_mm=1.4433558191811728, fov_radius_frac=0.6091486121478177)),
    (False, dict(a_mm=59.51830642507707, delta_mm=94.9054176792407, theta_deg=84.4599589653398,
         turn="right", mm_per_px=0.3042049549542221, seed=5089, size_px=640,
         heading_deg=-84.27810007910169, exit_mm=21.51471983836937, photons=600.0,
         branch=False, guidewire=False, table_edge=True, inverted=True, text=True,
         vessel_diameter_mm=7.2758105057124105, require_in_view_mm=0.0,
         wall_mm=0.7493223912303926, fov_radius_frac=0.7888984649232768)),
]


@pytest.mark.parametrize("with_start, kw", _SLANTED_RIM_FRAMES)
def test_a_bend_that_leaves_the_field_at_a_slant_says_theta_is_a_lower_bound(with_start, kw):
    """A bend that runs out of a small field before its exit straight, crossing the field's rim
    at a slant: its outer wall's circle leaves the view 20-41 px past that wall's last edges,
    the inner wall's runs on in view for 60-102 px, 6-11 px more than a wall's edges were
    allowed to stop short of the view's edge, so the bend was taken to end in view, and theta
    was read 4.7-16 deg short as the whole turn. The inner wall's arc ends 25-47 px from the
    field's edge (in a straight line): its edges faded in the field's dim rim, as the outer
    wall's did, and the reading says theta is a lower bound."""
    img, t = carm.render(**kw)
    start = t["start_px"] if with_start else None
    e = extract_path(img, mm_per_px=kw["mm_per_px"], start_px=start)
    assert e.bend_cut and not e.exit_seen
    assert t["theta_deg"] - 20 < e.theta_deg < t["theta_deg"] - 3
    assert e.delta_mm == pytest.approx(kw["delta_mm"], rel=0.01)
    if start is not None:
        assert e.a_mm == pytest.approx(kw["a_mm"], abs=1.0)


def test_an_exit_that_lies_on_the_bends_circle_at_the_view_edge_says_theta_is_a_lower_bound():
    """A bend cut by a small field (T2 lies 25 px outside it), whose last 22 edge points on
    one wall, before the field's edge, were read as an exit straight: 0.16 px from their line,
    0.14 px from their wall's circle, so a line and the bend fit them alike. Theta from that
    "exit" read 28.1 deg for 37.1 with nothing said. An exit that lies on the circle as closely
    as on its line and runs into the view's edge proves no end of the bend: the reading says
    theta is a lower bound; delta and a are read as before. (A path_stress "small field"
    frame, seed 11, #147, to the last digit.)"""
    kw = dict(a_mm=58.099376232239514, delta_mm=64.02596259365852,
              theta_deg=37.05476986268229, turn="right", mm_per_px=0.16921252576852067,
              seed=5147, size_px=640, heading_deg=162.32192634398177,
              exit_mm=31.13513605786665, photons=4000.0, branch=True, guidewire=False,
              table_edge=False, inverted=False, text=True, vessel_diameter_mm=5.747084559333677,
              require_in_view_mm=0.0, wall_mm=0.6048740043248789,
              fov_radius_frac=0.543468350462141)
    img, t = carm.render(**kw)
    assert math.dist(t["tangent_px"][1], t["fov_center_px"]) > t["fov_radius_px"] + 20
    e = extract_path(img, mm_per_px=kw["mm_per_px"], start_px=t["start_px"])
    assert e.exit_seen and e.bend_cut
    assert t["theta_deg"] - 15 < e.theta_deg < t["theta_deg"] - 5
    assert e.delta_mm == pytest.approx(kw["delta_mm"], rel=0.01)
    assert e.a_mm == pytest.approx(kw["a_mm"], abs=1.0)


@pytest.mark.parametrize("turn_deg", [0.0, 6.0, -8.0])
def test_exit_course_is_the_angle_of_the_vessels_centre_from_the_exit_read(turn_deg):
    """_exit_course on a drawn band 30 px wide that leaves T2 turned by ``turn_deg`` from the
    exit read (toward the bend's turn for positive; image-sense rotation sgn = 1), ending in
    view 250 px on: the centres' course is that angle, over the rows from 20 px on where the
    exit line is still in the band (to 15 / sin(turn) px) and the band has not ended; no band
    at all gives None."""
    from coast_vision.walls import _exit_course

    h = w = 400
    t2, sgn = np.array([60.0, 200.0]), 1.0
    u2 = np.array([1.0, 0.0])
    a = math.radians(turn_deg)  # turned toward the turn: rotated by sgn * a in image sense
    d = np.array([math.cos(sgn * a), math.sin(sgn * a)])
    yy, xx = np.mgrid[0:h, 0:w].astype(float)
    along = (xx - t2[0]) * d[0] + (yy - t2[1]) * d[1]
    across = -(xx - t2[0]) * d[1] + (yy - t2[1]) * d[0]
    opac = ((np.abs(across) <= 15) & (along >= -20) & (along <= 250)).astype(np.uint8) * 200
    valid = np.ones((h, w), np.uint8)
    crs = _exit_course(t2, u2, sgn, opac, valid, 100.0, 30.0, 20.0, 300.0)
    assert crs is not None
    ang, std, span = crs
    assert math.degrees(ang) == pytest.approx(turn_deg, abs=0.3)
    assert std < math.radians(0.5)
    reach = 250.0 if turn_deg == 0 else min(250.0, 15.0 / math.sin(abs(a)))
    assert span == pytest.approx(reach - 20.0, abs=8.0)  # (48 rows, 6 px apart)
    assert _exit_course(t2, u2, sgn, np.zeros_like(opac), valid, 100.0, 30.0, 20.0,
                        300.0) is None


def test_exit_course_stops_a_rim_before_the_view_edge():
    """The same band (straight on, 30 px wide) running at a slant into the view's edge (x + y
    = 460): the rows stop at the first whose run, widened by ``rim_px`` each side, leaves the
    view (s = 184 - rim_px px from T2), and rows up to there give the course."""
    from coast_vision.walls import _exit_course

    h = w = 400
    t2, u2 = np.array([60.0, 200.0]), np.array([1.0, 0.0])
    yy, xx = np.mgrid[0:h, 0:w]
    opac = ((np.abs(yy - 200) <= 15) & (xx >= 40) & (xx <= 310)).astype(np.uint8) * 200
    valid = (xx + yy < 460).astype(np.uint8)
    opac *= valid
    for rim in (0.0, 20.0):
        ang, _, span = _exit_course(t2, u2, 1.0, opac, valid, 100.0, 30.0, 20.0, 300.0,
                                    rim_px=rim)
        assert span == pytest.approx(184.0 - rim - 20.0, abs=8.0)
        assert abs(math.degrees(ang)) < 0.3


def test_an_exit_read_a_few_degrees_off_the_vessels_course_is_refused():
    """A wide vessel (73 px between its outer walls) scaled up 2x, whose exit's wall edges
    were not found at blur 2 px: one wall's last 40 edges of the bend were read as its exit,
    theta 38.9 deg for 44.6 with nothing said (a line 6 deg off stays on so wide a vessel up
    to its rounded end, so the run-on tests passed). The vessel's centre past T2 runs 5.7 deg
    further turned than that exit: the reading is refused, and with the default tries (3 px)
    the whole bend reads. (A path_stress "scaled up" frame, seed 7, #46.)"""
    img, t = carm.render(a_mm=57.17591198093488, delta_mm=181.46297412000368,
                         theta_deg=44.62480962233684, turn="left",
                         mm_per_px=0.3751465120589713, seed=5046, size_px=640,
                         heading_deg=159.43192321433418, exit_mm=26.945678237056832,
                         photons=4000.0, branch=False, guidewire=False, table_edge=True,
                         inverted=False, text=True, vessel_diameter_mm=15.030260524104921,
                         require_in_view_mm=10.0, wall_mm=1.0131720741409176)
    img = cv2.resize(img, None, fx=2, fy=2, interpolation=cv2.INTER_CUBIC)
    mm, start = t["mm_per_px"] / 2, [2 * v + 0.5 for v in t["start_px"]]
    only = WallSettings(blur_sigma_px=2.0, soft_edge_blur_px=(), coarser_levels=0)
    with pytest.raises(NoVesselFound, match="centre runs on past the bend 6 deg further turned"):
        extract_path(img, mm_per_px=mm, start_px=start, settings=only)
    e = extract_path(img, mm_per_px=mm, start_px=start)
    assert e.exit_seen and not e.bend_cut
    assert e.theta_deg == pytest.approx(t["theta_deg"], abs=0.5)
    assert e.delta_mm == pytest.approx(t["delta_mm"], rel=0.01)


def test_edge_distance_is_the_distance_to_the_nearest_point_out_of_view():
    """_edge_distance: to the nearest 0 of the mask or the array's edge, inf beyond ``within``
    (a disc of radius 100 about (150, 120) in a 300 x 260 array)."""
    from coast_vision.walls import _edge_distance

    yy, xx = np.mgrid[0:260, 0:300]
    valid = ((xx - 150) ** 2 + (yy - 120) ** 2 <= 100 ** 2).astype(np.uint8)
    assert _edge_distance(valid, 150.0, 60.0, 80.0) == pytest.approx(40.0, abs=1.0)
    assert _edge_distance(valid, 150.0 + 30 * 0.6, 120.0 + 30 * 0.8, 80.0) \
        == pytest.approx(70.0, abs=1.0)
    assert _edge_distance(valid, 150.0, 120.0, 80.0) == math.inf  # 100 px from the rim
    assert _edge_distance(valid, 400.0, 120.0, 80.0) == 0.0  # outside the array
    full = np.ones((260, 300), np.uint8)
    assert _edge_distance(full, 295.0, 120.0, 10.0) == pytest.approx(4.0)  # the array's edge


def test_a_straight_that_lies_on_the_bends_circle_is_a_stretch_of_the_bend():
    """A small field that cuts the entry straight off: the first stretch of the bend in view
    was taken for the straight, and with the start point given a read 72.9 mm for 37.4 (36
    stated stds), theta 16.1 for 37.0 (flagged as cut, but a was not). Points that lie on their
    wall's circle as closely as on their line are not a straight: the stage says so. (A
    path_stress "small field" frame, seed 11, #130, to the last digit.)"""
    img, t = carm.render(a_mm=37.39101421423163, delta_mm=224.651971233326,
                         theta_deg=36.968624263571144, turn="left",
                         mm_per_px=0.24998782946170295, seed=5130, size_px=640,
                         heading_deg=24.032291601908014, exit_mm=28.747591431147278,
                         photons=600.0, branch=True, guidewire=True, text=True,
                         vessel_diameter_mm=11.432190693150233, require_in_view_mm=0.0,
                         wall_mm=1.7265270299530084, fov_radius_frac=0.5664983776109892)
    with pytest.raises(NoVesselFound, match="it is a stretch of the bend"):  # (either test)
        extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"])


def test_a_straight_is_told_by_leaving_the_circle_as_a_tangent_does():
    """_leaves_as_tangent, over 200 seeds of 0.1 px edge noise: 30 and 60 px of a tangent
    straight depart from a 700 px circle as sqrt(R^2 + t^2) - R does and are taken; 60 px of
    the bend itself, 0.1 px off its circle as edges by a field's rim are, are refused (of 30 px
    of it, 30 in 200 are taken: the test's reach); a stretch too short to tell (20 px on a
    3,000 px radius: 0.07 px of departure) is hardly ever refused, whichever it is."""
    from coast_vision.fitting import LineFit, fit_line
    from coast_vision.walls import _Circle, _leaves_as_tangent

    def points(kind, length, R, rng):
        t = np.arange(0.0, length, 0.8)
        c = np.array([300.0, 200.0 + R])  # T1 at (300, 200); the straight runs along -x
        if kind == "straight":
            q = np.column_stack([300.0 - t, np.full_like(t, 200.0)])
        else:  # the same length of the bend, just before T1, 0.1 px outside its circle
            q = c + (R + 0.1) * np.column_stack([np.sin(-t / R), -np.cos(-t / R)])
        q = q + rng.normal(0, 0.1, q.shape)
        return q, _Circle(c[0], c[1], R, 0.1, 100)

    def taken(kind, length, R):
        rng = np.random.default_rng(11)
        n = 0
        for _ in range(200):
            q, circ = points(kind, length, R, rng)
            n += _leaves_as_tangent(q, fit_line(q), circ)
        return n

    assert taken("straight", 30.0, 700.0) >= 198
    assert taken("straight", 60.0, 700.0) == 200
    assert taken("bend", 60.0, 700.0) == 0
    assert taken("straight", 20.0, 3000.0) == 200
    assert taken("bend", 20.0, 3000.0) >= 195  # (too short to tell: other tests decide)
    two = np.array([[300.0, 200.0], [290.0, 200.0]])
    circ = _Circle(300.0, 900.0, 700.0, 0.1, 100)
    assert _leaves_as_tangent(two, LineFit(295.0, 200.0, -1.0, 0.0, 0.0, 2), circ)


def test_a_stretch_of_the_bend_by_the_fields_rim_is_no_straight():
    """A small field that cuts the entry straight off, where the bend's first 22-27 px by the
    rim sit 0.15 px from its circle and 0.10 from their line: they passed the rms test above,
    and with the start given a read 69.7 mm for 46.6 (53 stated stds; theta flagged as cut,
    a not). They do not leave the circle as a tangent would: the stage says so. (A
    path_stress "small field" frame, seed 7, #142, to the last digit.)"""
    img, t = carm.render(a_mm=46.5927289892423, delta_mm=235.36057289766745,
                         theta_deg=72.37217644940912, turn="left",
                         mm_per_px=0.3285053655856667, seed=5142, size_px=1024,
                         heading_deg=-149.7821557017901, exit_mm=35.456039861471226,
                         photons=600.0, branch=False, guidewire=True, table_edge=True,
                         inverted=False, text=True, vessel_diameter_mm=12.980581203008342,
                         require_in_view_mm=0.0, wall_mm=1.011082871861345,
                         fov_radius_frac=0.7326175067743683)
    with pytest.raises(NoVesselFound, match="it is a stretch of the bend"):
        extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"])
    # it is this test that refuses it (the message may be the rms test's, of a later try)
    import coast_vision.walls as W

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(W, "_leaves_as_tangent", lambda *a: True)
        e = extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"])
    assert e.a_mm == pytest.approx(69.7, abs=0.5)  # (46.6 true)


def test_a_vessel_that_ends_where_its_bend_does_reads_theta_at_the_arcs_end():
    """No exit straight (2 mm of it, too short to fit), but the vessel's rounded end is in
    view: the view does not cut the bend, and theta comes from the arcs' last wall points as
    before."""
    img, t = carm.render(a_mm=40, delta_mm=120, theta_deg=60, turn="left", mm_per_px=0.35,
                         size_px=640, seed=2, heading_deg=-90.0, exit_mm=2.0)
    e = extract_path(img, mm_per_px=0.35, start_px=t["start_px"])
    assert not e.exit_seen and not e.bend_cut
    assert e.theta_deg == pytest.approx(60, abs=3 * e.theta_std_deg + 1.0)


def test_thin_walls_that_break_up_mid_bend_give_no_short_theta():
    """The path_stress frame that found the case above (seeded render, thin 1.2 mm walls, a
    table edge): the stage either reads the bend as rendered or says it cannot."""
    # the draw to the last digit: rounded, the walls break up elsewhere and the check for
    # bends without an exit straight (the test above the previous one) catches it instead
    img, t = carm.render(a_mm=59.72831039220411, delta_mm=114.90721429056072,
                         theta_deg=35.94625636243861, turn="right", mm_per_px=0.2882298973676424,
                         seed=5107, size_px=512, heading_deg=-139.8369085826731,
                         exit_mm=34.255642879819256, photons=1500.0, table_edge=True,
                         text=False, vessel_diameter_mm=7.037087201493221,
                         wall_mm=1.2189161975349316, require_in_view_mm=10.0)
    try:
        e = extract_path(img, mm_per_px=t["mm_per_px"])
    except NoVesselFound as exc:
        assert "runs on" in str(exc)  # past the wall edges, whichever check saw it
    else:
        assert e.theta_deg == pytest.approx(t["theta_deg"], abs=1.5)


@pytest.mark.parametrize("into_arc_deg", [5.0, 8.0])
def test_an_entry_heading_on_the_arc_is_moved_back_to_the_straight(monkeypatch, into_arc_deg):
    """The entry heading comes from the densest headings near the end of the wall's range; on
    a gentle bend behind a short straight that can be a tangent of the arc a few degrees in
    (path_stress: a = 48 mm for 27, theta 4.4 deg low). The wall's points before the fitted
    straight then turn back from it, and the wall is split again from their heading. Here the
    entry heading of a rendered 60 deg bend is moved 5 and 8 deg into the arc."""
    import coast_vision.walls as walls

    img, t = carm.render(**_SIXTY_DEG_BEND)
    calls = []
    orig = walls._split_wall

    def spy(p, psi, peaks, entry, s, **kw):
        calls.append((p, psi, list(peaks), entry, s, kw))
        return orig(p, psi, peaks, entry, s, **kw)

    monkeypatch.setattr(walls, "_split_wall", spy)
    extract_path(img, mm_per_px=0.3, start_px=t["start_px"])
    p, psi, peaks, entry, s, kw = calls[0]
    # the arc's headings lie on one side of the entry heading: the sense of the turn
    sense = np.sign(np.median(walls._angdiff(psi, peaks[entry])))
    moved = list(peaks)
    moved[entry] = (peaks[entry] + sense * into_arc_deg) % 360.0

    def heading_error(w):
        h = np.degrees(np.arctan2(w.line.direction_y, w.line.direction_x))
        return abs(walls._angdiff(walls._angdiff(h, t["heading_deg"]) + 90.0, 0.0) % 180.0
                   - 90.0)

    once = orig(p, psi, moved, entry, s, _retries=0, **kw)  # the split without the check
    assert heading_error(once) > 4.0
    again = orig(p, psi, moved, entry, s, **kw)
    assert heading_error(again) < 0.2
    assert again.line_pts.shape[0] > 2 * once.line_pts.shape[0]


def test_a_short_straight_before_a_gentle_bend_gives_its_a():
    """The path_stress frame (seeded render, 'beyond' set): 27 mm of straight, about half of it
    in view, before a 258 mm bend; the stage read a = 48 mm and theta 4.4 deg low."""
    img, t = carm.render(a_mm=27.244899036949867, delta_mm=258.3017282812861,
                         theta_deg=53.31162130867077, turn="right", mm_per_px=0.4577705252561465,
                         seed=5031, size_px=640, heading_deg=1.85822533310224,
                         exit_mm=44.474687130179696, photons=800.0, guidewire=True,
                         table_edge=True, text=True, vessel_diameter_mm=7.6104630791644405,
                         wall_mm=1.9383415525374255, require_in_view_mm=10.0)
    e = extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"])
    assert e.a_mm == pytest.approx(t["a_mm"], abs=2.5)
    assert e.theta_deg == pytest.approx(t["theta_deg"], abs=1.0)
    assert e.delta_mm == pytest.approx(t["delta_mm"], rel=0.01)


def test_a_std_covers_short_straights_before_gentle_bends():
    """a is measured to T1, the foot of the arc's centre on the straight: the line's direction
    error moves it by the radius times that error, which on a short straight before a gentle
    bend is most of a's error (one of these frames was off by 5.8 of its stated standard
    errors before that term was added)."""
    rng = np.random.default_rng(3)
    z = []
    for k in range(60):
        kw = dict(a_mm=float(rng.uniform(12, 20)), delta_mm=float(rng.uniform(250, 450)),
                  theta_deg=float(rng.uniform(25, 45)), turn=["left", "right"][k % 2],
                  mm_per_px=float(rng.uniform(0.3, 0.45)), seed=700 + k, size_px=1024,
                  heading_deg=float(rng.uniform(-180, 180)), exit_mm=30.0)
        if k < 45:  # the draws above keep the stream; the last 15 frames are rendered
            continue
        try:
            img, t = carm.render(**kw)
        except ValueError:  # the draw does not fit the view
            continue
        try:
            e = extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"])
        except NoVesselFound:  # said it could not: no stated error to check
            continue
        z.append(abs(e.a_mm - t["a_mm"]) / e.a_std_mm)
    assert len(z) >= 12
    assert max(z) < 3.0, np.round(z, 2)
    assert np.median(z) > 0.2  # and not by stating huge errors


_MANY_POINT_FRAMES = [  # path_stress draws (issue ranges, seed 11: #16, #110, #66), exactly
    dict(a_mm=38.460934032733434, delta_mm=134.3224713209173, theta_deg=38.099130861937226,
         turn="left", mm_per_px=0.2134588015922786, seed=5016, size_px=1024,
         heading_deg=-66.958481843477, exit_mm=37.36683290497894, photons=4000.0,
         table_edge=True, text=False, vessel_diameter_mm=10.816146397176013,
         require_in_view_mm=10.0, wall_mm=1.5632848693548267),
    dict(a_mm=29.16546345709793, delta_mm=251.98241620766177, theta_deg=40.06782751545174,
         turn="left", mm_per_px=0.3297994556795991, seed=5110, size_px=1024,
         heading_deg=-74.80088974142903, exit_mm=32.84361365093624, photons=1500.0,
         guidewire=True, text=True, vessel_diameter_mm=14.565467527066541,
         require_in_view_mm=10.0, wall_mm=1.5351841950935854),
    dict(a_mm=49.635031947666924, delta_mm=81.10348695140506, theta_deg=45.847120242559434,
         turn="left", mm_per_px=0.3136009557764534, seed=5066, size_px=512,
         heading_deg=97.13007141100331, exit_mm=24.384992314278012, photons=4000.0,
         branch=True, guidewire=True, text=False, vessel_diameter_mm=7.078454651028446,
         require_in_view_mm=10.0, wall_mm=0.68582945907366),
]


@pytest.mark.parametrize("kw", _MANY_POINT_FRAMES)
def test_delta_std_keeps_a_floor_on_short_arcs_of_many_points(kw):
    """Walls of many points on 38-46 deg arcs: the fits alone claimed delta to 0.04-0.12 %,
    and the frames were off by 3.6-4.7 of that. The edge locator's bias, as a short arc
    magnifies it, is part of delta_std: within 3 standard errors, still well under the 1 %
    the stage is held to."""
    img, t = carm.render(**kw)
    e = extract_path(img, mm_per_px=t["mm_per_px"])
    assert abs(e.delta_mm - t["delta_mm"]) < 3.0 * e.delta_std_mm
    assert e.delta_std_mm < 0.005 * e.delta_mm


def test_a_soft_edge_of_a_thin_walled_vessel_is_an_outer_wall():
    """An 8 mm vessel with a 1 mm wall at 0.2 mm/px: its projected edge falls over about 10 px
    and, on a slightly raised background, 3 px outward is still on the slope. Most of the
    straight's edge points failed the outer-wall test and the rest of the straight was read as
    part of the bend: a 14 mm long, theta 5.3 deg low, without an error. Outward background is
    also accepted at 1.5 probes."""
    from coast_vision.walls import WallSettings

    img, t = carm.render(a_mm=40, delta_mm=160.48519380234984, theta_deg=53.55255877790877,
                         turn="left", mm_per_px=0.2, seed=300, size_px=1024,
                         heading_deg=-73.79768059001299, vessel_diameter_mm=8, wall_mm=1.0)
    e = extract_path(img, mm_per_px=0.2, start_px=t["start_px"])
    _check(e, t, a_tol=1.0)
    assert e.theta_deg == pytest.approx(t["theta_deg"], abs=0.5)
    # the old test alone, for comparison: the straight is lost, and what is left of it lies on
    # the bend's circle, which the stage refuses as a straight (before 2026-12-15 #10 it read
    # a 14 mm off); the wider blur's reading then finds the straight
    old = WallSettings(soft_probe_factor=1.0, soft_edge_blur_px=(), faint_vessel_fraction=0.0)
    with pytest.raises(NoVesselFound, match="lies on the bend's circle as closely as on a line"):
        extract_path(img, mm_per_px=0.2, start_px=t["start_px"], settings=old)
    e = extract_path(img, mm_per_px=0.2, start_px=t["start_px"],
                     settings=WallSettings(soft_probe_factor=1.0))
    assert e.blur_sigma_px > 1.5
    _check(e, t, a_tol=1.0)


def test_the_soft_edge_probe_still_rejects_inner_walls(monkeypatch):
    """path_accuracy frame 11: a 2 mm wall (7 px) and a side branch at the bend. At 1.5
    probes (4.5 px) outward of the inner wall edges the wall is still opaque; at 2 probes
    (6 px) some see background past it, and those inner edges pull the arcs apart: the first
    split's arcs disagree (the second split, about each other's centres, then repairs it)."""
    import coast_vision.walls as walls
    from coast_vision.walls import WallSettings

    img, t = carm.render(a_mm=56.94120639133878, delta_mm=72.72706061208275,
                         theta_deg=38.62911906046048, turn="right", mm_per_px=0.28473360190554675,
                         seed=1011, size_px=1024, heading_deg=-20.608981569168662,
                         exit_mm=38.620346319623096, photons=4000.0, branch=True,
                         require_in_view_mm=20.0)
    outcomes = []
    orig = walls._combine

    def spy(fits, **kw):
        try:
            est = orig(fits, **kw)
        except NoVesselFound as exc:
            outcomes.append(str(exc))
            raise
        outcomes.append("ok")
        return est

    monkeypatch.setattr(walls, "_combine", spy)
    e = extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"])
    _check(e, t, a_tol=1.0)
    assert outcomes == ["ok"]
    outcomes.clear()
    extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"],
                 settings=WallSettings(soft_probe_factor=2.0))
    assert "arcs disagree" in outcomes[0]


def test_without_a_start_the_entry_is_the_straight_whose_vessel_enters_the_view():
    """The exit straight (40 mm, ending inside the view) is longer than what is seen of the
    entry (from the field's edge to T1, about 27 mm): the stage still enters where the vessel
    comes into the field of view, not at the vessel's end inside it."""
    img, t = carm.render(a_mm=20, delta_mm=80, theta_deg=45, turn="left", mm_per_px=0.3,
                         seed=6, size_px=640, heading_deg=0.0, start_px=(40.0, 380.0),
                         exit_mm=40.0)
    e = extract_path(img, mm_per_px=0.3)
    assert e.start_source == "fov_entry" and e.turn == "left"
    assert e.start_px[0] < t["start_px"][0]  # at the field's edge, before the true start
    # a runs from there: the true a plus the lead-in seen before the start point
    lead_in = (t["start_px"][0] - e.start_px[0]) * 0.3
    assert e.a_mm == pytest.approx(20 + lead_in, abs=1.0)
    assert e.delta_mm == pytest.approx(80, rel=0.015)
    assert e.theta_deg == pytest.approx(45, abs=1.0)


@pytest.mark.parametrize("exit_mm", [6.0, 10.0])
def test_a_short_exit_before_the_vessel_ends_gives_theta(exit_mm):
    """A vessel that ends 6-10 mm after its bend: the first points of its rounded end lie near
    the exit straight and used to tilt it (theta 1.8-2.8 deg low at 6 mm; at 10 mm the walls
    disagreed and most frames raised). The exit's last half width is left out of its fit."""
    errs = []
    for k in (1, 2, 4, 6):
        img, t = carm.render(a_mm=35, delta_mm=120, theta_deg=30 + 5 * k,
                             turn=["left", "right"][k % 2], mm_per_px=0.3, seed=100 + k,
                             size_px=640, heading_deg=-90 + 25 * k, exit_mm=exit_mm)
        e = extract_path(img, mm_per_px=0.3, start_px=t["start_px"])
        errs.append(e.theta_deg - t["theta_deg"])
        assert e.delta_mm == pytest.approx(120, rel=0.015)
    assert np.max(np.abs(errs)) < 1.0, errs


def _reads_right_or_raises(img, t, *, with_start=True, theta_tol=1.5, a_tol=None, match=None):
    """The stage on a rendered frame either says it cannot (NoVesselFound, its message matching
    ``match`` if given) or reads theta (and a, if ``a_tol``) as rendered."""
    try:
        e = extract_path(img, mm_per_px=t["mm_per_px"],
                         start_px=t["start_px"] if with_start else None)
    except NoVesselFound as exc:
        if match is not None:
            assert match in str(exc)
        return
    assert e.theta_deg == pytest.approx(t["theta_deg"], abs=theta_tol)
    if a_tol is not None:
        assert e.a_mm == pytest.approx(t["a_mm"], abs=a_tol)


def test_an_exit_read_off_the_vessel_s_own_direction_is_refused():
    """path_stress "begins in view", seed 17, #83: at 600 photons the exit straight's edges were
    not taken, and the last of the arc's points gave the exit heading: theta 44.7 deg for 55.3,
    at 15 of its stated errors. A line along that exit ran on the vessel for 71 % of its steps,
    so the test at T2 (run-on under 60 %) let it pass; a direction turned on from it runs on
    fully. The first reading now says so, and the wider blur reads the bend."""
    kw = dict(a_mm=30.05423935036857, delta_mm=55.185377077083736, theta_deg=55.253169433897064,
              turn="right", mm_per_px=0.3537959222422647, seed=5083, size_px=640,
              heading_deg=-80.57910014916108, exit_mm=32.649191528256665, photons=600.0,
              text=True, vessel_diameter_mm=7.825321558210778, require_in_view_mm=10.0,
              wall_mm=1.5636179192997581, lead_in_mm=19.467292389876146)
    img, t = carm.render(**kw)
    one_try = WallSettings(soft_edge_blur_px=(), faint_vessel_fraction=0.3)
    with pytest.raises(NoVesselFound, match=r"the vessel leaves the bend \d+ deg further turned"):
        extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"], settings=one_try)
    e = extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"])
    assert e.theta_deg == pytest.approx(t["theta_deg"], abs=1.5)
    assert e.delta_mm == pytest.approx(t["delta_mm"], rel=0.03)


def _chain(x0, y0, ux, uy, n, nx, ny):
    """n points of a straight chain from (x0, y0) along (ux, uy) with outward normal (nx, ny)."""
    s = np.arange(n, dtype=float)
    return (np.round(x0 + s * ux).astype(np.intp), np.round(y0 + s * uy).astype(np.intp),
            np.full(n, nx), np.full(n, ny))


def test_a_chain_continues_another_across_a_gap_along_the_wall():
    """A wall broken where its edge is weak: the next piece starts a short gap further along
    the wall, with the same outward normal. A piece turned 50 deg (a branch's wall), one
    beside the wall (10 px across it), one of the other wall (normal opposite) and one beyond
    the largest gap do not continue it."""
    from coast_vision.walls import _ChainEnds

    c50, s50 = np.cos(np.radians(50)), np.sin(np.radians(50))
    pieces = {
        1: _chain(0, 100, 1, 0, 100, 0, -1),        # the vessel's wall, x 0..99
        2: _chain(110, 100, 1, 0, 90, 0, -1),       # 11 px further along: continues 1
        3: _chain(110, 100, c50, -s50, 90, -s50, -c50),  # turned 50 deg
        4: _chain(110, 110, 1, 0, 90, 0, -1),       # 10 px across the wall
        5: _chain(110, 130, 1, 0, 90, 0, 1),        # the other wall's edge
        6: _chain(140, 100, 1, 0, 90, 0, -1),       # 41 px further along
    }
    xs, ys, nx, ny = (np.concatenate([p[k] for p in pieces.values()]) for k in range(4))
    lbl = np.concatenate([np.full(p[0].size, k) for k, p in pieces.items()])
    ends = _ChainEnds(xs, ys, lbl, nx, ny)
    assert ends.continues(2, {1}, 22.0)
    assert not ends.continues(3, {1}, 22.0)
    assert not ends.continues(4, {1}, 22.0)
    assert not ends.continues(5, {1}, 22.0)
    assert not ends.continues(6, {1}, 22.0)
    assert ends.continues(6, {1}, 45.0)
    # either end, either order: the vessel's chain continues the piece too
    assert ends.continues(1, {2}, 22.0)


def test_a_wall_broken_into_facing_pieces_is_one_vessel():
    """The path_stress frame (seeded render, 'issue ranges'): the edges of the straight and of
    the bend's first third break where the guidewire and the noise weaken them; those pieces
    face each other but not the vessel's chains, and the stage said the bend ran on past its
    walls. They continue the vessel's chains along each wall, so they are its walls."""
    img, t = carm.render(a_mm=24.1264434914925, delta_mm=158.25054219097237,
                         theta_deg=51.216332478345734, turn="left",
                         mm_per_px=0.32823378862006464, seed=5098, size_px=640,
                         heading_deg=163.00731142082367, exit_mm=26.79238885105038,
                         photons=1500.0, guidewire=True, text=True,
                         vessel_diameter_mm=9.353892963380394, wall_mm=1.446878530860752,
                         require_in_view_mm=10.0)
    e = extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"])
    assert e.delta_mm == pytest.approx(t["delta_mm"], rel=0.01)
    assert e.theta_deg == pytest.approx(t["theta_deg"], abs=0.5)
    assert e.a_mm == pytest.approx(t["a_mm"], abs=1.0)


def test_a_side_branch_is_not_joined_to_the_vessel_by_continuation():
    """The path_stress frame (seeded render, 'thin walls'): a 4.8 mm vessel whose walls break
    into pieces, with a side branch that outvotes each piece. Pieces continuing the branch's
    chain are the vessel's, twice as wide as the branch: joining them read theta 28 deg
    low, so a pair joins by continuation only at the vessel's width. The stage reads the bend
    or says it cannot."""
    img, t = carm.render(a_mm=34.08264399634451, delta_mm=65.60951767547395,
                         theta_deg=42.0647197346357, turn="left",
                         mm_per_px=0.18952682262538195, seed=5004, size_px=1024,
                         heading_deg=148.5499804931141, exit_mm=22.313207474395128,
                         photons=1500.0, branch=True, text=False,
                         vessel_diameter_mm=4.801008959747863, wall_mm=1.1225605697123557,
                         require_in_view_mm=10.0)
    _reads_right_or_raises(img, t, with_start=False)


def test_a_branch_end_facing_itself_does_not_outvote_a_broken_wide_vessel():
    """The path_stress frame (seeded render, 'issue ranges', seed 7): a 14.6 mm vessel (77 px)
    with thin walls in an inverted display, whose walls Canny broke into a dozen pieces, and a
    side branch whose rounded end is one chain facing itself. That chain had the most votes
    of any pair; grown from it the vessel was the branch (37 px wide) and the stage said "no
    curved part". Grown from the next, wider pairs it has nearly twice the votes, and the stage
    reads the bend."""
    img, t = carm.render(a_mm=37.1513366313423, delta_mm=86.75690695235326,
                         theta_deg=45.018540219069905, turn="right",
                         mm_per_px=0.19072480080167123, seed=5135, size_px=1024,
                         heading_deg=71.79609963737101, exit_mm=39.67559570303857,
                         photons=1500.0, branch=True, inverted=True, text=True,
                         vessel_diameter_mm=14.60828532586816, wall_mm=0.8510915571900675,
                         require_in_view_mm=10.0)
    e = extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"])
    _check(e, t, theta_tol=2.0)
    assert e.width_mm == pytest.approx(t["vessel_diameter_mm"], rel=0.15)


def test_a_gentle_bend_keeps_enough_arc_points():
    """The path_stress frame (seeded render, 'issue ranges', seed 17): a 21 deg bend of a 6.8 mm
    vessel. With 6 deg of heading left out at each end of the turn the first arc fit had 9 deg of
    points and the walls' arcs disagreed; with at most a quarter of the turn left out at each end
    the stage reads the bend."""
    img, t = carm.render(a_mm=20.264166188445746, delta_mm=211.08857543998406,
                         theta_deg=21.356338038631485, turn="left",
                         mm_per_px=0.31853837792791106, seed=5050, size_px=640,
                         heading_deg=-175.4166691573732, exit_mm=33.722073702320316,
                         photons=4000.0, guidewire=True, text=True,
                         vessel_diameter_mm=6.849059367446332, wall_mm=1.6558710550595064,
                         require_in_view_mm=10.0)
    _check(extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"]), t)


def test_a_few_exit_edges_where_the_bend_breaks_off_give_no_short_theta():
    """The path_stress frame (seeded render, 'issue ranges', seed 11): a bend whose edges break
    off 60-70 deg into its 88, a few pieces beyond. Joining pieces across gaps of one vessel
    width (tried first) left 16 edge points where the bend's edges broke off that read as an
    exit straight on one wall: theta 67 deg for 88, with a stated std of 0.5 deg; across two
    widths the stage said the bend ran on past its walls; across 2.5 (used) the pieces beyond
    join and it reads the whole bend."""
    img, t = carm.render(a_mm=43.66237163614922, delta_mm=70.98261122629263,
                         theta_deg=87.77212582169783, turn="right",
                         mm_per_px=0.28288345914618973, seed=5063, size_px=1024,
                         heading_deg=-164.68800127950206, exit_mm=24.29074771028138,
                         photons=600.0, branch=True, text=True,
                         vessel_diameter_mm=11.562376855949042, wall_mm=1.3303381624864228,
                         require_in_view_mm=10.0)
    e = extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"])
    _check(e, t, theta_tol=1.5)


def test_wall_pieces_two_widths_apart_join_the_vessel():
    """The path_stress frame (seeded render, 'beyond', seed 11): a 6.2 mm vessel with 1.7 mm
    walls at 300 photons, whose edges break into pieces along the bend with gaps of over two
    vessel widths. With the pieces joined across two widths the stage said the vessel ran on
    past its last wall edges; across 2.5 it reads the bend."""
    img, t = carm.render(a_mm=61.26519536220299, delta_mm=119.41601280627795,
                         theta_deg=69.4567737595313, turn="right",
                         mm_per_px=0.41254768944544984, seed=5105, size_px=640,
                         heading_deg=-156.30717609635678, exit_mm=46.00070492859619,
                         photons=300.0, branch=True, text=False,
                         vessel_diameter_mm=6.20145376908588, wall_mm=1.6585757171833235,
                         require_in_view_mm=10.0)
    _check(extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"]), t)


def test_a_thin_walled_bend_broken_into_pieces_reads_its_whole_turn():
    """The path_stress frame (seeded render, 'thin walls', seed 13): a 12.9 mm vessel with
    1.05 mm walls at 0.23 mm/px. Without joining the pieces its walls broke into, the stage
    read theta 56 deg off (28.8 for 85.0), claiming a standard error of 0.4 deg."""
    img, t = carm.render(a_mm=47.46390994632412, delta_mm=121.78062409536582,
                         theta_deg=85.01289467942526, turn="right",
                         mm_per_px=0.23431335420854826, seed=5049, size_px=1024,
                         heading_deg=20.299029633072877, exit_mm=29.850770134634075,
                         photons=4000.0, text=True, vessel_diameter_mm=12.879346583363766,
                         wall_mm=1.0531703743811838, require_in_view_mm=10.0)
    e = extract_path(img, mm_per_px=t["mm_per_px"])
    assert e.turn == t["turn"]
    assert e.theta_deg == pytest.approx(t["theta_deg"], abs=1.0)
    assert e.delta_mm == pytest.approx(t["delta_mm"], rel=0.01)
    assert e.a_mm == pytest.approx(t["a_from_fov_entry_mm"], abs=2.5)


@pytest.mark.parametrize("kw", [
    dict(a_mm=57.4554661744107, delta_mm=85.16812647987672, theta_deg=20.045973084908894,
         turn="right", mm_per_px=0.2469013543953849, seed=5043, size_px=1024,
         heading_deg=94.94709315782075, exit_mm=21.19319760028645, photons=4000.0,
         text=False, vessel_diameter_mm=14.100425234799165, wall_mm=1.0375066815022052),
    dict(a_mm=39.16592981504435, delta_mm=87.51108085351272, theta_deg=22.113058442452157,
         turn="right", mm_per_px=0.34546110312178413, seed=5089, size_px=512,
         heading_deg=4.857818878118394, exit_mm=23.89478437810013, photons=1500.0,
         guidewire=True, text=False, vessel_diameter_mm=7.013817003795771,
         wall_mm=0.5957774470227014),
])
def test_a_short_arc_that_took_in_straight_points_is_split_again_about_the_other_wall(kw):
    """path_stress frames ('issue ranges'): 20-22 deg bends. The first wall, split on its own,
    took points of the straights into its arc (a span of 27-28 deg for 20-22) and settled on a
    circle 10 % too large, so the arcs disagreed and the stage raised. It is split again about
    the second wall's centre (the walls are concentric), then the second about its."""
    img, t = carm.render(require_in_view_mm=10.0, **kw)
    e = extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"])
    assert e.delta_mm == pytest.approx(t["delta_mm"], rel=0.03)
    assert abs(e.delta_mm - t["delta_mm"]) < 2.0 * e.delta_std_mm
    assert e.theta_deg == pytest.approx(t["theta_deg"], abs=0.5)
    assert e.a_mm == pytest.approx(t["a_mm"], abs=1.0)


def test_an_entry_is_a_guess_when_the_vessel_leaves_the_view_at_its_exit_too():
    """Without a start point the entry is the straight whose vessel comes in from outside the
    view. On right_wire the exit straight runs out of the view as well: nothing in the frame
    tells the ends apart, and the estimate says so. On seed_path the vessel ends inside the
    view (a rounded end) after its exit: no guess. A given start is never a guess."""
    img, t = _load("right_wire")
    e = extract_path(img, mm_per_px=t["mm_per_px"])
    assert e.entry_guessed and e.to_dict()["entry_guessed"] is True
    assert not extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"]).entry_guessed
    img, t = _load("seed_path")
    e = extract_path(img, mm_per_px=t["mm_per_px"])
    assert e.exit_seen and not e.entry_guessed


def test_an_entry_is_a_guess_when_both_ends_of_the_vessel_lie_in_the_view():
    """A vessel that begins inside the view (its rounded end 15 mm before S) and ends inside
    it after a 35 mm exit straight (path_stress "begins in view", seed 17 #68): neither end
    comes in from outside the view, so which one the wire comes in at is a guess, whichever
    the stage took (three such frames of 150 were read reversed, and said nothing)."""
    from coast_vision.walls import ENTRY_GUESSED_NOTE, estimate_notes

    img, t = carm.render(a_mm=20.92, delta_mm=361.54, theta_deg=34.13, turn="left",
                         mm_per_px=0.39, seed=5068, size_px=1024, heading_deg=40.6,
                         exit_mm=35.18, photons=4000.0, guidewire=True, vessel_diameter_mm=5.9,
                         wall_mm=0.53, lead_in_mm=15.41)
    e = extract_path(img, mm_per_px=t["mm_per_px"])
    assert e.start_source == "vessel_start" and e.entry_guessed
    assert ENTRY_GUESSED_NOTE in estimate_notes(e) and "begins inside the view" in \
        ENTRY_GUESSED_NOTE
    if e.turn == t["turn"]:  # from the rounded end's tip, as the renderer's S is 15 mm in
        assert e.a_mm == pytest.approx(t["a_mm"] + 15.41 + t["vessel_diameter_mm"] / 2, abs=1.0)
    given = extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"])
    assert not given.entry_guessed and given.turn == t["turn"]
    assert given.a_mm == pytest.approx(t["a_mm"], abs=1.0)


def test_an_entry_is_a_guess_when_the_bend_runs_off_the_view():
    """A bend across a small field (path_stress "small field", seed 7 #12): the vessel comes
    in from outside the view at one end and leaves it in the bend at the other, so nothing
    tells the ends apart. It was read from the wrong end (turn right for left) and said only
    that theta is a lower bound; now it also says the entry is a guess."""
    from coast_vision.walls import ENTRY_GUESSED_NOTE, estimate_notes

    img, t = carm.render(a_mm=21.56, delta_mm=170.66, theta_deg=31.62, turn="left",
                         mm_per_px=0.32, seed=5012, size_px=512, heading_deg=-68.19,
                         exit_mm=38.77, photons=600.0, text=True, vessel_diameter_mm=10.89,
                         wall_mm=0.56, fov_radius_frac=0.73, require_in_view_mm=0.0)
    e = extract_path(img, mm_per_px=t["mm_per_px"])
    assert e.bend_cut and e.start_source == "fov_entry" and e.entry_guessed
    assert ENTRY_GUESSED_NOTE in estimate_notes(e)
    assert e.delta_mm == pytest.approx(t["delta_mm"], rel=0.02)


def test_a_reversed_entry_behind_a_vessel_that_begins_in_view_is_flagged():
    """The path_stress frame (seeded render, 'issue ranges'): without a start the stage took
    the straight behind which the vessel begins inside the view as the entry (the other side
    could not be split across a table edge), so the path comes out reversed. Its exit runs
    out of the view, so the estimate says the entry was a guess."""
    img, t = carm.render(a_mm=33.429041567885605, delta_mm=145.25941950618852,
                         theta_deg=21.306401241684387, turn="left",
                         mm_per_px=0.3310315762061811, seed=5020, size_px=512,
                         heading_deg=-28.4215891511096, exit_mm=37.02962180937433,
                         photons=4000.0, guidewire=True, table_edge=True, inverted=True,
                         text=True, vessel_diameter_mm=7.6470163481432625,
                         wall_mm=1.1712735863308985, require_in_view_mm=10.0)
    e = extract_path(img, mm_per_px=t["mm_per_px"])
    if e.turn == t["turn"]:  # read the right way round: then it must not have been a guess
        assert e.start_source == "fov_entry"
    else:
        assert e.start_source == "vessel_start" and e.entry_guessed
    try:  # from the given start the walls are split across the table edge, or not at all
        e = extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"])
    except NoVesselFound:
        return
    assert e.turn == t["turn"] and not e.entry_guessed


def test_an_exit_on_one_wall_that_the_other_walls_arc_runs_past_is_not_used():
    """The path_stress frame (seeded render, 'issue ranges', seed 17): a 5.8 mm vessel at 600
    photons whose walls' edges stop before the end of its 65 deg bend. Ten edge points where
    one wall's edges broke off (36.6 deg into the bend) were read as its exit straight while
    the other wall's arc ran on to 52.5 deg: theta 45.4 deg with a stated std of 0.8. That
    arc may run past the exit's start only by sqrt(2 t / R) (plus theta_agreement_deg), so
    the exit is not used and the stage says the walls turn through different angles."""
    img, t = carm.render(a_mm=26.65232858747801, delta_mm=58.59960814315636,
                         theta_deg=64.57263660917715, turn="right",
                         mm_per_px=0.2867190847482095, seed=5091, size_px=512,
                         heading_deg=-141.44824977931836, exit_mm=31.830146790319112,
                         photons=600.0, guidewire=True, inverted=True, text=False,
                         vessel_diameter_mm=5.777567635298968, wall_mm=1.5219833242204053,
                         require_in_view_mm=10.0)
    _reads_right_or_raises(img, t)


def test_a_start_point_far_off_the_straight_found_is_an_error():
    """A start on the vessel's straight lies within half a width of its centreline. On the
    seed path (heading straight up the frame, 10 mm = 29 px wide) a start 5 px to the side
    still reads the path, one 30 mm to the side is refused with what to check."""
    img, t = _load("seed_path")
    x, y = t["start_px"]
    e = extract_path(img, mm_per_px=t["mm_per_px"], start_px=(x + 5.0, y))
    _check(e, t)
    with pytest.raises(NoVesselFound, match="start point lies .* mm from the straight part"):
        extract_path(img, mm_per_px=t["mm_per_px"], start_px=(x + 30.0 / t["mm_per_px"], y))


@pytest.mark.parametrize("start", [(99999.0, 5.0), (-1000.0, 100.0), (100.0, 1600.0),
                                   (float("nan"), 100.0)])
def test_a_start_point_far_off_the_frame_is_refused_before_the_search(start):
    """A start farther off the 640 px frame than its diagonal (905 px: a mistyped coordinate,
    or one of another image) is a StartPointError (a CoastError and a ValueError) naming the
    frame's size; it used to run three readings and then say no straight passes near it. A
    start outside the ROI, or just outside the frame on the straight's line (the wire may
    start before the view), is kept."""
    img, t = _load("seed_path")
    said = "is not finite" if math.isnan(start[0]) else r"outside the 640x640 px frame"
    with pytest.raises(StartPointError, match=said) as ei:
        extract_path(img, mm_per_px=t["mm_per_px"], start_px=start)
    assert isinstance(ei.value, CoastError) and isinstance(ei.value, ValueError)
    x, y = t["start_px"]
    e = extract_path(img, mm_per_px=t["mm_per_px"], start_px=(x, y),
                     roi=(200, 60, 560, int(y) - 20))
    assert e.start_source == "given" and e.start_px[1] == pytest.approx(y, abs=15)
    # 100 px below the frame, back along the entry straight (heading up the frame)
    u = np.subtract(t["tangent_px"][0], t["start_px"])
    u /= np.linalg.norm(u)
    s_out = np.array([x, y]) - u * (100.0 + 640.0 - y) / abs(u[1])
    assert s_out[1] > 640
    e = extract_path(img, mm_per_px=t["mm_per_px"], start_px=tuple(s_out))
    assert e.a_mm == pytest.approx(t["a_mm"] + np.linalg.norm(s_out - [x, y]) * t["mm_per_px"],
                                   abs=1.0)


def test_a_start_point_on_a_straight_that_was_not_found_is_an_error():
    """The path_stress frame (seeded render, 'beyond', seed 17): a 141 deg bend at 300 photons
    whose entry straight had one wall in the edges; the stage read a stretch of the arc near a
    side branch as the straight and, from the given start 174 mm off it, a = 167 mm for 37 and
    theta 80.7 for 141 (stated std 2 deg). The start point says that straight is the wrong
    one."""
    img, t = carm.render(a_mm=37.33161245249295, delta_mm=163.1881645223891,
                         theta_deg=141.1938419111444, turn="right",
                         mm_per_px=0.36968597299405836, seed=5009, size_px=1024,
                         heading_deg=-27.26991986000428, exit_mm=39.772237716432265,
                         photons=300.0, branch=True, table_edge=True, text=True,
                         vessel_diameter_mm=12.022118304008735, wall_mm=0.9903038736925054,
                         require_in_view_mm=10.0)
    _reads_right_or_raises(img, t, a_tol=2.5)


def test_overlay_centreline_arc_passes_through_the_tangent_points():
    """The centreline's arc is drawn through T1 and T2 even where they lie off delta from the
    centre (on IM6 and IM8 by a pixel: an arc of radius delta stepped at both)."""
    import dataclasses

    from coast_vision.plots.walls import _CENTRE, render_overlay

    img, t = _load("seed_path")
    e = extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"])
    off = dataclasses.replace(e, delta_mm=e.delta_mm + 3.0 * e.mm_per_px)  # 3 px too large
    ov = render_overlay(img, off, min_size_px=0)  # k = 1
    magenta = np.all(np.abs(ov.astype(int) - _CENTRE) < 60, axis=2)
    ys, xs = np.nonzero(magenta)
    c = np.array(off.center_px)
    ang = np.arctan2(ys - c[1], xs - c[0])
    rad = np.hypot(xs - c[0], ys - c[1])
    t1, t2 = (np.array(p_) for p_ in off.tangent_px)
    a1, a2 = (math.atan2(p_[1] - c[1], p_[0] - c[0]) for p_ in (t1, t2))
    span = (a2 - a1 + math.pi) % (2 * math.pi) - math.pi
    for a_end, r_end, sgn in ((a1, np.linalg.norm(t1 - c), 1.0),
                              (a2, np.linalg.norm(t2 - c), -1.0)):
        # the arc's pixels in the tenth of its sweep next to this end (the straight ends at T1
        # and the exit arrow starts at T2: neither reaches in there)
        rel = ((ang - a_end + math.pi) % (2 * math.pi) - math.pi) * sgn * np.sign(span)
        near = (rel > 0.02 * abs(span)) & (rel < 0.1 * abs(span))
        assert near.sum() > 5
        assert abs(np.median(rad[near]) - r_end) < 0.7
        assert abs(np.median(rad[near]) - off.delta_mm / off.mm_per_px) > 2.0


def test_legends_fit_small_overlays_and_colours_mean_one_thing():
    """The legend sized by its longest label (a fixed width cut "box analysed" at 320 px);
    the plan overlay's colours are none of the walls overlay's."""
    from coast_vision.plots import planner as PL
    from coast_vision.plots import walls as PW

    img = np.zeros((320, 320, 3), np.uint8)
    labels = ["edges", "outer-wall test", "walls chosen", "arcs fitted", "box analysed"]
    PW._legend(img, labels, [(255, 255, 255)] * len(labels), PW.text_scale(img))
    ys, xs = np.nonzero(img.max(axis=2) > 0)
    assert xs.size and xs.max() < 319 and xs.min() > 160 and ys.max() < 320
    walls = {PW._EDGE, PW._ARC_PTS, PW._LINE_PTS, PW._EXIT_PTS, PW._FIT, PW._CENTRE, PW._ROI}
    assert not walls & {PL._PLANNED, PL._CONFORMING, PL._FREE}


def test_overlay_zoomed_to_a_rectangle_draws_in_place():
    """zoom_px shows only that rectangle, scaled up to min_size_px, every drawn point moved
    with it: T1's circle is centred where T1 falls in the zoomed frame; a rectangle off the
    frame is a ValueError. _shifted there and back gives the estimate's coordinates again."""
    from coast_vision.plots.walls import _shifted, render_overlay, zoom_box

    img, t = _load("seed_path")
    e = extract_path(img, mm_per_px=t["mm_per_px"], start_px=t["start_px"])
    t1 = np.array(e.tangent_px[0])
    box = zoom_box((int(t1[0]) - 40, int(t1[1]) - 40, int(t1[0]) + 40, int(t1[1]) + 40),
                   img.shape)
    assert box == (int(t1[0]) - 52, int(t1[1]) - 52, int(t1[0]) + 52, int(t1[1]) + 52)
    ov = render_overlay(img, e, zoom_px=box, min_size_px=900)
    k = ov.shape[1] // (box[2] - box[0])
    assert ov.shape[1] >= 900 and ov.shape[:2] == ((box[3] - box[1]) * k, (box[2] - box[0]) * k)
    yellow = np.all(np.abs(ov.astype(int) - (0, 255, 255)) < 40, axis=2)
    want = (t1 - box[:2] + 0.5) * k - 0.5
    ys, xs = np.nonzero(yellow)
    near = np.hypot(xs - want[0], ys - want[1]) < 4 + 2 * k + 3  # the circle's ring
    assert near.sum() > 20
    assert np.hypot(xs[near].mean() - want[0], ys[near].mean() - want[1]) < 2.0
    back = _shifted(_shifted(e, 7, -3), -7, 3)
    assert back.tangent_px == e.tangent_px and back.start_px == e.start_px
    assert np.array_equal(back.walls[0].arc_points_px, e.walls[0].arc_points_px)
    assert np.array_equal(back.edges_px, e.edges_px)
    with pytest.raises(ValueError, match="holds no part"):
        render_overlay(img, e, zoom_px=(700, 700, 800, 800))


# --------------------------------------------------------------------------------------------
# walls many pixels wide: the coarser reading (WallSettings.coarser_levels)


def _seed_scaled_up(k: int):
    """The seed frame scaled up k times (bicubic): an 85 px wide vessel (k = 3) whose walls
    fall over some 10 px, and ``to_big`` that maps the truth's pixels onto it (OpenCV's resize
    puts source pixel u at k u + (k - 1) / 2)."""
    img, t = _load("seed_path")
    big = cv2.resize(img, None, fx=k, fy=k, interpolation=cv2.INTER_CUBIC)

    def to_big(p):
        return (k * p[0] + (k - 1) / 2, k * p[1] + (k - 1) / 2)

    return big, t, to_big


@pytest.mark.parametrize("k", [3, 4])
def test_soft_walls_many_pixels_wide_are_read_at_a_coarser_resolution(k):
    big, t, to_big = _seed_scaled_up(k)
    mm = t["mm_per_px"] / k
    kw = dict(mm_per_px=mm, start_px=to_big(t["start_px"]))
    # at the frame's own resolution no blur reads it (the walls break into short chains)
    with pytest.raises(NoVesselFound, match=r"not read at 2, 3 px or with vessel_fraction "
                                            r"0\.15 either\)$"):
        extract_path(big, **kw, settings=WallSettings(coarser_levels=0))
    e = extract_path(big, **kw)
    _check(e, t, a_tol=0.5, delta_rel=0.005, theta_tol=0.2)
    assert e.downsample == 2 and e.to_dict()["downsample"] == 2
    assert e.mm_per_px == pytest.approx(mm) and e.blur_sigma_px == 1.5
    # every pixel quantity in the frame's own pixels
    for got, want in zip(e.tangent_px, t["tangent_px"], strict=True):
        assert math.dist(got, to_big(want)) < 2.0 * k
    assert math.dist(e.start_px, to_big(t["start_px"])) < 2.0 * k
    r_px = sorted(w.radius_px for w in e.walls)
    assert r_px == pytest.approx(sorted(r / mm for r in t["outer_wall_radii_mm"]), rel=0.01)
    for w in e.walls:
        q = w.arc_points_px
        d = np.hypot(q[:, 0] - w.center_px[0], q[:, 1] - w.center_px[1]) - w.radius_px
        assert np.sqrt(np.mean(d ** 2)) == pytest.approx(w.rms_px, rel=1e-6)
        assert w.rms_px < 1.0 * k
    assert e.edges_px.max() < big.shape[0] and e.edges_px.max() > big.shape[0] / 2


def test_the_coarser_reading_maps_back_exactly(monkeypatch):
    """A frame of 2x2 copies of the seed's pixels halves back to the seed frame itself: read
    there (the full resolution's reading refused by a patch), the estimate is the seed's
    reading with every pixel quantity at 2 x + 0.5 (and the same with an ROI)."""
    import coast_vision.walls as W

    img, t = _load("seed_path")
    big = np.repeat(np.repeat(img, 2, axis=0), 2, axis=1)
    assert np.array_equal(W._halve(big), img)
    real = W._read_frame

    def refuse_full(gray, *a, **k):
        if gray.shape[0] > img.shape[0]:  # (as _read_frame says that no try read it)
            raise W._Unread(NoVesselFound("refused at full resolution (test)"), [WallSettings()])
        return real(gray, *a, **k)

    monkeypatch.setattr(W, "_read_frame", refuse_full)
    mm = t["mm_per_px"]
    for roi in (None, (100, 40, 560, 620)):
        ref = extract_path(img, mm_per_px=mm, start_px=t["start_px"], roi=roi)
        e = extract_path(big, mm_per_px=mm / 2,
                         start_px=(2 * t["start_px"][0] + 0.5, 2 * t["start_px"][1] + 0.5),
                         roi=None if roi is None else tuple(2 * v for v in roi))
        assert e.downsample == 2 and ref.downsample == 1
        for f in ("a_mm", "delta_mm", "theta_deg", "a_std_mm", "delta_std_mm", "theta_std_deg",
                  "turn", "width_mm", "heading_deg", "exit_seen", "bend_cut"):
            assert getattr(e, f) == getattr(ref, f), f
        assert e.mm_per_px == mm / 2
        assert e.roi_px == (None if roi is None else tuple(2 * v for v in roi))

        def big_px(p):
            return pytest.approx((2 * p[0] + 0.5, 2 * p[1] + 0.5), abs=1e-9)

        assert e.start_px == big_px(ref.start_px) and e.center_px == big_px(ref.center_px)
        assert e.tangent_px[0] == big_px(ref.tangent_px[0])
        assert e.tangent_px[1] == big_px(ref.tangent_px[1])
        for w, wr in zip(e.walls, ref.walls, strict=True):
            assert w.radius_px == pytest.approx(2 * wr.radius_px)
            assert w.rms_px == pytest.approx(2 * wr.rms_px)
            assert w.center_px == big_px(wr.center_px)
            assert w.line_point_px == big_px(wr.line_point_px)
            assert w.radius_mm == wr.radius_mm and w.n_points == wr.n_points
            np.testing.assert_allclose(w.arc_points_px, 2 * wr.arc_points_px + 0.5)
            np.testing.assert_allclose(w.exit_points_px, 2 * wr.exit_points_px + 0.5)
        np.testing.assert_array_equal(e.edges_px, 2 * ref.edges_px)


def test_the_coarser_reading_is_skipped_for_thin_walls_and_small_frames(monkeypatch,
                                                                       soft_edged_frame):
    calls = _record_blurs(monkeypatch)
    img, t = soft_edged_frame  # 640 px: one halving at most (320 >= 256, 160 is not)
    kw = dict(mm_per_px=t["mm_per_px"], start_px=t["start_px"])
    # walls paired narrower than coarser_min_width_px: not tried at half the resolution
    with pytest.raises(NoVesselFound, match=r"vessel_fraction 0\.15 either\)$"):
        extract_path(img, **kw, settings=WallSettings(min_arc_points=300,
                                                      coarser_min_width_px=1000.0))
    assert calls == [1.5, 2.0, 3.0, 1.5]
    # nor when a halving would leave fewer than coarser_min_px pixels
    calls.clear()
    with pytest.raises(NoVesselFound, match=r"vessel_fraction 0\.15 either\)$"):
        extract_path(img, **kw, settings=WallSettings(min_arc_points=300, coarser_min_px=321))
    assert calls == [1.5, 2.0, 3.0, 1.5]
    # an ROI is halved as the frame is: its 300 px are too few
    calls.clear()
    with pytest.raises(NoVesselFound):
        extract_path(img, **kw, roi=(0, 0, 300, 640), settings=WallSettings(min_arc_points=300))
    assert len(calls) == 4
    for bad in ({"coarser_levels": -1}, {"coarser_min_px": 10}, {"coarser_min_width_px": -1.0}):
        with pytest.raises(SettingsError, match=next(iter(bad))):
            WallSettings(**bad)
