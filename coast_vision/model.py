"""The bending-joint model of the modified COAST guidewire: kinematics, statics, friction, fit.

The model is the seed's Eq. (4), built as settled in ``shared/design/bending_model.md``
("Decisions")::

    X_t = dL_kin_mod(kappa, X_b) + F(X_b, X_d) * E I_out kappa / dy_t * L_total / (E_t pi r_t^2)

* ``dL_kin_mod`` (:func:`geometric_stroke`): the tendon leaves the internal tube (offset ``e0``
  toward the concave side), runs straight and tangent to the concave inner wall of the external
  tube, then lies on that wall (offset ``delta_w = r_i,out - r_t``) up to its anchor (offset
  ``e1``). With no wall contact the path is one chord. ``L_i`` is the same path at the
  pre-curvature ``kappa_pc``: ``dL_kin_mod = L(kappa_pc) - L(kappa)``. York's linear law
  ``(ybar + delta_w)(kappa - kappa_pc) X_b`` is the simple variant (``stroke_model = "york"``).
* The elastic stretch of the tendon (:func:`elastic_stroke_unit`, F = 1): tip tension
  ``E I_out kappa / dy_t`` with ``dy_t = ybar + r_i,out - r_t``, times ``L_total / (E_t A_t)``.
  ``elastic_reference = "kappa_minus_pc"`` uses ``kappa - kappa_pc`` instead of the seed's
  ``kappa``.
* The friction factor F of the seed's Eq. (3) (:func:`friction_factor`), the product of
  :func:`notch_friction_factor` (``eta ** N_f``), :func:`spool_friction_factor`
  (``exp(mu_inn 2 pi n_rot)``), :func:`proximal_friction_factor` (``exp(mu_inn alpha_o)``) and
  :func:`path_friction_factor` (``exp(mu_inn alpha_inn + mu_poly alpha_poly)`` with
  ``alpha_inn = alpha_path X_b / L_notch``).

Units: millimetres, 1/m, GPa and radians at every interface (the names carry them); SI inside.
Curvature is positive toward the notch (tendon) side. All model functions are vectorised: they
broadcast numpy arrays and return a float for scalar input. NaN inputs propagate to NaN outputs.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ParamsError, PlanError
from .settings import did_you_mean, load_toml, unknown_names

__all__ = [
    "ModelParams",
    "ModelDomainError",
    "ModelArgumentError",
    "NotchSection",
    "SectionProperties",
    "StrokeParts",
    "AxisLimits",
    "Transmission",
    "Mechanism",
    "notch_section",
    "n_notches",
    "section_properties",
    "tendon_path_length",
    "geometric_stroke",
    "york_stroke",
    "notch_tendon_shortening",
    "notch_curvature",
    "path_split",
    "elastic_stroke_unit",
    "n_rot",
    "notch_friction_factor",
    "spool_friction_factor",
    "proximal_friction_factor",
    "path_friction_factor",
    "friction_factor",
    "tendon_stroke",
    "stroke_parts",
    "curvature",
    "load_params",
    "load_mechanism",
    "params_from_mapping",
    "parse_overrides",
    "write_params_toml",
    "default_mechanism_path",
    "GroupRMSE",
    "ModelFit",
    "fit_bounds",
    "fit_params",
    "write_fit_report",
    "sweep_design",
]

_MM = 1e-3  # metres per millimetre
_GPA = 1e9  # pascal per GPa


class ModelDomainError(PlanError):
    """An input outside the model's domain (curvature below kappa_pc or past the notch hard stop,
    a bending length outside [0, notched length], a negative advancement)."""


class ModelArgumentError(ParamsError, ValueError):
    """A bad argument to a model or effects function (a ValueError too): arrays whose shapes do
    not broadcast together, a tolerance or an iteration cap out of range (or one too small for
    the root search to converge), a design that holds no point."""


# ----------------------------------------------------------------------------------------------
# Parameters
# ----------------------------------------------------------------------------------------------

_STROKE_MODELS = ("tangent_arc", "york")
_ELASTIC_REFERENCES = ("kappa", "kappa_minus_pc")


@dataclass(frozen=True)
class ModelParams:
    """Parameters of the bending-joint model (canonical keys of bending_model.md).

    Defaults are the seed's Table I and its hand-tuned friction values; the angles, wound length,
    ``e0_mm`` and ``e1_mm`` are assumptions (see the design notes). Construct with keywords, from
    a TOML file (:func:`load_params`) or a mapping (:func:`params_from_mapping`); every value is
    checked against its physical range (:class:`~coast_vision.errors.ParamsError` names the key).

    Attributes
    ----------
    E_gpa, E_t_gpa : float
        Young's modulus of the nitinol tubes and of the tendon [GPa].
    od_out_mm, id_out_mm : float
        External (notched) tube diameters [mm].
    notch_depth_mm, notch_height_mm, notch_spacing_mm : float
        Depth of cut from the outer surface, axial width of a cut, uncut length between cuts [mm].
    notched_length_mm : float
        Length of the notched section (the longest bending segment) [mm].
    od_in_mm, id_in_mm : float
        Internal tube diameters [mm].
    tendon_od_mm, tendon_length_mm : float
        Tendon diameter and length L_total [mm].
    eta : float
        Per-notch friction factor (>= 1).
    mu_inn, mu_poly : float
        Friction coefficients of the tendon on the internal tube and on the polyimide tube.
    kappa_pc_per_m : float
        Machining pre-curvature of the notched section [1/m] (>= 0; a curl toward the backbone
        would mirror the geometry, which is not modelled).
    alpha_o_rad, alpha_path_rad : float
        Wrap angle of the curved proximal part; total angle of the curved internal path [rad].
    spool_od_mm, wound_length_mm : float
        Spool diameter; guidewire length wound on the spool at X_d = 0 [mm].
    e0_mm, e1_mm : float or None
        Tendon-axis offset toward the concave side where it leaves the internal tube and at the
        tip anchor [mm]. ``None``: ``e0 = r_i,in - r_t`` (pulled against the internal lumen) and
        ``e1 = r_i,out - r_t`` (anchored on the wall).
    i_out_mm4 : float or None
        Second moment of area used in the elastic term [mm^4]; ``None`` = the notch-section value
        computed from the tube and notch dimensions (2.6635e-5 mm^4 for Table I).
    stroke_model : {"tangent_arc", "york"}
        Geometric stroke: tangent + arc tendon path (default) or York's linear law.
    elastic_reference : {"kappa", "kappa_minus_pc"}
        Curvature in the elastic term: the seed's ``kappa`` (default) or ``kappa - kappa_pc``.
    """

    E_gpa: float = 43.0
    E_t_gpa: float = 53.965
    od_out_mm: float = 0.480
    id_out_mm: float = 0.400
    notch_depth_mm: float = 0.341
    notch_height_mm: float = 0.290
    notch_spacing_mm: float = 0.270
    notched_length_mm: float = 75.0
    od_in_mm: float = 0.270
    id_in_mm: float = 0.190
    tendon_od_mm: float = 0.076
    tendon_length_mm: float = 525.0
    eta: float = 1.0065
    mu_inn: float = 0.26
    mu_poly: float = 0.70
    kappa_pc_per_m: float = 0.0
    alpha_o_rad: float = math.pi / 2
    alpha_path_rad: float = math.pi / 2
    spool_od_mm: float = 100.0
    wound_length_mm: float = 330.0
    e0_mm: float | None = None
    e1_mm: float | None = None
    i_out_mm4: float | None = None
    stroke_model: str = "tangent_arc"
    elastic_reference: str = "kappa"

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            object.__setattr__(self, f.name, _coerce(f.name, value))
        _validate(self)

    def replace(self, **changes: Any) -> ModelParams:
        """A copy with ``changes`` applied (validated; an unknown key is a ParamsError)."""
        _check_keys(changes, where="replace()")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """All keys and values (``None`` for the derived options)."""
        return dataclasses.asdict(self)

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        """The valid parameter keys."""
        return tuple(f.name for f in dataclasses.fields(cls))


_NUMERIC_OPTIONAL = ("e0_mm", "e1_mm", "i_out_mm4")
_STRING_KEYS = ("stroke_model", "elastic_reference")

# (low, high, low_inclusive, high_inclusive, meaning)
_RANGES: dict[str, tuple[float, float, bool, bool, str]] = {
    "E_gpa": (0.0, 1000.0, False, True, "Young's modulus of the tubes"),
    "E_t_gpa": (0.0, 1000.0, False, True, "Young's modulus of the tendon"),
    "od_out_mm": (0.0, 10.0, False, True, "external tube OD"),
    "id_out_mm": (0.0, 10.0, False, True, "external tube ID"),
    "notch_depth_mm": (0.0, 10.0, False, True, "depth of cut"),
    "notch_height_mm": (0.0, 10.0, False, True, "notch height"),
    "notch_spacing_mm": (0.0, 10.0, False, True, "uncut length between notches"),
    "notched_length_mm": (0.0, 1000.0, False, True, "notched length"),
    "od_in_mm": (0.0, 10.0, False, True, "internal tube OD"),
    "id_in_mm": (0.0, 10.0, False, True, "internal tube ID"),
    "tendon_od_mm": (0.0, 10.0, False, True, "tendon OD"),
    "tendon_length_mm": (0.0, 1e5, False, True, "tendon length"),
    "eta": (1.0, 1.1, True, True, "per-notch friction factor"),
    "mu_inn": (0.0, 2.0, True, True, "friction coefficient on the internal tube"),
    "mu_poly": (0.0, 2.0, True, True, "friction coefficient on the polyimide tube"),
    "kappa_pc_per_m": (0.0, 1000.0, True, True, "pre-curvature"),
    "alpha_o_rad": (0.0, 4 * math.pi, True, True, "proximal wrap angle"),
    "alpha_path_rad": (0.0, 4 * math.pi, True, True, "curved-path angle"),
    "spool_od_mm": (0.0, 1e4, False, True, "spool OD"),
    "wound_length_mm": (0.0, 1e5, True, True, "wound length at X_d = 0"),
    "i_out_mm4": (0.0, 1.0, False, True, "second moment of area"),
}


def _fmt_range(key: str) -> str:
    lo, hi, lo_in, hi_in, _ = _RANGES[key]
    return f"{'[' if lo_in else '('}{lo:g}, {hi:g}{']' if hi_in else ')'}"


def _check_keys(mapping: Mapping[str, Any], *, where: str) -> None:
    valid = ModelParams.keys()
    unknown = sorted(set(mapping) - set(valid))
    if unknown:
        loc = f" in {where}" if where else ""
        raise ParamsError(
            f"unknown model parameter(s){loc}: {unknown_names(unknown, valid)}; "
            f"valid keys are: {', '.join(valid)}"
        )


def _coerce(key: str, value: Any) -> Any:
    if key in _STRING_KEYS:
        if not isinstance(value, str):
            raise ParamsError(f"model parameter {key} must be a string, got {value!r}")
        return value.strip()
    if value is None:
        if key in _NUMERIC_OPTIONAL:
            return None
        raise ParamsError(f"model parameter {key} must be a number, got None")
    if isinstance(value, str):
        text = value.strip()
        if key in _NUMERIC_OPTIONAL and text.lower() in ("none", "auto", ""):
            return None
        try:
            value = float(text)
        except ValueError:
            raise ParamsError(f"model parameter {key} must be a number, got {value!r}") from None
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ParamsError(f"model parameter {key} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ParamsError(f"model parameter {key} must be finite, got {value!r}")
    return value


def _range_error(key: str, value: float, extra: str = "") -> ParamsError:
    meaning = _RANGES[key][4] if key in _RANGES else key
    msg = (
        f"model parameter {key} = {value:g} is out of range: {meaning} must be in {_fmt_range(key)}"
    )
    if extra:
        msg = f"model parameter {key} = {value:g} is out of range: {extra}"
    return ParamsError(msg)


def _validate(p: ModelParams) -> None:
    for key, (lo, hi, lo_in, hi_in, _) in _RANGES.items():
        v = getattr(p, key)
        if v is None:
            continue
        ok_lo = v >= lo if lo_in else v > lo
        ok_hi = v <= hi if hi_in else v < hi
        if not (ok_lo and ok_hi):
            if key == "kappa_pc_per_m" and v < 0:
                raise _range_error(
                    key,
                    v,
                    "must be >= 0; a pre-curvature toward the backbone mirrors the tendon "
                    "geometry (arm delta_w - ybar), which this model does not cover",
                )
            raise _range_error(key, v)
    if p.id_out_mm >= p.od_out_mm:
        raise _range_error("id_out_mm", p.id_out_mm, f"must be below od_out_mm = {p.od_out_mm:g}")
    if p.id_in_mm >= p.od_in_mm:
        raise _range_error("id_in_mm", p.id_in_mm, f"must be below od_in_mm = {p.od_in_mm:g}")
    if p.od_in_mm > p.id_out_mm:
        raise _range_error(
            "od_in_mm", p.od_in_mm, f"the internal tube must fit in id_out_mm = {p.id_out_mm:g}"
        )
    if p.tendon_od_mm >= p.id_in_mm:
        raise _range_error(
            "tendon_od_mm", p.tendon_od_mm, f"the tendon must fit in id_in_mm = {p.id_in_mm:g}"
        )
    if p.notch_depth_mm >= p.od_out_mm:
        raise _range_error(
            "notch_depth_mm", p.notch_depth_mm, f"must be in (0, od_out_mm = {p.od_out_mm:g})"
        )
    if p.notched_length_mm < p.notch_height_mm + p.notch_spacing_mm:
        raise _range_error(
            "notched_length_mm",
            p.notched_length_mm,
            "must hold at least one notch pitch (notch_height_mm + notch_spacing_mm)",
        )
    r_i_in, r_i_out, r_t = p.id_in_mm / 2, p.id_out_mm / 2, p.tendon_od_mm / 2
    if p.e0_mm is not None and abs(p.e0_mm) > r_i_in - r_t + 1e-12:
        raise _range_error(
            "e0_mm", p.e0_mm, f"|e0_mm| must be <= r_i,in - r_t = {r_i_in - r_t:g} mm"
        )
    if p.e1_mm is not None and abs(p.e1_mm) > r_i_out - r_t + 1e-12:
        raise _range_error(
            "e1_mm", p.e1_mm, f"|e1_mm| must be <= r_i,out - r_t = {r_i_out - r_t:g} mm"
        )
    if p.stroke_model not in _STROKE_MODELS:
        raise ParamsError(
            f"model parameter stroke_model = {p.stroke_model!r} is not one of {_STROKE_MODELS}"
        )
    if p.elastic_reference not in _ELASTIC_REFERENCES:
        raise ParamsError(
            f"model parameter elastic_reference = {p.elastic_reference!r} is not one of "
            f"{_ELASTIC_REFERENCES}"
        )
    props = section_properties(p)
    if p.kappa_pc_per_m >= props.kappa_max_per_m:
        raise _range_error(
            "kappa_pc_per_m",
            p.kappa_pc_per_m,
            f"must be below the notch hard stop {props.kappa_max_per_m:.4g} 1/m",
        )


# ----------------------------------------------------------------------------------------------
# Section properties
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class NotchSection:
    """Cross-section of a tube with one asymmetric notch (y toward the uncut backbone).

    Attributes
    ----------
    area_mm2 : float
        Remaining area.
    ybar_mm : float
        Neutral-axis (centroid) offset from the tube centre toward the backbone.
    i_mm4 : float
        Second moment of area about the neutral axis (parallel to the cut plane).
    case : str
        "lumen_intact" (d <= r_o - r_i), "lumen_open" (both segments), "solid" (d >= r_o + r_i).
    """

    area_mm2: float
    ybar_mm: float
    i_mm4: float
    case: str

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def _segment(r: float, d_c: float) -> tuple[float, float, float]:
    """Area, centroid and I about the centre of the part y >= d_c of a disc of radius r."""
    if d_c <= -r:
        return math.pi * r**2, 0.0, math.pi * r**4 / 4
    if d_c >= r:
        return 0.0, 0.0, 0.0
    a = math.acos(d_c / r)  # half angle phi/2
    phi = 2 * a
    area = r**2 * (phi - math.sin(phi)) / 2
    ybar = 4 * r * math.sin(a) ** 3 / (3 * (phi - math.sin(phi)))
    i0 = r**4 / 4 * (a - math.sin(a) * math.cos(a) + 2 * math.sin(a) ** 3 * math.cos(a))
    return area, ybar, i0


def notch_section(od_mm: float, id_mm: float, depth_mm: float) -> NotchSection:
    """Area, neutral-axis offset and second moment of a notched tube section (section 2).

    Parameters
    ----------
    od_mm, id_mm : float
        Tube diameters [mm], ``0 <= id < od``.
    depth_mm : float
        Depth of cut from the outer surface on the tendon side [mm], ``0 <= depth < od``.
        ``0`` gives the full annulus.

    Returns
    -------
    NotchSection
    """
    r_o, r_i = od_mm / 2, id_mm / 2
    if not (0 <= r_i < r_o) or not (0 <= depth_mm < od_mm):
        raise ParamsError(
            f"notch section needs 0 <= id < od and 0 <= depth < od, got od={od_mm}, id={id_mm}, "
            f"depth={depth_mm}"
        )
    d_c = depth_mm - r_o
    a_o, y_o, i_o = _segment(r_o, d_c)
    if depth_mm <= r_o - r_i:
        a_i, y_i, i_i = math.pi * r_i**2, 0.0, math.pi * r_i**4 / 4
        case = "lumen_intact"
    elif depth_mm >= r_o + r_i:
        a_i, y_i, i_i = 0.0, 0.0, 0.0
        case = "solid"
    else:
        a_i, y_i, i_i = _segment(r_i, d_c)
        case = "lumen_open"
    area = a_o - a_i
    ybar = (a_o * y_o - a_i * y_i) / area
    i_na = (i_o - i_i) - area * ybar**2
    return NotchSection(area_mm2=area, ybar_mm=ybar, i_mm4=i_na, case=case)


def n_notches(notched_length_mm: float, notch_height_mm: float, notch_spacing_mm: float) -> int:
    """Number of notches: ``round(L / (h + c))`` (134 for Table I).

    The alternative count with N cuts and N - 1 gaps, ``(L + c) / (h + c)``, gives the same
    integer for Table I.
    """
    return int(round(notched_length_mm / (notch_height_mm + notch_spacing_mm)))


@dataclass(frozen=True)
class SectionProperties:
    """Quantities derived from :class:`ModelParams` (mm unless named otherwise).

    Attributes
    ----------
    area_mm2, ybar_mm, i_notch_mm4 : float
        Notch section of the external tube.
    i_out_mm4 : float
        The value used in the elastic term (``params.i_out_mm4`` or the notch value).
    delta_w_mm : float
        Tendon-axis offset on the wall, ``r_i,out - r_t``.
    dy_t_mm : float
        Moment arm of the tendon about the neutral axis, ``ybar + delta_w`` (0.3413 mm).
    e0_mm, e1_mm : float
        Effective tendon offsets at the internal-tube exit and at the anchor.
    n_out : int
        Number of notches over the notched length.
    notches_per_mm : float
        ``n_out / notched_length``.
    theta_j_max_rad : float
        Per-notch closing angle ``h / (r_o + ybar)`` (hard stop).
    kappa_max_per_m : float
        Curvature at which the notches close (and well below ``1 / dy_t``).
    elastic_mm_per_inv_m : float
        Elastic stroke per 1/m of curvature with F = 1.
    """

    area_mm2: float
    ybar_mm: float
    i_notch_mm4: float
    i_out_mm4: float
    delta_w_mm: float
    dy_t_mm: float
    e0_mm: float
    e1_mm: float
    n_out: int
    notches_per_mm: float
    theta_j_max_rad: float
    kappa_max_per_m: float
    elastic_mm_per_inv_m: float

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@functools.lru_cache(maxsize=256)
def section_properties(params: ModelParams) -> SectionProperties:
    """Derived section and path quantities of ``params`` (cached; params are frozen)."""
    p = params
    sec = notch_section(p.od_out_mm, p.id_out_mm, p.notch_depth_mm)
    r_o, r_i = p.od_out_mm / 2, p.id_out_mm / 2
    r_t = p.tendon_od_mm / 2
    delta_w = r_i - r_t
    e0 = p.id_in_mm / 2 - r_t if p.e0_mm is None else p.e0_mm
    e1 = delta_w if p.e1_mm is None else p.e1_mm
    dy_t = sec.ybar_mm + delta_w
    n_out = n_notches(p.notched_length_mm, p.notch_height_mm, p.notch_spacing_mm)
    per_mm = n_out / p.notched_length_mm
    theta_j_max = p.notch_height_mm / (r_o + sec.ybar_mm)
    kappa_stop = per_mm * theta_j_max * 1e3  # 1/m
    offset_max = sec.ybar_mm + max(delta_w, abs(e0), abs(e1))
    kappa_max = min(kappa_stop, 0.5e3 / offset_max)
    i_out = sec.i_mm4 if p.i_out_mm4 is None else p.i_out_mm4
    # elastic stroke per 1/m, F = 1: E I kappa / dy_t * L / (E_t pi r_t^2), SI inside
    e_i = p.E_gpa * _GPA * i_out * _MM**4
    tension_per_kappa = e_i / (dy_t * _MM)  # N per (1/m)
    stretch_per_newton = p.tendon_length_mm * _MM / (p.E_t_gpa * _GPA * math.pi * (r_t * _MM) ** 2)
    elastic = tension_per_kappa * stretch_per_newton / _MM  # mm per (1/m)
    return SectionProperties(
        area_mm2=sec.area_mm2,
        ybar_mm=sec.ybar_mm,
        i_notch_mm4=sec.i_mm4,
        i_out_mm4=i_out,
        delta_w_mm=delta_w,
        dy_t_mm=dy_t,
        e0_mm=e0,
        e1_mm=e1,
        n_out=n_out,
        notches_per_mm=per_mm,
        theta_j_max_rad=theta_j_max,
        kappa_max_per_m=kappa_max,
        elastic_mm_per_inv_m=elastic,
    )


# ----------------------------------------------------------------------------------------------
# Input handling
# ----------------------------------------------------------------------------------------------


def _out(value: np.ndarray, scalar: bool) -> Any:
    return float(value) if scalar else value


def _is_scalar(*values: Any) -> bool:
    return all(np.ndim(v) == 0 for v in values)


def _check_domain(
    x: np.ndarray,
    name: str,
    lo: float,
    hi: float,
    unit: str,
    *,
    what: str,
    low: str = "",
    high: str = "",
    hint: str = "",
    tol: float = 0.0,
) -> np.ndarray:
    """The one domain check of the public model functions: refuse values outside ``[lo, hi]``.

    Parameters
    ----------
    x : ndarray
        The input.
    name : str
        The argument's name (it carries the unit: ``kappa_per_m``, ``x_b_mm``).
    lo, hi : float
        The valid range (``hi`` may be ``inf``).
    unit : str
        Unit of the range in the message.
    what : str
        What the argument is ("curvature", "bending length").
    low, high : str, optional
        Why a value below ``lo`` / above ``hi`` is outside the model (default: "outside" the
        range).
    hint : str, optional
        What to do, appended to the message.
    tol : float, optional
        Values within ``tol`` of the range (rounding) are accepted and clipped onto it.

    Returns
    -------
    ndarray
        ``x`` clipped to ``[lo, hi]``. NaN passes unchanged (NaN inputs propagate to NaN outputs).

    Raises
    ------
    ModelDomainError
        Naming the argument, its first value outside the range, and the range.
    """
    rng = f"[{lo:.6g}, {hi:.6g}] {unit}" if math.isfinite(hi) else f"[{lo:.6g}, inf) {unit}"
    for bad, reason in ((x < lo - tol, low), (x > hi + tol, high)):
        if np.any(bad):
            v = np.asarray(x)[bad].ravel()[0]
            said = f"{reason} (valid range {rng})" if reason else f"outside {rng}"
            raise ModelDomainError(
                f"{what} {name} = {v:g} is {said}" + (f"; {hint}" if hint else "")
            )
    return np.clip(x, lo, hi)


def _check_xb(x_b: np.ndarray, p: ModelParams) -> np.ndarray:
    return _check_domain(
        x_b,
        "x_b_mm",
        0.0,
        p.notched_length_mm,
        "mm",
        what="bending length",
        hint="the bending segment is at most the notched length; retract the internal tube no "
        "further than the notched section",
        tol=1e-9 * p.notched_length_mm,
    )


def _check_xd(x_d: np.ndarray) -> np.ndarray:
    return _check_domain(
        x_d, "x_d_mm", 0.0, math.inf, "mm", what="advancement", low="negative",
        hint="X_d starts at 0 mm",
    )


def _check_kappa(kappa: np.ndarray, p: ModelParams, *, low_pc: bool = True) -> np.ndarray:
    """Curvature in ``[kappa_pc, kappa_max]`` (``[0, kappa_max]`` with ``low_pc=False``)."""
    kmax = section_properties(p).kappa_max_per_m
    lo = p.kappa_pc_per_m if low_pc else 0.0
    low = (
        f"below the pre-curvature kappa_pc = {p.kappa_pc_per_m:g} 1/m"
        if low_pc
        else "negative (curvature is positive toward the notch side)"
    )
    k = np.asarray(kappa, dtype=float)
    gentle = bool(low_pc and p.kappa_pc_per_m > 0 and np.any((k >= 0) & (k < lo)))
    return _check_domain(
        kappa,
        "kappa_per_m",
        lo,
        kmax,
        "1/m",
        what="curvature",
        low=low,
        high=f"past the notch hard stop {kmax:.4g} 1/m",
        # (a gentler bend than the rest shape was told to roll the wire, which does not help)
        hint="the tendon only bends the joint further than its rest shape (the pre-curvature "
        "kappa_pc), so an arc gentler than that cannot be held: plan it as a straight, or check "
        "kappa_pc_per_m" if gentle else
        "the tendon bends the joint only toward the notch side, from its rest shape up to "
        "the notches closing (roll the wire 180 deg for the other side)",
        tol=1e-9 * max(1.0, lo),
    )


def _asfloat(x: Any) -> np.ndarray:
    return np.asarray(x, dtype=float)


def _shape_error(arrays: Mapping[str, Any], *, where: str) -> ModelArgumentError:
    """The error for inputs whose shapes do not broadcast together, naming each and its shape."""
    shapes = ", ".join(f"{name} {np.shape(v)}" for name, v in arrays.items())
    return ModelArgumentError(
        f"{where}: the shapes of {shapes} do not broadcast together; give arrays of one shape, "
        "scalars, or shapes that broadcast (e.g. (n, 1) against (m,) for a grid)"
    )


def _broadcast(*, where: str, **arrays: Any) -> list[np.ndarray]:
    """The inputs as float arrays broadcast together (:func:`numpy.broadcast_arrays`).

    Raises
    ------
    ModelArgumentError
        Shapes that do not broadcast, naming the arguments (the keywords) and their shapes.
    """
    values = [_asfloat(v) for v in arrays.values()]
    try:
        return np.broadcast_arrays(*values)
    except ValueError:
        raise _shape_error(dict(zip(arrays, values, strict=True)), where=where) from None


def _kappa_xb(kappa_per_m: Any, x_b_mm: Any, params: ModelParams, where: str, *,
              low_pc: bool = True) -> tuple[bool, np.ndarray, np.ndarray]:
    """(scalar, kappa, x_b) of a function of curvature and bending length: the two broadcast
    together (``where`` names the function in a shape error) and checked against the model's
    domain (:func:`_check_kappa`, :func:`_check_xb`)."""
    scalar = _is_scalar(kappa_per_m, x_b_mm)
    k, xb = _broadcast(kappa_per_m=kappa_per_m, x_b_mm=x_b_mm, where=where)
    return scalar, _check_kappa(k, params, low_pc=low_pc), _check_xb(xb, params)


def _check_tolerance(value: Any, name: str, *, where: str) -> float:
    """A tolerance: a finite number > 0 (0 or less can never be met; -1 was a math error)."""
    ok = not isinstance(value, bool) and isinstance(value, int | float | np.integer | np.floating)
    if not ok or not (math.isfinite(value) and value > 0):
        raise ModelArgumentError(
            f"{where}: {name} = {value!r} must be a finite number > 0 (an absolute tolerance); "
            "leave it out for the default"
        )
    return float(value)


def _check_count(value: Any, name: str, *, where: str, minimum: int = 1) -> int:
    """A count: an integer >= ``minimum`` (not a bool, not a float)."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ModelArgumentError(
            f"{where}: {name} = {value!r} must be an integer >= {minimum}"
        )
    return int(value)


# ----------------------------------------------------------------------------------------------
# Geometric stroke
# ----------------------------------------------------------------------------------------------


def tendon_path_length(kappa_per_m: Any, x_b_mm: Any, params: ModelParams) -> tuple[Any, Any, Any]:
    """Tendon length inside the bending segment, tangent + arc path (section 3.2).

    Parameters
    ----------
    kappa_per_m : array_like
        Neutral-axis curvature [1/m], in ``[0, kappa_max]`` (straight up to the notch hard stop;
        the path is geometry, so below ``kappa_pc`` too).
    x_b_mm : array_like
        Bending length (neutral-axis length of the segment) [mm], in ``[0, notched_length]``.
    params : ModelParams

    Returns
    -------
    length_mm, curved_mm, straight_mm : float or ndarray
        ``L = L_cur + L_str``. With no wall contact (``theta < beta_0 + beta_1``) the path is one
        chord and ``L_cur = 0``. At ``kappa <= 1e-9`` 1/m the exact straight limit
        ``sqrt(X_b^2 + (e1 - e0)^2)``.

    Raises
    ------
    ModelDomainError
        Curvature or bending length outside the model's domain.
    ModelArgumentError
        Shapes of ``kappa_per_m`` and ``x_b_mm`` that do not broadcast together.
    """
    scalar, k, xb = _kappa_xb(kappa_per_m, x_b_mm, params, "tendon_path_length", low_pc=False)
    length, l_cur, l_str = _path_length(k, xb, params)
    return _out(length, scalar), _out(l_cur, scalar), _out(l_str, scalar)


def _path_length(
    kappa_per_m: np.ndarray, x_b_mm: np.ndarray, params: ModelParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`tendon_path_length` of already-checked inputs, as arrays."""
    props = section_properties(params)
    k, xb = np.broadcast_arrays(_asfloat(kappa_per_m) * 1e-3, _asfloat(x_b_mm))  # 1/mm, mm
    ybar, dw, e0, e1 = props.ybar_mm, props.delta_w_mm, props.e0_mm, props.e1_mm
    # below 1e-9 1/m the path is straight to far better than 1e-12 mm (and 1/kappa would overflow)
    straight0 = k <= 1e-12
    ks = np.where(straight0, 1.0, k)
    R = 1.0 / ks
    theta = ks * xb
    rho_w = R - ybar - dw
    rho_0 = R - ybar - e0
    rho_1 = R - ybar - e1
    # tangent lengths: sqrt(rho^2 - rho_w^2) = sqrt((rho - rho_w)(rho + rho_w)), stable
    t0 = np.sqrt(np.maximum(dw - e0, 0.0) * (rho_0 + rho_w))
    t1 = np.sqrt(np.maximum(dw - e1, 0.0) * (rho_1 + rho_w))
    beta_0 = np.arctan2(t0, rho_w)
    beta_1 = np.arctan2(t1, rho_w)
    wrap = theta >= beta_0 + beta_1
    l_cur = np.where(wrap, rho_w * (theta - beta_0 - beta_1), 0.0)
    # rho_0 - rho_1 = e1 - e0 exactly (computing it from R cancels badly for small kappa)
    chord = np.sqrt((e1 - e0) ** 2 + 4.0 * rho_0 * rho_1 * np.sin(theta / 2) ** 2)
    l_str = np.where(wrap, t0 + t1, chord)
    l0 = np.sqrt(xb**2 + (e1 - e0) ** 2)
    l_str = np.where(straight0, l0, l_str)
    l_cur = np.where(straight0, 0.0, l_cur)
    return l_cur + l_str, l_cur, l_str


def _notch_limits(params: ModelParams) -> tuple[float, float]:
    """``(kappa, dl)`` at which one notch closes: ``1 / r_o`` [1/m] and
    ``theta_j_max (r_i + ybar)`` [mm]."""
    props = section_properties(params)
    r_o, r_i = params.od_out_mm / 2, params.id_out_mm / 2
    return 1e3 / r_o, props.theta_j_max_rad * (r_i + props.ybar_mm)


def notch_tendon_shortening(kappa_per_m: Any, params: ModelParams) -> Any:
    """Tendon shortening across one notch (York/Swaney) [mm].

    ``dl_j = h kappa (r_i + ybar) / (1 + ybar kappa)``, i.e. the joint angle
    ``theta_j = h kappa / (1 + ybar kappa)`` times the tendon's arm ``r_i + ybar``.

    Parameters
    ----------
    kappa_per_m : array_like
        Tube-centre-axis curvature inside the cut [1/m]; the tendon lies on the inner wall
        (York's convention, tendon radius ignored). In ``[0, 1 / r_o]``: the notch closes (its
        faces touch at the outer surface, ``theta_j = h / (r_o + ybar)``) when the centre axis
        bends to radius ``r_o`` (4167 1/m for Table I; the notched section's mean curvature is
        then its hard stop ``kappa_max``, 1236 1/m, the uncut spacing staying straight).
    params : ModelParams

    Returns
    -------
    float or ndarray
        Shortening [mm], in ``[0, theta_j_max (r_i + ybar)]``.

    Raises
    ------
    ModelDomainError
        A negative curvature or one past the notch's closure.
    """
    scalar = _is_scalar(kappa_per_m)
    k_close, _ = _notch_limits(params)
    k = _check_domain(
        _asfloat(kappa_per_m),
        "kappa_per_m",
        0.0,
        k_close,
        "1/m",
        what="curvature inside the cut",
        low="negative (the tendon only bends the notch closed)",
        high=f"past the notch's closure at 1/r_o = {k_close:.4g} 1/m",
        hint="the curvature inside one cut runs from 0 (open) to 1/r_o (closed)",
        tol=1e-9 * k_close,
    ) * 1e-3
    ybar = section_properties(params).ybar_mm
    r_i, h = params.id_out_mm / 2, params.notch_height_mm
    return _out(np.asarray(h * k * (r_i + ybar) / (1 + ybar * k)), scalar)


def notch_curvature(dl_mm: Any, params: ModelParams) -> Any:
    """Inverse of :func:`notch_tendon_shortening`: ``dl / (h (r_i + ybar) - dl ybar)`` [1/m].

    Parameters
    ----------
    dl_mm : array_like
        Tendon shortening across one notch (its closure at the tendon) [mm], in
        ``[0, theta_j_max (r_i + ybar)]`` (0.2623 mm for Table I, below the notch height): at
        the upper end the notch is closed. Beyond it the formula's pole
        (``dl = h (r_i + ybar) / ybar``) and a sign change follow, which no notch reaches.
    params : ModelParams

    Returns
    -------
    float or ndarray
        Tube-centre-axis curvature inside the cut [1/m], in ``[0, 1 / r_o]``.

    Raises
    ------
    ModelDomainError
        A negative shortening or one past the notch's closure.
    """
    scalar = _is_scalar(dl_mm)
    _, dl_close = _notch_limits(params)
    dl = _check_domain(
        _asfloat(dl_mm),
        "dl_mm",
        0.0,
        dl_close,
        "mm",
        what="tendon shortening across one notch",
        low="negative (the tendon only pulls, closing the notch)",
        high=f"past the closure of the notch, theta_j_max (r_i + ybar) = {dl_close:.4g} mm "
        f"(notch height {params.notch_height_mm:g} mm)",
        hint="the notch is open at 0 and closed at the upper end",
        tol=1e-9 * dl_close,
    )
    ybar = section_properties(params).ybar_mm
    r_i, h = params.id_out_mm / 2, params.notch_height_mm
    return _out(np.asarray(dl / (h * (r_i + ybar) - dl * ybar) * 1e3), scalar)


def york_stroke(kappa_per_m: Any, x_b_mm: Any, params: ModelParams) -> Any:
    """York's linear law ``(ybar + delta_w)(kappa - kappa_pc) X_b`` [mm] (section 3.1).

    Parameters
    ----------
    kappa_per_m : array_like
        Curvature [1/m], ``kappa_pc <= kappa <= kappa_max``.
    x_b_mm : array_like
        Bending length [mm], in ``[0, notched_length]``.
    params : ModelParams

    Returns
    -------
    float or ndarray
        Stroke [mm].

    Raises
    ------
    ModelDomainError
        Curvature or bending length outside the model's domain.
    ModelArgumentError
        Shapes of ``kappa_per_m`` and ``x_b_mm`` that do not broadcast together.
    """
    scalar, k, xb = _kappa_xb(kappa_per_m, x_b_mm, params, "york_stroke")
    return _out(_york(k, xb, params), scalar)


def _york(k: np.ndarray, xb: np.ndarray, p: ModelParams) -> np.ndarray:
    out = section_properties(p).dy_t_mm * (k - p.kappa_pc_per_m) * 1e-3 * xb
    return np.asarray(out, dtype=float)


def geometric_stroke(kappa_per_m: Any, x_b_mm: Any, params: ModelParams) -> Any:
    """Geometric tendon stroke ``dL_kin_mod = L(kappa_pc, X_b) - L(kappa, X_b)`` [mm].

    Uses ``params.stroke_model``: the tangent + arc path (default) or York's linear law. Zero at
    ``kappa = kappa_pc``, increasing with ``kappa``.

    Parameters
    ----------
    kappa_per_m : array_like
        Curvature [1/m], ``kappa_pc <= kappa <= kappa_max``.
    x_b_mm : array_like
        Bending length [mm], in ``[0, notched_length]``.
    params : ModelParams

    Returns
    -------
    float or ndarray
        Stroke [mm].

    Raises
    ------
    ModelDomainError
        Curvature or bending length outside the model's domain.
    ModelArgumentError
        Shapes of ``kappa_per_m`` and ``x_b_mm`` that do not broadcast together.
    """
    scalar, k, xb = _kappa_xb(kappa_per_m, x_b_mm, params, "geometric_stroke")
    return _out(np.asarray(_geometric(k, xb, params)), scalar)


def _geometric(k: np.ndarray, xb: np.ndarray, p: ModelParams) -> np.ndarray:
    if p.stroke_model == "york":
        return _york(k, xb, p)
    l_i, _, _ = _path_length(np.full_like(k, p.kappa_pc_per_m, dtype=float), xb, p)
    l, _, _ = _path_length(k, xb, p)
    return np.asarray(l_i - l, dtype=float)


def elastic_stroke_unit(kappa_per_m: Any, params: ModelParams) -> Any:
    """Tendon elongation with F = 1: ``E I_out kappa_ref / dy_t * L_total / (E_t pi r_t^2)`` [mm].

    ``kappa_ref`` is ``kappa`` (the seed's form, default) or ``kappa - kappa_pc``
    (``elastic_reference = "kappa_minus_pc"``).

    Parameters
    ----------
    kappa_per_m : array_like
        Curvature [1/m], ``kappa_pc <= kappa <= kappa_max``.
    params : ModelParams

    Returns
    -------
    float or ndarray
        Elongation [mm].

    Raises
    ------
    ModelDomainError
        Curvature outside the model's domain.
    """
    scalar = _is_scalar(kappa_per_m)
    k = _check_kappa(_asfloat(kappa_per_m), params)
    return _out(_elastic(k, params), scalar)


def _elastic(k: np.ndarray, p: ModelParams) -> np.ndarray:
    ref = k - p.kappa_pc_per_m if p.elastic_reference == "kappa_minus_pc" else k
    return np.asarray(section_properties(p).elastic_mm_per_inv_m * ref)


# ----------------------------------------------------------------------------------------------
# Friction
# ----------------------------------------------------------------------------------------------


def n_rot(x_d_mm: Any, params: ModelParams) -> Any:
    """Turns of guidewire on the spool: ``max(0, L_wound - X_d) / (pi (spool_od + od_out))``."""
    scalar = _is_scalar(x_d_mm)
    xd = _check_xd(_asfloat(x_d_mm))
    pitch = math.pi * (params.spool_od_mm + params.od_out_mm)
    return _out(np.maximum(0.0, params.wound_length_mm - xd) / pitch, scalar)


def notch_friction_factor(x_b_mm: Any, params: ModelParams) -> Any:
    """``eta ** N_f`` with ``N_f = X_b N_out / L_notch`` (notches in contact with the tendon)."""
    scalar = _is_scalar(x_b_mm)
    xb = _check_xb(_asfloat(x_b_mm), params)
    n_f = xb * section_properties(params).notches_per_mm
    return _out(np.asarray(params.eta**n_f), scalar)


def spool_friction_factor(x_d_mm: Any, params: ModelParams) -> Any:
    """Capstan factor of the turns on the spool: ``exp(mu_inn 2 pi n_rot(X_d))``."""
    scalar = _is_scalar(x_d_mm)
    return _out(np.exp(params.mu_inn * 2 * math.pi * np.asarray(n_rot(x_d_mm, params))), scalar)


def proximal_friction_factor(params: ModelParams) -> float:
    """Capstan factor of the curved proximal part: ``exp(mu_inn alpha_o)``."""
    return math.exp(params.mu_inn * params.alpha_o_rad)


def path_split(x_b_mm: Any, params: ModelParams) -> tuple[Any, Any]:
    """``(alpha_inn, alpha_poly)`` [rad]: ``alpha_inn = alpha_path X_b / L_notch`` (assumed)."""
    scalar = _is_scalar(x_b_mm)
    xb = _check_xb(_asfloat(x_b_mm), params)
    a_inn = params.alpha_path_rad * xb / params.notched_length_mm
    return _out(a_inn, scalar), _out(params.alpha_path_rad - a_inn, scalar)


def path_friction_factor(x_b_mm: Any, params: ModelParams) -> Any:
    """Curved internal path: ``exp(mu_inn alpha_inn + mu_poly alpha_poly)``."""
    scalar = _is_scalar(x_b_mm)
    a_inn, a_poly = path_split(_asfloat(x_b_mm), params)
    return _out(np.exp(params.mu_inn * a_inn + params.mu_poly * a_poly), scalar)


def friction_factor(x_b_mm: Any, x_d_mm: Any, params: ModelParams) -> Any:
    """The friction factor F of the seed's Eq. (3).

    ``F = eta^N_f exp(mu_inn (alpha_rot + alpha_o + alpha_inn)) exp(mu_poly alpha_poly)``.

    Parameters
    ----------
    x_b_mm, x_d_mm : array_like
        Bending length and advancement [mm]; broadcast together.
    params : ModelParams

    Returns
    -------
    float or ndarray
        F >= 1 (exactly 1 when eta = 1 and mu_inn = mu_poly = 0).

    Raises
    ------
    ModelDomainError
        Bending length or advancement outside the model's domain.
    ModelArgumentError
        Shapes of ``x_b_mm`` and ``x_d_mm`` that do not broadcast together.
    """
    scalar = _is_scalar(x_b_mm, x_d_mm)
    xb, xd = _broadcast(x_b_mm=x_b_mm, x_d_mm=x_d_mm, where="friction_factor")
    f = (
        np.asarray(notch_friction_factor(xb, params))
        * np.asarray(spool_friction_factor(xd, params))
        * proximal_friction_factor(params)
        * np.asarray(path_friction_factor(xb, params))
    )
    return _out(f, scalar)


# ----------------------------------------------------------------------------------------------
# Stroke and its inverse
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class StrokeParts:
    """The parts of the tendon stroke: ``x_t_mm = geometric_mm + elastic_mm``.

    ``elastic_mm`` already includes the friction factor (``friction_factor * elastic_unit``).
    Fields are floats for scalar input, arrays otherwise.
    """

    x_t_mm: Any
    geometric_mm: Any
    elastic_mm: Any
    friction_factor: Any

    def to_dict(self) -> dict[str, Any]:
        return {
            k: (v.tolist() if isinstance(v, np.ndarray) else v)
            for k, v in dataclasses.asdict(self).items()
        }


def stroke_parts(kappa_per_m: Any, x_b_mm: Any, x_d_mm: Any, params: ModelParams) -> StrokeParts:
    """Tendon stroke and its parts at curvature ``kappa_per_m`` (the seed's Eq. 4).

    Parameters
    ----------
    kappa_per_m : array_like
        Curvature [1/m], in ``[kappa_pc, kappa_max]``.
    x_b_mm, x_d_mm : array_like
        Bending length [mm] in ``[0, notched_length]``, advancement [mm] ``>= 0``.
    params : ModelParams

    Returns
    -------
    StrokeParts

    Raises
    ------
    ModelDomainError
        An input outside the model's domain (the message names it).
    ModelArgumentError
        Input shapes that do not broadcast together.
    """
    scalar = _is_scalar(kappa_per_m, x_b_mm, x_d_mm)
    k, xb, xd = _broadcast(
        kappa_per_m=kappa_per_m, x_b_mm=x_b_mm, x_d_mm=x_d_mm, where="tendon_stroke/stroke_parts"
    )
    k = _check_kappa(k, params)
    xb = _check_xb(xb, params)
    f = np.asarray(friction_factor(xb, xd, params), dtype=float)
    geo = _geometric(k, xb, params)
    ela = f * _elastic(k, params)
    return StrokeParts(
        x_t_mm=_out(geo + ela, scalar),
        geometric_mm=_out(geo, scalar),
        elastic_mm=_out(ela, scalar),
        friction_factor=_out(f, scalar),
    )


def tendon_stroke(kappa_per_m: Any, x_b_mm: Any, x_d_mm: Any, params: ModelParams) -> Any:
    """Tendon stroke X_t [mm] that holds curvature ``kappa_per_m`` (the seed's Eq. 4).

    Vectorised: the inputs broadcast together; a float for scalar input. See
    :func:`stroke_parts` for parameters and errors.
    """
    return stroke_parts(kappa_per_m, x_b_mm, x_d_mm, params).x_t_mm


def _stroke_fn(xb: np.ndarray, f: np.ndarray, p: ModelParams):
    """X_t(kappa) for fixed, already-checked X_b and friction factor (L_i computed once)."""
    unit = section_properties(p).elastic_mm_per_inv_m
    ref_pc = p.kappa_pc_per_m if p.elastic_reference == "kappa_minus_pc" else 0.0
    if p.stroke_model == "york":
        arm = section_properties(p).dy_t_mm * 1e-3 * xb

        def g(k: np.ndarray, idx: Any = slice(None)) -> np.ndarray:
            return arm[idx] * (k - p.kappa_pc_per_m) + f[idx] * unit * (k - ref_pc)

        return g
    l_i = _path_length(np.full(xb.shape, p.kappa_pc_per_m), xb, p)[0]

    def g(k: np.ndarray, idx: Any = slice(None)) -> np.ndarray:
        length = _path_length(k, xb[idx], p)[0]
        return l_i[idx] - length + f[idx] * unit * (k - ref_pc)

    return g


def curvature(
    x_t_mm: Any,
    x_b_mm: Any,
    x_d_mm: Any,
    params: ModelParams,
    *,
    tol_per_m: float = 1e-9,
    max_iter: int = 100,
) -> Any:
    """Curvature [1/m] reached by tendon stroke ``x_t_mm``: the inverse of :func:`tendon_stroke`.

    Vectorised bracketed root finding run on whole arrays (no Python loop over points): the
    bracket starts from York's linear law (a lower bound, since the tangent + arc stroke lies
    below it) and is refined by Illinois-modified regula falsi with a bisection safeguard, on
    the points not yet converged. The stroke is monotone in kappa on ``[kappa_pc, kappa_max]``.

    * Slack: a stroke at or below the stroke at ``kappa_pc`` (zero, or the elastic stroke at
      kappa_pc with the seed's ``"kappa"`` reference) gives ``kappa_pc``: the tendon is slack
      and the joint keeps its rest shape.
    * Hard stop: a stroke past the stroke at ``kappa_max`` (the notches close) gives
      ``kappa_max``.

    Parameters
    ----------
    x_t_mm : array_like
        Tendon stroke [mm].
    x_b_mm, x_d_mm : array_like
        Bending length [mm] in ``[0, notched_length]``, advancement [mm] ``>= 0``.
    params : ModelParams
    tol_per_m : float, optional
        Absolute tolerance on curvature [1/m], ``> 0`` (a tolerance below the floating-point
        resolution of the curvature is met at that resolution).
    max_iter : int, optional
        Iteration cap, ``>= 1`` (convergence normally takes fewer than 10, at most about 50).

    Returns
    -------
    float or ndarray
        Curvature [1/m]; NaN where ``x_t_mm`` is NaN.

    Raises
    ------
    ModelDomainError
        Bending length or advancement outside the model's domain.
    ModelArgumentError
        ``tol_per_m`` not a finite number > 0, ``max_iter`` not an integer >= 1, a point not
        converged within ``max_iter`` iterations (no unconverged value is returned), or input
        shapes that do not broadcast together.
    """
    tol_per_m = _check_tolerance(tol_per_m, "tol_per_m", where="curvature")
    max_iter = _check_count(max_iter, "max_iter", where="curvature")
    scalar = _is_scalar(x_t_mm, x_b_mm, x_d_mm)
    xt, xb, xd = _broadcast(x_t_mm=x_t_mm, x_b_mm=x_b_mm, x_d_mm=x_d_mm, where="curvature")
    shape = xt.shape
    xt, xb, xd = xt.ravel(), xb.ravel(), xd.ravel()
    xb = _check_xb(xb, params)
    f = np.asarray(friction_factor(xb, xd, params), dtype=float).ravel()
    props = section_properties(params)
    kpc, kmax = params.kappa_pc_per_m, props.kappa_max_per_m
    g = _stroke_fn(xb, f, params)
    s_lo = g(np.full(xt.shape, kpc))
    s_hi = g(np.full(xt.shape, kmax))
    out = np.full(xt.shape, np.nan)
    out[xt <= s_lo] = kpc
    out[xt >= s_hi] = kmax
    act = np.flatnonzero((xt > s_lo) & (xt < s_hi))
    if act.size:
        t = xt[act]
        # York's linear law + elastic term: exact for "york", a lower bound for "tangent_arc"
        slope = props.dy_t_mm * 1e-3 * xb[act] + f[act] * props.elastic_mm_per_inv_m
        k_lin = np.clip(kpc + (t - s_lo[act]) / slope, kpc, kmax)
        a = k_lin
        fa = g(a, act) - t
        b = np.minimum(kpc + 1.25 * (k_lin - kpc) + 0.5, kmax)
        fb = g(b, act) - t
        # repair the rare brackets that do not hold
        lo_bad = fa > 0
        a = np.where(lo_bad, kpc, a)
        fa = np.where(lo_bad, s_lo[act] - t, fa)
        hi_bad = fb < 0
        b = np.where(hi_bad, kmax, b)
        fb = np.where(hi_bad, s_hi[act] - t, fb)
        res = np.where(fa == 0, a, np.where(fb == 0, b, np.nan))
        live = np.flatnonzero(np.isnan(res))
        side = np.zeros(act.size, dtype=np.int8)
        for _ in range(max_iter):
            if live.size == 0:
                break
            al, bl, fal, fbl = a[live], b[live], fa[live], fb[live]
            x = (al * fbl - bl * fal) / (fbl - fal)
            bad = ~np.isfinite(x) | (x <= al) | (x >= bl)
            x = np.where(bad, 0.5 * (al + bl), x)
            fx = g(x, act[live]) - t[live]
            left = fx < 0  # root in (x, b]
            sd = side[live]
            fbl = np.where(left & (sd == 1), 0.5 * fbl, fbl)
            fal = np.where(~left & (sd == -1), 0.5 * fal, fal)
            a[live] = np.where(left, x, al)
            fa[live] = np.where(left, fx, fal)
            b[live] = np.where(left, bl, x)
            fb[live] = np.where(left, fbl, fx)
            side[live] = np.where(left, 1, -1)
            width = b[live] - a[live]
            conv = (
                (fx == 0)
                | (width <= tol_per_m)
                | (width <= 4 * np.finfo(float).eps * np.maximum(np.abs(a[live]), np.abs(b[live])))
                | (np.abs(fx) <= 1e-15 * np.maximum(1.0, np.abs(t[live])))
            )
            res[live[conv]] = x[conv]
            live = live[~conv]
        if live.size:
            i = act[live[0]]
            raise ModelArgumentError(
                f"curvature: {live.size} of {xt.size} point(s) did not converge to tol_per_m = "
                f"{tol_per_m:g} 1/m within max_iter = {max_iter} iteration(s) (first: x_t_mm = "
                f"{xt[i]:g}, x_b_mm = {xb[i]:g}, x_d_mm = {xd[i]:g}, bracket "
                f"[{a[live[0]]:.9g}, {b[live[0]]:.9g}] 1/m); raise max_iter (default 100) or "
                "loosen tol_per_m"
            )
        out[act] = res
    out[np.isnan(xt)] = np.nan
    return _out(out.reshape(shape), scalar)


# ----------------------------------------------------------------------------------------------
# Loading parameters and the mechanism
# ----------------------------------------------------------------------------------------------


def default_mechanism_path() -> Path:
    """The packaged ``mechanism.toml``."""
    return Path(__file__).with_name("data") / "mechanism.toml"


def params_from_mapping(
    mapping: Mapping[str, Any] | None, *, base: ModelParams | None = None, where: str = ""
) -> ModelParams:
    """Build :class:`ModelParams` from ``mapping`` over ``base`` (the defaults when None).

    Values may be numbers or strings (``--set eta=1.01``). An unknown key or a value out of range
    raises :class:`~coast_vision.errors.ParamsError` naming it (and ``where``).
    """
    mapping = dict(mapping or {})
    _check_keys(mapping, where=where)
    base = base or ModelParams()
    try:
        return dataclasses.replace(base, **mapping)
    except ParamsError as exc:
        if where:
            raise ParamsError(f"{where}: {exc}") from None
        raise


_SECTION_NAMES = ("limits", "transmission", "orientation")
_TABLES = ("model", *_SECTION_NAMES)


def _model_table(data: Mapping[str, Any], where: str) -> dict[str, Any]:
    if "model" in data:
        table = data["model"]
        if not isinstance(table, Mapping):
            raise ParamsError(f"{where}: [model] must be a table")
        return dict(table)
    out = {}
    for key, value in data.items():
        if isinstance(value, Mapping) and key in _SECTION_NAMES:
            continue
        out[key] = value
    return out


def _check_names(data: Mapping[str, Any], where: str) -> None:
    """Refuse the tables and keys of a parameters or mechanism file that no loader reads.

    A misspelt table (``[limit.x_t]``, ``[orientatoin]``) was silently left unread, and the
    packaged file's values stood in for the user's. The tables are ``[model]``,
    ``[limits.AXIS]``, ``[transmission.AXIS]`` and ``[orientation]``; top-level keys are model
    keys in a file without ``[model]`` (one written by :func:`write_params_toml`). The keys of
    ``[model]`` (or those top-level keys) are checked by :func:`params_from_mapping`; missing
    keys of a section by :func:`_axis_tables`.

    Raises
    ------
    ParamsError
        Naming the file, the table or key, and the known ones (with the close spelling).
    """
    for key, value in data.items():
        if key in _TABLES:
            continue
        if isinstance(value, Mapping):
            raise ParamsError(
                f"{where}: unknown table [{key}]{did_you_mean(key, _TABLES)}; the tables are "
                "[model], [limits.x_t|x_b|x_d], [transmission.x_t|x_b|x_d] and [orientation]"
            )
        if "model" in data:
            raise ParamsError(
                f"{where}: the key {key} is outside any table, where nothing reads it; model "
                "keys go in [model] (or all at the top level, in a file without [model])"
            )
    for name, cls in (("limits", AxisLimits), ("transmission", Transmission)):
        tables = data.get(name, {})
        if not isinstance(tables, Mapping):
            raise ParamsError(f"{where}: [{name}] must hold tables [{name}.x_t] etc.")
        unknown = sorted(set(tables) - set(_AXES))
        if unknown:
            raise ParamsError(f"{where}: unknown axis in [{name}]: "
                              f"{unknown_names(unknown, _AXES)}; axes are x_t, x_b, x_d")
        valid = [f.name for f in dataclasses.fields(cls)]
        for axis, table in tables.items():
            if not isinstance(table, Mapping):
                raise ParamsError(f"{where}: [{name}.{axis}] must be a table of "
                                  f"{', '.join(valid)}")
            bad = sorted(set(table) - set(valid))
            if bad:
                raise ParamsError(
                    f"{where}: unknown key(s) in [{name}.{axis}]: {unknown_names(bad, valid)}; "
                    f"valid keys are: {', '.join(valid)}"
                )
    orient = data.get("orientation", {})
    if not isinstance(orient, Mapping):
        raise ParamsError(f"{where}: [orientation] must be a table (notch_side = \"left\")")
    bad = sorted(set(orient) - {"notch_side"})
    if bad:
        raise ParamsError(f"{where}: unknown key(s) in [orientation]: "
                          f"{unknown_names(bad, ['notch_side'])}; the one key is notch_side")


def _read_toml(path: str | Path) -> dict[str, Any]:
    """A parameters or mechanism TOML as a dict; a file that sets nothing is an error.

    Sections and keys a file omits come from the packaged mechanism, so an empty file (one
    truncated by an editor or a failed copy, or the wrong file) would silently stand for the
    packaged mechanism, the one file a user who gives their own did not mean.
    """
    from .errors import SettingsError

    try:
        data = load_toml(path)
    except SettingsError as exc:
        raise ParamsError(str(exc)) from None
    if not data:
        raise ParamsError(f"{path} sets nothing (it is empty or all comments), so every value "
                          "would be the packaged mechanism's; write the keys you change (e.g. "
                          "[model] eta = 1.004), or leave the file out to use the packaged "
                          "mechanism")
    return data


def load_params(
    path: str | Path | None = None, *, overrides: Mapping[str, Any] | None = None
) -> ModelParams:
    """Model parameters from a TOML file, then ``overrides`` key by key.

    Parameters
    ----------
    path : path-like or None
        A TOML file holding the keys in a ``[model]`` table (a mechanism file) or at top level (a
        fitted-params file written by :func:`write_params_toml`). Keys it omits keep their
        defaults. ``None``: the packaged ``mechanism.toml``.
    overrides : mapping, optional
        ``{key: value}`` applied last (values may be strings, as from ``--set KEY=VALUE``).

    Returns
    -------
    ModelParams

    Raises
    ------
    ParamsError
        Missing, unreadable, invalid or empty file, an unknown table or key (anywhere in the
        file: a mechanism file's sections are checked too), or a value out of its physical
        range.
    """
    p = Path(path) if path is not None else default_mechanism_path()
    data = _read_toml(p)
    _check_names(data, str(p))
    params = params_from_mapping(_model_table(data, str(p)), where=str(p))
    if overrides:
        params = params_from_mapping(overrides, base=params, where="--set")
    return params


def parse_overrides(items: Any) -> dict[str, str]:
    """Parse ``["KEY=VALUE", ...]`` (``--set`` options) into a dict; a bad item is a ParamsError."""
    out: dict[str, str] = {}
    for item in items or ():
        if "=" not in item:
            raise ParamsError(f"--set expects KEY=VALUE, got {item!r}")
        key, value = item.split("=", 1)
        key = key.strip()
        if not key:
            raise ParamsError(f"--set expects KEY=VALUE, got {item!r}")
        out[key] = value.strip()
    return out


@dataclass(frozen=True)
class AxisLimits:
    """Travel, speed and acceleration limits of one axis (mm, mm/s, mm/s^2)."""

    min_mm: float
    max_mm: float
    v_max_mm_per_s: float
    a_max_mm_per_s2: float

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ParamsError(f"axis limit {f.name} must be a finite number, got {v!r}")
            object.__setattr__(self, f.name, float(v))
        if self.max_mm <= self.min_mm:
            raise ParamsError(f"axis limits need min_mm < max_mm, got {self.min_mm}, {self.max_mm}")
        if self.v_max_mm_per_s <= 0 or self.a_max_mm_per_s2 <= 0:
            raise ParamsError("axis limits v_max_mm_per_s and a_max_mm_per_s2 must be positive")

    def contains(self, value_mm: Any) -> Any:
        """Whether ``value_mm`` lies in ``[min_mm, max_mm]`` (vectorised)."""
        v = np.asarray(value_mm, dtype=float)
        return (v >= self.min_mm) & (v <= self.max_mm)

    def to_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class Transmission:
    """Motor counts per axis travel: ``counts_per_mm = counts_per_motor_rev / mm_per_motor_rev``."""

    counts_per_motor_rev: float
    mm_per_motor_rev: float

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (v > 0):
                raise ParamsError(f"transmission {f.name} must be a positive number, got {v!r}")
            object.__setattr__(self, f.name, float(v))

    @property
    def counts_per_mm(self) -> float:
        return self.counts_per_motor_rev / self.mm_per_motor_rev

    def to_dict(self) -> dict[str, float]:
        return {**dataclasses.asdict(self), "counts_per_mm": self.counts_per_mm}


_AXES = ("x_t", "x_b", "x_d")


@dataclass(frozen=True)
class Mechanism:
    """Model parameters plus the mechanism's limits, transmissions and notch side.

    Attributes
    ----------
    params : ModelParams
    limits : dict[str, AxisLimits]
        Keyed ``"x_t"``, ``"x_b"``, ``"x_d"``.
    transmission : dict[str, Transmission]
        Same keys.
    notch_side : {"left", "right"}
        Screen side, along the direction of travel, toward which the tip bends when pulled.
    """

    params: ModelParams
    limits: dict[str, AxisLimits] = field(default_factory=dict)
    transmission: dict[str, Transmission] = field(default_factory=dict)
    notch_side: str = "left"

    def __post_init__(self) -> None:
        if self.notch_side not in ("left", "right"):
            raise ParamsError(f"notch_side must be 'left' or 'right', got {self.notch_side!r}")

    def to_dict(self) -> dict[str, Any]:
        return {
            "params": self.params.to_dict(),
            "limits": {k: v.to_dict() for k, v in self.limits.items()},
            "transmission": {k: v.to_dict() for k, v in self.transmission.items()},
            "notch_side": self.notch_side,
        }


def _axis_tables(
    data: Mapping[str, Any], name: str, cls: type, default: Mapping[str, Any], where: str
) -> dict[str, Any]:
    tables = data.get(name, default.get(name, {}))  # names checked by _check_names
    out = {}
    valid = [f.name for f in dataclasses.fields(cls)]
    for axis in _AXES:
        table = tables.get(axis, default.get(name, {}).get(axis))
        if table is None:
            raise ParamsError(f"{where}: missing [{name}.{axis}]")
        missing = sorted(set(valid) - set(table))
        if missing:
            raise ParamsError(f"{where}: [{name}.{axis}] is missing {', '.join(missing)}")
        try:
            out[axis] = cls(**table)
        except ParamsError as exc:
            raise ParamsError(f"{where}: [{name}.{axis}]: {exc}") from None
    return out


def load_mechanism(
    path: str | Path | None = None, *, overrides: Mapping[str, Any] | None = None
) -> Mechanism:
    """The mechanism (model parameters, limits, transmissions, notch side) from a TOML file.

    Parameters
    ----------
    path : path-like or None
        A mechanism TOML (``[model]``, ``[limits.x_t|x_b|x_d]``, ``[transmission.*]``,
        ``[orientation] notch_side``). Sections it omits come from the packaged file. ``None``:
        the packaged ``mechanism.toml``.
    overrides : mapping, optional
        Model keys (``eta``) or dotted keys for the other sections (``limits.x_t.max_mm``,
        ``transmission.x_d.mm_per_motor_rev``, ``orientation.notch_side``).

    Returns
    -------
    Mechanism

    Raises
    ------
    ParamsError
        Missing, unreadable, invalid or empty file (one that sets nothing), an unknown table or
        key, or a value out of range.
    """
    default = _read_toml(default_mechanism_path())
    p = Path(path) if path is not None else default_mechanism_path()
    data = _read_toml(p) if path is not None else default
    _check_names(data, str(p))
    data = {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in data.items()}
    dotted = [f"{name}.{axis}.{f.name}" for name, cls in (("limits", AxisLimits),
                                                           ("transmission", Transmission))
              for axis in _AXES for f in dataclasses.fields(cls)] + ["orientation.notch_side"]
    model_over: dict[str, Any] = {}
    for key, value in (overrides or {}).items():
        parts = key.split(".")
        if len(parts) == 1:
            model_over[key] = value
            continue
        if key in dotted and parts[0] in ("limits", "transmission"):
            sec = data.setdefault(parts[0], {k: dict(v) for k, v in default[parts[0]].items()})
            sec.setdefault(parts[1], dict(default[parts[0]].get(parts[1], {})))
            sec[parts[1]] = dict(sec[parts[1]])
            try:
                sec[parts[1]][parts[2]] = float(value)
            except ValueError:
                raise ParamsError(f"--set {key} must be a number, got {value!r}") from None
        elif parts == ["orientation", "notch_side"]:
            data.setdefault("orientation", {})
            data["orientation"] = {**data["orientation"], "notch_side": str(value)}
        elif parts[0] == "model" and len(parts) == 2:
            model_over[parts[1]] = value
        else:
            raise ParamsError(
                f"unknown mechanism key {key!r}{did_you_mean(key, dotted)}; use a model key, "
                "limits.AXIS.KEY, transmission.AXIS.KEY or orientation.notch_side"
            )
    params = params_from_mapping(_model_table(data, str(p)), where=str(p))
    if model_over:
        params = params_from_mapping(model_over, base=params, where="--set")
    limits = _axis_tables(data, "limits", AxisLimits, default, str(p))
    trans = _axis_tables(data, "transmission", Transmission, default, str(p))
    orient = data.get("orientation", default.get("orientation", {}))
    side = orient.get("notch_side", default["orientation"]["notch_side"])
    return Mechanism(params=params, limits=limits, transmission=trans, notch_side=side)


def _toml_value(v: Any) -> str:
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(float(v))


def write_params_toml(path: str | Path, params: ModelParams, *, comment: str | None = None) -> None:
    """Write ``params`` as a top-level TOML file (atomic), readable by :func:`load_params`.

    Keys whose value is ``None`` (derived options) are left out. ``comment`` lines go at the top.
    """
    from .io import write_text_atomic

    lines = []
    if comment:
        lines += [f"# {line}" for line in comment.splitlines()]
    lines.append("# coast-vision bending-joint model parameters (canonical keys, bending_model.md)")
    for key, value in params.to_dict().items():
        if value is None:
            continue
        lines.append(f"{key} = {_toml_value(value)}")
    write_text_atomic(path, "\n".join(lines) + "\n")


# ----------------------------------------------------------------------------------------------
# Calibration: fit parameters to measured curvature
# ----------------------------------------------------------------------------------------------

_FIXED_KEYS = _STRING_KEYS
_IDENT_CORR = 0.95


@dataclass(frozen=True)
class GroupRMSE:
    """Curvature RMSE of one (X_d, X_b) group, before and after the fit (the seed's Table II)."""

    x_d_mm: float
    x_b_mm: float
    n: int
    rmse_initial_per_m: float
    rmse_fitted_per_m: float

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass(frozen=True, eq=False)
class ModelFit:
    """Result of :func:`fit_params`.

    Attributes
    ----------
    params : ModelParams
        Fitted parameters (the free keys replaced, the others as given).
    initial_params : ModelParams
        The starting point.
    free : tuple of str
        The fitted keys, in the order of ``correlation``.
    estimates, std_errors : dict
        Estimate and standard error per free key (standard errors from the Jacobian at the
        solution, scaled by the residual variance ``sum(r^2) / (n - p)``).
    correlation : ndarray, shape (p, p)
        Correlation matrix of the estimates.
    rmse_per_m, rmse_initial_per_m : float
        Curvature RMSE over all points, after and before the fit.
    groups : tuple of GroupRMSE
        RMSE per (X_d, X_b) group.
    residuals_per_m : ndarray
        ``kappa_model - kappa_measured`` at the fitted parameters.
    kappa_model_per_m, kappa_initial_per_m : ndarray
        Model curvature at each measured point, after and before the fit.
    n_points, dof : int
        Number of points, and ``n - p``.
    success : bool
    message : str
        The optimiser's message.
    nfev : int
        Residual evaluations.
    warnings : tuple of str
        Non-identifiable pairs (``|corr| > 0.95``), estimates at a bound, no convergence.
    rmse_by_direction : dict
        Fitted RMSE of the ``"pulling"`` (+1) and ``"releasing"`` (-1) rows when the data have a
        direction column (a large difference points at hysteresis the model does not hold).
    """

    params: ModelParams
    initial_params: ModelParams
    free: tuple[str, ...]
    estimates: dict[str, float]
    std_errors: dict[str, float]
    correlation: np.ndarray
    rmse_per_m: float
    rmse_initial_per_m: float
    groups: tuple[GroupRMSE, ...]
    residuals_per_m: np.ndarray
    kappa_model_per_m: np.ndarray
    kappa_initial_per_m: np.ndarray
    n_points: int
    dof: int
    success: bool
    message: str
    nfev: int
    warnings: tuple[str, ...] = ()
    rmse_by_direction: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Estimates, errors, correlation, RMSEs and warnings (no per-point arrays)."""
        return {
            "free": list(self.free),
            "estimates": dict(self.estimates),
            "std_errors": dict(self.std_errors),
            "initial": {k: _param_value(self.initial_params, k) for k in self.free},
            "correlation": self.correlation.tolist(),
            "rmse_per_m": self.rmse_per_m,
            "rmse_initial_per_m": self.rmse_initial_per_m,
            "groups": [g.to_dict() for g in self.groups],
            "n_points": self.n_points,
            "dof": self.dof,
            "success": self.success,
            "message": self.message,
            "nfev": self.nfev,
            "warnings": list(self.warnings),
            "rmse_by_direction": dict(self.rmse_by_direction),
            "params": self.params.to_dict(),
        }


def _param_value(p: ModelParams, key: str) -> float:
    """The value of ``key`` in ``p``, resolving the derived options (None) to their values."""
    v = getattr(p, key)
    if v is not None:
        return float(v)
    props = section_properties(p)
    return float({"e0_mm": props.e0_mm, "e1_mm": props.e1_mm, "i_out_mm4": props.i_out_mm4}[key])


def _check_free_keys(keys: tuple[str, ...], *, where: str) -> None:
    """Refuse keys that are not ModelParams keys, and the options (string keys)."""
    _check_keys(dict.fromkeys(keys), where=where)
    bad = [k for k in keys if k in _FIXED_KEYS]
    if bad:
        raise ParamsError(f"cannot fit the option(s) {', '.join(bad)}; free keys must be numeric")


def fit_bounds(key: str, params: ModelParams) -> tuple[float, float]:
    """Physical bounds of a free parameter for :func:`fit_params`.

    Friction and angle keys use their validation ranges; tube, notch and tendon dimensions,
    moduli and lengths are kept within 0.5 to 1.5 times their starting value (and their range),
    so that trial steps stay inside the geometry's consistency checks.

    Parameters
    ----------
    key : str
        A numeric :class:`ModelParams` key.
    params : ModelParams
        The starting values.

    Returns
    -------
    (float, float)
        Lower and upper bound.

    Raises
    ------
    ParamsError
        An unknown key (the message lists the valid ones) or an option (a string key).
    """
    _check_free_keys((key,), where="fit_bounds")
    start = _param_value(params, key)
    if key in ("e0_mm", "e1_mm"):
        r = params.id_in_mm / 2 if key == "e0_mm" else params.id_out_mm / 2
        lim = r - params.tendon_od_mm / 2
        return (-lim, lim)
    if key == "i_out_mm4":
        return (start / 4, start * 4)
    lo, hi, _, _, _ = _RANGES[key]
    if key in (
        "eta",
        "mu_inn",
        "mu_poly",
        "alpha_o_rad",
        "alpha_path_rad",
        "kappa_pc_per_m",
        "wound_length_mm",
    ):
        if key == "kappa_pc_per_m":
            hi = min(hi, 0.5 * section_properties(params).kappa_max_per_m)
        if key == "wound_length_mm":
            hi = max(start * 3, 1.0)
        return (lo, hi)
    return (max(lo, 0.5 * start), min(hi, 1.5 * start))


def fit_params(
    data: Any,
    *,
    free: Any = ("eta", "mu_inn", "mu_poly"),
    params: ModelParams | None = None,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    weighted: bool | None = None,
) -> ModelFit:
    """Fit model parameters to measured curvature by nonlinear least squares.

    The residuals are ``curvature(x_t, x_b, x_d; params) - kappa_measured`` (the model's inverse
    at each measured stroke), minimised with :func:`scipy.optimize.least_squares` (trust region
    reflective) inside physical bounds (:func:`fit_bounds`). This replaces the seed's hand-tuning.

    Parameters
    ----------
    data : Measurements
        Measured points (at least one more than the number of free keys).
    free : sequence of str or str, optional
        The keys to fit (comma-separated string accepted); any numeric ModelParams keys.
    params : ModelParams, optional
        Starting values and the fixed keys; the defaults when None.
    bounds : mapping, optional
        ``{key: (low, high)}`` overriding :func:`fit_bounds`.
    weighted : bool or None, optional
        Weight residuals by ``1 / kappa_std_per_m``; None = when the data have that column.

    Returns
    -------
    ModelFit

    Raises
    ------
    ParamsError
        An unknown or non-numeric free key, or a bound that does not hold the start.
    DataError
        Too few points for the number of free keys.
    """
    from scipy.optimize import least_squares

    from .errors import DataError

    base = params or ModelParams()
    if isinstance(free, str):
        free = [k.strip() for k in free.split(",") if k.strip()]
    free = tuple(free)
    if not free:
        raise ParamsError("fit_params needs at least one free parameter")
    _check_free_keys(free, where="free")
    if len(set(free)) != len(free):
        raise ParamsError(f"free keys repeat: {', '.join(free)}")
    n, p = int(data.n), len(free)
    if n <= p:
        raise DataError(f"{n} measured points cannot fit {p} free parameters; measure more")
    x0 = np.array([_param_value(base, k) for k in free])
    lo = np.empty(p)
    hi = np.empty(p)
    for j, k in enumerate(free):
        b = (bounds or {}).get(k) or fit_bounds(k, base)
        lo[j], hi[j] = float(b[0]), float(b[1])
        if not lo[j] <= x0[j] <= hi[j]:
            raise ParamsError(
                f"start value {k} = {x0[j]:g} is outside its bounds [{lo[j]:g}, {hi[j]:g}]"
            )
    xt = np.asarray(data.x_t_mm, dtype=float)
    xb = np.asarray(data.x_b_mm, dtype=float)
    xd = np.asarray(data.x_d_mm, dtype=float)
    kap = np.asarray(data.kappa_per_m, dtype=float)
    std = getattr(data, "kappa_std_per_m", None)
    use_w = (std is not None) if weighted is None else bool(weighted)
    if use_w and std is None:
        raise DataError("weighted fit asked for, but the data have no kappa_std_per_m column")
    w = 1.0 / np.asarray(std, dtype=float) if use_w else np.ones(n)

    def make(x: np.ndarray) -> ModelParams:
        return dataclasses.replace(base, **{k: float(v) for k, v in zip(free, x, strict=True)})

    def model_kappa(pp: ModelParams) -> np.ndarray:
        return np.asarray(curvature(xt, xb, xd, pp), dtype=float)

    def resid(x: np.ndarray) -> np.ndarray:
        try:
            pp = make(x)
        except ParamsError:
            return np.full(n, 1e3)
        return (model_kappa(pp) - kap) * w

    k_init = model_kappa(base)
    x0 = np.clip(x0, lo, hi)
    # strictly inside for the trust-region method
    span = hi - lo
    x0 = np.minimum(np.maximum(x0, lo + 1e-10 * span), hi - 1e-10 * span)
    res = least_squares(
        resid,
        x0,
        bounds=(lo, hi),
        x_scale="jac",
        method="trf",
        xtol=1e-12,
        ftol=1e-12,
        gtol=1e-12,
        max_nfev=200 * (p + 1),
    )
    fitted = make(res.x)
    k_fit = model_kappa(fitted)
    r = k_fit - kap
    dof = n - p
    # covariance from the Jacobian (of the weighted residuals), scaled by the residual variance
    jac = np.asarray(res.jac, dtype=float)
    s2 = float(np.sum(res.fun**2) / dof)
    u, sv, vt = np.linalg.svd(jac, full_matrices=False)
    tiny = sv.max() * max(jac.shape) * np.finfo(float).eps if sv.size else 0.0
    inv = np.where(sv > tiny, 1.0 / np.where(sv > tiny, sv, 1.0) ** 2, np.inf)
    cov = (vt.T * inv) @ vt * s2
    if np.any(~np.isfinite(inv)):
        cov = np.where(np.isfinite(cov), cov, np.inf)
    se = np.sqrt(np.clip(np.diag(cov), 0.0, np.inf))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    corr = np.where(np.isfinite(corr), corr, np.nan)
    np.fill_diagonal(corr, 1.0)
    warns: list[str] = []
    for i in range(p):
        for j in range(i + 1, p):
            c = corr[i, j]
            if not np.isfinite(c) or abs(c) > _IDENT_CORR:
                cs = "undefined" if not np.isfinite(c) else f"{c:+.3f}"
                warns.append(
                    f"{free[i]} and {free[j]} are not separately identifiable from these data "
                    f"(correlation {cs}); fix one of them (leave it out of --free) or measure at "
                    "more X_b / X_d settings"
                )
    # a combination of three or more keys that the data do not fix, where no pair's
    # correlation passes the line (six keys: no pair over 0.94, eta +- 126 in [1, 1.1])
    finite = np.all(np.isfinite(corr))
    if p >= 3 and finite and not warns:  # (warns holds the pairs' warnings only, so far)
        lam, vec = np.linalg.eigh(corr)
        if lam[0] < 1.0 - _IDENT_CORR:
            v = np.abs(vec[:, 0])
            who = [free[j] for j in np.argsort(-v) if v[j] >= 0.25 * v.max()]
            warns.append(
                f"{', '.join(who[:-1])} and {who[-1]} are not separately identifiable from "
                f"these data together (a combination of them is not fixed by them: the "
                f"correlation matrix's smallest eigenvalue is {lam[0]:.2g}); fix one of them "
                "(leave it out of --free) or measure at more X_b / X_d settings")
    for j, k in enumerate(free):
        if not np.isfinite(se[j]):
            warns.append(
                f"{k} is not determined by these data (standard error infinite: the model's "
                "curvature at the measured points does not change with it, e.g. points where "
                "the tendon is slack); its value is the start's, not a fit")
        elif se[j] > span[j]:
            warns.append(
                f"{k}'s standard error ({se[j]:.3g}) is larger than its whole allowed range "
                f"[{lo[j]:g}, {hi[j]:g}]: these data do not fix it")
    for j, k in enumerate(free):
        if (
            res.active_mask[j] != 0
            or np.isclose(res.x[j], lo[j], rtol=0, atol=1e-9 * span[j])
            or np.isclose(res.x[j], hi[j], rtol=0, atol=1e-9 * span[j])
        ):
            side = "lower" if abs(res.x[j] - lo[j]) <= abs(res.x[j] - hi[j]) else "upper"
            warns.append(
                f"{k} ended at its {side} bound {lo[j] if side == 'lower' else hi[j]:g}; "
                "its standard error is not meaningful"
            )
    if not res.success:
        warns.append(f"the optimiser did not converge: {res.message}")
    groups = []
    for (g_xd, g_xb), idx in data.groups().items():
        groups.append(
            GroupRMSE(
                x_d_mm=float(g_xd),
                x_b_mm=float(g_xb),
                n=int(idx.size),
                rmse_initial_per_m=float(np.sqrt(np.mean((k_init[idx] - kap[idx]) ** 2))),
                rmse_fitted_per_m=float(np.sqrt(np.mean(r[idx] ** 2))),
            )
        )
    by_dir: dict[str, float] = {}
    direction = getattr(data, "direction", None)
    if direction is not None:
        for name, sign in (("pulling", 1), ("releasing", -1)):
            sel = np.asarray(direction) == sign
            if np.any(sel):
                by_dir[name] = float(np.sqrt(np.mean(r[sel] ** 2)))
    return ModelFit(
        params=fitted,
        initial_params=base,
        free=free,
        estimates={k: float(v) for k, v in zip(free, res.x, strict=True)},
        std_errors={k: float(v) for k, v in zip(free, se, strict=True)},
        correlation=corr,
        rmse_per_m=float(np.sqrt(np.mean(r**2))),
        rmse_initial_per_m=float(np.sqrt(np.mean((k_init - kap) ** 2))),
        groups=tuple(groups),
        residuals_per_m=r,
        kappa_model_per_m=k_fit,
        kappa_initial_per_m=k_init,
        n_points=n,
        dof=dof,
        success=bool(res.success),
        message=str(res.message),
        nfev=int(res.nfev),
        warnings=tuple(warns),
        rmse_by_direction=by_dir,
    )


def write_fit_report(directory: str | Path, fit: ModelFit, data: Any) -> dict[str, Path]:
    """Write a fit report: ``fit.json``, ``group_rmse.csv`` and ``fit.png`` (data vs model).

    Returns the paths written, keyed ``"json"``, ``"groups_csv"``, ``"figure"``.
    """
    from .io import write_json_atomic, write_text_atomic
    from .plots.model import plot_fit

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    paths = {"json": d / "fit.json", "groups_csv": d / "group_rmse.csv", "figure": d / "fit.png"}
    write_json_atomic(paths["json"], _jsonable(fit.to_dict()))
    lines = ["x_d_mm,x_b_mm,n,rmse_initial_per_m,rmse_fitted_per_m"]
    for g in fit.groups:
        lines.append(
            f"{g.x_d_mm:g},{g.x_b_mm:g},{g.n},{g.rmse_initial_per_m:.6g},{g.rmse_fitted_per_m:.6g}"
        )
    lines.append(f"all,all,{fit.n_points},{fit.rmse_initial_per_m:.6g},{fit.rmse_per_m:.6g}")
    write_text_atomic(paths["groups_csv"], "\n".join(lines) + "\n")
    plot_fit(fit, data, out=paths["figure"])
    return paths


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def sweep_design(
    params: ModelParams,
    *,
    x_b_mm: Any = (30.0, 40.0, 50.0, 60.0),
    x_d_mm: Any = (200.0, 250.0),
    n_strokes: int = 20,
    kappa_end_per_m: float = 30.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The seed's validation design: at each (X_d, X_b), ``n_strokes`` strokes from 0 to the
    stroke that gives ``kappa_end_per_m`` under ``params``.

    Parameters
    ----------
    params : ModelParams
    x_b_mm, x_d_mm : float or sequence of float
        Bending lengths and advancements [mm] (finite, at least one of each, in the model's
        domain).
    n_strokes : int
        Strokes per (X_d, X_b), ``>= 2`` (the first is 0, the last the end stroke).
    kappa_end_per_m : float
        Curvature reached by the last stroke [1/m], finite, in ``[kappa_pc, kappa_max]``.

    Returns
    -------
    x_t_mm, x_b_mm, x_d_mm, kappa_per_m : ndarray
        One row per point (X_d outer, X_b inner, stroke innermost); ``kappa_per_m`` is the
        model's noise-free curvature.

    Raises
    ------
    ModelArgumentError
        ``n_strokes`` not an integer >= 2, no or non-finite X_b or X_d, more than one axis, or a
        non-finite ``kappa_end_per_m``.
    ModelDomainError
        A bending length, advancement or end curvature outside the model's domain.
    """
    n_strokes = _check_count(n_strokes, "n_strokes", where="sweep_design", minimum=2)
    axes = {}
    for name, value in (("x_b_mm", x_b_mm), ("x_d_mm", x_d_mm)):
        arr = np.atleast_1d(_asfloat(value))
        if arr.ndim != 1 or arr.size == 0 or not np.all(np.isfinite(arr)):
            raise ModelArgumentError(
                f"sweep_design: {name} = {value!r} must be a finite number or a non-empty 1-D "
                "sequence of finite numbers"
            )
        axes[name] = arr
    if np.ndim(kappa_end_per_m) != 0 or not math.isfinite(float(kappa_end_per_m)):
        raise ModelArgumentError(
            f"sweep_design: kappa_end_per_m = {kappa_end_per_m!r} must be one finite number"
        )
    rows = []
    for xd in axes["x_d_mm"]:
        for xb in axes["x_b_mm"]:
            x_end = tendon_stroke(kappa_end_per_m, xb, xd, params)
            xt = np.linspace(0.0, x_end, n_strokes)
            rows.append((xt, np.full(n_strokes, xb), np.full(n_strokes, xd)))
    xt = np.concatenate([r[0] for r in rows])
    xb = np.concatenate([r[1] for r in rows])
    xd = np.concatenate([r[2] for r in rows])
    return xt, xb, xd, np.asarray(curvature(xt, xb, xd, params), dtype=float)
