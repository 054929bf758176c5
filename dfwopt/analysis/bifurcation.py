"""Periodic orbits of delay equations by shooting: Newton on the period map, Floquet
multipliers, pseudo-arclength continuation with fold / period-doubling / torus detection, the
start from a Hopf point and the Hopf point's criticality.

The seed closes with the bifurcation analysis of the delay equations of bit-bounce as future
work (sec 6.2, item h); this module is its numerical core and knows nothing of drilling.

The flow
--------
A delay equation's state at time t is the solution segment ``x_t(theta) = x(t + theta)``,
theta in [-tau, 0] (the seed's solution operator T(h), sec 4, after eq 4.1). Discretised, it is
a vector ``u`` in R^N: the current state and samples of its history, in whatever layout the
caller's integrator uses. The only thing this module needs is a *batched flow map*

    flow(u0: (B, N), T: (B,), p: (B,)) -> (B, N),     row b = Phi(u0[b], T[b], p[b]),

the state advanced by time ``T[b]`` at parameter ``p[b]``, B runs in one call (the protocol
:class:`Flow`). Nothing is assumed about how it integrates: the drilling model is non-smooth
(the bit leaves the bottom, sticks) and its delay depends on the state, so the method is
shooting on a black-box map, not collocation on smooth right-hand sides (as DDE-BIFTOOL does
for smooth equations: Engelborghs, Luzyanina & Roose, ACM TOMS 28(1), 2002).

Periodic orbits (:func:`periodic_orbit`)
----------------------------------------
A periodic orbit of period T is a zero of

    G(u, T) = [ Phi(u, T, p) - u ]  (N equations)
              [ c . u - d        ]  (the phase condition, 1 equation),

N + 1 equations in the N + 1 unknowns (u, T). The phase condition removes the orbit's
invariance under time shifts; it is linear in u (:class:`Phase`): a Poincare section
``u_k = level`` (:func:`section`) or the orthogonality condition ``v_ref . (u - u_ref) = 0``
(:func:`orthogonal`) against a reference state ``u_ref`` and its flow direction ``v_ref``,
which picks the shift of the orbit closest to the reference (the condition a continuation uses
between successive orbits; the default here is the guess and its own flow direction).

Newton's method solves G = 0 with a Jacobian by forward differences,

    dPhi/du_j ~ (Phi(u + h_j e_j, T) - Phi(u, T)) / h_j,   dPhi/dT ~ (Phi(u, T + h_T) - Phi) / h_T,

``h_j = fd_step * max(|u_j|, u_scale_j)``, all N + 2 runs (the base run, N state columns, the
period column) in ONE batched flow call per Newton step (N + 3 when the parameter is an
unknown too, as in continuation). The iteration stops, converged, when the max-norm of G at
the current iterate is at most ``tol`` (in the units of the state); the Jacobian of that last
evaluation is then exact at the returned orbit and gives its multipliers and tangent. It stops,
failed, with the reason in the record: ``max_iter`` (the residual after the last step),
``non_finite`` (the flow returned NaN/inf), ``singular`` (the Newton matrix), ``diverged``
(residual above 1e3 times the first one), ``nonpositive_period`` or ``collapsed`` (the flow
direction ||dPhi/dT|| fell below ``collapse_tol``: Newton went to an equilibrium, which solves
Phi(u) = u for every T).

Floquet multipliers
-------------------
The monodromy matrix is ``M = dPhi/du`` at the orbit, the block the Newton Jacobian already
holds. The flow direction ``v = dPhi/dT = u'(T) = u'(0)`` is its eigenvector of the trivial
multiplier 1 (M v = v). It is deflated before the eigensolve: with the orthogonal projector
``P = I - v v^T / |v|^2``, ``P M`` has the eigenvalues of M with the trivial 1 replaced by 0
(in a basis (v, v-perp), ``M = [[1, *], [0, M22]]`` and ``P M = [[0, 0], [0, M22]]``). Deflating rather
than deleting the eigenvalue nearest 1 keeps the multiplier that goes through +1 at a fold
simple: without it, the Jordan block of the double 1 there spreads the forward-difference
error (about fd_step) into a complex pair 1 +- i sqrt(fd_step). The multipliers reported are
the N - 1 eigenvalues of P M other than its deflated 0, by decreasing modulus (the discretised
monodromy also has near-zero eigenvalues of the history samples; the compact operator's
dominant multipliers are the large ones). ``trivial_error = |M v - v| / |v|`` measures the
discretisation and difference error. An orbit is unstable when a multiplier has modulus above
``1 + unit_tol`` (default 1e-6, about ten times the forward-difference error at fd_step =
1e-7); a multiplier counts as real when ``|Im mu| <= imag_tol max(1, |mu|)`` (default 1e-8).

Continuation (:func:`continue_branch`)
--------------------------------------
Pseudo-arclength continuation (Keller 1977; Kuznetsov, Elements of Applied Bifurcation
Theory, ch 10) of y = (u, T, p) in R^(N+2), with the weighted inner product
``<a, b>_W = sum_j a_j b_j / N + a_T b_T + a_p b_p`` (the state's RMS, so that a step means the
same at any history resolution; ``weights`` overrides it). From an orbit y_i with unit
tangent t_i, the predictor is ``y_i + ds t_i`` and the corrector solves

    Phi(u, T, p) - u = 0,    v_i . (u - u_i) = 0,    <t_i, y - y_i - ds t_i>_W = 0

(the phase condition orthogonal to the previous orbit's flow direction v_i, the step
measured along the tangent). The new tangent solves ``[J_(N+1); (W t_i)^T] t = e_(N+2)``
(J_(N+1): the first N+1 rows of the converged Jacobian), normalised, so it keeps the
orientation. Step control: a failed corrector (or a tangent that turned by more than
``acos(min_cos)``) halves ds, down to ``ds_min`` (then the branch stops with that reason); a
corrector that converged in at most ``fast_iter`` Newton updates grows ds by 1.5, up to
``ds_max``. The branch stops when p leaves ``p_range``, T exceeds ``T_max``, the orbit
collapses onto the equilibrium, or after ``max_points`` orbits.

Detection and location, between each accepted pair of orbits (a, b):

* **fold** (limit point of cycles): the tangent's parameter component t_p changes sign; a real
  multiplier goes through +1 with it (the count of real multipliers above 1 + unit_tol
  changes: ``confirmed`` in the event);
* **branch point**: that count changes without a sign change of t_p;
* **period doubling**: the count of real multipliers below -1 - unit_tol changes;
* **torus** (Neimark-Sacker): the count of non-real multipliers outside the circle changes;
* **tag change** (grazing): a value of the caller's ``classify(u, T, p) -> dict`` differs.

The three multiplier counts flag an event only when their sum (the unstable dimension) changes,
so that two real multipliers outside the circle that collide into a complex pair are not taken
for a torus.

Each is located between a and b on the arclength ray from a (the corrector at step sigma in
(0, ds)): folds, branch points, period doublings and tori by the Illinois variant of regula
falsi on a test function that changes sign there (t_p; the real multiplier nearest +1, minus 1;
the real multiplier nearest -1, plus 1; the modulus of the non-real multiplier nearest the
unit circle, minus 1) until ``|psi| <= psi_tol`` (default 1e-7) or the bracket is below
``loc_tol`` ds (default 1e-3), at most ``loc_max_iter`` (16) corrector solves; tag changes by
bisection to ``loc_tol`` ds. A multiplier's test function cannot go below the
forward-difference error of the monodromy (about fd_step times the flow's second derivative),
so the bracket test usually ends it: the event's orbit is the one of smallest |psi| seen. An
event that cannot be bracketed (two changes in one step, a corrector failure) is reported with
``located = False`` and the later orbit.

Start from a Hopf point (:func:`hopf_start`)
--------------------------------------------
At a Hopf point (p0, w0) with critical eigenfunction ``phi(theta) = exp(i w0 theta) q`` (its
samples in the state's layout: :func:`eigenfunction_state`), the bifurcating orbit is
``u(t) ~ u_eq + eps Re(q_hat exp(i w0 t)) = u_eq + eps (a cos w0 t - b sin w0 t)`` with
period 2 pi / w0 (q_hat = a + i b: q rotated so that its largest component is real and scaled to
modulus 1, so that eps is the first-harmonic amplitude of that component). With
``(alpha, beta)`` the least-squares coordinates of ``u - u_eq`` along (a, -b) (Gram matrix of
a and b; over a history window shorter than the period a and b are not orthogonal), the
first orbit solves, with p unknown,

    Phi(u, T, p) - u = 0,     beta(u) = 0 (phase),     alpha(u) = eps (amplitude),

so Newton finds the side of p0 on which the orbits exist, p - p0 ~ a2 eps^2, whichever it is:
the sub- and the supercritical case start alike. Its tangent is oriented so that alpha grows.

Criticality
-----------
Two independent routes.

*From the branch* (:func:`branch_criticality`): least squares ``p - p0 = a2 A^2 + a4 A^4`` over
the orbits nearest the Hopf point (A: the half peak-to-peak amplitude of one state component,
which is the first harmonic's amplitude plus O(A^3)). The orbits exist on the side sign(a2);
with ``alpha_sign`` the side on which the equilibrium is unstable (sign of d Re lambda/dp), the
Hopf point is supercritical when they agree and subcritical otherwise. The small orbits'
multipliers give the same answer when the equilibrium has no other unstable root: stable
small orbits (supercritical) or one real multiplier above 1 (subcritical).

*From the normal form* (:func:`hopf_normal_form`), for a smooth equation with one constant
delay ``x' = f(x(t), x(t - tau); p)``, x in R^m, equilibrium x_eq: with
``Delta(lambda) = lambda I - A0 - A1 exp(-lambda tau)`` (A0, A1: the Jacobians of f in its two
arguments; the seed's eq 4.2), ``Delta(i w) q = 0``, ``p^H Delta(i w) = 0``,
``p^H Delta'(i w) q = 1``, ``Delta'(lambda) = I + tau A1 exp(-lambda tau)``, and B, C the second
and third derivatives of ``F(phi) = f(phi(0), phi(-tau))`` (so a function
``exp(lambda theta) v`` enters as the pair (v, exp(-lambda tau) v)):

    h20 = exp(2 i w theta) Delta(2 i w)^-1 B(phi, phi),     h11 = Delta(0)^-1 B(phi, conj phi),
    c1  = 1/2 p^H [ C(phi, phi, conj phi) + B(conj phi, h20) + 2 B(phi, h11) ],
    l1  = Re(c1) / w,

the restriction to the centre manifold ``z' = i w z + c1 z |z|^2 + O(|z|^4)``, x = z q + c.c.
+ ... (the invariant formula for ODEs in Kuznetsov, Elements, ch 3 (l1 of the Hopf point)
and ch 5 (the projection method), with Delta in place of lambda I - A, which is how the
sun-star calculus carries it to delay equations: Hassard, Kazarinoff & Wan, Theory and
Applications of Hopf Bifurcation, 1981; Janssens, On a normalization technique for
codimension two bifurcations of equilibria of delay differential equations, MSc thesis,
Utrecht 2010). tests/test_bifurcation.py checks it against the closed form for Hutchinson's
equation. l1 > 0 is subcritical, l1 < 0
supercritical. With ``dlambda/dp = -p^H (d Delta/dp) q / p^H Delta' q = alpha' + i w'``, the
orbits have ``|z|^2 = -alpha' (p - p0) / Re c1``, so the first harmonic of component k has
amplitude ``2 |q_k| |z|`` (``amplitude_coefficient`` times sqrt|p - p0|) and the frequency is
``w + (w' - Im(c1) alpha' / Re(c1)) (p - p0)``. B and C are central differences of f on unit
directions (steps fd_step2 = 1e-3 and fd_step3 = 4e-3 in the state's units, each extrapolated
from h and h/2 to an O(h^4) error: about 1e-10 and 1e-9 relative for an O(1) state), complex
arguments by multilinearity.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable, Mapping, Protocol, Sequence

import numpy as np

__all__ = ["Flow", "Phase", "section", "orthogonal", "PeriodicOrbit", "periodic_orbit",
           "sample_orbit", "floquet_multipliers", "Event", "Branch", "continue_branch",
           "eigenfunction_state", "HopfStart", "hopf_start", "HopfNormalForm",
           "hopf_normal_form", "Criticality", "branch_criticality", "forced_orbit",
           "forced_branch"]


class Flow(Protocol):
    """A batched flow map: ``flow(u0 (B, N), T (B,), p (B,)) -> (B, N)``, each row the state
    ``u0[b]`` advanced by time ``T[b]`` [s] at parameter ``p[b]``."""

    def __call__(self, u0: np.ndarray, T: np.ndarray, p: np.ndarray) -> np.ndarray: ...


# ----------------------------------------------------------------------------- phase condition

@dataclass(frozen=True, eq=False)
class Phase:
    """A linear phase condition ``c . u - d = 0``.

    Attributes
    ----------
    c : (N,) ndarray
        Its gradient.
    d : float
        Its offset.
    """

    c: np.ndarray
    d: float

    def __call__(self, u: np.ndarray) -> np.ndarray:
        """The condition's value at each row of ``u`` ((N,) or (B, N))."""
        return np.asarray(u, float) @ self.c - self.d


def section(n: int, index: int, level: float) -> Phase:
    """Poincare-section phase condition ``u[index] = level`` on states of size ``n``."""
    if not 0 <= index < n:
        raise ValueError(f"index: {index} outside the state (size {n})")
    c = np.zeros(n)
    c[index] = 1.0
    return Phase(c=c, d=float(level))


def orthogonal(u_ref, v_ref) -> Phase:
    """Orthogonality phase condition ``v_ref . (u - u_ref) = 0`` (``v_ref`` normalised): the
    time shift of the orbit nearest the reference state ``u_ref`` whose flow direction
    (``u'``) is ``v_ref``."""
    u_ref = np.asarray(u_ref, float)
    v = np.asarray(v_ref, float)
    nv = np.linalg.norm(v)
    if not nv > 0 or not np.isfinite(nv):
        raise ValueError("v_ref: the flow direction must be finite and non-zero")
    v = v / nv
    return Phase(c=v, d=float(v @ u_ref))


# ----------------------------------------------------------------------------- records

@dataclass(frozen=True, eq=False)
class PeriodicOrbit:
    """One periodic orbit (or the last iterate of a failed attempt).

    Attributes
    ----------
    u : (N,) ndarray
        The state at phase 0 (in the flow's units).
    T : float
        Period [s].
    p : float
        Parameter.
    converged : bool
        Newton met ``tol``.
    reason : str
        ``"converged"`` or why not (see the module docstring).
    residual : float
        Max-norm of ``Phi(u, T, p) - u`` and the other rows at ``u``.
    iterations : int
        Newton updates; the Newton matrix was evaluated ``iterations + 1`` times, each one
        batched flow call (the last at the returned orbit).
    multipliers : (N-1,) complex ndarray
        Nontrivial Floquet multipliers by decreasing modulus (empty when not computed).
    trivial_error : float
        ``|M v - v| / |v|`` (v = flow direction), the quality of the trivial multiplier 1.
    flow_direction : (N,) ndarray
        ``dPhi/dT`` at the orbit (= u'(0)).
    monodromy : (N, N) ndarray
        ``dPhi/du``.
    dphi_dp : (N,) ndarray or None
        ``dPhi/dp`` (when p was an unknown).
    tangent : (N+2,) ndarray or None
        Unit tangent of the branch in (u, T, p) (continuation and Hopf start only).
    amplitude : float
        Half the peak-to-peak of ``u[component]`` over ``n_samples`` phases (nan if none).
    mean : float
        Its mean over the orbit.
    harmonics : (n_samples//2 + 1,) complex ndarray
        Its complex Fourier coefficients ``c_k`` (``x(t) = sum c_k exp(2 pi i k t / T)``
        + c.c. for k >= 1): the first harmonic's amplitude is ``2 |c_1|``.
    tags : mapping
        ``classify(u, T, p)`` (continuation only).
    unit_tol : float
        The stability tolerance on the multipliers' moduli.
    """

    u: np.ndarray
    T: float
    p: float
    converged: bool
    reason: str
    residual: float
    iterations: int
    multipliers: np.ndarray
    trivial_error: float
    flow_direction: np.ndarray
    monodromy: np.ndarray
    dphi_dp: np.ndarray | None = None
    tangent: np.ndarray | None = None
    amplitude: float = math.nan
    mean: float = math.nan
    harmonics: np.ndarray = field(default_factory=lambda: np.zeros(0, complex))
    tags: Mapping = field(default_factory=dict)
    unit_tol: float = 1e-6

    @property
    def n_unstable(self) -> int:
        """Number of nontrivial multipliers with modulus above ``1 + unit_tol``."""
        return int(np.sum(np.abs(self.multipliers) > 1.0 + self.unit_tol))

    @property
    def stable(self) -> bool:
        """Every nontrivial multiplier inside the circle of radius ``1 + unit_tol``."""
        return self.converged and self.multipliers.size > 0 and self.n_unstable == 0

    @property
    def max_multiplier(self) -> complex:
        """The nontrivial multiplier of largest modulus."""
        return complex(self.multipliers[0]) if self.multipliers.size else complex("nan")


@dataclass(frozen=True)
class _Options:
    tol: float
    max_iter: int
    fd_step: float
    u_scale: np.ndarray | float
    p_scale: float
    collapse_tol: float
    unit_tol: float
    imag_tol: float
    batched: bool


@dataclass(frozen=True, eq=False)
class _Solve:
    u: np.ndarray
    T: float
    p: float
    converged: bool
    reason: str
    residual: float
    iterations: int
    M: np.ndarray
    dT: np.ndarray
    dp: np.ndarray | None


# ----------------------------------------------------------------------------- core Newton

def _call(flow, U, Ts, Ps, batched: bool) -> np.ndarray:
    """One batched flow call (or, for the comparison baseline, one call per row)."""
    if batched:
        Y = np.asarray(flow(U, Ts, Ps), float)
    else:
        Y = np.concatenate([np.asarray(flow(U[b:b + 1], Ts[b:b + 1], Ps[b:b + 1]), float)
                            for b in range(U.shape[0])])
    if Y.shape != U.shape:
        raise ValueError(f"flow returned shape {Y.shape}, expected {U.shape}")
    return Y


def _jacobian(flow, u, T, p, free_p: bool, o: _Options):
    """Phi and its forward-difference Jacobian columns in one flow call of N + 2 (+1) runs."""
    N = u.size
    hu = o.fd_step * np.maximum(np.abs(u), o.u_scale)
    hT = o.fd_step * max(abs(T), 1.0)
    hp = o.fd_step * max(abs(p), o.p_scale)
    B = N + 2 + int(free_p)
    U = np.repeat(u[None], B, axis=0)
    U[1:N + 1] += np.diag(hu)
    Ts = np.full(B, T)
    Ts[N + 1] += hT
    Ps = np.full(B, p)
    if free_p:
        Ps[N + 2] += hp
    Y = _call(flow, U, Ts, Ps, o.batched)
    phi = Y[0]
    M = ((Y[1:N + 1] - phi) / hu[:, None]).T
    dT = (Y[N + 1] - phi) / hT
    dp = (Y[N + 2] - phi) / hp if free_p else None
    return phi, M, dT, dp, Y


def _newton(flow, u, T, p, free_p: bool, rows: np.ndarray, rhs: np.ndarray, o: _Options
            ) -> _Solve:
    """Newton on ``[Phi(u, T, p) - u; rows . y - rhs] = 0``, y = (u, T[, p])."""
    u = np.array(u, float)
    N = u.size
    first = None
    M = dT = dp = None
    res = math.inf
    for it in range(o.max_iter + 1):
        if not T > 0:
            return _Solve(u, T, p, False, "nonpositive_period", res, it, M, dT, dp)
        phi, M, dT, dp, Y = _jacobian(flow, u, T, p, free_p, o)
        if not np.all(np.isfinite(Y)):
            return _Solve(u, T, p, False, "non_finite: the flow returned NaN or inf", res, it,
                          M, dT, dp)
        y = np.concatenate([u, [T]] + ([[p]] if free_p else []))
        G = np.concatenate([phi - u, rows @ y - rhs])
        res = float(np.max(np.abs(G)))
        if first is None:
            first = max(res, o.tol)
        if np.max(np.abs(dT)) < o.collapse_tol:
            return _Solve(u, T, p, False, f"collapsed: |dPhi/dT| = {np.max(np.abs(dT)):.2e} "
                          f"below {o.collapse_tol:g} (an equilibrium)", res, it, M, dT, dp)
        if res <= o.tol:
            return _Solve(u, T, p, True, "converged", res, it, M, dT, dp)
        if res > 1e3 * first:
            return _Solve(u, T, p, False, f"diverged: residual {res:.2e} from {first:.2e}", res,
                          it, M, dT, dp)
        if it == o.max_iter:
            break
        cols = [M - np.eye(N), dT[:, None]] + ([dp[:, None]] if free_p else [])
        J = np.vstack([np.hstack(cols), rows])
        try:
            dy = np.linalg.solve(J, -G)
        except np.linalg.LinAlgError:
            return _Solve(u, T, p, False, "singular: the Newton matrix", res, it, M, dT, dp)
        if not np.all(np.isfinite(dy)):
            return _Solve(u, T, p, False, "singular: the Newton matrix", res, it, M, dT, dp)
        u = u + dy[:N]
        T = T + dy[N]
        if free_p:
            p = p + dy[N + 1]
    return _Solve(u, T, p, False, f"max_iter: residual {res:.2e} after {o.max_iter} steps",
                  res, o.max_iter, M, dT, dp)


def floquet_multipliers(monodromy, flow_direction) -> tuple[np.ndarray, float]:
    """Nontrivial Floquet multipliers of a periodic orbit, by decreasing modulus.

    Parameters
    ----------
    monodromy : (N, N) array
        ``M = dPhi/du`` at the orbit.
    flow_direction : (N,) array
        ``v = u'(0)``, the eigenvector of the trivial multiplier 1.

    Returns
    -------
    multipliers : (N-1,) complex ndarray
        Eigenvalues of ``(I - v v^T/|v|^2) M`` without its deflated 0 (module docstring).
    trivial_error : float
        ``|M v - v| / |v|``.
    """
    M = np.asarray(monodromy, float)
    v = np.asarray(flow_direction, float)
    nv = np.linalg.norm(v)
    if nv > 0 and np.isfinite(nv):
        w = v / nv
        err = float(np.linalg.norm(M @ w - w))
        mu = np.linalg.eigvals(M - np.outer(w, w @ M))
        drop = int(np.argmin(np.abs(mu)))           # the deflated trivial multiplier
    else:                                           # no flow direction: drop the nearest to 1
        err = math.nan
        mu = np.linalg.eigvals(M)
        drop = int(np.argmin(np.abs(mu - 1.0)))
    mu = np.delete(mu, drop)
    mu = mu[np.lexsort((-mu.imag, -np.abs(mu)))]
    return mu, err


def sample_orbit(flow, u, T: float, p: float, n: int, *, batched: bool = True) -> np.ndarray:
    """States along an orbit at the phases ``k T / n``, k = 0..n-1, as an (n, N) array (one
    flow call of n - 1 runs; row 0 is ``u``)."""
    u = np.asarray(u, float)
    k = np.arange(1, n)
    U = np.repeat(u[None], n - 1, axis=0)
    Y = _call(flow, U, T * k / n, np.full(n - 1, p), batched)
    return np.vstack([u[None], Y])


def _measure(flow, u, T, p, n_samples, component, batched):
    if n_samples < 4:
        return math.nan, math.nan, np.zeros(0, complex)
    x = sample_orbit(flow, u, T, p, n_samples, batched=batched)[:, component]
    if not np.all(np.isfinite(x)):
        return math.nan, math.nan, np.zeros(0, complex)
    c = np.fft.rfft(x) / n_samples
    return 0.5 * float(x.max() - x.min()), float(x.mean()), c


def _orbit(flow, s: _Solve, o: _Options, n_samples: int, component: int, tangent=None,
           tags=None) -> PeriodicOrbit:
    if s.converged and np.all(np.isfinite(s.M)):
        mu, err = floquet_multipliers(s.M, s.dT)
    else:
        mu, err = np.zeros(0, complex), math.nan
    if s.converged:
        amp, mean, harm = _measure(flow, s.u, s.T, s.p, n_samples, component, o.batched)
    else:
        amp, mean, harm = math.nan, math.nan, np.zeros(0, complex)
    N = s.u.size
    return PeriodicOrbit(u=s.u, T=float(s.T), p=float(s.p), converged=s.converged,
                         reason=s.reason, residual=s.residual, iterations=s.iterations,
                         multipliers=mu, trivial_error=err,
                         flow_direction=s.dT if s.dT is not None else np.full(N, np.nan),
                         monodromy=s.M if s.M is not None else np.full((N, N), np.nan),
                         dphi_dp=s.dp, tangent=tangent, amplitude=amp, mean=mean,
                         harmonics=harm, tags=dict(tags or {}), unit_tol=o.unit_tol)


def _options(tol, max_iter, fd_step, u_scale, p_scale, collapse_tol, unit_tol, imag_tol,
             batched) -> _Options:
    for name, v in (("tol", tol), ("fd_step", fd_step), ("p_scale", p_scale),
                    ("unit_tol", unit_tol)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"{name}: expected a positive number, got {v!r}")
    if int(max_iter) < 1:
        raise ValueError(f"max_iter: expected at least 1, got {max_iter!r}")
    u_scale = np.asarray(u_scale, float)
    if np.any(~(u_scale > 0)):
        raise ValueError("u_scale: expected positive values")
    return _Options(float(tol), int(max_iter), float(fd_step), u_scale, float(p_scale),
                    float(collapse_tol), float(unit_tol), float(imag_tol), bool(batched))


def _check_state(u, name="u_guess") -> np.ndarray:
    u = np.asarray(u, float)
    if u.ndim != 1 or u.size < 2 or not np.all(np.isfinite(u)):
        raise ValueError(f"{name}: expected a finite 1-D state of at least 2 components")
    return u


def _check_component(component: int, N: int) -> int:
    if not 0 <= int(component) < N:
        raise ValueError(f"component: {component} outside the state (size {N})")
    return int(component)


def periodic_orbit(flow: Flow, u_guess, T_guess: float, p: float, *, phase: Phase | None = None,
                   tol: float = 1e-9, max_iter: int = 20, fd_step: float = 1e-7,
                   u_scale=1.0, collapse_tol: float = 1e-10, unit_tol: float = 1e-6,
                   n_samples: int = 64, component: int = 0, batched: bool = True
                   ) -> PeriodicOrbit:
    """A periodic orbit at fixed parameter by Newton on the period map (module docstring).

    Parameters
    ----------
    flow : Flow
        The batched flow map.
    u_guess : (N,) array
        Starting state (the flow's units).
    T_guess : float
        Starting period [s].
    p : float
        The parameter (fixed).
    phase : Phase, optional
        The phase condition; default :func:`orthogonal` to the guess and its flow direction
        (one extra flow call of 2 runs).
    tol : float
        Converged when the max-norm of the residual is at most ``tol`` (state units).
    max_iter : int
        Most Newton updates (the Newton matrix is evaluated up to max_iter + 1 times, each one
        batched call of N + 2 runs).
    fd_step : float
        Relative forward-difference step; ``u_scale`` (scalar or (N,)) is the floor of
        ``|u_j|`` in ``h_j = fd_step max(|u_j|, u_scale_j)``; the period's step is
        ``fd_step max(T, 1)``. A flow whose output is only piecewise smooth in its inputs
        (fixed-step integration across events) needs a step above its own kinks' scale.
    collapse_tol : float
        Failure when ``max |dPhi/dT|`` falls below it (an equilibrium).
    unit_tol : float
        Stability tolerance of the multipliers' moduli.
    n_samples, component : int
        The amplitude, mean and harmonics of ``u[component]`` from ``n_samples`` phases (one
        more flow call; 0 skips it).
    batched : bool
        False evaluates the N + 2 runs one flow call each (the baseline of the benchmark).

    Returns
    -------
    PeriodicOrbit
    """
    u = _check_state(u_guess)
    component = _check_component(component, u.size)
    o = _options(tol, max_iter, fd_step, u_scale, 1.0, collapse_tol, unit_tol, 1e-8, batched)
    if not (np.isfinite(T_guess) and T_guess > 0):
        raise ValueError(f"T_guess: expected a positive period, got {T_guess!r}")
    if phase is None:
        hT = fd_step * max(T_guess, 1.0)
        Y = _call(flow, np.repeat(u[None], 2, 0), np.array([T_guess, T_guess + hT]),
                  np.full(2, float(p)), batched)
        phase = orthogonal(u, (Y[1] - Y[0]) / hT)
    if phase.c.shape != u.shape:
        raise ValueError(f"phase: gradient of size {phase.c.size}, the state has {u.size}")
    rows = np.concatenate([phase.c, [0.0]])[None]
    s = _newton(flow, u, float(T_guess), float(p), False, rows, np.array([phase.d]), o)
    return _orbit(flow, s, o, n_samples, component)


# ----------------------------------------------------------------------------- forced orbits

def forced_orbit(flow: Flow, u_guess, T: float, p: float, *, phase: Phase | None = None,
                 tol: float = 1e-9, max_iter: int = 20, fd_step: float = 1e-7, u_scale=1.0,
                 unit_tol: float = 1e-6, n_samples: int = 64, component: int = 0,
                 batched: bool = True) -> PeriodicOrbit:
    """A periodic orbit of fixed period T: Newton on ``Phi(u, T, p) - u = 0``.

    Two cases. A forced system (the period the forcing's, or a multiple): no phase condition,
    and the multipliers are all N eigenvalues of the monodromy ``M = dPhi/du`` (``phase``
    None). A system whose forcing it makes itself (a bit turning on a wavy surface: the
    forcing is a state, and the period is fixed by a resonance condition): every point of the
    orbit solves the equations, ``M`` has the trivial multiplier 1, and ``phase`` picks the
    point; Gauss-Newton solves the N + 1 equations (least squares, exact at the orbit), the
    flow direction ``dPhi/dT`` (one more run) deflates the trivial multiplier as in
    :func:`floquet_multipliers`. The Jacobian is one batched flow call of N + 1 (N + 2) runs
    per Newton step (forward differences as in :func:`periodic_orbit`). Other parameters as
    :func:`periodic_orbit`.
    """
    u = _check_state(u_guess)
    component = _check_component(component, u.size)
    if not (np.isfinite(T) and T > 0):
        raise ValueError(f"T: expected a positive period, got {T!r}")
    o = _options(tol, max_iter, fd_step, u_scale, 1.0, 1e-300, unit_tol, 1e-8, batched)
    N = u.size
    if phase is not None and phase.c.shape != u.shape:
        raise ValueError(f"phase: gradient of size {phase.c.size}, the state has {N}")
    res, M, it = math.inf, None, 0
    reason = ""
    v = np.full(N, np.nan)
    extra = 1 if phase is not None else 0
    hT = fd_step * max(T, 1.0)
    for it in range(max_iter + 1):
        hu = fd_step * np.maximum(np.abs(u), o.u_scale)
        U = np.repeat(u[None], N + 1 + extra, axis=0)
        U[1:N + 1] += np.diag(hu)
        Ts = np.full(N + 1 + extra, float(T))
        Ts[N + 1:] += hT
        Y = _call(flow, U, Ts, np.full(N + 1 + extra, float(p)), batched)
        if not np.all(np.isfinite(Y)):
            reason = "non_finite: the flow returned NaN or inf"
            break
        M = ((Y[1:N + 1] - Y[0]) / hu[:, None]).T
        if extra:
            v = (Y[N + 1] - Y[0]) / hT
        G = Y[0] - u
        if extra:
            G = np.concatenate([G, [float(phase(u))]])
        res = float(np.max(np.abs(G)))
        if res <= tol:
            reason = "converged"
            break
        if it == max_iter:
            reason = f"max_iter: residual {res:.2e} after {max_iter} steps"
            break
        A = M - np.eye(N)
        if extra:
            A = np.vstack([A, phase.c[None]])
            du = np.linalg.lstsq(A, -G, rcond=None)[0]
        else:
            try:
                du = np.linalg.solve(A, -G)
            except np.linalg.LinAlgError:
                reason = "singular: the Newton matrix"
                break
        if not np.all(np.isfinite(du)):
            reason = "singular: the Newton matrix"
            break
        u = u + du
    ok = reason == "converged"
    err = math.nan
    if ok:
        if extra:
            mu, err = floquet_multipliers(M, v)
        else:
            mu = np.linalg.eigvals(M)
            mu = mu[np.lexsort((-mu.imag, -np.abs(mu)))]
        amp, mean, harm = _measure(flow, u, T, p, n_samples, component, batched)
    else:
        mu, amp, mean, harm = np.zeros(0, complex), math.nan, math.nan, np.zeros(0, complex)
    return PeriodicOrbit(u=u, T=float(T), p=float(p), converged=ok, reason=reason,
                         residual=res, iterations=it, multipliers=mu, trivial_error=err,
                         flow_direction=v,
                         monodromy=M if M is not None else np.full((N, N), np.nan),
                         amplitude=amp, mean=mean, harmonics=harm, unit_tol=unit_tol)


def forced_branch(flow: Flow, u0, p_values: Sequence[float], period: Callable[[float], float],
                  *, tol: float = 1e-9, max_iter: int = 20, fd_step: float = 1e-7,
                  u_scale=1.0, unit_tol: float = 1e-6, imag_tol: float = 1e-8,
                  n_samples: int = 64, component: int = 0, classify: Callable | None = None,
                  phase: Callable | None = None) -> Branch:
    """Forced orbits along ``p_values`` (natural-parameter continuation: each orbit starts
    from the last one, extrapolated linearly from the last two), the period ``period(p)``
    (the forcing's). A change of the unstable multipliers' counts between neighbours is an
    event (``fold``: a real one through +1, the jump of a forced response;
    ``period_doubling``; ``torus``), not located (``located = False``, the later orbit). The
    branch stops at the first orbit that does not converge (beyond a fold of the forced
    response): ``stop_reason`` says where. ``phase(u) -> Phase`` (optional) gives each orbit's
    phase condition from its starting state (:func:`forced_orbit`)."""
    orbits: list[PeriodicOrbit] = []
    events: list[Event] = []
    stop = "p_values: done"
    u = _check_state(u0)
    for i, p in enumerate(map(float, p_values)):
        dp = orbits[-1].p - orbits[-2].p if len(orbits) >= 2 else 0.0
        guess = u if dp == 0.0 else orbits[-1].u + (orbits[-1].u - orbits[-2].u) * (
            (p - orbits[-1].p) / dp)
        o = forced_orbit(flow, guess, period(p), p, tol=tol, max_iter=max_iter,
                         fd_step=fd_step, u_scale=u_scale, unit_tol=unit_tol,
                         n_samples=n_samples, component=component,
                         phase=phase(guess) if phase is not None else None)
        if not o.converged:
            stop = f"no forced orbit at p = {p:.6g} ({o.reason})"
            break
        if classify is not None:
            o = _with_tags(o, classify(o.u, o.T, o.p))
        if orbits:
            a = _counts(orbits[-1].multipliers, unit_tol, imag_tol)
            b = _counts(o.multipliers, unit_tol, imag_tol)
            for kind, x, y in zip(("fold", "period_doubling", "torus"), a, b):
                if x != y:
                    events.append(Event(kind=kind, index=len(orbits) - 1, orbit=o,
                                        located=False, confirmed=kind == "fold"))
            if classify is not None:
                for tag, v in o.tags.items():
                    if orbits[-1].tags.get(tag) != v:
                        events.append(Event(kind="tag_change", index=len(orbits) - 1, orbit=o,
                                            located=False, detail={"tag": tag,
                                                                   "before": orbits[-1].tags.get(tag),
                                                                   "after": v}))
        orbits.append(o)
        u = o.u
    return Branch(orbits=tuple(orbits), events=tuple(events), stop_reason=stop)


# ----------------------------------------------------------------------------- tangents

def _weights(N: int, weights) -> np.ndarray:
    if weights is None:
        return np.concatenate([np.full(N, 1.0 / N), [1.0, 1.0]])
    w = np.asarray(weights, float)
    if w.shape == (3,) and np.all(w > 0):
        return np.concatenate([np.full(N, w[0]), w[1:]])
    if w.shape != (N + 2,) or np.any(~(w > 0)):
        raise ValueError(f"weights: expected 3 or N + 2 = {N + 2} positive values")
    return w


def _tangent(s: _Solve, c: np.ndarray, W: np.ndarray, t_ref: np.ndarray) -> np.ndarray:
    """Unit (W-norm) null vector of [M - I, Phi_T, Phi_p; c, 0, 0], oriented along t_ref."""
    N = s.u.size
    J = np.vstack([np.hstack([s.M - np.eye(N), s.dT[:, None], s.dp[:, None]]),
                   np.concatenate([c, [0.0, 0.0]])[None], (W * t_ref)[None]])
    rhs = np.zeros(N + 2)
    rhs[-1] = 1.0
    z = np.linalg.solve(J, rhs)
    return z / math.sqrt(float(z @ (W * z)))


# ----------------------------------------------------------------------------- Hopf start

def eigenfunction_state(q, omega: float, lags, index) -> np.ndarray:
    """Samples of the eigenfunction ``exp(i omega theta) q`` in a state's layout.

    Parameters
    ----------
    q : (m,) complex array
        Eigenvector of the characteristic matrix at ``i omega`` (eq 4.2).
    omega : float
        Frequency [rad/s].
    lags : (N,) array
        theta_j <= 0 [s] at which state component j samples the history.
    index : (N,) int array
        Which of the m variables state component j samples.

    Returns
    -------
    (N,) complex ndarray
        ``exp(i omega lags_j) q[index_j]``.
    """
    q = np.asarray(q, complex)
    return np.exp(1j * omega * np.asarray(lags, float)) * q[np.asarray(index, int)]


@dataclass(frozen=True, eq=False)
class HopfStart:
    """The first orbit from a Hopf point.

    Attributes
    ----------
    orbit : PeriodicOrbit
        The orbit of amplitude ``eps`` along ``Re q_hat`` (p solved for); its ``tangent`` grows
        the amplitude.
    p0, omega : float
        The Hopf point and its frequency [rad/s].
    side : int
        sign(p - p0) of the orbit: the side on which the small orbits exist.
    u_eq : (N,) ndarray
        The equilibrium's state.
    q_hat : (N,) complex ndarray
        The eigenvector used (largest component real, modulus 1).
    """

    orbit: PeriodicOrbit
    p0: float
    omega: float
    side: int
    u_eq: np.ndarray
    q_hat: np.ndarray


def hopf_start(flow: Flow, p0: float, omega: float, eigenvector, *, eps: float = 1e-2,
               u_eq=None, tol: float = 1e-9, max_iter: int = 20, fd_step: float = 1e-7,
               u_scale=1.0, p_scale: float = 1.0, collapse_tol: float = 1e-10,
               unit_tol: float = 1e-6, weights=None, n_samples: int = 64, component: int = 0,
               batched: bool = True) -> HopfStart:
    """The first small periodic orbit at a Hopf point (module docstring).

    Parameters
    ----------
    flow : Flow
        The batched flow map.
    p0 : float
        Parameter at the Hopf point.
    omega : float
        Its frequency [rad/s] (the period starts at 2 pi / omega).
    eigenvector : (N,) complex array
        The critical eigenfunction in the state's layout (:func:`eigenfunction_state`).
    eps : float
        Amplitude along ``Re q_hat`` (state units): the first-harmonic amplitude of the
        component where ``q`` is largest.
    u_eq : (N,) array, optional
        The equilibrium's state (default 0).
    p_scale : float
        Floor of ``|p|`` in the parameter's difference step.
    weights : optional
        Continuation weights (see :func:`continue_branch`) for the tangent's norm.
    Other parameters as :func:`periodic_orbit`.

    Returns
    -------
    HopfStart
    """
    q = np.asarray(eigenvector, complex)
    if q.ndim != 1 or q.size < 2 or not np.all(np.isfinite(q)) or not np.any(q != 0):
        raise ValueError("eigenvector: expected a finite non-zero (N,) complex array")
    if not (np.isfinite(omega) and omega > 0):
        raise ValueError(f"omega: expected a positive frequency, got {omega!r}")
    if not (np.isfinite(eps) and eps > 0):
        raise ValueError(f"eps: expected a positive amplitude, got {eps!r}")
    N = q.size
    component = _check_component(component, N)
    u_eq = np.zeros(N) if u_eq is None else _check_state(u_eq, "u_eq")
    if u_eq.size != N:
        raise ValueError(f"u_eq: size {u_eq.size}, the eigenvector has {N}")
    k = int(np.argmax(np.abs(q)))
    q_hat = q * np.conj(q[k]) / abs(q[k]) ** 2
    a, b = q_hat.real, q_hat.imag
    if not np.linalg.norm(b) > 0:
        raise ValueError("eigenvector: its imaginary part is zero (not a Hopf eigenfunction)")
    o = _options(tol, max_iter, fd_step, u_scale, p_scale, collapse_tol, unit_tol, 1e-8,
                 batched)
    G = np.array([[a @ a, -a @ b], [-a @ b, b @ b]])
    if not np.linalg.cond(G) < 1e12:
        raise ValueError("eigenvector: its real and imaginary parts are parallel")
    R = np.linalg.solve(G, np.vstack([a, -b]))      # coordinates along (a, -b)
    rows = np.hstack([R[::-1], np.zeros((2, 2))])   # phase (-b coordinate), amplitude (a)
    rhs = np.array([R[1] @ u_eq, R[0] @ u_eq + eps])
    s = _newton(flow, u_eq + eps * a, 2 * math.pi / omega, float(p0), True, rows, rhs, o)
    tangent = None
    if s.converged:
        W = _weights(N, weights)
        c = s.dT / np.linalg.norm(s.dT)             # the phase row continuation will use
        grow = np.concatenate([R[0] / W[:N], [0.0, 0.0]])  # <W grow, t> = d(amplitude)/ds
        tangent = _tangent(s, c, W, grow)
    orbit = _orbit(flow, s, o, n_samples, component, tangent=tangent)
    side = int(np.sign(s.p - p0))
    return HopfStart(orbit=orbit, p0=float(p0), omega=float(omega), side=side, u_eq=u_eq,
                     q_hat=q_hat)


# ----------------------------------------------------------------------------- continuation

@dataclass(frozen=True, eq=False)
class Event:
    """A bifurcation or tag change detected on a branch.

    Attributes
    ----------
    kind : str
        ``"fold"``, ``"branch_point"``, ``"period_doubling"``, ``"torus"`` or ``"tag_change"``.
    index : int
        Index in :attr:`Branch.orbits` of the orbit before it.
    orbit : PeriodicOrbit
        The located orbit (or, when ``located`` is False, the orbit after it).
    located : bool
        Whether the test function's zero (or the tag's change) was bracketed to tolerance.
    test_value : float
        The test function at the located orbit (nan for tag changes).
    confirmed : bool
        For a fold: a real multiplier crossed +1 in the same step.
    detail : mapping
        For tag changes: ``tag``, ``before``, ``after``.
    """

    kind: str
    index: int
    orbit: PeriodicOrbit
    located: bool
    test_value: float = math.nan
    confirmed: bool = False
    detail: Mapping = field(default_factory=dict)

    @property
    def p(self) -> float:
        """The parameter at the event."""
        return self.orbit.p


@dataclass(frozen=True, eq=False)
class Branch:
    """A continued branch of periodic orbits.

    Attributes
    ----------
    orbits : tuple of PeriodicOrbit
        The accepted orbits in the order of continuation.
    events : tuple of Event
        Detected events in the order found.
    stop_reason : str
        Why the continuation ended.
    steps_failed : int
        Corrector failures (each followed by a smaller step).
    """

    orbits: tuple
    events: tuple
    stop_reason: str
    steps_failed: int = 0

    @property
    def p(self) -> np.ndarray:
        """Parameter along the branch."""
        return np.array([o.p for o in self.orbits])

    @property
    def T(self) -> np.ndarray:
        """Period [s] along the branch."""
        return np.array([o.T for o in self.orbits])

    @property
    def amplitude(self) -> np.ndarray:
        """Half peak-to-peak amplitude of the measured component along the branch."""
        return np.array([o.amplitude for o in self.orbits])

    @property
    def n_unstable(self) -> np.ndarray:
        """Number of unstable multipliers along the branch."""
        return np.array([o.n_unstable for o in self.orbits])

    def of_kind(self, kind: str) -> tuple:
        """The events of one kind."""
        return tuple(e for e in self.events if e.kind == kind)


def _counts(mu: np.ndarray, unit_tol: float, imag_tol: float) -> tuple[int, int, int]:
    out = np.abs(mu) > 1.0 + unit_tol
    real = np.abs(mu.imag) <= imag_tol * np.maximum(1.0, np.abs(mu))
    return (int(np.sum(out & real & (mu.real > 0))), int(np.sum(out & real & (mu.real < 0))),
            int(np.sum(out & ~real)))


def _psi(kind: str, orb: PeriodicOrbit, imag_tol: float) -> float:
    """The test function of an event kind at an orbit (module docstring)."""
    mu = orb.multipliers
    real = np.abs(mu.imag) <= imag_tol * np.maximum(1.0, np.abs(mu))
    if kind == "fold":
        return float(orb.tangent[-1])
    if kind == "branch_point":
        r = mu[real].real
        return float(r[np.argmin(np.abs(r - 1.0))] - 1.0) if r.size else math.nan
    if kind == "period_doubling":
        r = mu[real].real
        return float(r[np.argmin(np.abs(r + 1.0))] + 1.0) if r.size else math.nan
    if kind == "torus":
        z = np.abs(mu[~real])
        return float(z[np.argmin(np.abs(z - 1.0))] - 1.0) if z.size else math.nan
    raise ValueError(kind)


def continue_branch(flow: Flow, start, p_range: Sequence[float], *, direction: int = 1,
                    ds: float = 0.05, ds_min: float = 1e-5, ds_max: float = 0.5,
                    max_points: int = 200, tol: float = 1e-9, max_iter: int = 8,
                    fast_iter: int = 2, min_cos: float = 0.9, fd_step: float = 1e-7,
                    u_scale=1.0, p_scale: float = 1.0, unit_tol: float = 1e-6,
                    imag_tol: float = 1e-8, weights=None, T_max: float = math.inf,
                    collapse_tol: float = 1e-10, classify: Callable | None = None,
                    loc_tol: float = 1e-3, psi_tol: float = 1e-7, loc_max_iter: int = 16,
                    n_samples: int = 64, component: int = 0, batched: bool = True) -> Branch:
    """Pseudo-arclength continuation of periodic orbits in (u, T, p) (module docstring).

    Parameters
    ----------
    flow : Flow
        The batched flow map.
    start : HopfStart or PeriodicOrbit
        The first orbit: a Hopf start (its tangent grows the amplitude) or a converged orbit
        (its tangent is computed, one flow call, oriented by ``direction``).
    p_range : (2,) floats
        The continuation stops once p leaves [min, max].
    direction : int
        +1 or -1: initial sign of dp/ds for a PeriodicOrbit start (ignored for a Hopf start).
    ds, ds_min, ds_max : float
        Initial, smallest and largest step (W-norm).
    max_points : int
        Most orbits on the branch (the start included).
    tol, max_iter : float, int
        Corrector tolerance (max-norm) and its most Newton steps.
    fast_iter : int
        A corrector converged in at most this many updates grows the step by 1.5.
    min_cos : float
        Smallest cosine (W) between successive tangents before the step is halved.
    fd_step, u_scale, p_scale : float
        Forward-difference steps (see :func:`periodic_orbit`; ``p_scale`` the floor of |p|).
    unit_tol, imag_tol : float
        Multiplier tolerances (module docstring).
    weights : 3 or N + 2 positive floats, optional
        The W-norm's weights of (each u_j, T, p); default (1/N, 1, 1).
    T_max : float
        Stop when the period exceeds it [s].
    collapse_tol : float
        Stop when max |dPhi/dT| falls below it (the branch returned to an equilibrium).
    classify : callable, optional
        ``classify(u, T, p) -> dict`` of tags stored on every orbit; a change of a tag's value
        is an event, located by bisection.
    loc_tol, psi_tol, loc_max_iter
        Location tolerances: bracket width relative to the step, test-function value, and the
        most corrector solves per event.
    n_samples, component : int
        The amplitude measurement of every orbit (see :func:`periodic_orbit`).
    batched : bool
        As :func:`periodic_orbit`.

    Returns
    -------
    Branch
    """
    lo, hi = sorted(map(float, p_range))
    o = _options(tol, max_iter, fd_step, u_scale, p_scale, collapse_tol, unit_tol, imag_tol,
                 batched)
    if not 0 < ds_min <= ds <= ds_max:
        raise ValueError(f"steps: expected 0 < ds_min <= ds <= ds_max, got {ds_min}, {ds}, "
                         f"{ds_max}")
    if direction not in (1, -1):
        raise ValueError(f"direction: expected +1 or -1, got {direction!r}")

    def tags_of(orb_u, orb_T, orb_p):
        return dict(classify(orb_u, orb_T, orb_p)) if classify is not None else {}

    if isinstance(start, HopfStart):
        first = start.orbit
    elif isinstance(start, PeriodicOrbit):
        first = start
    else:
        raise TypeError("start: expected a HopfStart or a PeriodicOrbit")
    if not first.converged:
        raise ValueError(f"start: the first orbit did not converge ({first.reason})")
    N = first.u.size
    component = _check_component(component, N)
    W = _weights(N, weights)
    if first.tangent is None or first.dphi_dp is None:
        c0 = first.flow_direction / np.linalg.norm(first.flow_direction)
        phi, M, dT, dp, Y = _jacobian(flow, first.u, first.T, first.p, True, o)
        s0 = _Solve(first.u, first.T, first.p, True, "converged", first.residual, 0, M, dT, dp)
        ref = np.zeros(N + 2)
        ref[-1] = direction / math.sqrt(W[-1])
        t0 = _tangent(s0, c0, W, ref)
        first = _orbit(flow, s0, o, n_samples, component, tangent=t0)
    first = _with_tags(first, tags_of(first.u, first.T, first.p))

    def correct(prev: PeriodicOrbit, step: float) -> PeriodicOrbit:
        """The orbit at arclength ``step`` along prev's tangent."""
        c = prev.flow_direction / np.linalg.norm(prev.flow_direction)
        y0 = np.concatenate([prev.u, [prev.T, prev.p]])
        pred = y0 + step * prev.tangent
        rows = np.vstack([np.concatenate([c, [0.0, 0.0]]), W * prev.tangent])
        rhs = np.array([c @ prev.u, (W * prev.tangent) @ pred])
        s = _newton(flow, pred[:N], pred[N], pred[N + 1], True, rows, rhs, o)
        if not s.converged:
            return _orbit(flow, s, o, 0, component)
        try:
            t = _tangent(s, c, W, prev.tangent)
        except np.linalg.LinAlgError:
            return _orbit(flow, _Solve(s.u, s.T, s.p, False, "singular: the tangent system",
                                       s.residual, s.iterations, s.M, s.dT, s.dp), o, 0,
                          component)
        orb = _orbit(flow, s, o, n_samples, component, tangent=t)
        return _with_tags(orb, tags_of(orb.u, orb.T, orb.p))

    orbits = [first]
    events: list[Event] = []
    failed = 0
    stop = f"max_points: {max_points} orbits"
    h = float(ds)
    while len(orbits) < max_points:
        prev = orbits[-1]
        new = correct(prev, h)
        ok = new.converged
        if ok:
            cosang = float(new.tangent @ (W * prev.tangent))
            ok = cosang >= min_cos or h <= ds_min
        if not ok:
            failed += 1
            if new.reason.startswith("collapsed") and h <= ds_min:
                stop = f"collapsed onto an equilibrium at p = {new.p:.6g}"
                break
            if h <= ds_min:
                stop = f"step below ds_min = {ds_min:g} at p = {prev.p:.6g} ({new.reason})"
                break
            h = max(0.5 * h, ds_min)
            continue
        events += _detect(prev, new, len(orbits) - 1, h, correct, o, loc_tol, psi_tol,
                          loc_max_iter)
        orbits.append(new)
        if new.iterations <= fast_iter:
            h = min(1.5 * h, ds_max)
        if not lo <= new.p <= hi:
            stop = f"p = {new.p:.6g} left p_range [{lo:g}, {hi:g}]"
            break
        if new.T > T_max:
            stop = f"T = {new.T:.6g} above T_max = {T_max:g}"
            break
        if np.max(np.abs(new.flow_direction)) < 1e3 * collapse_tol:
            stop = f"collapsed onto an equilibrium at p = {new.p:.6g}"
            break
    return Branch(orbits=tuple(orbits), events=tuple(events), stop_reason=stop,
                  steps_failed=failed)


def _with_tags(orb: PeriodicOrbit, tags: Mapping) -> PeriodicOrbit:
    return replace(orb, tags=dict(tags))


def _detect(a: PeriodicOrbit, b: PeriodicOrbit, index: int, h: float, correct, o: _Options,
            loc_tol: float, psi_tol: float, loc_max_iter: int) -> list[Event]:
    """Events between two accepted orbits, each located on the arclength ray from ``a``."""
    out = []
    ca, cb = _counts(a.multipliers, o.unit_tol, o.imag_tol), \
        _counts(b.multipliers, o.unit_tol, o.imag_tol)
    fold = a.tangent[-1] * b.tangent[-1] < 0
    kinds = ["fold"] if fold else []
    if sum(ca) != sum(cb):          # a collision of two real multipliers outside keeps the sum
        if ca[0] != cb[0] and not fold:
            kinds.append("branch_point")
        if ca[1] != cb[1]:
            kinds.append("period_doubling")
        if ca[2] != cb[2]:
            kinds.append("torus")
    for kind in kinds:
        orb, located, val = _locate(kind, a, b, h, correct, o, loc_tol, psi_tol, loc_max_iter)
        out.append(Event(kind=kind, index=index, orbit=orb, located=located, test_value=val,
                         confirmed=(kind == "fold" and ca[0] != cb[0])))
    for tag in sorted(set(a.tags) | set(b.tags)):
        va, vb = a.tags.get(tag), b.tags.get(tag)
        if va == vb:
            continue
        orb, located = _bisect_tag(tag, va, a, b, h, correct, loc_tol, loc_max_iter)
        out.append(Event(kind="tag_change", index=index, orbit=orb, located=located,
                         detail={"tag": tag, "before": va, "after": orb.tags.get(tag, vb)}))
    return out


def _locate(kind, a, b, h, correct, o, loc_tol, psi_tol, loc_max_iter):
    """Illinois regula falsi on the test function over sigma in (0, h)."""
    fa, fb = _psi(kind, a, o.imag_tol), _psi(kind, b, o.imag_tol)
    if not (np.isfinite(fa) and np.isfinite(fb)) or fa * fb > 0:
        return b, False, fb
    sa, sb = 0.0, h
    best, best_f = b, fb
    side = 0
    for _ in range(loc_max_iter):
        s = (sa * fb - sb * fa) / (fb - fa)
        if not sa < s < sb:
            s = 0.5 * (sa + sb)
        orb = correct(a, s)
        if not orb.converged:
            return best, False, best_f
        f = _psi(kind, orb, o.imag_tol)
        if not np.isfinite(f):
            return best, False, best_f
        if abs(f) < abs(best_f):
            best, best_f = orb, f
        if abs(f) <= psi_tol:
            return orb, True, f
        if f * fa > 0:
            sa, fa = s, f
            if side == -1:
                fb *= 0.5
            side = -1
        else:
            sb, fb = s, f
            if side == 1:
                fa *= 0.5
            side = 1
        if sb - sa <= loc_tol * h:
            return best, True, best_f
    return best, False, best_f


def _bisect_tag(tag, va, a, b, h, correct, loc_tol, loc_max_iter):
    """Bisection on sigma in (0, h) for the first orbit whose tag differs from ``va``."""
    sa, sb = 0.0, h
    after = b
    for _ in range(loc_max_iter):
        if sb - sa <= loc_tol * h:
            return after, True
        s = 0.5 * (sa + sb)
        orb = correct(a, s)
        if not orb.converged:
            return after, False
        if orb.tags.get(tag) == va:
            sa = s
        else:
            sb, after = s, orb
    return after, sb - sa <= loc_tol * h


# ----------------------------------------------------------------------------- criticality

@dataclass(frozen=True)
class Criticality:
    """Criticality of a Hopf point from the branch that leaves it.

    Attributes
    ----------
    kind : str
        ``"subcritical"``, ``"supercritical"`` or ``"undetermined"``: from the slope when
        ``alpha_sign`` was given, else from the multipliers.
    a2, a4 : float
        ``p - p0 = a2 A^2 + a4 A^4`` fitted over ``n_fit`` orbits.
    side : int
        sign(a2): the side of p0 on which the small orbits exist.
    alpha_sign : int
        The side on which the equilibrium is unstable (0 when not given).
    kind_from_multipliers : str
        From the small orbits' stability (``"undetermined"`` if they disagree).
    n_fit : int
        Orbits used.
    """

    kind: str
    a2: float
    a4: float
    side: int
    alpha_sign: int
    kind_from_multipliers: str
    n_fit: int


def branch_criticality(branch: Branch, p0: float, *, alpha_sign: int | None = None,
                       n_fit: int = 6, max_amplitude: float | None = None) -> Criticality:
    """Sub/supercritical from the amplitude against the parameter near the Hopf point.

    Parameters
    ----------
    branch : Branch
        A branch continued from :func:`hopf_start` (its first orbits the smallest).
    p0 : float
        The Hopf point.
    alpha_sign : int, optional
        +1 when the equilibrium is unstable for p > p0, -1 when for p < p0 (the sign of
        d Re lambda / dp, e.g. from :func:`hopf_normal_form` or two ``dfwopt.dde`` abscissas).
    n_fit : int
        How many of the first orbits to fit (those of amplitude at most ``max_amplitude``
        when given).
    """
    orbs = [o for o in branch.orbits if np.isfinite(o.amplitude)]
    if max_amplitude is not None:
        orbs = [o for o in orbs if o.amplitude <= max_amplitude]
    orbs = orbs[:n_fit]
    if len(orbs) < 2:
        raise ValueError("branch: at least 2 orbits with a measured amplitude are needed")
    A2 = np.array([o.amplitude for o in orbs]) ** 2
    dp = np.array([o.p for o in orbs]) - p0
    X = np.column_stack([A2, A2 ** 2]) if len(orbs) >= 3 else A2[:, None]
    coef = np.linalg.lstsq(X, dp, rcond=None)[0]
    a2 = float(coef[0])
    a4 = float(coef[1]) if coef.size > 1 else math.nan
    side = int(np.sign(a2))
    unstable = [o.n_unstable for o in orbs]
    if all(n == 0 for n in unstable):
        kind_mu = "supercritical"
    elif all(n >= 1 for n in unstable):
        kind_mu = "subcritical"
    else:
        kind_mu = "undetermined"
    if alpha_sign:
        kind = "supercritical" if side == int(np.sign(alpha_sign)) else "subcritical"
        if side == 0:
            kind = "undetermined"
    else:
        kind = kind_mu
    return Criticality(kind=kind, a2=a2, a4=a4, side=side,
                       alpha_sign=int(np.sign(alpha_sign or 0)), kind_from_multipliers=kind_mu,
                       n_fit=len(orbs))


# ----------------------------------------------------------------------------- normal form

@dataclass(frozen=True, eq=False)
class HopfNormalForm:
    """The Hopf point of ``x' = f(x(t), x(t - tau); p)`` and its first Lyapunov coefficient.

    Attributes
    ----------
    p0 : float
        The parameter at the Hopf point (refined when asked).
    omega : float
        Its frequency [rad/s].
    q, p_adj : (m,) complex ndarray
        Right and left null vectors of Delta(i omega), ``|q| = 1``, ``p^H Delta'(i omega) q = 1``.
    c1 : complex
        The cubic normal-form coefficient (``z' = i omega z + c1 z |z|^2``).
    l1 : float
        First Lyapunov coefficient ``Re(c1) / omega``.
    dlambda_dp : complex
        Derivative of the critical root with respect to p.
    criticality : str
        ``"subcritical"`` (l1 > 0), ``"supercritical"`` (l1 < 0) or ``"degenerate"`` (l1 = 0).
    side : int
        sign(p - p0) on which the small orbits exist: ``-sign(alpha' Re c1)``.
    amplitude_coefficient : (m,) ndarray
        First-harmonic amplitude of x_k ~ ``amplitude_coefficient[k] sqrt|p - p0|``.
    period_slope : float
        dT/dp of the orbits at the Hopf point [s per unit p].
    residual : float
        Smallest singular value of Delta(i omega) over ``omega + ||A0|| + ||A1||``.
    """

    p0: float
    omega: float
    q: np.ndarray
    p_adj: np.ndarray
    c1: complex
    l1: float
    dlambda_dp: complex
    criticality: str
    side: int
    amplitude_coefficient: np.ndarray
    period_slope: float
    residual: float

    @property
    def alpha_sign(self) -> int:
        """+1 when the equilibrium is unstable for p > p0 (sign of Re dlambda/dp)."""
        return int(np.sign(self.dlambda_dp.real))


def _eval(f, X, Xd, p) -> np.ndarray:
    X = np.atleast_2d(X)
    out = np.asarray(f(X, np.atleast_2d(Xd), np.full(X.shape[0], float(p))), float)
    if out.shape != X.shape:
        raise ValueError(f"f returned shape {out.shape}, expected {X.shape}")
    return out


def _jacobians(f, xe, p, h):
    m = xe.size
    E = np.eye(m) * h
    X = np.vstack([xe + E, xe - E, np.repeat(xe[None], 2 * m, 0)])
    Xd = np.vstack([np.repeat(xe[None], 2 * m, 0), xe + E, xe - E])
    F = _eval(f, X, Xd, p)
    A0 = (F[:m] - F[m:2 * m]).T / (2 * h)
    A1 = (F[2 * m:3 * m] - F[3 * m:]).T / (2 * h)
    return A0, A1


def _multilinear(f, ye, p, vecs, h):
    """The k-th derivative of y -> f(y[:m], y[m:]) at ye on real directions ``vecs`` (k = 2, 3)
    by the central 2^k-point formula, each direction scaled to unit norm."""
    m = ye.size // 2
    norms = [np.linalg.norm(v) for v in vecs]
    if min(norms) == 0:
        return np.zeros(m)
    units = [v / n for v, n in zip(vecs, norms)]
    k = len(vecs)
    signs = np.array(np.meshgrid(*[[1.0, -1.0]] * k, indexing="ij")).reshape(k, -1).T
    Y = ye[None] + h * signs @ np.array(units)
    F = _eval(f, Y[:, :m], Y[:, m:], p)
    w = np.prod(signs, axis=1)
    return (w @ F) / (2 ** k * h ** k) * float(np.prod(norms))


def _complex_multilinear(f, ye, p, vecs, h):
    """Multilinear form on complex directions by expanding each into its real and imaginary
    parts, each real form by Richardson extrapolation of the steps h and h/2."""
    out = np.zeros(ye.size // 2, complex)
    k = len(vecs)
    for mask in range(2 ** k):
        parts, coef = [], 1.0 + 0j
        for j, v in enumerate(vecs):
            if mask >> j & 1:
                parts.append(np.imag(v))
                coef *= 1j
            else:
                parts.append(np.real(v))
        if all(np.any(x != 0) for x in parts):       # Richardson: O(h^4)
            out += coef * (4 * _multilinear(f, ye, p, parts, h / 2)
                           - _multilinear(f, ye, p, parts, h)) / 3
    return out


def _delta(lam, A0, A1, tau):
    return lam * np.eye(A0.shape[0]) - A0 - A1 * np.exp(-lam * tau)


def _border_scalar(lam, A0, A1, tau, b, c):
    m = A0.shape[0]
    K = np.zeros((m + 1, m + 1), complex)
    K[:m, :m] = _delta(lam, A0, A1, tau)
    K[:m, m] = b
    K[m, :m] = c.conj()
    rhs = np.zeros(m + 1, complex)
    rhs[m] = 1.0
    return np.linalg.solve(K, rhs)[m]


def hopf_normal_form(f: Callable, x_eq, p0: float, tau: float, omega: float, *,
                     refine: bool = True, fd_step: float = 1e-6, fd_step2: float = 1e-3,
                     fd_step3: float = 4e-3, p_step: float = 1e-6) -> HopfNormalForm:
    """First Lyapunov coefficient of a Hopf point of a smooth constant-delay equation.

    Parameters
    ----------
    f : callable
        ``f(x (B, m), xd (B, m), p (B,)) -> (B, m)``: the right-hand side of
        ``x'(t) = f(x(t), x(t - tau); p)``, batched.
    x_eq : (m,) array or callable
        The equilibrium, or ``p -> (m,)`` when it moves with p.
    p0 : float
        The Hopf point (refined with ``omega`` by Newton on the bordered characteristic
        matrix when ``refine``).
    tau : float
        The delay [s].
    omega : float
        The Hopf frequency [rad/s].
    fd_step, fd_step2, fd_step3, p_step : float
        Difference steps of the Jacobians, the second and third derivatives (on unit
        directions) and the parameter (relative to max(1, |p0|)).

    Returns
    -------
    HopfNormalForm
    """
    xe_of = x_eq if callable(x_eq) else (lambda p, _x=np.asarray(x_eq, float): _x)
    if not (np.isfinite(tau) and tau > 0):
        raise ValueError(f"tau: expected a positive delay, got {tau!r}")
    if not (np.isfinite(omega) and omega > 0):
        raise ValueError(f"omega: expected a positive frequency, got {omega!r}")
    hp = p_step * max(1.0, abs(p0))

    def mats(p):
        xe = np.asarray(xe_of(p), float)
        return (xe,) + _jacobians(f, xe, p, fd_step)

    p, w = float(p0), float(omega)
    xe, A0, A1 = mats(p)
    m = xe.size
    U, S, Vh = np.linalg.svd(_delta(1j * w, A0, A1, tau))
    b, c = U[:, -1], Vh[-1].conj()
    if refine:
        for _ in range(30):
            g = _border_scalar(1j * w, A0, A1, tau, b, c)
            if abs(g) < 1e-14 * max(1.0, np.linalg.norm(A0) + np.linalg.norm(A1)):
                break
            hw = 1e-7 * max(1.0, w)
            gw = (_border_scalar(1j * (w + hw), A0, A1, tau, b, c) - g) / hw
            _, A0p, A1p = mats(p + hp)
            gp = (_border_scalar(1j * w, A0p, A1p, tau, b, c) - g) / hp
            J = np.array([[gw.real, gp.real], [gw.imag, gp.imag]])
            try:
                d = np.linalg.solve(J, -np.array([g.real, g.imag]))
            except np.linalg.LinAlgError:
                raise ValueError(f"p0, omega: no transversal Hopf point near ({p0}, {omega}): "
                                 "d Delta / d(omega, p) is singular") from None
            w, p = w + d[0], p + d[1]
            if not (np.isfinite(w) and np.isfinite(p) and w > 0):
                raise ValueError(f"p0, omega: Newton from ({p0}, {omega}) reached no Hopf "
                                 f"point (omega = {w:.3g}, p = {p:.3g})")
            xe, A0, A1 = mats(p)
    D = _delta(1j * w, A0, A1, tau)
    U, S, Vh = np.linalg.svd(D)
    residual = float(S[-1] / (w + np.linalg.norm(A0, 2) + np.linalg.norm(A1, 2)))
    if refine and not residual <= 1e-8:
        raise ValueError(f"p0, omega: Newton from ({p0}, {omega}) reached no Hopf point (relative "
                         f"smallest singular value of Delta(i omega) {residual:.1e})")
    q = Vh[-1].conj()
    k = int(np.argmax(np.abs(q)))
    q = q * np.conj(q[k]) / abs(q[k])                 # largest component real, |q| = 1
    padj = U[:, -1]
    e = np.exp(-1j * w * tau)
    dD = np.eye(m) + tau * A1 * e
    padj = padj / np.conj(padj.conj() @ dD @ q)       # p^H Delta'(i w) q = 1
    ye = np.concatenate([xe, xe])

    def ev(v, lam):          # a function exp(lam theta) v enters F as (v, exp(-lam tau) v)
        return np.concatenate([v, np.exp(-lam * tau) * v])

    phi, phib = ev(q, 1j * w), ev(q.conj(), -1j * w)
    B2 = lambda a, bb: _complex_multilinear(f, ye, p, [a, bb], fd_step2)  # noqa: E731
    w20 = np.linalg.solve(_delta(2j * w, A0, A1, tau), B2(phi, phi))
    w11 = np.linalg.solve(_delta(0.0, A0, A1, tau), B2(phi, phib)).real
    C = _complex_multilinear(f, ye, p, [phi, phi, phib], fd_step3)
    c1 = 0.5 * (padj.conj() @ (C + B2(phib, ev(w20, 2j * w)) + 2 * B2(phi, ev(w11, 0.0))))
    _, A0p, A1p = mats(p + hp)
    _, A0m, A1m = mats(p - hp)
    dDp = -((A0p - A0m) + (A1p - A1m) * e) / (2 * hp)
    dlam = complex(-(padj.conj() @ dDp @ q) / (padj.conj() @ dD @ q))
    l1 = float(c1.real / w)
    if c1.real > 0:
        crit = "subcritical"
    elif c1.real < 0:
        crit = "supercritical"
    else:
        crit = "degenerate"
    side = -int(np.sign(dlam.real * c1.real))
    with np.errstate(divide="ignore", invalid="ignore"):
        amp = 2 * np.abs(q) * math.sqrt(abs(dlam.real / c1.real)) if c1.real else \
            np.full(m, np.inf)
        dw = dlam.imag - c1.imag * dlam.real / c1.real if c1.real else math.nan
    return HopfNormalForm(p0=p, omega=w, q=q, p_adj=padj, c1=complex(c1), l1=l1,
                          dlambda_dp=dlam, criticality=crit, side=side,
                          amplitude_coefficient=amp, period_slope=float(-2 * math.pi / w ** 2
                                                                        * dw),
                          residual=residual)
