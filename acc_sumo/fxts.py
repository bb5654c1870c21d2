"""Fixed-time stability (FxTS) theory of the paper: gains, time bounds, domains, feasibility.

The comparison system of Lemma "FxTS new" (eq. ``dot V new ineq``) is
``Vdot <= delta1 V - a1 V^g1 - a2 V^g2``, ``g1,2 = 1 +- 1/mu``, ``mu > 1``, with
``r = delta1 / (2 sqrt(a1 a2))``. With ``w = V^(1/mu)`` it becomes
``wdot <= -(a1 w^2 - delta1 w + a2)/mu``, which is where every closed form below comes
from. Theorem "delta a1 a2 Th 2" is printed without three squares; :func:`theorem_bound`
is the corrected form and :func:`theorem_bound_as_printed` the printed one (SPEC
section 2). Assumption "Assum feas" is checked in closed form for the ACC by
:func:`acc_feasibility` and for any model by :func:`sample_feasibility`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
from scipy.integrate import quad
from scipy.optimize import brentq, linprog

from .barriers import ScalarFunction, acc_barrier, lie
from .errors import ConfigError, check_positive, check_range
from .models import AccModel, AccParams, ControlAffineModel

# fmt: off
__all__ = [
    "ClosedForm1D", "FeasibilityCheck", "SampledFeasibility", "TheoremBound", "acc_feasibility",
    "closed_form_1d", "comparison_time", "domain_from_r_max", "domain_level", "fixed_time_gains",
    "project_to_boundary", "sample_feasibility", "settling_time_bound", "theorem_bound",
    "theorem_bound_as_printed",
]
# fmt: on


def _open(name: str, x: Any, lo: float, hi: float = math.inf) -> float:
    return check_range(name, x, lo, hi, low_open=True, high_open=True)


def _lemma_args(delta1: Any, a1: Any, a2: Any, mu: Any, k: Any) -> tuple[float, ...]:
    d, a1, a2 = check_range("delta1", delta1), check_positive("a1", a1), check_positive("a2", a2)
    return d, a1, a2, _open("mu", mu, 1.0), _open("k", k, 0.0, 1.0)


def _t1(d: float, disc: float, a1: float, mu: float) -> float:
    """``mu/(a1 k1) (pi/2 - atan k2)``, ``k1 = sqrt(disc/(4 a1^2))``, ``k2 = -d/sqrt(disc)``."""
    k1, k2 = math.sqrt(disc / (4.0 * a1 * a1)), -d / math.sqrt(disc)
    return mu / (a1 * k1) * (math.pi / 2.0 - math.atan(k2))


def fixed_time_gains(T_ud: Any, mu: Any) -> tuple[float, float, float, float]:
    """Gains of eq. ``QP 1d old FxTS``: ``a1 = a2 = mu pi / (2 T_ud)``, ``g1,2 = 1 +- 1/mu``.

    With these, Lemma "FxTS TH" gives ``T <= mu pi / (2 sqrt(a1 a2)) = T_ud``.
    Returns ``(a1, a2, g1, g2)``; raises :class:`ConfigError` unless ``T_ud > 0`` and
    ``mu > 1`` (both finite).
    """
    T = check_positive("T_ud", T_ud)
    m = _open("mu", mu, 1.0)
    a = m * math.pi / (2.0 * T)
    return a, a, 1.0 + 1.0 / m, 1.0 - 1.0 / m


def settling_time_bound(delta1: Any, a1: Any, a2: Any, mu: Any, k: Any = 0.95) -> float:
    """Time bound of Lemma "FxTS new" (eq. ``new FxTS T est``), ``r = delta1/(2 sqrt(a1 a2))``.

    - ``r <= 0``: ``T <= mu pi / (2 sqrt(a1 a2))``;
    - ``0 <= r < 1``: ``T <= mu/(a1 k1) (pi/2 - atan k2)``,
      ``k1 = sqrt((4 a1 a2 - delta1^2)/(4 a1^2))``, ``k2 = -delta1/sqrt(4 a1 a2 - delta1^2)``
      (exact: it is the time of the comparison ODE from ``V = inf``);
    - ``r >= 1``: ``T <= mu k / ((1 - k) sqrt(a1 a2))`` from inside the domain
      :func:`domain_level`.

    The first two cases agree at ``r = 0``. ``0 < k < 1``.
    """
    d, a1, a2, mu, k = _lemma_args(delta1, a1, a2, mu, k)
    s = math.sqrt(a1 * a2)
    r = d / (2.0 * s)
    if r <= 0.0:
        return mu * math.pi / (2.0 * s)
    if r < 1.0:
        return _t1(d, 4.0 * a1 * a2 - d * d, a1, mu)
    return mu * k / ((1.0 - k) * s)


def domain_level(delta1: Any, a1: Any, a2: Any, mu: Any, k: Any = 0.95) -> float:
    """Level ``c`` of the FxT-DoA ``D = {V <= c}`` of Lemma "FxTS new" (eq. ``new FxTS D est``).

    ``c = inf`` (``D = R^n``) if ``r < 1``; otherwise
    ``c = k^mu ((delta1 - sqrt(delta1^2 - 4 a1 a2)) / (2 a1))^mu``, i.e. ``k^mu`` times the
    smaller equilibrium ``V_-`` of ``Vdot = delta1 V - a1 V^g1 - a2 V^g2`` (in ``w``).
    """
    d, a1, a2, mu, k = _lemma_args(delta1, a1, a2, mu, k)
    if d / (2.0 * math.sqrt(a1 * a2)) < 1.0:
        return math.inf
    w_minus = (d - math.sqrt(max(d * d - 4.0 * a1 * a2, 0.0))) / (2.0 * a1)
    return float(k**mu * w_minus**mu)


@dataclass(frozen=True)
class TheoremBound:
    """Outcome of Theorem "delta a1 a2 Th 2" for ``d1 = sup delta1*`` over ``S_S \\ S_G``.

    ``case`` is ``"T1"`` (``d1 < 2 sqrt(a1 a2)``: reach ``S_G`` from all of int S_S) or
    ``"T2"`` (only from the sub-level set ``D_G = {h_G <= domain_level}``);
    ``time_bound`` is T1 or T2 [s]; ``domain_level`` is ``inf`` for T1.
    """

    case: str
    d1: float
    r: float
    time_bound: float
    domain_level: float


def theorem_bound(d1: Any, a1: Any, a2: Any, mu: Any, k: Any = 0.95) -> TheoremBound:
    """Theorem "delta a1 a2 Th 2" with the squares restored (SPEC section 2).

    T1 (``d1 < 2 sqrt(a1 a2)``): ``T1 <= mu/(a1 k1) (pi/2 - atan k2)`` with
    ``k1 = sqrt((4 a1 a2 - d1^2)/(4 a1^2))``, ``k2 = -d1/sqrt(4 a1 a2 - d1^2)``; for
    ``d1 <= 0`` the Lemma's ``mu pi/(2 sqrt(a1 a2))`` is used (the T1 formula is undefined
    for ``d1 <= -2 sqrt(a1 a2)``). T2: ``T2 <= mu k/((1-k) sqrt(a1 a2))`` on
    ``D_G = {h_G <= k^mu ((d1 - sqrt(d1^2 - 4 a1 a2))/(2 a1))^mu}``.
    """
    d, a1, a2, mu, k = _lemma_args(d1, a1, a2, mu, k)
    r = d / (2.0 * math.sqrt(a1 * a2))
    case = "T1" if r < 1.0 else "T2"
    return TheoremBound(
        case, d, r, settling_time_bound(d, a1, a2, mu, k), domain_level(d, a1, a2, mu, k)
    )


def theorem_bound_as_printed(d1: Any, a1: Any, a2: Any, mu: Any, k: Any = 0.95) -> TheoremBound:
    """Theorem "delta a1 a2 Th 2" exactly as printed: ``4 a1 a2 - d1`` and ``sqrt(d1 - 4 a1 a2)``.

    ``k1 = sqrt((4 a1 a2 - d1)/(4 a1^2))``, ``k2 = -d1/sqrt(4 a1 a2 - d1)``,
    ``D_G = {h_G <= k^mu ((d1 - sqrt(d1 - 4 a1 a2))/(2 a1))^mu}``; ``nan`` where a square
    root of a negative number is printed. Kept only to document the misprint.
    """
    d, a1, a2, mu, k = _lemma_args(d1, a1, a2, mu, k)
    r = d / (2.0 * math.sqrt(a1 * a2))
    disc = 4.0 * a1 * a2 - d
    if r < 1.0:
        return TheoremBound("T1", d, r, _t1(d, disc, a1, mu) if disc > 0 else math.nan, math.inf)
    w = (d - math.sqrt(-disc)) / (2.0 * a1) if disc <= 0.0 else math.nan
    level = k**mu * w**mu if w >= 0.0 else math.nan  # nan >= 0 is False
    return TheoremBound("T2", d, r, mu * k / ((1.0 - k) * math.sqrt(a1 * a2)), level)


def comparison_time(
    delta1: Any, a1: Any, a2: Any, g1: Any, g2: Any, V0: Any = math.inf, *, epsrel: float = 1e-12
) -> float:
    """Time for ``Vdot = delta1 V - a1 V^g1 - a2 V^g2`` to go from ``V0`` to 0, by quadrature.

    ``T = int_0^V0 dV / phi(V)``, ``phi(V) = a1 V^g1 + a2 V^g2 - delta1 V``; ``inf`` if
    ``phi`` vanishes on ``(0, V0]`` (``V0`` at or above the smaller equilibrium, which
    exists only for ``r >= 1``). The interval is split at the balance point
    ``V_c = (a2/a1)^(1/(g1-g2))``; on ``(0, V_c]`` the variable ``s = V^(1-g2)`` removes the
    ``V^-g2`` singularity, on ``[V_c, V0)`` ``s = V^(1-g1)`` maps the slow ``V^-g1`` tail to
    a finite interval; ``quad`` then integrates smooth functions (relative error ~1e-12).
    Requires ``g1 > 1 > g2 >= 0``.
    """
    d = check_range("delta1", delta1)
    a1, a2 = check_positive("a1", a1), check_positive("a2", a2)
    g1 = _open("g1", g1, 1.0)
    g2 = check_range("g2", g2, 0.0, 1.0, high_open=True)
    if V0 is None or math.isnan(float(V0)) or float(V0) < 0.0:
        raise ConfigError(f"V0 must be >= 0 (inf allowed), got {V0!r}")
    V0 = float(V0)
    if V0 == 0.0:
        return 0.0
    p, q, e = g1 - g2, 1.0 - g2, g1 - 1.0
    # psi(s) = phi(V)/V^g2 with s = V^q: a2 + a1 s^(p/q) - d s, convex in s (p/q > 1)
    s_min = (d * q / (a1 * p)) ** (q / (p - q)) if d > 0.0 else 0.0
    V_min = s_min ** (1.0 / q)
    if d > 0.0 and a2 + a1 * s_min ** (p / q) - d * s_min <= 0.0:
        s_eq = brentq(lambda s: a2 + a1 * s ** (p / q) - d * s, 0.0, s_min, xtol=1e-15)
        if V0 >= s_eq ** (1.0 / q):
            return math.inf
    Vc = (a2 / a1) ** (1.0 / p)

    def head(s: float) -> float:
        return 1.0 / (q * (a2 + a1 * s ** (p / q) - d * s))

    def tail(s: float) -> float:
        return 1.0 / (e * (a1 + a2 * s ** (p / e) - d * s))

    opts: dict[str, Any] = {"epsabs": 0.0, "epsrel": epsrel, "limit": 400}
    hi = min(V0, Vc) ** q
    pts = [V_min**q] if 0.0 < V_min**q < hi else None
    total = quad(head, 0.0, hi, points=pts, **opts)[0]
    if V0 > Vc:
        lo, hi = (0.0 if math.isinf(V0) else V0 ** (-e)), Vc ** (-e)
        pts = [V_min ** (-e)] if 0.0 < V_min and lo < V_min ** (-e) < hi else None
        total += quad(tail, lo, hi, points=pts, **opts)[0]
    return float(total)


@dataclass(frozen=True)
class ClosedForm1D:
    """Lemma "delta closed form": the 1-D QP's solution where the input saturates at ``u_M``.

    ``a``, ``in_S_M`` everywhere; ``u``, ``delta1``, ``lambda1``, ``lambda2``, ``r`` on
    ``S_M`` and ``nan`` outside (floats for scalar input, arrays otherwise).
    """

    a: Any
    in_S_M: Any
    u: Any
    delta1: Any
    lambda1: Any
    lambda2: Any
    r: Any


def closed_form_1d(
    LfV: Any, LgV: Any, V: Any, u_M: Any, c: Any, a1: Any, a2: Any, g1: Any, g2: Any
) -> ClosedForm1D:
    """Closed form of eq. ``QP 1d``: ``min u^2/2 + d^2/2 + c d`` s.t. ``u_m <= u <= u_M``,
    ``LfV + LgV u <= d V - a1 V^g1 - a2 V^g2`` (Lemma "delta closed form", appendix).

    ``a = LfV + LgV u_M + c V + a1 V^g1 + a2 V^g2``, ``S_M = {a LgV + u_M V^2 < 0, a > 0}``;
    on ``S_M``: ``u* = u_M``, ``delta1* = (LfV + LgV u_M)/V + a1 V^(g1-1) + a2 V^(g2-1)``,
    ``lambda1* = a/V^2``, ``lambda2* = -u_M - LgV a/V^2`` (the appendix prints ``-u_m``, a
    typo) and ``r* = delta1*/(2 sqrt(a1 a2))`` (eq. ``r closed 1d`` when ``a1 = a2``).
    Vectorised: any broadcastable arrays; ``V <= 0`` is outside ``S_M``.
    """
    a1, a2, c = check_positive("a1", a1), check_positive("a2", a2), check_positive("c", c)
    Lf, Lg, Vv, uM = np.broadcast_arrays(*(np.asarray(z, dtype=float) for z in (LfV, LgV, V, u_M)))
    with np.errstate(all="ignore"):
        Vp = np.where(Vv > 0.0, Vv, np.nan)
        a = Lf + Lg * uM + c * Vp + a1 * Vp**g1 + a2 * Vp**g2
        in_sm = (a * Lg + uM * Vp**2 < 0.0) & (a > 0.0)
        delta1 = np.where(
            in_sm, (Lf + Lg * uM) / Vp + a1 * Vp ** (g1 - 1) + a2 * Vp ** (g2 - 1), np.nan
        )
        lam1 = np.where(in_sm, a / Vp**2, np.nan)
        lam2 = np.where(in_sm, -uM - Lg * a / Vp**2, np.nan)
        u = np.where(in_sm, uM, np.nan)
    r = delta1 / (2.0 * math.sqrt(a1 * a2))
    fields = (a, in_sm, u, delta1, lam1, lam2, r)
    return ClosedForm1D(*(z.item() if z.ndim == 0 else z for z in fields))


def domain_from_r_max(r_M: Any, mu: Any, k: Any = 0.95) -> float:
    """FxT-DoA level of eq. ``DoA rm``: ``inf`` if ``r_M < 1``, else ``k^mu (r_M - s)^mu``.

    ``s = sqrt(r_M^2 - 1)``. Equals :func:`domain_level` with ``delta1 = 2 a r_M`` when
    ``a1 = a2 = a``; ``r - sqrt(r^2 - 1)`` decreases on ``[1, inf)``, so the domain shrinks as
    ``r_M`` grows.
    """
    r, mu, k = check_range("r_M", r_M), _open("mu", mu, 1.0), _open("k", k, 0.0, 1.0)
    if r < 1.0:
        return math.inf
    return float(k**mu * (r - math.sqrt(r * r - 1.0)) ** mu)


@dataclass(frozen=True)
class FeasibilityCheck:
    """Assumption "Assum feas" for an ACC barrier on the boundary ``h_S = 0`` of a grid.

    Arrays have the grid's shape: ``v_f, v_l, D`` the boundary points, ``a_L`` the worst lead
    acceleration used, ``Lf, Lg`` (``L_g h`` per unit force), ``u_best`` the input minimising
    ``hdot``, ``hdot_min`` that minimum, ``holds = hdot_min <= atol``, ``physical = D >= 0``.
    ``fraction_failing`` is over the physical points. ``closing_speed_threshold`` (headway
    only, one per ``v_f`` row of a mesh) is the ``v_f - v_l`` at which ``hdot_min`` crosses 0.
    """

    barrier: str
    v_f: np.ndarray
    v_l: np.ndarray
    D: np.ndarray
    a_L: np.ndarray
    Lf: np.ndarray
    Lg: np.ndarray
    u_best: np.ndarray
    hdot_min: np.ndarray
    holds: np.ndarray
    physical: np.ndarray
    fraction_failing: float
    closing_speed_threshold: np.ndarray | None = None

    @property
    def points(self) -> np.ndarray:
        """Boundary states ``[v_f, v_l, D]`` stacked on the last axis."""
        return np.stack([self.v_f, self.v_l, self.D], axis=-1)

    def summary(self) -> str:
        """One line: barrier, fraction failing, worst ``hdot``, headway threshold range."""
        s = (
            f"{self.barrier}: feasibility fails at {self.fraction_failing:.1%} of "
            f"{int(self.physical.sum())} boundary points, max min-hdot {self.hdot_min.max():.3g}"
        )
        if (t := self.closing_speed_threshold) is not None:
            s += f", fails for closing speed > {t.min():.3f}..{t.max():.3f} m/s"
        return s


def acc_feasibility(
    params: AccParams | None = None,
    barrier: str = "headway",
    v_f: Any = None,
    v_l: Any = None,
    *,
    a_L: float | None = None,
    mesh: bool = True,
    b_f: float | None = None,
    atol: float = 1e-9,
) -> FeasibilityCheck:
    """Closed-form check of Assumption "Assum feas" (``min_u hdot_S <= 0`` on ``h_S = 0``).

    Every ACC barrier is ``h_S = h0(v_f, v_l) - D`` (checked: ``dh/dD = -1``), so the
    boundary is ``D = h0``. ``hdot = L_f h + L_g h u + (dh/dv_l) a_L`` with
    ``L_g h = (dh/dv_f)/M``: the best input is ``u = -u_max sign(L_g h)`` (full braking when
    ``L_g h >= 0``; the conservative barrier has ``L_g h < 0`` when the lead is much faster)
    and the worst lead acceleration is ``a_L = a_l a_g sign(dh/dv_l)`` (``-a_l a_g`` when the
    sign is 0). For headway this gives ``hdot_min = (v_f - v_l) - tau_d (u_max + F_r)/M``.
    ``v_f, v_l`` default to ``linspace(0, 40, 81)``; ``mesh=False`` pairs them elementwise;
    a given ``a_L`` replaces the worst case.
    """
    p = AccParams() if params is None else params
    vf_in = np.linspace(0.0, 40.0, 81) if v_f is None else np.asarray(v_f, dtype=float)
    vl_in = np.linspace(0.0, 40.0, 81) if v_l is None else np.asarray(v_l, dtype=float)
    if mesh:
        vf, vl = np.meshgrid(vf_in.ravel(), vl_in.ravel(), indexing="ij")
    else:
        vf, vl = np.broadcast_arrays(vf_in, vl_in)
    fn = acc_barrier(barrier, p, b_f=b_f)
    D = fn.value_grad(np.stack([vf, vl, np.zeros_like(vf)], axis=-1))[0]
    X = np.stack([vf, vl, D], axis=-1)
    h, grad = fn.value_grad(X)
    if not (
        np.allclose(grad[..., 2], -1.0) and np.allclose(h, 0.0, atol=1e-9 * (1 + abs(D).max()))
    ):
        raise ConfigError(f"barrier {barrier!r} is not of the form h0(v_f, v_l) - D")
    if a_L is None:
        aL = np.where(grad[..., 1] > 0.0, p.lead_brake, -p.lead_brake)
    else:
        aL = np.full(vf.shape, check_range("a_L", a_L))
    lv = lie(fn, cast(ControlAffineModel, AccModel(p)), X, a_L=aL)
    Lg = lv.Lg[..., 0]
    u_best = np.where(Lg >= 0.0, -p.u_max, p.u_max)
    hdot = lv.Lf + Lg * u_best
    holds = hdot <= atol
    physical = D >= 0.0
    frac = float(np.mean(~holds[physical])) if physical.any() else 0.0
    thr = ((vf - vl) - hdot)[:, 0] if barrier == "headway" and mesh else None
    return FeasibilityCheck(
        barrier, vf, vl, D, aL, lv.Lf, Lg, u_best, hdot, holds, physical, frac, thr
    )


@dataclass(frozen=True)
class SampledFeasibility:
    """Result of :func:`sample_feasibility` (row i = point i)."""

    points: np.ndarray
    h: np.ndarray
    Lf: np.ndarray
    Lg: np.ndarray
    u_best: np.ndarray
    hdot_min: np.ndarray
    holds: np.ndarray
    fraction_failing: float


def _box_bounds(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """``(lo, hi)`` if every row of ``A u <= b`` bounds a single input, else None."""
    nz = A != 0.0
    if not np.all(nz.sum(axis=1) == 1):
        return None
    j = nz.argmax(axis=1)
    coef = A[np.arange(A.shape[0]), j]
    lo, hi = np.full(A.shape[1], -math.inf), np.full(A.shape[1], math.inf)
    np.minimum.at(hi, j[coef > 0], (b / coef)[coef > 0])
    np.maximum.at(lo, j[coef < 0], (b / coef)[coef < 0])
    if np.any(lo > hi):
        raise ConfigError(f"input box is empty: lo {lo.tolist()} > hi {hi.tolist()}")
    return lo, hi


def _min_over_inputs(Lg: np.ndarray, A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``min_u Lg_i . u`` over ``A u <= b`` for every row of ``Lg``: (argmin (N, m), min (N,))."""
    box = _box_bounds(A, b)
    if box is not None:
        lo, hi = box
        u0 = np.where(np.isfinite(lo), lo, np.where(np.isfinite(hi), hi, 0.0))  # Lg_j = 0
        u = np.where(Lg > 0.0, lo, np.where(Lg < 0.0, hi, u0))
        return u, np.sum(Lg * u, axis=-1)
    us, vals = np.empty_like(Lg), np.empty(Lg.shape[0])
    for i, c in enumerate(Lg):
        res = linprog(c, A_ub=A, b_ub=b, bounds=[(None, None)] * A.shape[1], method="highs")
        if res.status == 2:
            raise ConfigError("input polytope A_u u <= b_u is empty")
        us[i] = res.x if res.status == 0 else np.nan  # status 3: unbounded below
        vals[i] = res.fun if res.status == 0 else (-math.inf if res.status == 3 else np.nan)
    return us, vals


def sample_feasibility(
    model: ControlAffineModel,
    barrier: ScalarFunction,
    boundary_points: Any,
    *,
    atol: float = 1e-9,
    **w: Any,
) -> SampledFeasibility:
    """Assumption "Assum feas" at given (near-)boundary points of any model.

    ``hdot_min(x) = L_f h(x) + min_{A_u u <= b_u} L_g h(x) u`` (vertex choice for a box,
    ``linprog`` otherwise; ``-inf`` if unbounded); fails where ``hdot_min > atol``. ``w``
    (e.g. ``a_L``) goes to ``model.f``; 1-D arrays in ``w`` are per point (length N).
    """
    X = np.atleast_2d(np.asarray(boundary_points, dtype=float))
    N = X.shape[0]
    if isinstance(model, AccModel):  # documented to take stacked states
        lvs = [lie(barrier, model, X, **w)]
    else:  # the protocol promises single states (n,) only
        per = [{kk: v[i] if np.ndim(v) == 1 else v for kk, v in w.items()} for i in range(N)]
        lvs = [lie(barrier, model, X[i], **per[i]) for i in range(N)]
    h = np.concatenate([np.ravel(lv.h) for lv in lvs]).reshape(N)
    Lf = np.concatenate([np.ravel(lv.Lf) for lv in lvs]).reshape(N)
    Lg = np.concatenate([np.ravel(lv.Lg) for lv in lvs]).reshape(N, model.n_inputs)
    u, val = _min_over_inputs(Lg, np.asarray(model.A_u, float), np.asarray(model.b_u, float))
    hdot = Lf + val
    holds = hdot <= atol
    return SampledFeasibility(X, h, Lf, Lg, u, hdot, holds, float(np.mean(~holds)))


def project_to_boundary(
    barrier: ScalarFunction, X: Any, iters: int = 50, tol: float = 1e-9
) -> np.ndarray:
    """Move samples onto ``h = 0`` by Newton steps ``x <- x - h grad/|grad|^2``.

    Points where the gradient vanishes, values become non-finite or ``|h| > tol`` after
    ``iters`` steps are dropped; returns the converged points, shape (K, n).
    """
    Y = np.atleast_2d(np.array(X, dtype=float))
    for _ in range(int(iters)):
        h, g = barrier.value_grad(Y)
        g2 = np.sum(g * g, axis=-1)
        with np.errstate(all="ignore"):
            step = np.where(g2 > 0.0, h / g2, np.nan)
        Y = Y - step[:, None] * g
        if np.all(~np.isfinite(step) | (np.abs(h) <= tol)):
            break
    h, _ = barrier.value_grad(Y)
    keep = np.all(np.isfinite(Y), axis=-1) & np.isfinite(h) & (np.abs(h) <= tol)
    return Y[keep]
