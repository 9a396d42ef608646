"""Top-view camera renderer of the bending tip, and a checkerboard seen through a distorted lens.

:func:`render` draws what the seed's CMOS camera (1440 x 1080, mounted above the bending segment)
sees: the 0.48 mm wire leaves a clamp, runs straight (the non-bending segment), then bends at a
constant curvature over the bending length X_b up to its free, flat-cut tip. Uneven lighting, a
specular line along the wire, a soft shadow, sensor noise, optical blur, an optional ruler and
clutter make it realistic enough to test :func:`coast_vision.tip.measure_tip`. Everything is
seeded; the returned truth dictionary is what the sample JSON files hold.

:func:`render_checkerboard` draws a checkerboard through a pinhole camera with known radial and
tangential (OpenCV model) distortion, to test :mod:`coast_vision.calibration`.

Conventions
-----------
Pixel coordinates are (x, y) with y pointing down and the origin at the centre of the top-left
pixel. Headings are in degrees counter-clockwise *on screen* from the +x axis (image right), so a
heading of 90 deg points up the image. A "left" turn is a turn to the left seen on screen along
the direction of travel (the heading increases along the wire).

Run ``python -m coast_vision.sim.camera OUT_DIR`` to write the bundled sample frames.
"""

from __future__ import annotations

import csv
import io as _io
import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from scipy.spatial import cKDTree

from ..io import write_image_atomic, write_json_atomic, write_text_atomic

WIRE_DIAMETER_MM = 0.48
DEFAULT_SIZE = (1440, 1080)  # (width, height), the seed's Zelux 1.6 MP camera

__all__ = [
    "WIRE_DIAMETER_MM",
    "centreline_px",
    "render",
    "render_checkerboard",
    "checkerboard_views",
    "cluttered_sweep",
    "write_samples",
]


# --------------------------------------------------------------------------------------------
# geometry
# --------------------------------------------------------------------------------------------
def _integrate(
    psi0: float, curv: np.ndarray, ds: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact positions (mm, image axes, y down) of a curve with piecewise-constant curvature.

    ``curv[i]`` is the screen curvature (1/mm, counter-clockwise positive) on step i of length
    ``ds[i]``.
    """
    psi = np.concatenate([[psi0], psi0 + np.cumsum(curv * ds)])
    p0, p1 = psi[:-1], psi[1:]
    small = np.abs(curv) < 1e-12
    safe = np.where(small, 1.0, curv)
    dx = np.where(small, ds * np.cos(p0), (np.sin(p1) - np.sin(p0)) / safe)
    dy = np.where(small, -ds * np.sin(p0), (np.cos(p1) - np.cos(p0)) / safe)
    x = np.concatenate([[0.0], np.cumsum(dx)])
    y = np.concatenate([[0.0], np.cumsum(dy)])
    return x, y, psi


def centreline_px(
    *,
    kappa_per_m: float,
    x_b_mm: float,
    mm_per_px: float,
    start_px: tuple[float, float] = (0.0, 0.0),
    heading_deg: float = 0.0,
    direction: int = 1,
    precurvature_per_m: float = 0.0,
    straight_length_mm: float = 15.0,
    hidden_length_mm: float = 0.0,
    step_px: float = 0.25,
) -> dict[str, np.ndarray]:
    """The wire's centreline in pixels, from ``hidden_length_mm`` inside the clamp to the tip.

    Parameters
    ----------
    kappa_per_m : float
        Curvature of the bending segment, positive toward the notch side.
    x_b_mm : float
        Bending length (arc length from the junction to the free tip).
    mm_per_px : float
        Pixel spacing in the wire's plane.
    start_px : (x, y)
        Where the wire leaves the clamp (pixels, y down).
    heading_deg : float
        Direction of travel of the non-bending segment, degrees counter-clockwise on screen
        from +x, where the wire begins: ``hidden_length_mm`` inside the clamp. With
        ``precurvature_per_m`` the wire turns along that hidden part as well, so it leaves the
        clamp face turned by ``direction * precurvature_per_m * hidden_length_mm`` (about 1 deg
        at 1.5 1/m and 12 mm), and the clamp, drawn along ``heading_deg``, is that much off it.
    direction : {+1, -1}
        +1: the notch side is on the screen-left of the direction of travel (a positive kappa
        turns left on screen); -1: on the screen-right.
    precurvature_per_m : float
        Residual curvature of the non-bending segment (same sign convention as kappa).
    straight_length_mm : float
        Visible length of the non-bending segment, clamp face to junction.
    hidden_length_mm : float
        Length drawn before the clamp face (hidden under the clamp).
    step_px : float
        Sampling step along the curve.

    Returns
    -------
    dict
        ``x``, ``y`` (pixels), ``s_mm`` (arc length, 0 at the clamp face, junction at
        ``straight_length_mm``), ``psi_rad`` (screen heading).
    """
    if direction not in (1, -1):
        raise ValueError(f"direction must be +1 or -1, got {direction!r}")
    ds0 = step_px * mm_per_px
    k_bend = direction * kappa_per_m * 1e-3
    k_pre = direction * precurvature_per_m * 1e-3
    # three pieces (hidden, straight, bending), each an integer number of steps, so that the
    # clamp face (s = 0) and the junction are exact samples
    pieces = [(hidden_length_mm, k_pre), (straight_length_mm, k_pre), (x_b_mm, k_bend)]
    steps, curvs = [], []
    for length, k in pieces:
        if length <= 0:
            continue
        m = max(1, int(math.ceil(length / ds0)))
        steps.append(np.full(m, length / m))
        curvs.append(np.full(m, k))
    ds = np.concatenate(steps)
    curv = np.concatenate(curvs)
    x, y, psi = _integrate(math.radians(heading_deg), curv, ds)
    s = -hidden_length_mm + np.concatenate([[0.0], np.cumsum(ds)])
    i0 = len(steps[0]) if hidden_length_mm > 0 else 0
    x0, y0 = x[i0], y[i0]
    return {
        "x": start_px[0] + (x - x0) / mm_per_px,
        "y": start_px[1] + (y - y0) / mm_per_px,
        "s_mm": s,
        "psi_rad": psi,
    }


def _point_at(line: dict[str, np.ndarray], s_mm: float) -> tuple[float, float]:
    return (
        float(np.interp(s_mm, line["s_mm"], line["x"])),
        float(np.interp(s_mm, line["s_mm"], line["y"])),
    )


# --------------------------------------------------------------------------------------------
# the top view
# --------------------------------------------------------------------------------------------
def _lighting_field(w: int, h: int, strength: float, rng: np.random.Generator) -> np.ndarray:
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    xn = (xx - w / 2) / (w / 2)
    yn = (yy - h / 2) / (h / 2)
    ang = rng.uniform(0, 2 * np.pi)
    grad = 0.35 * (np.cos(ang) * xn + np.sin(ang) * yn)
    cx, cy = rng.uniform(-0.6, 0.6, size=2)
    spot = 0.25 * np.exp(-((xn - cx) ** 2 + (yn - cy) ** 2) / 0.5)
    vign = -0.25 * (xn**2 + yn**2) / 2
    return (1.0 + strength * (grad + spot + vign)).astype(np.float32)


def _coverage_polys(shape: tuple[int, int], polys: list[np.ndarray]) -> np.ndarray:
    """Anti-aliased coverage (0..1, float32) of filled polygons (float pixel vertices)."""
    canvas = np.zeros(shape, np.uint8)
    shift = 4
    pts = [np.round(np.asarray(p, np.float64) * (1 << shift)).astype(np.int32) for p in polys]
    cv2.fillPoly(canvas, pts, 255, lineType=cv2.LINE_AA, shift=shift)
    return canvas.astype(np.float32) / 255.0


def _draw_ruler(img: np.ndarray, mm_per_px: float, level: float, rng: np.random.Generator) -> None:
    h, w = img.shape
    strip_h = 9.0 / mm_per_px
    y0 = h - 0.04 * h - strip_h
    y1 = y0 + strip_h
    cov = _coverage_polys(img.shape, [np.array([[-5, y0], [w + 5, y0], [w + 5, y1], [-5, y1]])])
    img[:] = img * (1 - cov) + cov * (1.2 * level)
    tick_w = max(0.12 / mm_per_px, 0.9)
    x_off = rng.uniform(0, 1.0 / mm_per_px)
    ticks = []
    n_mm = int(w * mm_per_px) + 2
    for i in range(n_mm):
        x = x_off + i / mm_per_px
        length = (4.0 if i % 10 == 0 else 2.8 if i % 5 == 0 else 1.8) / mm_per_px
        ticks.append(
            np.array(
                [
                    [x - tick_w / 2, y0],
                    [x + tick_w / 2, y0],
                    [x + tick_w / 2, y0 + length],
                    [x - tick_w / 2, y0 + length],
                ]
            )
        )
    cov = _coverage_polys(img.shape, ticks)
    img[:] = img * (1 - cov) + cov * (0.25 * level)
    canvas = np.zeros(img.shape, np.uint8)
    scale = max(0.4, 2.2 / mm_per_px / 30.0)
    for i in range(0, n_mm, 10):
        x = x_off + i / mm_per_px
        cv2.putText(
            canvas,
            str(i // 10),
            (int(x + 2), int(y0 + 7.0 / mm_per_px)),
            cv2.FONT_HERSHEY_SIMPLEX,
            scale,
            255,
            max(1, int(scale * 2)),
            cv2.LINE_AA,
        )
    cov = canvas.astype(np.float32) / 255.0
    img[:] = img * (1 - cov) + cov * (0.25 * level)


def _draw_clutter(
    img: np.ndarray, n: int, mm_per_px: float, level: float, rng: np.random.Generator
) -> None:
    h, w = img.shape
    for _ in range(n):
        kind = rng.choice(["blob", "scratch", "speck"], p=[0.4, 0.4, 0.2])
        cx, cy = rng.uniform(0, w), rng.uniform(0, h)
        canvas = np.zeros(img.shape, np.uint8)
        if kind == "blob":
            ax = (int(rng.uniform(0.8, 4.0) / mm_per_px), int(rng.uniform(0.8, 4.0) / mm_per_px))
            cv2.ellipse(
                canvas, (int(cx), int(cy)), ax, rng.uniform(0, 180), 0, 360, 255, -1, cv2.LINE_AA
            )
            canvas = cv2.GaussianBlur(canvas, (0, 0), max(1.0, 0.3 / mm_per_px))
            target = level * rng.uniform(0.45, 0.8)
        elif kind == "scratch":
            length = rng.uniform(1.5, 6.0) / mm_per_px
            ang = rng.uniform(0, np.pi)
            p0 = (cx - 0.5 * length * np.cos(ang), cy - 0.5 * length * np.sin(ang))
            p1 = (cx + 0.5 * length * np.cos(ang), cy + 0.5 * length * np.sin(ang))
            th = max(1, int(round(rng.uniform(0.08, 0.2) / mm_per_px)))
            cv2.line(
                canvas, (int(p0[0]), int(p0[1])), (int(p1[0]), int(p1[1])), 255, th, cv2.LINE_AA
            )
            target = level * rng.uniform(0.55, 0.8)
        else:
            r = max(1, int(rng.uniform(0.1, 0.5) / mm_per_px))
            cv2.circle(canvas, (int(cx), int(cy)), r, 255, -1, cv2.LINE_AA)
            target = min(255.0, level * rng.uniform(1.15, 1.35))
        cov = canvas.astype(np.float32) / 255.0
        img[:] = img * (1 - cov) + cov * target


def render(
    *,
    kappa_per_m: float,
    x_b_mm: float,
    mm_per_px: float,
    seed: int,
    **options: Any,
) -> tuple[np.ndarray, dict[str, Any]]:
    """Render a top-view camera frame of the bending tip, with its ground truth.

    Parameters
    ----------
    kappa_per_m : float
        Curvature of the bending segment (1/m), positive toward the notch side.
    x_b_mm : float
        Bending length X_b (mm): arc length from the junction to the free tip.
    mm_per_px : float
        Pixel spacing in the wire's plane (mm per pixel), e.g. 0.03 to 0.1.
    seed : int
        Seed of every random choice (noise, lighting, clutter).
    **options
        ``width``, ``height`` (default 1440 x 1080);
        ``heading_deg`` (0: travel direction of the straight segment where it begins inside the
        clamp, degrees counter-clockwise on screen from +x; with ``precurvature_per_m`` the wire
        leaves the clamp face turned from it, see :func:`centreline_px`);
        ``direction`` (+1: the notch side is screen-left of the travel direction, so a positive
        kappa turns left on screen; -1: screen-right);
        ``precurvature_per_m`` (0: residual curvature of the non-bending segment);
        ``straight_length_mm`` (15: visible non-bending length from the clamp face to the junction);
        ``start_px`` ((x, y) of the clamp face centre; default places the wire in the frame);
        ``wire_diameter_mm`` (0.48);
        ``noise`` (2.0: Gaussian sensor noise, grey levels of 255);
        ``blur`` (1.0: optical blur, Gaussian sigma in pixels);
        ``lighting`` (0.5: strength of the uneven illumination, 0 = flat);
        ``specular`` (0.35: amplitude of the specular line along the wire, fraction of the wire's
        contrast);
        ``shadow`` (0.12: darkening of the wire's soft shadow, 0 = none);
        ``shadow_offset_mm`` (2.0);
        ``ruler`` (False: a mm ruler strip near the bottom edge);
        ``clutter`` (0: number of blobs, scratches and specks);
        ``clamp`` (True: draw the clamp block the wire leaves from);
        ``polarity`` ("dark": dark wire on a bright table; "bright": bright wire on dark).

    Returns
    -------
    image : ndarray, uint8, (height, width)
        The grey frame.
    truth : dict
        ``kappa_per_m``, ``x_b_mm``, ``mm_per_px``, ``direction``, ``notch_side``
        ("left"/"right" on screen), ``turn`` (the screen turn, "left"/"right"/"straight"),
        ``heading_deg``, ``tip_heading_deg``, ``bend_angle_deg`` (signed like kappa),
        ``start_px`` (clamp face), ``junction_px``, ``tip_px`` (centre of the flat tip end),
        ``tip_in_view``, ``precurvature_per_m``, ``straight_length_mm``, ``wire_diameter_mm``,
        ``seed`` and the options used. Pixel coordinates are (x, y), y down.
    """
    known = {
        "width",
        "height",
        "heading_deg",
        "direction",
        "precurvature_per_m",
        "straight_length_mm",
        "start_px",
        "wire_diameter_mm",
        "noise",
        "blur",
        "lighting",
        "specular",
        "shadow",
        "shadow_offset_mm",
        "ruler",
        "clutter",
        "clamp",
        "polarity",
    }
    unknown = sorted(set(options) - known)
    if unknown:
        raise TypeError(
            f"unknown render option(s): {', '.join(unknown)}; valid: {', '.join(sorted(known))}"
        )
    if mm_per_px <= 0:
        raise ValueError(f"mm_per_px must be > 0, got {mm_per_px}")
    if x_b_mm <= 0:
        raise ValueError(f"x_b_mm must be > 0, got {x_b_mm}")
    width = int(options.get("width", DEFAULT_SIZE[0]))
    height = int(options.get("height", DEFAULT_SIZE[1]))
    heading_deg = float(options.get("heading_deg", 0.0))
    direction = int(options.get("direction", 1))
    pre = float(options.get("precurvature_per_m", 0.0))
    straight_mm = float(options.get("straight_length_mm", 15.0))
    diam = float(options.get("wire_diameter_mm", WIRE_DIAMETER_MM))
    noise = float(options.get("noise", 2.0))
    blur = float(options.get("blur", 1.0))
    lighting = float(options.get("lighting", 0.5))
    specular = float(options.get("specular", 0.35))
    shadow = float(options.get("shadow", 0.12))
    shadow_off = float(options.get("shadow_offset_mm", 2.0))
    ruler = bool(options.get("ruler", False))
    clutter = int(options.get("clutter", 0))
    clamp = bool(options.get("clamp", True))
    polarity = str(options.get("polarity", "dark"))
    if polarity not in ("dark", "bright"):
        raise ValueError(f"polarity must be 'dark' or 'bright', got {polarity!r}")
    rng = np.random.default_rng(seed)

    hidden_mm = 12.0
    geom = dict(
        kappa_per_m=kappa_per_m,
        x_b_mm=x_b_mm,
        mm_per_px=mm_per_px,
        heading_deg=heading_deg,
        direction=direction,
        precurvature_per_m=pre,
        straight_length_mm=straight_mm,
        hidden_length_mm=hidden_mm,
    )
    start_px = options.get("start_px")
    if start_px is None:
        probe = centreline_px(**geom, start_px=(0.0, 0.0), step_px=2.0)
        vis = probe["s_mm"] >= 0
        xs, ys = probe["x"][vis], probe["y"][vis]
        lo_x, hi_x, lo_y, hi_y = xs.min(), xs.max(), ys.min(), ys.max()
        sx = 0.5 * (width - 1) - 0.5 * (lo_x + hi_x)
        sy = 0.5 * (height - 1) - 0.5 * (lo_y + hi_y)
        margin = 0.08 * min(width, height)
        if hi_x - lo_x > width - 2 * margin:  # too wide: keep the clamp face in view
            sx = float(np.clip(sx, margin - 0.0, width - 1 - margin))
            sx = float(np.clip(sx, margin, width - 1 - margin))
        if hi_y - lo_y > height - 2 * margin:
            sy = float(np.clip(sy, margin, height - 1 - margin))
        start_px = (float(sx), float(sy))
    start_px = (float(start_px[0]), float(start_px[1]))
    line = centreline_px(**geom, start_px=start_px, step_px=0.25)

    # --- background: table, lighting, ruler, clutter --------------------------------------
    bg_level, wire_level = (190.0, 62.0) if polarity == "dark" else (55.0, 185.0)
    img = np.full((height, width), bg_level, np.float32)
    light = _lighting_field(width, height, lighting, rng)
    if ruler:
        _draw_ruler(img, mm_per_px, bg_level, rng)
    if clutter:
        _draw_clutter(img, clutter, mm_per_px, bg_level, rng)

    # --- exact signed distance to the centreline in a band around it ----------------------
    r_px = 0.5 * diam / mm_per_px
    pts = np.stack([line["x"], line["y"]], axis=1)
    band = np.zeros((height, width), np.uint8)
    poly = np.round(pts * 16).astype(np.int32).reshape(-1, 1, 2)
    half = int(math.ceil(r_px + 3))
    cv2.polylines(band, [poly], False, 255, thickness=2 * half + 1, shift=4)
    by, bx = np.nonzero(band)
    q = np.stack([bx, by], axis=1).astype(np.float64)
    tree = cKDTree(pts)
    _, idx = tree.query(q)
    psi = line["psi_rad"][idx]
    tx, ty = np.cos(psi), -np.sin(psi)
    dx, dy = q[:, 0] - pts[idx, 0], q[:, 1] - pts[idx, 1]
    along = dx * tx + dy * ty
    perp = (
        -dx * ty + dy * tx
    )  # screen-left of travel is negative here; sign only matters for shading
    cover = np.clip(r_px + 0.5 - np.abs(perp), 0.0, 1.0)
    last = idx == len(pts) - 1
    cover = np.where(last, cover * np.clip(0.5 - along, 0.0, 1.0), cover)
    u = np.clip(perp / r_px, -1, 1)
    # specular line: its position across the wire follows the local normal against the light
    light_dir = np.array([math.cos(0.7), math.sin(0.7)])
    ndot = (-ty) * light_dir[0] + tx * light_dir[1]
    u_s = 0.45 * ndot
    sw = 0.18
    wire_val = wire_level + (bg_level - wire_level) * (
        0.10 * u**2 + specular * np.exp(-0.5 * ((u - u_s) / sw) ** 2)
    ) * (1 if polarity == "dark" else -1)

    # --- shadow -----------------------------------------------------------------------------
    if shadow > 0:
        cov_img = np.zeros((height, width), np.float32)
        cov_img[by, bx] = cover
        off = shadow_off / mm_per_px
        m = np.float32([[1, 0, off * 0.6], [0, 1, off * 0.8]])
        sh = cv2.warpAffine(cov_img, m, (width, height))
        sh = cv2.GaussianBlur(sh, (0, 0), max(1.0, 0.35 / mm_per_px))
        img *= 1.0 - shadow * np.clip(sh * 2.0, 0, 1)

    # --- wire on top, then the clamp ----------------------------------------------------------
    vals = img[by, bx]
    img[by, bx] = vals * (1 - cover) + cover * wire_val.astype(np.float32)
    if clamp:
        hw = 2.5 / mm_per_px
        psi0 = math.radians(heading_deg)
        t0 = np.array([math.cos(psi0), -math.sin(psi0)])
        n0 = np.array([-t0[1], t0[0]])
        p = np.array(start_px)
        far = (width + height) * 2.0
        quad = np.array([p + hw * n0, p - hw * n0, p - hw * n0 - far * t0, p + hw * n0 - far * t0])
        cov = _coverage_polys((height, width), [quad])
        clamp_level = 0.5 * bg_level if polarity == "dark" else 2.4 * bg_level
        img[:] = img * (1 - cov) + cov * clamp_level
        # a bright chamfer along the clamp face
        face = np.array(
            [
                p + hw * n0,
                p - hw * n0,
                p - hw * n0 - 0.25 / mm_per_px * t0,
                p + hw * n0 - 0.25 / mm_per_px * t0,
            ]
        )
        cov = _coverage_polys((height, width), [face])
        img[:] = img * (1 - cov) + cov * (0.8 * bg_level)

    img *= light
    if blur > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur)
    if noise > 0:
        img += rng.normal(0.0, noise, img.shape).astype(np.float32)
    image = np.clip(np.rint(img), 0, 255).astype(np.uint8)

    # --- truth --------------------------------------------------------------------------------
    junction = _point_at(line, straight_mm)
    tip = (float(line["x"][-1]), float(line["y"][-1]))
    psi_tip = float(line["psi_rad"][-1])
    inside = (0 <= tip[0] <= width - 1) and (0 <= tip[1] <= height - 1)
    signed_screen = direction * kappa_per_m
    turn = "straight" if abs(kappa_per_m) < 1e-12 else ("left" if signed_screen > 0 else "right")
    truth = {
        "kappa_per_m": float(kappa_per_m),
        "radius_mm": float(1e3 / abs(kappa_per_m)) if kappa_per_m else math.inf,
        "x_b_mm": float(x_b_mm),
        "mm_per_px": float(mm_per_px),
        "direction": direction,
        "notch_side": "left" if direction == 1 else "right",
        "turn": turn,
        "heading_deg": heading_deg,
        "tip_heading_deg": float(math.degrees(math.atan2(math.sin(psi_tip), math.cos(psi_tip)))),
        "bend_angle_deg": float(math.degrees(kappa_per_m * 1e-3 * x_b_mm)),
        "start_px": [start_px[0], start_px[1]],
        "junction_px": [junction[0], junction[1]],
        "tip_px": [tip[0], tip[1]],
        "tip_in_view": bool(inside),
        "precurvature_per_m": pre,
        "straight_length_mm": straight_mm,
        "wire_diameter_mm": diam,
        "width": width,
        "height": height,
        "seed": int(seed),
        "options": {
            "noise": noise,
            "blur": blur,
            "lighting": lighting,
            "specular": specular,
            "shadow": shadow,
            "shadow_offset_mm": shadow_off,
            "ruler": ruler,
            "clutter": clutter,
            "clamp": clamp,
            "polarity": polarity,
        },
    }
    return image, truth


# --------------------------------------------------------------------------------------------
# checkerboard through a distorted lens
# --------------------------------------------------------------------------------------------
def render_checkerboard(
    *,
    pattern: tuple[int, int] = (9, 6),
    square_mm: float = 5.0,
    camera_matrix: np.ndarray | None = None,
    dist_coeffs: np.ndarray | None = None,
    rvec: tuple[float, float, float] = (0.0, 0.0, 0.0),
    tvec: tuple[float, float, float] | None = None,
    image_size: tuple[int, int] = (720, 540),
    blur: float = 0.8,
    noise: float = 1.5,
    seed: int = 0,
) -> tuple[np.ndarray, dict[str, Any]]:
    """Render a checkerboard seen by a pinhole camera with OpenCV-model lens distortion.

    Parameters
    ----------
    pattern : (cols, rows)
        Inner corners per row and per column (OpenCV's ``patternSize``); the board has
        (cols + 1) x (rows + 1) squares plus a white margin of one square.
    square_mm : float
        Side of one square.
    camera_matrix : (3, 3) array, optional
        Intrinsics K; default fx = fy = 1.1 * width, principal point near the centre.
    dist_coeffs : array (k1, k2, p1, p2, k3), optional
        Distortion; default (-0.18, 0.05, 0.0008, -0.0005, 0.0).
    rvec, tvec : 3-vectors
        Board pose (Rodrigues rotation, translation in mm) in the camera frame; the board's
        origin is its first inner corner and it lies in its z = 0 plane. Default tvec centres the
        board at a distance where it fills about 60 % of the frame.
    image_size : (width, height)
    blur, noise : float
        Gaussian blur sigma (px) and noise std (grey levels).
    seed : int

    Returns
    -------
    image : ndarray uint8 (height, width)
    truth : dict
        ``camera_matrix``, ``dist_coeffs``, ``rvec``, ``tvec``, ``corners_px`` (distorted image
        positions of the inner corners in OpenCV's order, (x, y), y down), ``pattern``,
        ``square_mm``, ``image_size``, ``mm_per_px_center`` (board-plane mm per undistorted pixel
        at the principal point for a fronto-parallel board: tvec_z / f).
    """
    w, h = image_size
    cols, rows = pattern
    if camera_matrix is None:
        f = 1.1 * w
        camera_matrix = np.array(
            [[f, 0, 0.5 * (w - 1) + 3.0], [0, f, 0.5 * (h - 1) - 2.0], [0, 0, 1]]
        )
    k = np.asarray(camera_matrix, np.float64)
    d = np.asarray(
        dist_coeffs if dist_coeffs is not None else (-0.18, 0.05, 0.0008, -0.0005, 0.0), np.float64
    ).ravel()
    if tvec is None:
        board_w = (cols + 1) * square_mm
        z = k[0, 0] * board_w / (0.6 * w)
        tvec = (-(cols - 1) * square_mm / 2, -(rows - 1) * square_mm / 2, z)
    rv = np.asarray(rvec, np.float64).reshape(3)
    tv = np.asarray(tvec, np.float64).reshape(3)
    rng = np.random.default_rng(seed)

    # for every pixel: undistort to a normalised ray, intersect with the board plane
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    pix = np.stack([xx.ravel(), yy.ravel()], axis=1).reshape(-1, 1, 2)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-10)
    norm = cv2.undistortPoints(pix, k, d, None, None, None, crit).reshape(-1, 2)
    r, _ = cv2.Rodrigues(rv)
    hmat = np.column_stack([r[:, 0], r[:, 1], tv])  # normalised = H @ (X, Y, 1)
    hinv = np.linalg.inv(hmat)
    ray = np.column_stack([norm, np.ones(len(norm))])
    bxy = ray @ hinv.T
    bx = (bxy[:, 0] / bxy[:, 2]).reshape(h, w)
    by = (bxy[:, 1] / bxy[:, 2]).reshape(h, w)
    # footprint of one pixel on the board, for anti-aliasing
    fx = np.hypot(np.gradient(bx, axis=1), np.gradient(by, axis=1))
    fy = np.hypot(np.gradient(bx, axis=0), np.gradient(by, axis=0))
    foot = np.maximum(0.5 * (fx + fy), 1e-6)
    u = bx / square_mm + 1.0  # squares counted from the board's outer corner
    v = by / square_mm + 1.0

    def smooth_sign(t: np.ndarray, n_sq: int) -> np.ndarray:
        # +1/-1 alternating per unit interval, with a linear ramp one footprint wide at the
        # inner edges (the board's outer edge is left hard: the blur smooths it)
        fl = np.floor(t)
        frac = t - fl
        dist = np.minimum(frac, 1 - frac) * square_mm / foot
        outer = ((fl <= 0) & (frac < 0.5)) | ((fl >= n_sq - 1) & (frac > 0.5))
        dist = np.where(outer, 1.0, dist)
        parity = np.where(fl % 2 == 0, 1.0, -1.0)
        return parity * np.clip(dist * 2.0, 0.0, 1.0)

    check = smooth_sign(u, cols + 1) * smooth_sign(v, rows + 1)
    inside = (u >= 0) & (u <= cols + 1) & (v >= 0) & (v <= rows + 1)
    margin = (u >= -1) & (u <= cols + 2) & (v >= -1) & (v <= rows + 2)
    val = np.where(inside, 0.5 - 0.5 * check, 1.0)  # (0,0) square dark
    img = np.where(margin, 40 + 180 * val, 110.0).astype(np.float32)
    if blur > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur)
    if noise > 0:
        img += rng.normal(0, noise, img.shape).astype(np.float32)
    image = np.clip(np.rint(img), 0, 255).astype(np.uint8)

    obj = np.zeros((rows * cols, 3))
    obj[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square_mm
    corners, _ = cv2.projectPoints(obj, rv, tv, k, d)
    truth = {
        "camera_matrix": k.tolist(),
        "dist_coeffs": d.tolist(),
        "rvec": rv.tolist(),
        "tvec": tv.tolist(),
        "corners_px": corners.reshape(-1, 2).tolist(),
        "pattern": [cols, rows],
        "square_mm": square_mm,
        "image_size": [w, h],
        "mm_per_px_center": float(tv[2] / k[0, 0]),
    }
    return image, truth


def checkerboard_views(
    n: int = 8,
    *,
    seed: int = 0,
    pattern: tuple[int, int] = (9, 6),
    square_mm: float = 5.0,
    image_size: tuple[int, int] = (720, 540),
    camera_matrix: np.ndarray | None = None,
    dist_coeffs: np.ndarray | None = None,
    noise: float = 1.5,
) -> list[tuple[np.ndarray, dict[str, Any]]]:
    """``n`` views of one board by one camera; the first is fronto-parallel (the working plane).

    Returns a list of ``(image, truth)`` from :func:`render_checkerboard`; the later views are
    tilted up to about 30 deg and shifted, so that a calibration can separate focal length from
    distortion.
    """
    rng = np.random.default_rng(seed)
    w, h = image_size
    cols, rows = pattern
    out = []
    for i in range(n):
        if i == 0:
            rv = (0.0, 0.0, 0.0)
            tv = None
        else:
            rv = tuple(rng.uniform(-0.5, 0.5, 2).tolist() + [rng.uniform(-0.3, 0.3)])
            f = 1.1 * w if camera_matrix is None else float(np.asarray(camera_matrix)[0, 0])
            z = f * (cols + 1) * square_mm / (rng.uniform(0.55, 0.75) * w)
            cx = -(cols - 1) * square_mm / 2 + rng.uniform(-0.12, 0.12) * z * w / f
            cy = -(rows - 1) * square_mm / 2 + rng.uniform(-0.12, 0.12) * z * h / f
            tv = (cx, cy, z)
        out.append(
            render_checkerboard(
                pattern=pattern,
                square_mm=square_mm,
                camera_matrix=camera_matrix,
                dist_coeffs=dist_coeffs,
                rvec=rv,
                tvec=tv,
                image_size=image_size,
                noise=noise,
                seed=seed * 100 + i,
            )
        )
    return out


# --------------------------------------------------------------------------------------------
# bundled samples
# --------------------------------------------------------------------------------------------
SAMPLE_FRAMES: list[dict[str, Any]] = [
    # name, render kwargs (sensor noise 1 grey level keeps the PNGs small enough to ship)
    {
        "name": "tip_k10_xb50",
        "kappa_per_m": 10.0,
        "x_b_mm": 50.0,
        "mm_per_px": 0.06,
        "seed": 1,
        "noise": 1.0,
    },
    {
        "name": "tip_k25_xb40_right",
        "kappa_per_m": 25.0,
        "x_b_mm": 40.0,
        "mm_per_px": 0.05,
        "seed": 2,
        "direction": -1,
        "heading_deg": 12.0,
        "noise": 1.0,
    },
    {
        "name": "tip_k3_xb60_ruler",
        "kappa_per_m": 3.0,
        "x_b_mm": 60.0,
        "mm_per_px": 0.08,
        "seed": 3,
        "ruler": True,
        "heading_deg": -8.0,
        "noise": 1.0,
    },
    {
        "name": "tip_k40_xb30_clutter",
        "kappa_per_m": 40.0,
        "x_b_mm": 30.0,
        "mm_per_px": 0.04,
        "seed": 4,
        "clutter": 12,
        "heading_deg": 90.0,
        "noise": 1.0,
    },
    {
        "name": "tip_straight_xb50",
        "kappa_per_m": 0.0,
        "x_b_mm": 50.0,
        "mm_per_px": 0.07,
        "seed": 5,
        "heading_deg": 5.0,
        "noise": 1.0,
    },
    {
        "name": "tip_k15_xb75_tip_out",
        "kappa_per_m": 15.0,
        "x_b_mm": 75.0,
        "mm_per_px": 0.03,
        "seed": 6,
        "heading_deg": -15.0,
        "start_px": (60.0, 700.0),
        "noise": 1.0,
    },
    {
        "name": "tip_k20_xb45_noisy",
        "kappa_per_m": 20.0,
        "x_b_mm": 45.0,
        "mm_per_px": 0.09,
        "seed": 7,
        "noise": 5.0,
        "blur": 1.8,
        "lighting": 0.9,
        "heading_deg": 170.0,
        "width": 960,
        "height": 720,
    },
]

RAMP = {
    "x_b_mm": 30.0,
    "mm_per_px": 0.1,
    "n_frames": 12,
    "fps": 5.0,
    "kappa_max_per_m": 30.0,
    "width": 640,
    "height": 480,
    "heading_deg": 0.0,
    "start_px": (40.0, 400.0),
    "straight_length_mm": 8.0,
    "noise": 1.0,
}


def cluttered_sweep(seed: int, n: int) -> list[dict[str, Any]]:
    """:func:`render`'s keyword arguments for ``n`` random frames far from the accuracy
    benchmark's: curvature 0-60 1/m (a tenth straight), X_b 10-80 mm, 0.03-0.2 mm/px, noise
    0-8, blur 0-3 px, both directions, any heading, both polarities, 0, 5 or 15 clutter items,
    a ruler in a quarter of them, uneven lighting; 960 x 720 px. The same ``seed`` gives the
    same frames (``benchmarks/tip_stress.py``; the tests take single frames of it)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        out.append(dict(
            kappa_per_m=float(rng.choice([0, rng.uniform(0, 60)], p=[0.1, 0.9])),
            x_b_mm=float(rng.uniform(10, 80)), mm_per_px=float(rng.uniform(0.03, 0.2)),
            seed=int(rng.integers(1e6)), noise=float(rng.uniform(0, 8)),
            blur=float(rng.uniform(0, 3)), direction=int(rng.choice([-1, 1])),
            heading_deg=float(rng.uniform(-180, 180)),
            polarity=str(rng.choice(["dark", "bright"])),
            clutter=int(rng.choice([0, 0, 5, 15])), ruler=bool(rng.random() < 0.25),
            lighting=float(rng.uniform(0, 1)), width=960, height=720))
    return out


def ramp_render(frame: int, kappa_per_m: float) -> tuple[np.ndarray, dict[str, Any]]:
    """Render frame ``frame`` of the stroke-ramp sequence at curvature ``kappa_per_m``."""
    r = RAMP
    return render(
        kappa_per_m=kappa_per_m,
        x_b_mm=r["x_b_mm"],
        mm_per_px=r["mm_per_px"],
        seed=100 + frame,
        width=r["width"],
        height=r["height"],
        heading_deg=r["heading_deg"],
        start_px=r["start_px"],
        straight_length_mm=r["straight_length_mm"],
        noise=r["noise"],
    )


def ramp_truth() -> list[dict[str, float]]:
    """Truth of the bundled stroke-ramp sequence: one dict per frame.

    The tendon stroke rises linearly from 0; the curvature follows the packaged bending model
    (:func:`coast_vision.model.curvature`) when it is importable, else a linear kappa ramp (the
    ``kappa_source`` key says which).
    """
    n = RAMP["n_frames"]
    t = np.arange(n) / RAMP["fps"]
    kappa = np.linspace(0.0, RAMP["kappa_max_per_m"], n)
    source = "linear"
    x_t = np.full(n, math.nan)
    try:  # stroke from the model for the same curvature (the model is one-to-one above kappa_pc)
        from ..model import load_params, tendon_stroke

        params = load_params()
        x_t = np.asarray(tendon_stroke(kappa, RAMP["x_b_mm"], 0.0, params), float)
        source = "model"
    except Exception:  # noqa: BLE001 - the ramp works without the model
        pass
    return [
        {
            "frame": i,
            "t_s": float(t[i]),
            "x_t_mm": float(x_t[i]),
            "x_b_mm": RAMP["x_b_mm"],
            "x_d_mm": 0.0,
            "kappa_per_m": float(kappa[i]),
            "kappa_source": source,
        }
        for i in range(n)
    ]


def write_samples(out_dir: str | Path) -> list[Path]:
    """Write the bundled sample frames, their truth JSON and the stroke-ramp folder.

    Parameters
    ----------
    out_dir : path
        Destination (``sample_images/camera`` in the source tree).

    Returns
    -------
    list of Path
        Every file written.
    """
    out = Path(out_dir)
    written: list[Path] = []
    for spec in SAMPLE_FRAMES:
        kw = dict(spec)
        name = kw.pop("name")
        image, truth = render(**kw)
        truth["name"] = name
        write_image_atomic(out / f"{name}.png", image)
        write_json_atomic(out / f"{name}.json", truth)
        written += [out / f"{name}.png", out / f"{name}.json"]
    ramp_dir = out / "ramp"
    rows = ramp_truth()
    frames_truth = []
    for row in rows:
        image, truth = ramp_render(row["frame"], row["kappa_per_m"])
        p = ramp_dir / f"frame_{row['frame']:03d}.png"
        write_image_atomic(p, image)
        written.append(p)
        frames_truth.append(
            {
                **row,
                "junction_px": truth["junction_px"],
                "tip_px": truth["tip_px"],
                "tip_in_view": truth["tip_in_view"],
            }
        )
    buf = _io.StringIO()
    cols = ["frame", "t_s", "x_t_mm", "x_b_mm", "x_d_mm", "kappa_per_m"]
    wr = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore", lineterminator="\n")
    wr.writeheader()
    for row in rows:
        wr.writerow({c: (f"{row[c]:.6g}" if isinstance(row[c], float) else row[c]) for c in cols})
    write_text_atomic(ramp_dir / "truth.csv", buf.getvalue())
    write_json_atomic(
        ramp_dir / "truth.json",
        {"ramp": RAMP, "frames": frames_truth, "mm_per_px": RAMP["mm_per_px"]},
    )
    written += [ramp_dir / "truth.csv", ramp_dir / "truth.json"]
    board_dir = out / "checkerboard"
    for i, (image, truth) in enumerate(
        checkerboard_views(5, seed=11, image_size=(640, 480), noise=1.0)
    ):
        write_image_atomic(board_dir / f"board_{i:02d}.png", image)
        written.append(board_dir / f"board_{i:02d}.png")
        if i == 0:
            write_json_atomic(board_dir / "truth.json", truth)
            written.append(board_dir / "truth.json")
    lines = [
        "# Camera samples (rendered by coast_vision.sim.camera; regenerate with",
        "# `python -m coast_vision.sim.camera sample_images/camera`)",
        "",
        "Top views of the bending tip, 8-bit PNG, each with its ground truth in NAME.json",
        "(kappa_per_m positive toward the notch side; `notch_side` says which screen side that is,",
        "pass it as `--notch-side`; pixel coordinates (x, y), y down).",
        "",
        "| frame | kappa (1/m) | X_b (mm) | mm/px | notch side | notes |",
        "|---|---|---|---|---|---|",
    ]
    for spec in SAMPLE_FRAMES:
        notes = ", ".join(
            f"{k}={v}"
            for k, v in spec.items()
            if k not in ("name", "kappa_per_m", "x_b_mm", "mm_per_px", "seed", "direction")
        )
        side = "left" if spec.get("direction", 1) == 1 else "right"
        lines.append(
            f"| {spec['name']}.png | {spec['kappa_per_m']:g} | {spec['x_b_mm']:g} | "
            f"{spec['mm_per_px']:g} | {side} | {notes} |"
        )
    lines += [
        "",
        f"`ramp/`: a tendon-stroke ramp, {RAMP['n_frames']} frames of {RAMP['width']} x "
        f"{RAMP['height']} px at {RAMP['mm_per_px']} mm/px, X_b = {RAMP['x_b_mm']:g} mm, kappa "
        f"0 to {RAMP['kappa_max_per_m']:g} 1/m; truth in `ramp/truth.csv` (frame, t_s, x_t_mm,",
        "x_b_mm, x_d_mm, kappa_per_m; x_t from the packaged bending model) and `ramp/truth.json`.",
        "Try: `coast tip ramp --mm-per-px 0.1 --csv ramp.csv`.",
        "",
        "`checkerboard/`: 9 x 6 inner corners, 5 mm squares, seen through a lens with known",
        "distortion (`checkerboard/truth.json`, the first, fronto-parallel, view). Try:",
        "`coast calibrate checkerboard checkerboard --square-mm 5 --pattern 9x6 "
        "--out camera.toml`.",
        "",
    ]
    from . import finish_samples

    return finish_samples(out, written, lines)


def main(argv: list[str] | None = None) -> int:
    """``python -m coast_vision.sim.camera OUT_DIR``: write the samples (:func:`write_samples`)."""
    from . import samples_main

    return samples_main("camera", write_samples, argv)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
