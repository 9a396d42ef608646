"""Circle and line fits to 2-D points, with uncertainties.

Points are an ``(N, 2)`` array of ``(x, y)``; in image use ``x`` is the column and ``y`` the row
(y down), but nothing here depends on the axis orientation.

Circle fits
-----------
Algebraic fits write a circle as ``A (x^2 + y^2) + B x + C y + D = 0`` and minimise
``a^T M a`` for the moment matrix ``M`` of the points, subject to a normalisation ``a^T N a = 1``
that names the method (Chernov, *Circular and Linear Regression*, 2010):

========== ================================================= ======================================
method     constraint                                        notes
========== ================================================= ======================================
"kasa"     ``A = 1`` (plain linear least squares)            shrinks circles on short arcs
"pratt"    ``B^2 + C^2 - 4 A D = 1``                         Pratt 1987
"taubin"   gradient-weighted (Taubin 1991)                   nearly unbiased
"hyper"    ``2 Taubin - Pratt`` (Al-Sharadqah, Chernov 2009) no essential bias; the default start
"geometric" minimum sum of squared point-to-circle distances Levenberg-Marquardt from "hyper"
========== ================================================= ======================================

The geometric fit runs in the *natural* parametrisation ``(A, D, phi)`` with
``B = s cos(phi)``, ``C = s sin(phi)``, ``s = sqrt(1 + 4 A D)`` (Gander, Golub and Strebel 1994;
Chernov and Lesort 2005). Its signed point-to-circle distance, ``d = 2 P / (1 + sqrt(1 + 4 A P))``
with ``P = A z + B x + C y + D``, stays smooth as the circle opens into a line (``A -> 0``), so a
nearly straight set of points is fitted without overflow and reports a huge radius and a curvature
``2 A`` near zero with its standard error, instead of failing. Data are centred and scaled before
fitting, which keeps the problem well conditioned at any pixel offset.

Uncertainties are the usual least-squares ones: ``cov = s^2 (J^T J)^-1`` with
``s^2 = SS / (N - 3)`` and ``J`` the Jacobian of the geometric distances, propagated to the radius
and the curvature. For the algebraic methods the same Jacobian is evaluated at their solution.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

__all__ = [
    "CircleFit",
    "LineFit",
    "CIRCLE_METHODS",
    "fit_circle",
    "fit_circle_ransac",
    "fit_line",
    "circle_distances",
]

CIRCLE_METHODS = ("kasa", "pratt", "taubin", "hyper", "geometric")


@dataclass(frozen=True)
class CircleFit:
    """A circle fitted to points.

    Attributes
    ----------
    center_x, center_y : float
        Centre, in the points' units (pixels for image points). Far off (or infinite) for
        points on a line.
    radius : float
        Radius (huge, e.g. 1e32, or ``inf`` for points on a line: use ``curvature``, which is
        then about 0).
    rms : float
        RMS geometric (point-to-circle) distance.
    n_points : int
        Number of points fitted.
    arc_span_deg : float
        Angular extent of the points seen from the centre, in degrees (360 minus the largest
        angular gap; 0 for a line).
    radius_std : float
        Standard error of the radius from the fit.
    curvature_std : float
        Standard error of the curvature (``1 / radius``); finite even for a line.
    method : str
        The method that produced the fit.
    converged : bool
        For "geometric": whether Levenberg-Marquardt met its tolerance. Always True otherwise.
    """

    center_x: float
    center_y: float
    radius: float
    rms: float
    n_points: int
    arc_span_deg: float
    radius_std: float
    curvature_std: float
    method: str
    converged: bool = True

    @property
    def curvature(self) -> float:
        """Unsigned curvature ``1 / radius`` (0 for a line), in 1/(points' unit)."""
        return 0.0 if not math.isfinite(self.radius) or self.radius == 0 else 1.0 / self.radius

    @property
    def well_determined(self) -> bool:
        """False when the radius's standard error exceeds 10 % of the radius."""
        return bool(np.isfinite(self.radius_std) and self.radius_std < 0.1 * self.radius)

    def to_dict(self) -> dict:
        """Fields and the curvature, as plain floats."""
        d = asdict(self)
        d["curvature"] = self.curvature
        return d


@dataclass(frozen=True)
class LineFit:
    """A total-least-squares line: a point on it, a unit direction, and the RMS distance."""

    point_x: float
    point_y: float
    direction_x: float
    direction_y: float
    rms: float
    n_points: int

    def distances(self, points: np.ndarray) -> np.ndarray:
        """Signed perpendicular distances of ``points`` (positive to the left of the direction
        in a y-up frame, i.e. to the right on screen with y down)."""
        p = np.asarray(points, dtype=float)
        dx, dy = p[:, 0] - self.point_x, p[:, 1] - self.point_y
        return dx * (-self.direction_y) + dy * self.direction_x

    def to_dict(self) -> dict:
        return asdict(self)


# ----------------------------------------------------------------------------------------------
# input handling


def _as_points(points, min_points: int = 3) -> np.ndarray:
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"points must be an (N, 2) array of (x, y); got shape {p.shape}")
    if p.shape[0] < min_points:
        raise ValueError(f"need at least {min_points} points to fit, got {p.shape[0]}")
    if not np.all(np.isfinite(p)):
        bad = int(np.count_nonzero(~np.isfinite(p).all(axis=1)))
        raise ValueError(f"points contain {bad} row(s) with NaN or infinite values")
    return p


def _normalise(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Centre on the centroid and scale to unit RMS distance from it. Returns x, y (1-D,
    contiguous, normalised), the centroid and the scale."""
    n = p.shape[0]
    q = p.T.copy()  # (2, N): x and y as contiguous rows
    c = q.sum(axis=1) / n
    q -= c[:, None]
    s = math.sqrt(float(np.vdot(q, q)) / n)
    if s == 0.0:
        raise ValueError("all points coincide; a circle is not defined")
    q *= 1.0 / s
    return q[0], q[1], c, s


# ----------------------------------------------------------------------------------------------
# algebraic fits, on normalised data; each returns a = (A, B, C, D)


def _kasa(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
    # centred data: sum x = sum y = 0, sum z = n; normal equations of z + B x + C y + D = 0
    n = x.size
    xx, xy, yy = x @ x, x @ y, y @ y
    G = np.array([[xx, xy, 0.0], [xy, yy, 0.0], [0.0, 0.0, n]])
    rhs = -np.array([z @ x, z @ y, z.sum()])
    b, c, d = np.linalg.solve(G, rhs)
    return np.array([1.0, b, c, d])


# Constraint matrices on centred data scaled to unit RMS radius (mean z = 1, mean x = mean y = 0)
_PRATT = np.array([[0, 0, 0, -2], [0, 1, 0, 0], [0, 0, 1, 0], [-2, 0, 0, 0]], dtype=float)
_TAUBIN = np.array([[4, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 0]], dtype=float)
_CONSTRAINTS = {"pratt": _PRATT, "taubin": _TAUBIN, "hyper": 2.0 * _TAUBIN - _PRATT}


# (N[0][0], N[0][3]) of each constraint on normalised data; N[1][1] = N[2][2] = 1 for all
_NEWTON_COEFFS = {"pratt": (0.0, -2.0), "taubin": (4.0, 0.0), "hyper": (8.0, 2.0)}


def _algebraic_newton(x: np.ndarray, y: np.ndarray, z: np.ndarray, method: str):
    """The same solution as :func:`_generalised_eig_fit`, by Newton's method on the
    characteristic polynomial (Chernov's approach), in scalar arithmetic.

    On centred data with mean z = 1 the last row of ``(M - eta N) a = 0`` gives
    ``D = -(1 - c14 eta) A`` and rows 2-3 give ``(B, C)`` from a 2x2 solve, so ``det(M - eta N)``
    is proportional to ``p(eta) = u(eta) det2(eta) - q(eta)``. Newton from ``eta = 0`` descends
    monotonically to the smallest non-negative root. Returns None if it does not settle, and
    the caller falls back to the eigen-solver."""
    n = float(x.size)
    c11, c14 = _NEWTON_COEFFS[method]
    Mzz, Mxz, Myz = (z @ z) / n, (z @ x) / n, (z @ y) / n
    Mxx, Mxy, Myy = (x @ x) / n, (x @ y) / n, (y @ y) / n
    e = 0.0
    p_prev = math.inf
    mxy2, mxz2, myz2 = Mxy * Mxy, Mxz * Mxz, Myz * Myz
    q0 = 2.0 * Mxz * Myz * Mxy
    sxy = Mxx + Myy
    for _ in range(40):
        a, b = Mxx - e, Myy - e
        det2 = a * b - mxy2
        ce = 1.0 - c14 * e
        u = (Mzz - c11 * e) - ce * ce
        p = u * det2 - (mxz2 * b + myz2 * a - q0)
        if abs(p) >= abs(p_prev):
            break
        p_prev = p
        dp = (2.0 * c14 * ce - c11) * det2 + u * (2.0 * e - sxy) + (mxz2 + myz2)
        if dp == 0.0:
            return None
        step = p / dp
        e_new = e - step
        if e_new < 0.0:
            return None
        if abs(step) <= 1e-15 * max(abs(e_new), 1e-300):
            e = e_new
            break
        e = e_new
    a, b = Mxx - e, Myy - e
    det2 = a * b - Mxy * Mxy
    if abs(det2) < 1e-14:
        return None
    B = -(b * Mxz - Mxy * Myz) / det2
    C = -(a * Myz - Mxy * Mxz) / det2
    return np.array([1.0, B, C, -(1.0 - c14 * e)])


def _algebraic(x: np.ndarray, y: np.ndarray, z: np.ndarray, method: str) -> np.ndarray:
    """a = (A, B, C, D) of an algebraic fit on normalised data: Kasa's normal equations, or
    Newton's method on the characteristic polynomial with the eigen-solver as its fallback."""
    if method == "kasa":
        return _kasa(x, y, z)
    a = _algebraic_newton(x, y, z, method)
    return _generalised_eig_fit(x, y, z, method) if a is None else a


def _generalised_eig_fit(x: np.ndarray, y: np.ndarray, z: np.ndarray, method: str) -> np.ndarray:
    """Minimise a^T M a subject to a^T N a = 1 (M the moment matrix of [z, x, y, 1], N the
    method's constraint): the eigenvector of the smallest positive eigenvalue of M a = eta N a."""
    n = float(x.size)
    N = _CONSTRAINTS[method]
    zz, zx, zy, zs = z @ z, z @ x, z @ y, z.sum()
    xx, xy, yy = x @ x, x @ y, y @ y
    M = np.array([[zz, zx, zy, zs], [zx, xx, xy, 0.0], [zy, xy, yy, 0.0], [zs, 0.0, 0.0, n]])
    # a is an eigenvector of M^-1 N with eigenvalue 1/eta: the smallest positive eta is the
    # largest positive eigenvalue. M is well conditioned on normalised data unless the points
    # lie (almost) exactly on a circle, handled below through the SVD.
    dM = np.diag(M)
    if n > 4 and M[3, 3] > 0 and np.linalg.det(M) > 1e-10 * float(np.prod(dM)):
        w, vecs = np.linalg.eig(np.linalg.solve(M, N))
        w = w.real
        k = int(np.argmax(w))
        if w[k] > 0:
            return vecs[:, k].real
    # near-exact circle (M almost singular): the same through the SVD of Z (Chernov's code)
    Z = np.column_stack([z, x, y, np.ones_like(x)])
    if Z.shape[0] < 4:  # three points: the circle through them is Z's null vector, which the
        return np.linalg.svd(Z)[2][-1]  # thin SVD leaves out (it gave r 1.85 for 1)
    _, sv, vt = np.linalg.svd(Z, full_matrices=False)
    if sv[-1] < 1e-12 * sv[0]:
        return vt[-1]  # the points lie exactly on a circle (or line)
    Yinv = vt.T @ np.diag(1.0 / sv) @ vt
    w, vecs = np.linalg.eigh(Yinv @ N @ Yinv)
    pos = np.flatnonzero(w > 0)
    if pos.size == 0:
        return vt[-1]
    return Yinv @ vecs[:, pos[np.argmax(w[pos])]]


# ----------------------------------------------------------------------------------------------
# natural parametrisation and geometric distances


def _to_natural(a: np.ndarray) -> tuple[float, float, float] | None:
    A, B, C, D = (float(v) for v in a)
    disc = B * B + C * C - 4 * A * D
    if not disc > 0:
        return None
    k = math.sqrt(disc)
    A, B, C, D = A / k, B / k, C / k, D / k
    return A, D, math.atan2(C, B)


def _residuals_jac(
    x: np.ndarray,
    y: np.ndarray,
    z: np.ndarray,
    A: float,
    D: float,
    phi: float,
    want_jac: bool = True,
):
    """Geometric distances d (N,) at (A, D, phi) and their Jacobian, transposed: (3, N), one
    contiguous row per parameter (``Jt @ Jt.T`` is J^T J). Computed in place: these few
    dozen vector operations are most of the time of an algebraic fit."""
    s2 = 1.0 + 4.0 * A * D
    if s2 <= 0:
        return None, None
    s = math.sqrt(s2)
    cph, sph = math.cos(phi), math.sin(phi)
    u = cph * x
    u += sph * y
    P = A * z
    P += s * u
    P += D
    Q = P * (4.0 * A)
    Q += 1.0
    np.maximum(Q, 0.0, out=Q)
    np.sqrt(Q, out=Q)
    d = Q + 1.0
    np.divide(P, d, out=d)
    d *= 2.0  # d = 2P / (1 + Q)
    if not want_jac:
        return d, None
    # dd/dP = 2/(1+Q) - 4AP/(Q(1+Q)^2) = 1/Q  (using Q^2 = 1 + 4AP)
    np.maximum(Q, 1e-300, out=Q)
    g = np.divide(1.0, Q, out=Q)
    Jt = np.empty((3, x.size))
    # dd/dA at fixed P = -4P^2/(Q(1+Q)^2) = -d^2/Q, plus dd/dP * dP/dA
    j0, j1, j2 = Jt[0], Jt[1], Jt[2]
    np.multiply(u, 2.0 * D / s, out=j0)
    j0 += z
    h = d * d
    j0 -= h
    j0 *= g
    np.multiply(u, 2.0 * A / s, out=j1)
    j1 += 1.0
    j1 *= g
    np.multiply(y, s * cph, out=j2)
    j2 -= (s * sph) * x
    j2 *= g
    return d, Jt


def _solve_spd3(m: list[list[float]], g: list[float]) -> tuple[float, float, float] | None:
    """Solve m s = g for a symmetric positive definite 3x3 ``m`` by Cholesky, in Python floats
    (a tenth of the time of ``np.linalg.solve`` at this size); None if m is not positive
    definite."""
    a00, a01, a02 = m[0]
    a11, a12 = m[1][1], m[1][2]
    a22 = m[2][2]
    if not a00 > 0:
        return None
    l00 = math.sqrt(a00)
    l10, l20 = a01 / l00, a02 / l00
    d1 = a11 - l10 * l10
    if not d1 > 0:
        return None
    l11 = math.sqrt(d1)
    l21 = (a12 - l20 * l10) / l11
    d2 = a22 - l20 * l20 - l21 * l21
    if not d2 > 0:
        return None
    l22 = math.sqrt(d2)
    y0 = g[0] / l00
    y1 = (g[1] - l10 * y0) / l11
    y2 = (g[2] - l20 * y0 - l21 * y1) / l22
    s2 = y2 / l22
    s1 = (y1 - l21 * s2) / l11
    s0 = (y0 - l10 * s1 - l20 * s2) / l00
    return s0, s1, s2


def _lm(x, y, z, start: tuple[float, float, float], max_iter: int = 200):
    """Levenberg-Marquardt on geometric distances in (A, D, phi).

    Returns (theta, JtJ, ss, converged), JtJ = J^T J at theta."""
    theta = [float(v) for v in start]
    r, Jt = _residuals_jac(x, y, z, *theta)
    ss = float(r @ r)
    lam = 1e-4
    converged = False
    JtJ = Jt @ Jt.T
    for _ in range(max_iter):
        g = (Jt @ r).tolist()
        m0 = JtJ.tolist()
        diag = [max(m0[k][k], 1e-300) for k in range(3)]
        improved = False
        for _inner in range(40):
            m = [row[:] for row in m0]
            for k in range(3):
                m[k][k] += lam * diag[k]
            sol = _solve_spd3(m, g)
            if sol is None:
                lam *= 10.0
                continue
            step = [-v for v in sol]
            cand = [t + d for t, d in zip(theta, step, strict=True)]
            r_new, J_new = _residuals_jac(x, y, z, *cand)
            if r_new is not None:
                ss_new = float(r_new @ r_new)
                if ss_new <= ss:
                    improved = True
                    break
                if ss_new - ss <= 1e-12 * ss:  # a rounding-level difference: at the minimum
                    break
            lam *= 10.0
        if not improved:
            converged = True  # no downhill step exists at machine precision: a minimum
            break
        gain = ss - ss_new
        small_step = all(abs(d) <= 1e-10 * (abs(c) + 1e-10) for d, c in zip(step, cand,
                                                                            strict=True))
        theta, r, Jt, ss = cand, r_new, J_new, ss_new
        JtJ = Jt @ Jt.T
        lam = max(lam / 10.0, 1e-12)
        if small_step or gain <= 1e-13 * max(ss, 1e-300):
            converged = True
            break
    return np.array(theta), JtJ, ss, converged


# ----------------------------------------------------------------------------------------------
# public API


def circle_distances(points, center_x: float, center_y: float, radius: float) -> np.ndarray:
    """Signed distances of ``points`` to a circle (positive outside)."""
    p = np.asarray(points, dtype=float)
    return np.hypot(p[:, 0] - center_x, p[:, 1] - center_y) - radius


def _arc_span_deg(x: np.ndarray, y: np.ndarray, cx: float, cy: float) -> float:
    """Angular extent (deg) of points about the centre (cx, cy), in any one unit (the circle
    fits pass normalised points; the angles do not depend on the scale)."""
    if not (math.isfinite(cx) and math.isfinite(cy)):
        return 0.0
    ang = np.arctan2(y - cy, x - cx)
    ang.sort()
    inner = float((ang[1:] - ang[:-1]).max()) if ang.size > 1 else 0.0
    largest = max(inner, float(ang[0] + 2 * math.pi - ang[-1]))
    return math.degrees(2 * math.pi - largest)


def _var_first(JtJ: np.ndarray) -> float:
    """[0, 0] element of the inverse of a symmetric 3x3 matrix (by cofactors)."""
    (a, b, c), (_, e, f), (_, _, i) = JtJ.tolist()
    cof00 = e * i - f * f
    det = a * cof00 - b * (b * i - f * c) + c * (b * f - e * c)
    if not det > 0:
        return math.inf
    return cof00 / det


def _finish(x, y, n, c, scale, theta, JtJ, ss, method, converged) -> CircleFit:
    A, D, phi = (float(v) for v in theta)
    s2 = ss / max(n - 3, 1)
    var_A = s2 * _var_first(JtJ)
    # curvature of the circle in normalised units is |2A|; back to the points' units
    kappa = abs(2.0 * A) / scale
    kappa_std = 2.0 * math.sqrt(max(var_A, 0.0)) / scale if math.isfinite(var_A) else math.inf
    if A == 0.0:
        cx = cy = radius = radius_std = math.inf
        span = 0.0
    else:
        sq = math.sqrt(max(1.0 + 4.0 * A * D, 0.0))
        cxn, cyn = -sq * math.cos(phi) / (2 * A), -sq * math.sin(phi) / (2 * A)
        radius = 1.0 / kappa
        cx, cy = cxn * scale + c[0], cyn * scale + c[1]
        radius_std = kappa_std / (kappa * kappa)
        span = _arc_span_deg(x, y, cxn, cyn)
    return CircleFit(
        center_x=float(cx),
        center_y=float(cy),
        radius=float(radius),
        rms=math.sqrt(ss / n) * scale,
        n_points=int(n),
        arc_span_deg=span,
        radius_std=float(radius_std),
        curvature_std=float(kappa_std),
        method=method,
        converged=bool(converged),
    )


def fit_circle(points, *, method: str = "geometric", max_iter: int = 200) -> CircleFit:
    """Fit a circle to 2-D points.

    Parameters
    ----------
    points : (N, 2) array_like
        Points ``(x, y)``; N >= 3.
    method : {"geometric", "hyper", "taubin", "pratt", "kasa"}
        See the module docstring. "geometric" (the default) minimises the sum of squared
        point-to-circle distances by Levenberg-Marquardt started from "hyper".
    max_iter : int
        Iteration cap of the geometric fit.

    Returns
    -------
    CircleFit
        Centre, radius, RMS distance, arc span, and the standard errors of radius and curvature.
        A nearly straight set of points gives a huge radius and a curvature near zero with its
        standard error.

    Raises
    ------
    ValueError
        If ``points`` is not (N, 2), N < 3, any value is NaN/inf, all points coincide, or
        ``method`` is unknown.
    """
    if method not in CIRCLE_METHODS:
        raise ValueError(f"unknown method {method!r}; choose one of {', '.join(CIRCLE_METHODS)}")
    p = _as_points(points)
    x, y, c, scale = _normalise(p)
    z = x * x + y * y
    line = _collinear_normal(p, x, y)
    if line is not None:  # every method: the line through them, a circle of infinite radius
        start = (0.0, 0.0, line)  # (kasa's normal equations were singular, hyper gave r 1.02)
    else:
        a = _algebraic(x, y, z, "hyper" if method == "geometric" else method)
        start = _to_natural(a)
        if start is not None and 1.0 + 4.0 * start[0] * start[1] < 0.01:
            # the centre (almost) at the points' centroid, as for a full circle of evenly
            # spread points: the natural parametrisation is singular there (s = 0; four points
            # of a square were a TypeError). The same circle about an origin one unit off it
            A, B, C, D = (float(v) for v in a)
            x = x + 1.0
            z = x * x + y * y
            c = c - np.array([scale, 0.0])
            start = _to_natural(np.array([A, B - 2.0 * A, C, A - B + D]))
        if start is None:  # imaginary circle from a degenerate algebraic fit: start from a line
            start = (0.0, 0.0, 0.0)
    if method == "geometric":
        theta, JtJ, ss, ok = _lm(x, y, z, start, max_iter=max_iter)
    else:
        theta = np.array(start)
        r, Jt = _residuals_jac(x, y, z, *theta)
        ss, ok = float(r @ r), True
        JtJ = Jt @ Jt.T
    return _finish(x, y, p.shape[0], c, scale, theta, JtJ, ss, method, ok)


def _collinear_normal(p: np.ndarray, x: np.ndarray, y: np.ndarray) -> float | None:
    """None for points that span a plane; for points on one line (to rounding), the angle
    ``phi`` of the line's normal in the natural parametrisation (the line through the centroid
    of the normalised points ``x``, ``y``: ``cos(phi) x + sin(phi) y = 0``).

    Raises
    ------
    ValueError
        Fewer than three distinct points: neither a circle nor its curvature is defined.
    """
    mxx, mxy, myy = float(x @ x), float(x @ y), float(y @ y)
    if mxx * myy - mxy * mxy > 1e-13 * (mxx + myy) ** 2:  # (rounding: ~1e-16)
        return None
    k = np.unique(p, axis=0).shape[0]
    if k < 3:
        raise ValueError(f"the points hold only {k} distinct positions; a circle needs at least "
                         "3 that do not lie on one line")
    # the normal: the eigenvector of the smaller eigenvalue of the scatter matrix
    return 0.5 * math.atan2(2.0 * mxy, mxx - myy) + 0.5 * math.pi


def _hyper_circle(p: np.ndarray) -> tuple[float, float, float] | None:
    """Centre and radius ``(cx, cy, r)`` of the Hyper fit to finite (N, 2) points ``p``
    (N >= 3), without the standard errors and arc span of :func:`fit_circle`: for the
    intermediate refits of robust loops, whose final fit is a full one. None when the fit is
    degenerate (coincident or collinear points)."""
    n = p.shape[0]
    if n < 3:
        return None
    try:
        x, y, c, scale = _normalise(p)
    except ValueError:
        return None
    z = x * x + y * y
    A, B, C, D = (float(v) for v in _algebraic(x, y, z, "hyper"))
    if A == 0.0 or not math.isfinite(A):
        return None
    xc, yc = -B / (2.0 * A), -C / (2.0 * A)
    r2 = xc * xc + yc * yc - D / A
    if not r2 > 0.0:
        return None
    return xc * scale + float(c[0]), yc * scale + float(c[1]), math.sqrt(r2) * scale


def _circles_through_triplets(p: np.ndarray, idx: np.ndarray):
    """Circumcircles of point triplets (vectorised). Returns cx, cy, r (nan for collinear)."""
    a, b, c = p[idx[:, 0]], p[idx[:, 1]], p[idx[:, 2]]
    ax, ay, bx, by, cx, cy = a[:, 0], a[:, 1], b[:, 0], b[:, 1], c[:, 0], c[:, 1]
    d = 2.0 * (ax * (by - cy) + bx * (cy - ay) + cx * (ay - by))
    with np.errstate(divide="ignore", invalid="ignore"):
        a2, b2, c2 = ax * ax + ay * ay, bx * bx + by * by, cx * cx + cy * cy
        ux = (a2 * (by - cy) + b2 * (cy - ay) + c2 * (ay - by)) / d
        uy = (a2 * (cx - bx) + b2 * (ax - cx) + c2 * (bx - ax)) / d
        r = np.hypot(ax - ux, ay - uy)
    bad = np.abs(d) < 1e-12
    ux[bad] = uy[bad] = r[bad] = np.nan
    return ux, uy, r


def _draw_triplets(gen: np.random.Generator, n: int, m: int) -> np.ndarray:
    """``m`` random triplets of distinct indices below ``n`` (n >= 3), drawn at once: all
    indices with one ``integers`` call, rows with a repeated index drawn again."""
    idx = gen.integers(0, n, size=(m, 3))
    while True:
        bad = (idx[:, 0] == idx[:, 1]) | (idx[:, 0] == idx[:, 2]) | (idx[:, 1] == idx[:, 2])
        nb = int(np.count_nonzero(bad))
        if nb == 0:
            return idx
        idx[bad] = gen.integers(0, n, size=(nb, 3))


def _band_masks(p: np.ndarray, cx: np.ndarray, cy: np.ndarray, r: np.ndarray,
                threshold: float) -> np.ndarray:
    """(M, N) bool: point n lies within ``threshold`` of circle m, ``|d - r| < threshold``.

    Tested as ``r - threshold < d < r + threshold`` on squared distances: np.hypot is most of
    the cost otherwise (0.99 -> 0.30 ms for 64 circles and 1,000 points). The same masks but
    for a point within rounding of the band's edge."""
    d2 = np.subtract(p[:, 0], cx[:, None])
    d2 *= d2
    dy2 = np.subtract(p[:, 1], cy[:, None])
    dy2 *= dy2
    d2 += dy2
    masks = d2 < ((r + threshold) ** 2)[:, None]
    masks &= d2 > np.where(r >= threshold, (r - threshold) ** 2, -1.0)[:, None]
    return masks


def fit_circle_ransac(
    points,
    *,
    threshold: float,
    max_trials: int = 1000,
    stop_probability: float = 0.999,
    min_inliers: int = 3,
    rng: int | np.random.Generator | None = 0,
    method: str = "geometric",
) -> tuple[CircleFit, np.ndarray]:
    """Fit a circle robustly: RANSAC on point triplets, then a refit on the inliers.

    Parameters
    ----------
    points : (N, 2) array_like
        Points ``(x, y)`` with outliers.
    threshold : float
        A point is an inlier when its distance to the circle is below this (points' units).
    max_trials : int
        Upper bound on the number of random triplets.
    stop_probability : float
        Stop early once a triplet of pure inliers has been drawn with this probability, given
        the best inlier fraction so far.
    min_inliers : int
        Fewest inliers accepted.
    rng : int or numpy.random.Generator, optional
        Seed or generator (seeded by default, so results repeat).
    method : str
        Method of the final refit on the inliers (see :func:`fit_circle`).

    Returns
    -------
    fit : CircleFit
        The refit on the final inliers.
    inliers : (N,) bool ndarray

    Raises
    ------
    ValueError
        Bad ``points`` or ``threshold``, or no circle with ``min_inliers`` inliers was found.
    """
    p = _as_points(points)
    if not (threshold > 0 and math.isfinite(threshold)):
        raise ValueError(f"threshold must be a positive distance, got {threshold!r}")
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    n = p.shape[0]
    best_count, best_mask = 0, None
    trials_needed = max_trials
    done = 0
    batch = 64
    while done < min(max_trials, trials_needed):
        m = min(batch, max_trials - done)
        idx = _draw_triplets(gen, n, m)
        ux, uy, r = _circles_through_triplets(p, idx)
        ok = np.isfinite(r)
        if ok.any():
            masks = _band_masks(p, ux[ok], uy[ok], r[ok], threshold)
            counts = np.count_nonzero(masks, axis=1)
            k = int(np.argmax(counts))
            if counts[k] > best_count:
                best_count, best_mask = int(counts[k]), masks[k]
                frac = best_count / n
                if frac >= 1.0:
                    trials_needed = 0
                else:
                    denom = math.log(max(1e-12, 1.0 - frac**3))
                    trials_needed = int(math.ceil(math.log(1.0 - stop_probability) / denom))
        done += m
    if best_mask is None or best_count < max(min_inliers, 3):
        raise ValueError(
            f"RANSAC found no circle with at least {max(min_inliers, 3)} inliers within "
            f"{threshold} of it; raise the threshold or check the points"
        )
    mask = best_mask
    # consensus refinement: re-select inliers against the refit, refit (at most 3 times). With
    # method "hyper" the intermediate refits skip the standard errors; the last one is full.
    quick = method == "hyper"
    fit = None if quick else fit_circle(p[mask], method=method)
    for _ in range(3):
        circ = _hyper_circle(p[mask]) if quick else (fit.center_x, fit.center_y, fit.radius)
        if circ is None:
            break
        new_mask = np.abs(circle_distances(p, *circ)) < threshold
        if new_mask.sum() < 3 or np.array_equal(new_mask, mask):
            break
        mask = new_mask
        if not quick:
            fit = fit_circle(p[mask], method=method)
    if fit is None:
        fit = fit_circle(p[mask], method=method)
    return fit, mask


def fit_line(points) -> LineFit:
    """Total-least-squares line through 2-D points.

    Parameters
    ----------
    points : (N, 2) array_like
        Points ``(x, y)``; N >= 2.

    Returns
    -------
    LineFit
        Centroid, unit direction (the principal axis, oriented from the first point toward the
        last), RMS perpendicular distance.

    Raises
    ------
    ValueError
        Bad shape, N < 2, non-finite values, or coincident points.
    """
    p = _as_points(points, min_points=2)
    c = p.mean(axis=0)
    q = p - c
    _, sv, vt = np.linalg.svd(q, full_matrices=False)
    if sv[0] == 0:
        raise ValueError("all points coincide; a line is not defined")
    d = vt[0]
    if np.dot(p[-1] - p[0], d) < 0:
        d = -d
    rms = float(sv[1] / math.sqrt(p.shape[0])) if sv.size > 1 else 0.0
    return LineFit(float(c[0]), float(c[1]), float(d[0]), float(d[1]), rms, int(p.shape[0]))
