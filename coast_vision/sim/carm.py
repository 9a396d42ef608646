"""C-arm phantom renderer: an X-ray transmission frame of a contrast-filled vessel with known path.

Path geometry (the one definition shared with :mod:`coast_vision.walls`)
-----------------------------------------------------------------------
Pixel coordinates are (x, y) with y pointing DOWN and the origin at the centre of the top-left
pixel. Millimetres in the image plane are pixels times ``mm_per_px``.

The vessel centreline is, in the direction of travel:

1. a lead-in straight that ends at the **start point** S (``start_px``);
2. the straight part of length **a** (``a_mm``) from S along the unit heading
   u1 = (cos h, sin h) (h = ``heading_deg``, measured in image coordinates from +x toward +y,
   so h = 90 deg points down the screen) to the first tangent point T1 = S + a u1;
3. a circular arc of radius **delta** (``delta_mm``) that turns the heading by **theta**
   (``theta_deg``, always positive) to the ``turn`` side, ending at the second tangent point T2;
4. a straight exit along the final heading u2.

``turn`` is "left" or "right" as seen on the screen when moving along the direction of travel:
the screen-left normal of a heading u is n_left = (u_y, -u_x) (with y down; e.g. moving right,
+x, left is up the screen, -y). The arc centre is C = T1 + delta n_turn with n_turn = n_left for
"left" and -n_left for "right"; T2 = C + R(s theta) (T1 - C) where R(b) is the image-coordinate
rotation [[cos b, -sin b], [sin b, cos b]] and s = -1 for "left", +1 for "right".

The vessel is a tube of outer radius r_o (``vessel_diameter_mm / 2``) with a wall of thickness
``wall_mm``; its two outer walls are the parallel curves at +-r_o from the centreline, with arc
radii delta - r_o and delta + r_o about the same centre C, so their mean is delta.

Image formation
---------------
I = I0 * B(x, y) * exp(-A(x, y)) with A the projected attenuation (chord lengths through the
lumen filled with contrast and through the wall), B a smooth low-frequency background, then the
detector blur, Poisson quantum noise at ``photons`` counts per pixel, a display mapping to 8 bit
(dark vessels, or bright with ``inverted=True``), the circular field of view of an image
intensifier (black outside) and burned-in white text. Options add a guidewire in the lumen, a
side branch, and a table edge (a straight attenuation step across the field).

``python -m coast_vision.sim.carm OUT_DIR`` writes the bundled samples (:func:`write_samples`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..io import write_image_atomic, write_json_atomic

__all__ = ["render", "path_points", "write_samples", "write_dicom", "SAMPLES", "FOV_RIM_PX"]

#: Width of the field of view's rim: the image fades linearly to black over this many pixels
#: inside ``fov_radius_px``. ``fov_entry_px`` lies at the rim's middle (half a rim inside the
#: radius), where the wall stage finds it (an edge's 50 % point).
FOV_RIM_PX = 3.0


# --------------------------------------------------------------------------------------------
# geometry


def _rot(b: float) -> np.ndarray:
    c, s = math.cos(b), math.sin(b)
    return np.array([[c, -s], [s, c]])


def _geometry(a_px: float, delta_px: float, theta_rad: float, turn: str, heading_rad: float,
              start: np.ndarray) -> dict[str, Any]:
    if turn not in ("left", "right"):
        raise ValueError(f"turn must be 'left' or 'right', not {turn!r}")
    u1 = np.array([math.cos(heading_rad), math.sin(heading_rad)])
    n_left = np.array([u1[1], -u1[0]])
    n_turn = n_left if turn == "left" else -n_left
    sgn = -1.0 if turn == "left" else 1.0
    t1 = start + a_px * u1
    c = t1 + delta_px * n_turn
    r0 = t1 - c
    t2 = c + _rot(sgn * theta_rad) @ r0
    u2 = _rot(sgn * theta_rad) @ u1
    return {"u1": u1, "u2": u2, "t1": t1, "t2": t2, "c": c, "r0": r0, "sgn": sgn,
            "n_turn": n_turn}


def path_points(g: dict[str, Any], delta_px: float, theta_rad: float, offset_px: float = 0.0,
                lead_px: float = 0.0, exit_px: float = 0.0, step_px: float = 1.0) -> np.ndarray:
    """Points (x, y) of the centreline, or of its parallel curve at ``offset_px`` toward n_turn's
    opposite side (positive = outside of the bend), from ``lead_px`` before S to ``exit_px``
    past T2."""
    u1, u2, c, r0, sgn = g["u1"], g["u2"], g["c"], g["r0"], g["sgn"]
    rr = delta_px + offset_px
    r0n = r0 / np.linalg.norm(r0)
    t1o = c + rr * r0n
    s_pts = np.arange(-lead_px - np.dot(g["t1"] - g["start"], u1), 0.0, step_px)
    pts = [t1o + s_pts[:, None] * u1]
    nb = max(2, int(math.ceil(rr * theta_rad / step_px)))
    bs = np.linspace(0.0, theta_rad, nb)
    arc = np.array([c + _rot(sgn * b) @ (rr * r0n) for b in bs])
    pts.append(arc)
    e = np.arange(step_px, exit_px + step_px, step_px)
    pts.append(arc[-1] + e[:, None] * u2)
    return np.vstack(pts)


def _dist_segment(px: np.ndarray, py: np.ndarray, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
    d = p1 - p0
    L2 = float(d @ d)
    t = ((px - p0[0]) * d[0] + (py - p0[1]) * d[1]) / max(L2, 1e-12)
    t = np.clip(t, 0.0, 1.0)
    return np.hypot(px - (p0[0] + t * d[0]), py - (p0[1] + t * d[1]))


def _dist_path(px: np.ndarray, py: np.ndarray, g: dict[str, Any], delta_px: float,
               theta_rad: float, offset_px: float, lead_px: float, exit_px: float) -> np.ndarray:
    """Distance of every pixel to the (offset) line-arc-line curve."""
    u1, u2, c, r0, sgn = g["u1"], g["u2"], g["c"], g["r0"], g["sgn"]
    r0n = r0 / np.linalg.norm(r0)
    rr = delta_px + offset_px
    t1o = c + rr * r0n
    t2o = c + _rot(sgn * theta_rad) @ (rr * r0n)
    a_px = float(np.dot(g["t1"] - g["start"], u1))
    d1 = _dist_segment(px, py, t1o - (a_px + lead_px) * u1, t1o)
    d3 = _dist_segment(px, py, t2o, t2o + exit_px * u2)
    vx, vy = px - c[0], py - c[1]
    cr = r0n[0] * vy - r0n[1] * vx
    dt = r0n[0] * vx + r0n[1] * vy
    beta = sgn * np.arctan2(cr, dt)
    d2 = np.abs(np.hypot(vx, vy) - rr)
    d2 = np.where((beta >= 0) & (beta <= theta_rad), d2, np.inf)
    return np.minimum(np.minimum(d1, d3), d2)


def _tube_attenuation(d_mm: np.ndarray, r_out: float, r_in: float, mu_lumen: float | np.ndarray,
                      mu_wall: float) -> np.ndarray:
    """Projected attenuation of a contrast-filled tube at distance d from its axis (chords)."""
    co = 2.0 * np.sqrt(np.clip(r_out * r_out - d_mm * d_mm, 0.0, None))
    ci = 2.0 * np.sqrt(np.clip(r_in * r_in - d_mm * d_mm, 0.0, None))
    return mu_wall * (co - ci) + mu_lumen * ci


# --------------------------------------------------------------------------------------------
# renderer


def render(*, a_mm: float, delta_mm: float, theta_deg: float, turn: str, mm_per_px: float,
           seed: int = 0, size_px: int = 640, heading_deg: float | None = None,
           start_px: tuple[float, float] | None = None, lead_in_mm: float | None = None,
           exit_mm: float = 30.0, vessel_diameter_mm: float = 10.0, wall_mm: float = 2.0,
           mu_lumen_per_mm: float = 0.5, mu_wall_per_mm: float = 0.12, photons: float = 3000.0,
           blur_px: float = 1.0, background: float = 0.25, fov: bool = True,
           fov_radius_frac: float = 0.97, text: bool = True, guidewire: bool = False,
           branch: bool = False, inverted: bool = False, table_edge: bool = False,
           require_in_view_mm: float = 10.0, contrast_fade: float = 1.0
           ) -> tuple[np.ndarray, dict[str, Any]]:
    """Render one 8-bit C-arm frame of a vessel along a line-arc-line path, with its truth.

    Parameters
    ----------
    a_mm, delta_mm, theta_deg, turn : float, float, float, {"left", "right"}
        The path (module docstring): straight length, arc radius, turned angle (> 0), turn side.
    mm_per_px : float
        Pixel spacing in the image plane.
    seed : int
        Seeds every random choice (noise, background, text).
    size_px : int
        The frame is ``size_px`` x ``size_px``.
    heading_deg : float, optional
        Direction of travel at the start, from +x toward +y (y down). Default: chosen from the
        seed.
    start_px : (x, y), optional
        The start point S. Default: placed so that the whole path is centred in the frame.
    lead_in_mm : float, optional
        Length of the straight before S. Default: long enough to come from outside the frame.
    exit_mm : float
        Length of the straight after T2.
    vessel_diameter_mm, wall_mm : float
        Outer diameter of the vessel and thickness of its wall.
    mu_lumen_per_mm, mu_wall_per_mm : float
        Linear attenuation of the contrast-filled lumen and of the wall.
    photons : float
        Mean photon count per pixel of the unattenuated beam (quantum noise level; lower is
        noisier).
    blur_px : float
        Gaussian sigma of the detector blur.
    background : float
        Relative amplitude of the low-frequency background.
    fov, fov_radius_frac : bool, float
        Circular field of view of radius ``fov_radius_frac * size_px / 2``, black outside,
        fading to black over :data:`FOV_RIM_PX` inside that radius.
    text, guidewire, branch, inverted, table_edge : bool
        Burned-in text; a guidewire in the lumen; a side branch off the outside of the bend;
        bright vessels on a dark background; a straight attenuation step across the field.
    require_in_view_mm : float
        The straight parts this far before T1 and after T2 (and T1, T2 themselves) must lie
        inside the field of view, at least a vessel radius from its border; 0 disables the
        check.
    contrast_fade : float
        The fraction of the lumen's contrast (``mu_lumen_per_mm``) left at the end of the exit
        straight: it falls linearly with the distance from S, as a diluted bolus does (1: none;
        the wall's attenuation does not fade).

    Returns
    -------
    image : ndarray, uint8, shape (size_px, size_px)
    truth : dict
        a_mm, delta_mm, theta_deg, turn, mm_per_px, heading_deg, start_px, tangent_px [T1, T2],
        center_px, outer_wall_radii_mm, fov_center_px, fov_radius_px, fov_entry_px (where the
        centreline crosses the middle of the field of view's rim before S, or None),
        a_from_fov_entry_mm, the options.

    Raises
    ------
    ValueError
        A bad turn, a radius smaller than the vessel, or a path whose arc and the straights
        next to it do not fit the field of view (see ``require_in_view_mm``).
    """
    import cv2

    rng = np.random.default_rng(seed)
    if delta_mm <= vessel_diameter_mm / 2 + 1.0:
        raise ValueError(f"delta_mm={delta_mm} must exceed the vessel radius")
    if not 0.0 < theta_deg < 180.0:
        raise ValueError(f"theta_deg must be in (0, 180), got {theta_deg}")
    s = float(mm_per_px)
    a_px, delta_px, th = a_mm / s, delta_mm / s, math.radians(theta_deg)
    exit_px = exit_mm / s
    if heading_deg is None:
        heading_deg = float(rng.uniform(-180.0, 180.0))
    h = math.radians(heading_deg)
    g = _geometry(a_px, delta_px, th, turn, h, np.zeros(2))
    g["start"] = np.zeros(2)
    if start_px is None:
        pts = path_points(g, delta_px, th, 0.0, lead_px=0.0, exit_px=exit_px, step_px=4.0)
        mid = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
        start = np.array([(size_px - 1) / 2.0, (size_px - 1) / 2.0]) - mid
    else:
        start = np.asarray(start_px, dtype=float)
    g = _geometry(a_px, delta_px, th, turn, h, start)
    g["start"] = start
    lead_px = (2.0 * size_px) if lead_in_mm is None else lead_in_mm / s

    fc = np.array([(size_px - 1) / 2.0, (size_px - 1) / 2.0])
    fr = fov_radius_frac * size_px / 2.0 if fov else size_px / 2.0
    if require_in_view_mm > 0:
        q = require_in_view_mm / s
        e_q = min(q, exit_px)
        need = [g["t1"], g["t2"], g["t1"] - q * g["u1"], g["t2"] + e_q * g["u2"]]
        lim = fr - (vessel_diameter_mm / 2.0 + 2.0) / s
        far = [float(np.linalg.norm(p - fc)) for p in need]
        if max(far) > lim:
            raise ValueError(
                f"the path does not fit the field of view: a point {max(far) - lim:.0f} px "
                "beyond it; lower mm_per_px or delta, or move start_px/heading_deg")

    yy, xx = np.mgrid[0:size_px, 0:size_px].astype(np.float64)
    r_o = vessel_diameter_mm / 2.0
    r_i = max(r_o - wall_mm, 0.1)
    d_main = _dist_path(xx, yy, g, delta_px, th, 0.0, lead_px, exit_px) * s
    if not 0.0 < contrast_fade <= 1.0:
        raise ValueError(f"contrast_fade must be in (0, 1], got {contrast_fade}")
    mu_l: float | np.ndarray = mu_lumen_per_mm
    if contrast_fade < 1.0:
        far = float(np.linalg.norm(g["t2"] + exit_px * g["u2"] - start))
        frac = np.clip(np.hypot(xx - start[0], yy - start[1]) / max(far, 1.0), 0.0, 1.0)
        mu_l = mu_lumen_per_mm * (1.0 - (1.0 - contrast_fade) * frac)
    att = _tube_attenuation(d_main, r_o, r_i, mu_l, mu_wall_per_mm)

    branch_truth = None
    if branch:
        # off the outside of the bend, halfway along the arc, 50 deg from the local heading
        bm = 0.5 * th
        rr = g["r0"] / np.linalg.norm(g["r0"])
        p_b = g["c"] + _rot(g["sgn"] * bm) @ (delta_px * rr)
        u_b = _rot(g["sgn"] * bm) @ g["u1"]
        out = _rot(g["sgn"] * bm) @ (-g["n_turn"])
        d_b = math.radians(50.0)
        dir_b = math.cos(d_b) * u_b + math.sin(d_b) * out
        len_b = 30.0 / s
        db = _dist_segment(xx, yy, p_b, p_b + len_b * dir_b) * s
        rb_o = 0.6 * r_o
        att_b = _tube_attenuation(db, rb_o, max(rb_o - wall_mm, 0.1), mu_l, mu_wall_per_mm)
        att = np.maximum(att, att_b)
        branch_truth = {"origin_px": p_b.tolist(), "direction": dir_b.tolist(),
                        "length_mm": 30.0, "outer_diameter_mm": 2 * rb_o}

    if guidewire:
        off = -0.35 * r_i / s  # inside of the bend, in the lumen
        dw = _dist_path(xx, yy, g, delta_px, 0.6 * th, off, lead_px, 0.0) * s
        att = att + _tube_attenuation(dw, 0.45, 0.0, 0.0, 1.2)

    if table_edge:
        ang = rng.uniform(0, math.pi)
        nx, ny = math.cos(ang), math.sin(ang)
        c0 = (size_px - 1) / 2.0
        off = rng.uniform(0.25, 0.4) * size_px
        side = (xx - c0) * nx + (yy - c0) * ny - off
        att = att + 0.25 / (1.0 + np.exp(np.clip(-side, -60.0, 60.0)))

    # low-frequency background: a tilt plus a few broad bumps
    bg = np.ones_like(xx)
    if background > 0:
        c0 = (size_px - 1) / 2.0
        gx, gy = rng.normal(0, 1, 2)
        bg += 0.5 * background * ((xx - c0) * gx + (yy - c0) * gy) / size_px
        for _ in range(3):
            cx, cy = rng.uniform(0, size_px, 2)
            sig = rng.uniform(0.2, 0.5) * size_px
            bg += background * rng.uniform(-0.5, 0.5) * np.exp(
                -((xx - cx) ** 2 + (yy - cy) ** 2) / (2 * sig * sig))
        bg = np.clip(bg, 0.3, None)

    inten = bg * np.exp(-att)
    if blur_px > 0:
        inten = cv2.GaussianBlur(inten, (0, 0), blur_px)
    counts = rng.poisson(np.clip(inten * photons, 0, None)).astype(np.float64)
    rel = counts / photons
    disp = 20.0 + 200.0 * rel / max(float(np.percentile(bg, 99)), 1e-6)
    if inverted:
        disp = 255.0 - disp
    img = np.clip(disp, 0, 254).astype(np.uint8)

    if fov:
        rad = np.hypot(xx - fc[0], yy - fc[1])
        vign = np.clip((fr - rad) / FOV_RIM_PX, 0.0, 1.0)
        img = (img * vign).astype(np.uint8)
    if text:
        font = cv2.FONT_HERSHEY_SIMPLEX
        sc = size_px / 800.0
        cv2.putText(img, "COAST PHANTOM", (int(10 * sc), int(30 * sc)), font, 0.8 * sc, 255,
                    max(1, int(2 * sc)), cv2.LINE_AA)
        cv2.putText(img, f"FPS 15  {int(rng.integers(60, 90))} kV", (int(10 * sc),
                    size_px - int(15 * sc)), font, 0.7 * sc, 255, max(1, int(2 * sc)),
                    cv2.LINE_AA)
        cv2.putText(img, "L", (size_px - int(60 * sc), int(140 * sc)), font, 1.4 * sc, 255,
                    max(1, int(3 * sc)), cv2.LINE_AA)

    # where the centreline enters the field of view on the straight (the stage's default
    # start): the middle of the rim, halfway up its ramp. Before S when S is in the field (if
    # the vessel reaches back that far), after it when S lies outside (before T1)
    entry = None
    t_entry = 0.0  # along the straight from S (negative: before it)
    if fov:
        u1 = g["u1"]
        w = start - fc
        bq = float(w @ u1)
        r_mid = fr - 0.5 * FOV_RIM_PX
        cq = float(w @ w) - r_mid * r_mid
        disc = bq * bq - cq
        if disc > 0:
            t_entry = -bq - math.sqrt(disc)  # the first crossing along the travel
            back = lead_px + r_o / s  # the rounded end reaches half a width beyond the lead-in
            if (cq < 0 and -t_entry <= back) or (cq >= 0 and 0.0 <= t_entry < a_mm / s):
                entry = (start + t_entry * u1).tolist()
    truth = {
        "a_mm": float(a_mm), "delta_mm": float(delta_mm), "theta_deg": float(theta_deg),
        "turn": turn, "mm_per_px": s, "heading_deg": float(heading_deg),
        "start_px": [float(start[0]), float(start[1])],
        "tangent_px": [g["t1"].tolist(), g["t2"].tolist()],
        "center_px": g["c"].tolist(),
        "outer_wall_radii_mm": [delta_mm - r_o, delta_mm + r_o],
        "vessel_diameter_mm": vessel_diameter_mm, "wall_mm": wall_mm,
        "fov_center_px": fc.tolist(), "fov_radius_px": fr if fov else None,
        "fov_entry_px": entry,
        "a_from_fov_entry_mm": None if entry is None else float(a_mm - t_entry * s),
        "exit_mm": exit_mm, "seed": int(seed), "size_px": int(size_px),
        "options": {"photons": photons, "blur_px": blur_px, "background": background,
                    "fov": fov, "text": text, "guidewire": guidewire, "branch": branch,
                    "inverted": inverted, "table_edge": table_edge,
                    "contrast_fade": contrast_fade},
        "branch": branch_truth,
    }
    return img, truth


# --------------------------------------------------------------------------------------------
# samples

#: The bundled samples: name -> render keyword arguments (``dicom=True`` writes a .dcm).
SAMPLES: dict[str, dict[str, Any]] = {
    "seed_path": dict(a_mm=40.0, delta_mm=159.6, theta_deg=40.45, turn="left", mm_per_px=0.35,
                      size_px=640, heading_deg=-90.0, seed=1, guidewire=True),
    "right_wire": dict(a_mm=30.0, delta_mm=100.0, theta_deg=70.0, turn="right",
                       mm_per_px=0.25, size_px=640, heading_deg=10.0, seed=2, guidewire=True,
                       exit_mm=25.0),
    "branch": dict(a_mm=50.0, delta_mm=250.0, theta_deg=30.0, turn="left", mm_per_px=0.4,
                   size_px=640, heading_deg=-60.0, seed=3, branch=True, guidewire=True),
    "inverted": dict(a_mm=25.0, delta_mm=80.0, theta_deg=60.0, turn="right", mm_per_px=0.2,
                     size_px=640, heading_deg=180.0, seed=4, inverted=True, exit_mm=20.0,
                     vessel_diameter_mm=8.0, wall_mm=1.2),
    "noisy_table": dict(a_mm=45.0, delta_mm=180.0, theta_deg=45.0, turn="right",
                        mm_per_px=0.35, size_px=640, heading_deg=120.0, seed=5,
                        photons=600.0, table_edge=True),
    "dicom_path": dict(a_mm=35.0, delta_mm=120.0, theta_deg=55.0, turn="left", mm_per_px=0.3,
                       size_px=560, heading_deg=0.0, seed=6, guidewire=True, dicom=True),
}


def write_dicom(path: str | Path, image: np.ndarray, *, mm_per_px: float,
                description: str = "coast-vision C-arm phantom") -> None:
    """Write an 8-bit frame as an uncompressed single-frame XA DICOM with pixel spacing tags.

    Both PixelSpacing and ImagerPixelSpacing are ``mm_per_px`` (with an estimated
    magnification factor of 1), so either reading gives the same spacing.
    """
    import io

    import pydicom
    from pydicom.dataset import FileDataset, FileMetaDataset
    from pydicom.uid import ExplicitVRLittleEndian, generate_uid

    from ..io import atomic_write

    meta = FileMetaDataset()
    meta.MediaStorageSOPClassUID = "1.2.840.10008.5.1.4.1.1.12.1"  # XA Image Storage
    meta.MediaStorageSOPInstanceUID = generate_uid(entropy_srcs=[description, str(mm_per_px)])
    meta.TransferSyntaxUID = ExplicitVRLittleEndian
    ds = FileDataset(str(path), {}, file_meta=meta, preamble=b"\0" * 128)
    ds.SOPClassUID = meta.MediaStorageSOPClassUID
    ds.SOPInstanceUID = meta.MediaStorageSOPInstanceUID
    ds.StudyInstanceUID = generate_uid(entropy_srcs=["study", description])
    ds.SeriesInstanceUID = generate_uid(entropy_srcs=["series", description])
    ds.Modality = "XA"
    ds.PatientName = "PHANTOM^COAST"
    ds.PatientID = "COAST-PHANTOM"
    ds.SeriesDescription = description
    ds.Rows, ds.Columns = image.shape
    ds.SamplesPerPixel = 1
    ds.PhotometricInterpretation = "MONOCHROME2"
    ds.BitsAllocated = 8
    ds.BitsStored = 8
    ds.HighBit = 7
    ds.PixelRepresentation = 0
    ds.PixelSpacing = [float(mm_per_px), float(mm_per_px)]
    ds.ImagerPixelSpacing = [float(mm_per_px), float(mm_per_px)]
    ds.EstimatedRadiographicMagnificationFactor = 1.0
    ds.PixelData = np.ascontiguousarray(image, dtype=np.uint8).tobytes()
    buf = io.BytesIO()
    pydicom.dcmwrite(buf, ds, enforce_file_format=True)
    with atomic_write(path, "wb") as fh:
        fh.write(buf.getvalue())


def write_samples(out_dir: str | Path) -> list[Path]:
    """Render every entry of :data:`SAMPLES` into ``out_dir`` (frame + ``NAME.json`` truth).

    Also writes ``empty_fov.png`` (a field of view with text and no vessel) for the error path.

    Returns
    -------
    list of Path
        The frames written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, kw in SAMPLES.items():
        kw = dict(kw)
        dicom = kw.pop("dicom", False)
        img, truth = render(**kw)
        truth["name"] = name
        if dicom:
            p = out / f"{name}.dcm"
            write_dicom(p, img, mm_per_px=kw["mm_per_px"], description=name)
        else:
            p = out / f"{name}.png"
            write_image_atomic(p, img)
        truth["file"] = p.name
        write_json_atomic(out / f"{name}.json", truth)
        written.append(p)
    # a field of view with text but no vessel: the stage must say so
    img, truth = render(a_mm=30, delta_mm=100, theta_deg=40, turn="left", mm_per_px=0.3,
                        size_px=512, seed=7, mu_lumen_per_mm=0.0, mu_wall_per_mm=0.0)
    p = out / "empty_fov.png"
    write_image_atomic(p, img)
    write_json_atomic(out / "empty_fov.json", {"name": "empty_fov", "file": p.name,
                                              "mm_per_px": 0.3, "vessel": False,
                                              "note": "no vessel: extract_path raises "
                                                      "NoVesselFound"})
    written.append(p)
    return written


def main(argv: list[str] | None = None) -> int:
    """``python -m coast_vision.sim.carm OUT_DIR``: write the samples (:func:`write_samples`)."""
    from . import samples_main

    return samples_main("carm", write_samples, argv)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
