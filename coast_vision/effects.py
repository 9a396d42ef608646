"""Candidate effects for the model-discrepancy workflow: a small library of named physics.

Each candidate is one small class: a one-paragraph docstring of its physics, its parameters with
units, bounds, start and neutral values (:class:`EffectParameter`), and how it enters the
bending-joint model of :mod:`coast_vision.model`. Effects compose with the base model (the
seed's Eq. 4 with any ``ModelParams``) as::

    X_t = dL_kin_mod(kappa, X_b; kappa_pc + dkappa_pc)
          + F_base(X_b, X_d) * exp(sum_e log_friction_e(X_b, X_d)) * elastic_unit(kappa)
          + sum_e stroke_offset_e(kappa, X_b, X_d, direction)

so an effect enters in one (or more) of three ways: it multiplies the friction factor F
(``log_friction``), it changes a model key (``params_update``, e.g. the pre-curvature), or it adds
stroke (``stroke_offset``: slack, hysteresis, compliance). :class:`EffectModel` evaluates the
composition forward (curvature -> stroke) and backward (stroke -> curvature, by vectorised
bisection). The plant (:mod:`coast_vision.sim.plant`) and the diagnosis
(:mod:`coast_vision.discrepancy`) both build on it.

Mapping back onto Eq. (4). Eq. (3) ties one ``mu_inn`` to three wraps (spool turns, proximal
curve, internal-tube part of the curved path). The candidates free them so that each can be
added on its own: ``spool_friction.mu_spool`` is Eq. (4)'s ``mu_inn`` in ``alpha_rot``;
``path_friction`` carries ``mu_path_inn`` (``mu_inn`` on ``alpha_inn``) and ``mu_path_poly``
(``mu_poly``); ``proximal_friction.mu_proximal`` is ``mu_inn`` on ``alpha_o``;
``notch_friction.eta`` is ``eta``. A fit is consistent with Eq. (4) when the three ``mu_inn``
copies agree. Because ``alpha_inn + alpha_poly = alpha_path`` is constant, the path factor is a
constant gain times ``exp(slope * X_b)``; the proximal factor is a constant gain, so on any design
the constant parts of ``path_friction`` and ``proximal_friction`` cannot be told apart, and on a
design that varies only ``X_b`` the slope of ``path_friction`` cannot be told from
``notch_friction`` (see :attr:`Effect.separate_by`).

Adding a candidate: subclass :class:`Effect`, give it ``name``, ``parameters``, ``depends_on``,
``separate_by`` and the hooks it needs, and decorate it with :func:`register`.

Direction convention: ``+1`` pulling (stroke increasing), ``-1`` releasing, ``0`` unknown;
:func:`direction_sign` converts the measurement file's strings.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from . import model as _model
from .errors import DataError, ParamsError
from .model import ModelParams

__all__ = [
    "EffectParameter",
    "Effect",
    "OperatingPoints",
    "EffectModel",
    "EFFECTS",
    "register",
    "get_effect",
    "effect_names",
    "direction_sign",
    "contained_effects",
    "NotchFriction",
    "SpoolFriction",
    "ProximalFriction",
    "PathFriction",
    "Precurvature",
    "TendonSlack",
    "Hysteresis",
    "LowStrokeCompliance",
]


@dataclass(frozen=True)
class EffectParameter:
    """One parameter of a candidate effect.

    Attributes
    ----------
    name : str
        Key (unit in the name: ``slack_mm``, ``kappa_0_per_m``; dimensionless keys have none).
    unit : str
        Unit for reports (``"mm"``, ``"1/m"``, ``"-"``).
    lower, upper : float
        Bounds used by the fit.
    start : float
        Starting value of the fit (strictly inside the bounds).
    neutral : float
        The value at which the effect vanishes.
    scale : float
        Typical size, used to scale the fit's steps.
    meaning : str
        One line for reports.
    """

    name: str
    unit: str
    lower: float
    upper: float
    start: float
    neutral: float
    scale: float
    meaning: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "unit": self.unit,
            "lower": self.lower,
            "upper": self.upper,
            "start": self.start,
            "neutral": self.neutral,
            "meaning": self.meaning,
        }


def direction_sign(direction: Any, n: int | None = None) -> np.ndarray:
    """Direction of motion as +1 (pulling, stroke increasing), -1 (releasing) or 0 (unknown).

    Parameters
    ----------
    direction : array_like or None
        Strings (``up``/``pull``/``load``/``+`` and ``down``/``release``/``unload``/``-``) or
        numbers (the sign is used). ``None`` gives zeros.
    n : int, optional
        Length to use when ``direction`` is None.

    Returns
    -------
    ndarray of float

    Raises
    ------
    DataError
        An unrecognised direction label.
    """
    if direction is None:
        return np.zeros(0 if n is None else n)
    arr = np.asarray(direction)
    if arr.dtype.kind in "iufb":
        return np.sign(arr.astype(float))
    pos = {"up", "pull", "pulling", "load", "loading", "+", "+1", "1", "forward", "in"}
    neg = {"down", "release", "releasing", "unload", "unloading", "-", "-1", "backward", "out"}
    out = np.zeros(arr.shape)
    bad = []
    for i, v in enumerate(arr.ravel()):
        s = str(v).strip().lower()
        if s in pos:
            out.flat[i] = 1.0
        elif s in neg:
            out.flat[i] = -1.0
        elif s in ("", "nan", "none", "0", "unknown"):
            out.flat[i] = 0.0
        else:
            bad.append((i, v))
    if bad:
        rows = ", ".join(f"row {i + 1} ({v!r})" for i, v in bad[:5])
        raise DataError(
            f"unrecognised direction value(s): {rows}; use 'up'/'down' (or 'pull'/'release', +1/-1)"
        )
    return out


@dataclass(frozen=True, eq=False)
class OperatingPoints:
    """Operating points (X_b, X_d, direction) with the geometry quantities effects need.

    Build with :meth:`build`; every array broadcasts against curvature arrays of the same shape
    (or has shape ``(n, 1)`` against a curvature grid of shape ``(n, m)``).

    Attributes
    ----------
    x_b_mm, x_d_mm, direction : ndarray
        Bending length, advancement [mm] and direction sign (+1 pulling, -1 releasing, 0).
    n_f : ndarray
        Notches in contact, ``X_b N_out / L_notch``.
    n_rot : ndarray
        Turns of guidewire left on the spool.
    alpha_inn_rad, alpha_poly_rad : ndarray
        Split of the curved internal path (internal tube, polyimide tube) [rad].
    alpha_o_rad : float
        Wrap of the curved proximal part [rad].
    """

    x_b_mm: np.ndarray
    x_d_mm: np.ndarray
    direction: np.ndarray
    n_f: np.ndarray
    n_rot: np.ndarray
    alpha_inn_rad: np.ndarray
    alpha_poly_rad: np.ndarray
    alpha_o_rad: float

    @classmethod
    def build(
        cls, x_b_mm: Any, x_d_mm: Any, direction: Any, params: ModelParams
    ) -> OperatingPoints:
        """Operating points from arrays (broadcast together) and the base geometry ``params``.

        Raises
        ------
        ModelArgumentError
            Shapes of ``x_b_mm``, ``x_d_mm`` and ``direction`` that do not broadcast together
            (``direction`` to the shape of the other two).
        ModelDomainError
            Bending length or advancement outside the model's domain.
        """
        xb, xd = _model._broadcast(x_b_mm=x_b_mm, x_d_mm=x_d_mm, where="OperatingPoints.build")
        xb, xd = xb.copy(), xd.copy()
        if direction is None:
            d = np.zeros(xb.shape)
        else:
            d = direction_sign(direction)
            try:
                d = np.broadcast_to(d, xb.shape).astype(float)
            except ValueError:
                raise _model._shape_error(
                    {"x_b_mm": xb, "x_d_mm": xd, "direction": d}, where="OperatingPoints.build"
                ) from None
        props = _model.section_properties(params)
        a_inn, a_poly = _model.path_split(xb, params)
        return cls(
            x_b_mm=xb,
            x_d_mm=xd,
            direction=d,
            n_f=xb * props.notches_per_mm,
            n_rot=np.asarray(_model.n_rot(xd, params), float),
            alpha_inn_rad=np.asarray(a_inn, float),
            alpha_poly_rad=np.asarray(a_poly, float),
            alpha_o_rad=float(params.alpha_o_rad),
        )


class Effect:
    """Base class of a candidate effect (see the module docstring for how effects enter).

    Class attributes
    ----------------
    name : str
        Registry key.
    summary : str
        One line for reports.
    parameters : tuple of EffectParameter
    depends_on : tuple of str
        Operating variables its signature changes with (``"x_t"``, ``"x_b"``, ``"x_d"``,
        ``"direction"``, ``"rest"`` for the zero-stroke shape).
    model_keys : tuple of str
        ``ModelParams`` keys that carry this effect in Eq. (4) (empty: not in Eq. 4).
    needs_direction : bool
        Only identifiable with a direction column.
    separate_by : str
        A measurement that isolates this effect from look-alikes.
    """

    name: ClassVar[str] = ""
    summary: ClassVar[str] = ""
    parameters: ClassVar[tuple[EffectParameter, ...]] = ()
    depends_on: ClassVar[tuple[str, ...]] = ()
    model_keys: ClassVar[tuple[str, ...]] = ()
    needs_direction: ClassVar[bool] = False
    separate_by: ClassVar[str] = ""

    # --- hooks (override what applies) ---------------------------------------------------------
    @classmethod
    def contained_in(cls, params: ModelParams) -> bool:
        """True when ``params`` already carries this effect (its Eq. 4 keys are non-neutral)."""
        return False

    @classmethod
    def log_friction(cls, v: np.ndarray, pts: OperatingPoints) -> Any:
        """Added to ln F (0 when the effect does not act on friction)."""
        return 0.0

    @classmethod
    def params_update(cls, v: np.ndarray, params: ModelParams) -> dict[str, float]:
        """``ModelParams`` changes made by the effect (empty when none)."""
        return {}

    @classmethod
    def stroke_offset(
        cls, v: np.ndarray, kappa: np.ndarray, kappa_rest: float, pts: OperatingPoints
    ) -> Any:
        """Stroke [mm] added to the model's stroke at curvature ``kappa`` (0 when none)."""
        return 0.0

    # --- helpers -------------------------------------------------------------------------------
    @classmethod
    def param_names(cls) -> tuple[str, ...]:
        return tuple(p.name for p in cls.parameters)

    @classmethod
    def values(cls, mapping: Mapping[str, float] | Sequence[float] | None = None) -> np.ndarray:
        """Parameter vector in declaration order from a mapping (missing keys: start values).

        Raises
        ------
        ParamsError
            An unknown key, a value that is not a number, or one outside the bounds (NaN is).
        """
        if mapping is None:
            return np.array([p.start for p in cls.parameters], float)
        if not isinstance(mapping, Mapping):
            try:
                v = np.asarray(mapping, float).ravel()
            except (TypeError, ValueError):
                raise ParamsError(
                    f"effect {cls.name} takes {len(cls.parameters)} number(s) "
                    f"({', '.join(cls.param_names())}), got {mapping!r}"
                ) from None
            if v.size != len(cls.parameters):
                raise ParamsError(
                    f"effect {cls.name} takes {len(cls.parameters)} value(s) "
                    f"({', '.join(cls.param_names())}), got {v.size}"
                )
            mapping = dict(zip(cls.param_names(), v.tolist(), strict=True))
        unknown = sorted(set(mapping) - set(cls.param_names()))
        if unknown:
            raise ParamsError(
                f"unknown parameter(s) of effect {cls.name}: {', '.join(unknown)}; "
                f"valid: {', '.join(cls.param_names())}"
            )
        out = []
        for p in cls.parameters:
            raw = mapping.get(p.name, p.start)
            try:
                val = float(raw)
            except (TypeError, ValueError):
                raise ParamsError(
                    f"{cls.name}.{p.name} must be a number ({p.unit}), got {raw!r}"
                ) from None
            if not (p.lower <= val <= p.upper):  # False for NaN too
                raise ParamsError(
                    f"{cls.name}.{p.name} = {val:g} {p.unit} is outside its bounds "
                    f"[{p.lower:g}, {p.upper:g}]"
                )
            out.append(val)
        return np.array(out, float)

    @classmethod
    def neutral(cls) -> np.ndarray:
        return np.array([p.neutral for p in cls.parameters], float)

    @classmethod
    def describe(cls) -> dict[str, Any]:
        """Name, summary, parameters, dependencies (for reports and ``--json``)."""
        return {
            "name": cls.name,
            "summary": cls.summary,
            "parameters": [p.to_dict() for p in cls.parameters],
            "depends_on": list(cls.depends_on),
            "model_keys": list(cls.model_keys),
            "needs_direction": cls.needs_direction,
            "separate_by": cls.separate_by,
        }


EFFECTS: dict[str, type[Effect]] = {}


def register(cls: type[Effect]) -> type[Effect]:
    """Class decorator: add a candidate to the registry under ``cls.name``."""
    if not cls.name:
        raise ValueError("an effect needs a name")
    for p in cls.parameters:
        if not (p.lower < p.start < p.upper) or not (p.lower <= p.neutral <= p.upper):
            raise ValueError(f"effect {cls.name}: parameter {p.name} start/neutral outside bounds")
    EFFECTS[cls.name] = cls
    return cls


def effect_names() -> tuple[str, ...]:
    """Registered candidate names, in registration order."""
    return tuple(EFFECTS)


def get_effect(name: str) -> type[Effect]:
    """The candidate class registered as ``name``.

    Raises
    ------
    ParamsError
        An unknown name (the message lists the valid ones).
    """
    try:
        return EFFECTS[name]
    except KeyError:
        raise ParamsError(f"unknown effect {name!r}; known effects: {', '.join(EFFECTS)}") from None


def contained_effects(params: ModelParams) -> tuple[str, ...]:
    """Names of the registered effects that ``params`` already carries (non-neutral keys)."""
    return tuple(n for n, e in EFFECTS.items() if e.contained_in(params))


# ----------------------------------------------------------------------------------------------
# The candidates
# ----------------------------------------------------------------------------------------------


@register
class NotchFriction(Effect):
    """Tendon-notch friction in the bending segment: the seed's ``eta ** N_f``.

    Where the tendon bridges a cut it bends over the two corners of the notch and rubs; each notch
    in contact costs a constant fraction of the tension (Swaney et al.'s corner factor, which for
    the small per-notch angles here is capstan friction ``1 + mu theta_j`` per notch). The number
    of notches in contact grows with the bending length, ``N_f = X_b N_out / L_notch``, so the
    factor ``eta ** N_f`` multiplies the elastic (tendon-stretch) stroke by an amount that grows
    exponentially with X_b and vanishes at X_b = 0. Parameter: ``eta`` (dimensionless, >= 1).
    Enters as ``ln F += N_f ln(eta)``; maps onto Eq. (4)'s ``eta`` (multiplying a base eta).
    """

    name = "notch_friction"
    summary = "tendon-notch friction eta^N_f, growing with the bending length X_b"
    parameters = (
        EffectParameter("eta", "-", 1.0, 1.03, 1.001, 1.0, 0.002, "friction factor per notch"),
    )
    depends_on = ("x_b",)
    model_keys = ("eta",)
    separate_by = (
        "sweep X_b down to short bending lengths (the notch factor is 1 at X_b = 0, a path or "
        "proximal gain is not) or measure the tendon tension at the tip and at the actuator"
    )

    @classmethod
    def contained_in(cls, params: ModelParams) -> bool:
        return params.eta != 1.0

    @classmethod
    def log_friction(cls, v, pts):
        return pts.n_f * math.log(max(v[0], 1e-12))


@register
class SpoolFriction(Effect):
    """Capstan friction of the tendon wrapped on the spool with the guidewire.

    The guidewire (and with it the internal tube and the tendon inside it) is coiled on the
    10 cm spool. The tendon slides inside the coiled internal tube, so every turn still on the
    spool wraps it through 2 pi more and costs ``exp(mu 2 pi)`` of tension (capstan equation).
    The turns left are ``n_rot = (L_wound - X_d) / (pi D_pitch)``: the factor grows with the wire
    left on the spool, i.e. falls as X_d grows. Parameter: ``mu_spool`` (dimensionless friction
    coefficient of the tendon in the coiled internal tube). Enters as
    ``ln F += mu_spool 2 pi n_rot(X_d)``; maps onto Eq. (4)'s ``mu_inn`` in ``alpha_rot``.
    """

    name = "spool_friction"
    summary = "capstan friction of the turns on the spool, set by the wire left on it (X_d)"
    parameters = (
        EffectParameter(
            "mu_spool", "-", 0.0, 2.0, 0.02, 0.0, 0.05, "friction coefficient in the coiled tube"
        ),
    )
    depends_on = ("x_d",)
    model_keys = ("mu_inn",)
    separate_by = (
        "repeat the stroke sweeps at three or more X_d (different turns left on the spool)"
    )

    @classmethod
    def contained_in(cls, params: ModelParams) -> bool:
        return params.mu_inn != 0.0 and params.wound_length_mm > 0.0

    @classmethod
    def log_friction(cls, v, pts):
        return v[0] * 2.0 * math.pi * pts.n_rot


@register
class ProximalFriction(Effect):
    """Capstan friction in the curved proximal part of the external tube (spool hole to clamp).

    Between the hole in the spool wall and the clamp the external tube follows a fixed curve of
    wrap ``alpha_o``; the tendon slides through it inside the internal tube. The curve does not
    change during actuation, so this is a constant gain ``exp(mu alpha_o)`` on the tendon tension
    and so on the elastic stroke, the same at every X_b and X_d. Parameter: ``mu_proximal``.
    Enters as ``ln F += mu_proximal alpha_o``; maps onto Eq. (4)'s ``mu_inn`` on ``alpha_o``. A
    constant gain is indistinguishable from any other constant factor (the polyimide part of the
    path, or the tendon's modulus E_t).
    """

    name = "proximal_friction"
    summary = "constant capstan gain of the curved proximal part (wrap alpha_o)"
    parameters = (
        EffectParameter(
            "mu_proximal", "-", 0.0, 2.0, 0.02, 0.0, 0.05, "friction coefficient on alpha_o"
        ),
    )
    depends_on = ()
    model_keys = ("mu_inn",)
    separate_by = (
        "measure the tendon tension at the actuator with and without the proximal curve "
        "(straighten the spool exit), or calibrate E_t on a straight tendon"
    )

    @classmethod
    def contained_in(cls, params: ModelParams) -> bool:
        return params.mu_inn != 0.0 and params.alpha_o_rad > 0.0

    @classmethod
    def log_friction(cls, v, pts):
        return v[0] * pts.alpha_o_rad


@register
class PathFriction(Effect):
    """Friction in the 75 mm curved internal path, split between internal and polyimide tube.

    Behind the bending segment the tendon runs through a fixed curved path of total angle
    ``alpha_path``. The part still inside the internal tube (``alpha_inn``) rubs on nitinol, the
    rest (``alpha_poly``) on the polyimide tube; retracting the internal tube by X_b moves the
    split, ``alpha_inn = alpha_path X_b / L_notch``, ``alpha_inn + alpha_poly = alpha_path``. The
    capstan factor ``exp(mu_i alpha_inn + mu_p alpha_poly)`` is therefore a constant gain times
    ``exp((mu_i - mu_p) alpha_path X_b / L_notch)``. Parameters: ``mu_path_inn`` and
    ``mu_path_poly`` (dimensionless). Enters as ``ln F += mu_i alpha_inn + mu_p alpha_poly``;
    maps onto Eq. (4)'s ``mu_inn`` (on alpha_inn) and ``mu_poly``.
    """

    name = "path_friction"
    summary = "capstan friction in the curved internal path, split internal/polyimide tube by X_b"
    parameters = (
        EffectParameter(
            "mu_path_inn", "-", 0.0, 2.0, 0.02, 0.0, 0.05, "friction on the internal tube part"
        ),
        EffectParameter(
            "mu_path_poly", "-", 0.0, 2.0, 0.02, 0.0, 0.05, "friction on the polyimide part"
        ),
    )
    depends_on = ("x_b",)
    model_keys = ("mu_inn", "mu_poly")
    separate_by = (
        "change the curved path's angle alpha_path at fixed X_b (or measure the tension at the "
        "path's two ends); sweeping X_b alone moves notch and path friction together"
    )

    @classmethod
    def contained_in(cls, params: ModelParams) -> bool:
        return (params.mu_inn != 0.0 or params.mu_poly != 0.0) and params.alpha_path_rad > 0.0

    @classmethod
    def log_friction(cls, v, pts):
        return v[0] * pts.alpha_inn_rad + v[1] * pts.alpha_poly_rad


@register
class Precurvature(Effect):
    """Machining pre-curvature of the notched section, ``kappa_pc``.

    Laser-cutting 71 % of the tube's diameter leaves residual stress, so the notched section rests
    curled toward the notch side by ``kappa_pc`` at zero stroke. The tip then shows ``kappa_pc``
    with the tendon slack, and the geometric stroke is measured from the pre-curved tendon length
    ``L_i(kappa_pc, X_b)``: ``dL_kin_mod = L(kappa_pc) - L(kappa)``, which needs less stroke for
    a given curvature, more so at long X_b. Parameter: ``dkappa_pc_per_m`` [1/m], added to the
    base's ``kappa_pc_per_m``. Enters through ``params_update``; maps onto Eq. (4)'s
    ``kappa_pc_per_m``.
    """

    name = "precurvature"
    summary = "machining pre-curvature kappa_pc of the notched section (bent at zero stroke)"
    parameters = (
        EffectParameter("dkappa_pc_per_m", "1/m", 0.0, 20.0, 0.2, 0.0, 1.0, "added pre-curvature"),
    )
    depends_on = ("rest", "x_b")
    model_keys = ("kappa_pc_per_m",)
    separate_by = "image the tip at zero stroke (X_t = 0) at several X_b"

    @classmethod
    def contained_in(cls, params: ModelParams) -> bool:
        return params.kappa_pc_per_m != 0.0

    @classmethod
    def params_update(cls, v, params):
        return {"kappa_pc_per_m": params.kappa_pc_per_m + float(v[0])}


@register
class TendonSlack(Effect):
    """Tendon slack: a dead band of stroke before the tip starts to bend.

    A tendon fixed with a little play (slack at its anchor or in the slotted shaft, the tendon
    settling into the internal tube's curve) must be taken up before it carries load: the first
    ``s`` millimetres of stroke produce no bending, after which the curve is the model's, shifted
    by ``s``. The shift is the same in both directions of motion and at every X_b and X_d.
    Parameter: ``slack_mm`` [mm]. Enters as ``X_t += slack_mm``. Not part of Eq. (4).
    """

    name = "tendon_slack"
    summary = "dead band of stroke before the tip bends"
    parameters = (
        EffectParameter(
            "slack_mm", "mm", 0.0, 2.0, 0.005, 0.0, 0.02, "stroke taken up before bending"
        ),
    )
    depends_on = ("x_t",)
    separate_by = "sample the stroke finely near zero to see the dead band's sharp corner"

    @classmethod
    def stroke_offset(cls, v, kappa, kappa_rest, pts):
        return v[0]


@register
class Hysteresis(Effect):
    """Hysteresis: stroke lost pulling and gained releasing (backlash and sliding friction).

    Backlash in the tendon spur gears and Coulomb friction between the tendon and the tubes
    oppose the motion: when pulling, part of the stroke goes into overcoming them, so the tip lags
    (more stroke for the same curvature); when releasing, the tendon stays tighter than the
    stroke says. Modelled as a loop of constant width ``h``: ``X_t += h/2`` pulling and
    ``X_t -= h/2`` releasing. Parameter: ``hysteresis_mm`` [mm], the full loop width. Needs a
    direction column. Not part of Eq. (4).
    """

    name = "hysteresis"
    summary = "stroke lost pulling and gained releasing (a loop of constant width)"
    parameters = (
        EffectParameter(
            "hysteresis_mm", "mm", 0.0, 2.0, 0.005, 0.0, 0.02, "full width of the loop"
        ),
    )
    depends_on = ("direction",)
    needs_direction = True
    separate_by = "sweep the stroke up and down, reversing at several points"

    @classmethod
    def stroke_offset(cls, v, kappa, kappa_rest, pts):
        return 0.5 * v[0] * pts.direction


@register
class LowStrokeCompliance(Effect):
    """The seed's initial non-linearity at low stroke: compliance of the deeply cut tube.

    The seed attributes the non-linear start of its kappa-X_t curves to the high compliance of
    the external tube (71 % depth of cut). At low tendon tension the thin backbone and the open
    notches give before the joint bends as one arc (the tube shortens, the tendon seats into the
    notch corners); the give saturates as the load rises and the notch faces engage. Modelled as
    an extra stroke that saturates with curvature,
    ``X_t += c (1 - exp(-(kappa - kappa_rest) / kappa_0))``: the slope of the curve is changed
    by ``c / kappa_0`` at zero stroke and the change fades after a few ``kappa_0``, leaving the
    model's curve shifted by ``c``. ``c > 0``: the tip starts slowly (a soft start); ``c < 0``:
    it starts fast. Parameters: ``compliance_mm`` [mm] and ``kappa_0_per_m`` [1/m]. Not part of
    Eq. (4). (An alternative reading, an effective stiffness reduced at low stroke, gives the same
    shape to first order.)
    """

    name = "low_stroke_compliance"
    summary = "extra compliant stroke at low curvature that saturates (the seed's non-linearity)"
    parameters = (
        EffectParameter(
            "compliance_mm", "mm", -0.3, 1.0, 0.005, 0.0, 0.02, "saturated extra stroke"
        ),
        EffectParameter(
            "kappa_0_per_m", "1/m", 0.5, 30.0, 4.0, 4.0, 2.0, "curvature scale of the saturation"
        ),
    )
    depends_on = ("x_t",)
    separate_by = "sample the stroke finely at low curvature (below a few kappa_0)"

    @classmethod
    def stroke_offset(cls, v, kappa, kappa_rest, pts):
        dk = np.maximum(np.asarray(kappa, float) - kappa_rest, 0.0)
        return v[0] * -np.expm1(-dk / v[1])


# ----------------------------------------------------------------------------------------------
# Composition
# ----------------------------------------------------------------------------------------------


def _as_effect_list(
    effects: Mapping[str, Any] | Iterable[Any] | None,
) -> tuple[tuple[type[Effect], np.ndarray], ...]:
    if effects is None:
        return ()
    items: list[tuple[type[Effect], np.ndarray]] = []
    if isinstance(effects, Mapping):
        for name, vals in effects.items():
            eff = get_effect(name)
            items.append((eff, eff.values(vals)))
        return tuple(items)
    for item in effects:
        if isinstance(item, str):
            eff = get_effect(item)
            items.append((eff, eff.values(None)))
        else:
            try:
                eff, vals = item
            except (TypeError, ValueError):
                raise ParamsError(
                    f"an effect is a name or a (name, values) pair, got {item!r}"
                ) from None
            eff = get_effect(eff) if isinstance(eff, str) else eff
            items.append((eff, eff.values(vals)))  # checked as the mapping form is
    return tuple(items)


@dataclass(frozen=True, eq=False)
class EffectModel:
    """The base model plus a set of effects with their parameter values.

    Parameters
    ----------
    params : ModelParams
        The base model (Eq. 1 with eta = 1, mu = 0; Eq. 4; or any parameter file).
    effects : mapping or sequence
        ``{name: {param: value}}``, ``{name: [values]}``, or ``[(name_or_class, values), ...]``.
    """

    params: ModelParams
    effects: tuple[tuple[type[Effect], np.ndarray], ...] = ()

    def __post_init__(self) -> None:
        # every form the docstring names, checked against the effects' bounds, however the
        # model is built (built directly, it took a value outside its effect's bounds as given,
        # and a mapping was stored unconverted, failing only when the model was evaluated)
        object.__setattr__(self, "effects", _as_effect_list(self.effects))

    @classmethod
    def create(cls, params: ModelParams, effects: Any = None) -> EffectModel:
        return cls(params=params, effects=effects)

    @property
    def effective_params(self) -> ModelParams:
        """``params`` with the effects' model-key changes (e.g. the pre-curvature) applied."""
        upd: dict[str, float] = {}
        for eff, v in self.effects:
            upd.update(eff.params_update(v, self.params))
        return self.params.replace(**upd) if upd else self.params

    def stroke(self, kappa_per_m: Any, pts: OperatingPoints) -> np.ndarray:
        """Tendon stroke [mm] holding ``kappa_per_m`` at the operating points ``pts``.

        ``kappa_per_m`` broadcasts against ``pts`` arrays; it is clipped to
        ``[kappa_rest, kappa_max]``. Returns an ndarray of the broadcast shape.

        Raises
        ------
        ModelArgumentError
            A shape of ``kappa_per_m`` that does not broadcast against ``pts``.
        """
        p = self.effective_params
        props = _model.section_properties(p)
        k, xb = _model._broadcast(
            kappa_per_m=kappa_per_m, pts=pts.x_b_mm, where="EffectModel.stroke"
        )
        k = np.clip(k, p.kappa_pc_per_m, props.kappa_max_per_m)
        geo = _model.geometric_stroke(k, xb, p)
        logf = np.zeros(np.broadcast(pts.x_b_mm, pts.x_d_mm).shape)
        for eff, v in self.effects:
            logf = logf + eff.log_friction(v, pts)
        f = np.asarray(_model.friction_factor(pts.x_b_mm, pts.x_d_mm, p)) * np.exp(logf)
        xt = geo + f * np.asarray(_model.elastic_stroke_unit(k, p))
        for eff, v in self.effects:
            xt = xt + eff.stroke_offset(v, k, p.kappa_pc_per_m, pts)
        return np.asarray(xt, float)

    def curvature(
        self, x_t_mm: Any, pts: OperatingPoints, *, tol_per_m: float = 1e-10
    ) -> np.ndarray:
        """Curvature [1/m] reached by stroke ``x_t_mm`` at ``pts`` (vectorised bisection).

        A stroke at or below the stroke of the rest shape gives the rest curvature
        ``kappa_pc`` (slack tendon); a stroke beyond the hard stop gives ``kappa_max``. The
        stroke is monotone in curvature for every registered effect (with
        ``compliance_mm >= -kappa_0 * slope``; a fold is resolved by the first crossing).

        Parameters
        ----------
        x_t_mm : array_like
            Tendon stroke [mm]; broadcasts against ``pts``.
        pts : OperatingPoints
        tol_per_m : float, optional
            Absolute tolerance on curvature [1/m], a finite number ``> 0`` (bisection runs at
            most 80 halvings, below the floating-point resolution of any curvature here).

        Returns
        -------
        ndarray
            Curvature [1/m]; NaN where ``x_t_mm`` is NaN.

        Raises
        ------
        ModelArgumentError
            ``tol_per_m`` not a finite number > 0, or a shape of ``x_t_mm`` that does not
            broadcast against ``pts``.
        """
        tol_per_m = _model._check_tolerance(tol_per_m, "tol_per_m", where="EffectModel.curvature")
        p = self.effective_params
        props = _model.section_properties(p)
        xt, _ = _model._broadcast(x_t_mm=x_t_mm, pts=pts.x_b_mm, where="EffectModel.curvature")
        shape = xt.shape
        lo = np.full(shape, p.kappa_pc_per_m)
        hi = np.full(shape, props.kappa_max_per_m)
        x_lo = self.stroke(lo, pts)
        x_hi = self.stroke(hi, pts)
        n_iter = int(math.ceil(math.log2(max(hi.max() - lo.min(), 1e-9) / tol_per_m))) + 1
        a, b = lo.copy(), hi.copy()
        for _ in range(min(n_iter, 80)):
            m = 0.5 * (a + b)
            below = self.stroke(m, pts) < xt
            a = np.where(below, m, a)
            b = np.where(below, b, m)
        out = 0.5 * (a + b)
        out = np.where(xt <= x_lo, lo, out)
        out = np.where(xt >= x_hi, hi, out)
        return np.where(np.isnan(xt), np.nan, out)
