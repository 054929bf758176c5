"""dfwopt.analysis.bifurcation on delay equations with known answers.

Hutchinson's (Wright's, the delayed logistic) equation ``x'(t) = -a x(t - 1) (1 + x(t))``:
its linearisation x' = -a x(t - 1) has the roots +-i pi/2 at a = pi/2. Poincare-Lindstedt with
``x = eps cos s + eps^2 x2 + ...``, ``s = w t``, ``w = pi/2 + eps^2 w2``, ``a = pi/2 + eps^2 a2``
gives at second order ``x2 = cos(2s)/5 + sin(2s)/10`` and, from the first harmonics at third
order, ``w2 = -1/20`` and ``a2 = (3 pi - 2)/40`` (as Hassard, Kazarinoff & Wan 1981 find for
Wright's equation). So near the Hopf point the orbit's first-harmonic amplitude r and period T
follow

    r^2 / (a - pi/2) -> 40 / (3 pi - 2),          (T - 4) / (a - pi/2) -> 16 / (pi (3 pi - 2)),

a supercritical Hopf point. The normal form of the module docstring gives in closed form
``c1 = (pi/10) ((1 - 3 pi/2) - i (pi/2 + 3)) / (1 + pi^2/4)`` and
``dlambda/da = (pi/2 + i) / (1 + pi^2/4)``, whose ratio ``-Re c1 / (4 Re dlambda/da)`` is a2.

The delayed oscillator ``y'' + 2 zeta y' + y = -k y(t - tau) + c3 y'^3 - c5 y'^5`` (zeta = 0.1,
tau = 1, c3 = 0.5, c5 = 1) loses stability at k0 = 0.2428 (``k e^{-i w tau} = w^2 - 1 - 2 i zeta
w``, w = 1.0579); the negative cubic damping makes the Hopf point subcritical and the quintic
term bounds the orbits, so an unstable small branch for k < k0 turns at a fold of cycles into a
stable large branch. With only odd terms (B = 0) its cubic coefficient is
``c1 = 3 c3 conj(p_v) q_v |q_v|^2``.

Two closed-form flows (no integration) check the detection of period doubling and tori: a
stable unit cycle with a transverse plane that turns by half a revolution per period (a Moebius
band: multiplier ``-exp(2 pi p)``) or by 0.3 of one with growth p (multipliers
``exp(2 pi (p +- 0.3 i))``), both critical at p = 0.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from dfwopt.analysis import bifurcation as bf

from _delay_flow import DelayFlow, hutchinson, oscillator

A2_HUTCHINSON = (3 * math.pi - 2) / 40           # a - pi/2 = a2 r^2
T_SLOPE_HUTCHINSON = 16 / (math.pi * (3 * math.pi - 2))
ZETA, TAU, C3, C5 = 0.1, 1.0, 0.5, 1.0


def _oscillator_hopf():
    """(k0, w0) of the oscillator's first Hopf point from the characteristic equation."""
    g = lambda w: w * TAU + np.angle(w * w - 1 - 2j * ZETA * w)   # noqa: E731
    w = brentq(g, 0.5, 1.5)
    return abs(w * w - 1 - 2j * ZETA * w), w


@pytest.fixture(scope="module")
def hutch():
    return DelayFlow(hutchinson, 1, 1.0, 40)


@pytest.fixture(scope="module")
def osc():
    return DelayFlow(oscillator(ZETA, C3, C5), 2, TAU, 40)


@pytest.fixture(scope="module")
def osc_nf():
    k0, w0 = _oscillator_hopf()
    return bf.hopf_normal_form(oscillator(ZETA, C3, C5), np.zeros(2), k0 * 1.01, TAU, w0 * 0.99)


GRAZE = 0.4


@pytest.fixture(scope="module")
def osc_branch(osc, osc_nf):
    """The oscillator's branch from the Hopf point through the fold, tagged by amplitude."""
    def classify(u, T, p):
        x = bf.sample_orbit(osc, u, T, p, 64)[:, 0]
        return {"above_0.4": bool(0.5 * (x.max() - x.min()) > GRAZE)}
    q = bf.eigenfunction_state(osc_nf.q, osc_nf.omega, osc.lags, osc.index)
    hs = bf.hopf_start(osc, osc_nf.p0, osc_nf.omega, q, eps=0.02)
    br = bf.continue_branch(osc, hs, (0.1, 0.3), ds=0.02, ds_max=0.1, classify=classify)
    return hs, br


# ----------------------------------------------------------------------------- Hutchinson

def test_hutchinson_normal_form_is_the_closed_form():
    nf = bf.hopf_normal_form(hutchinson, np.zeros(1), 1.5, 1.0, 1.4)     # refined from here
    assert nf.p0 == pytest.approx(math.pi / 2, abs=1e-12)
    assert nf.omega == pytest.approx(math.pi / 2, abs=1e-12)
    P = 1 + math.pi ** 2 / 4
    c1 = math.pi / 10 * ((1 - 3 * math.pi / 2) - 1j * (math.pi / 2 + 3)) / P
    assert abs(nf.c1 - c1) < 1e-6 * abs(c1)
    assert abs(nf.dlambda_dp - (math.pi / 2 + 1j) / P) < 1e-8
    assert nf.criticality == "supercritical" and nf.l1 < 0 and nf.side == 1
    assert nf.amplitude_coefficient[0] == pytest.approx(1 / math.sqrt(A2_HUTCHINSON), rel=1e-6)
    assert nf.period_slope == pytest.approx(T_SLOPE_HUTCHINSON, rel=1e-6)


def test_hutchinson_shooting_follows_the_normal_form(hutch):
    mus = np.array([0.0025, 0.005, 0.01, 0.02])
    r2, dT = [], []
    for mu in mus:
        r = math.sqrt(mu / A2_HUTCHINSON)
        u0 = hutch.state(lambda th: (1.1 * r * np.cos(0.5 * math.pi * th))[:, None])
        orb = bf.periodic_orbit(hutch, u0, 4.1, math.pi / 2 + mu)
        assert orb.converged and orb.residual <= 1e-6
        assert orb.stable and abs(orb.max_multiplier) < 1
        r2.append((2 * abs(orb.harmonics[1])) ** 2 / mu)
        dT.append((orb.T - 4) / mu)
    # r^2/mu and (T - 4)/mu are smooth in mu: their values at mu -> 0 by a quadratic fit
    assert np.polyfit(mus, r2, 2)[-1] == pytest.approx(1 / A2_HUTCHINSON, rel=1e-4)
    assert np.polyfit(mus, dT, 2)[-1] == pytest.approx(T_SLOPE_HUTCHINSON, rel=1e-4)


def test_hutchinson_branch_is_supercritical_by_both_routes(hutch):
    nf = bf.hopf_normal_form(hutchinson, np.zeros(1), math.pi / 2, 1.0, math.pi / 2)
    q = bf.eigenfunction_state(nf.q, nf.omega, hutch.lags, hutch.index)
    hs = bf.hopf_start(hutch, nf.p0, nf.omega, q, eps=0.02)
    assert hs.side == 1 and hs.orbit.amplitude == pytest.approx(0.02, rel=0.01)
    br = bf.continue_branch(hutch, hs, (1.5, 1.8), ds=0.01, ds_max=0.05, max_points=8)
    assert np.all(np.diff(br.p) > 0) and not br.events
    crit = bf.branch_criticality(br, nf.p0, alpha_sign=nf.alpha_sign)
    assert crit.kind == crit.kind_from_multipliers == nf.criticality == "supercritical"
    assert crit.a2 == pytest.approx(A2_HUTCHINSON, rel=1e-3)


# ----------------------------------------------------------------------------- subcritical

def test_oscillator_normal_form(osc_nf):
    k0, w0 = _oscillator_hopf()
    assert osc_nf.p0 == pytest.approx(k0, rel=1e-10)
    assert osc_nf.omega == pytest.approx(w0, rel=1e-10)
    pv, qv = osc_nf.p_adj[1], osc_nf.q[1]
    c1 = 3 * C3 * np.conj(pv) * qv * abs(qv) ** 2
    assert abs(osc_nf.c1 - c1) < 1e-5 * abs(c1)
    assert osc_nf.criticality == "subcritical" and osc_nf.l1 > 0
    assert osc_nf.alpha_sign == 1 and osc_nf.side == -1


def test_oscillator_branch_turns_at_a_fold(osc_branch, osc_nf):
    hs, br = osc_branch
    assert hs.side == -1 and hs.orbit.p < osc_nf.p0
    folds = br.of_kind("fold")
    assert len(folds) == 1 and folds[0].located and folds[0].confirmed
    fold = folds[0]
    i = fold.index
    before, after = br.orbits[:i + 1], br.orbits[i + 1:]
    # the small branch is unstable (one real multiplier above 1), the large one stable
    assert all(o.n_unstable == 1 and o.max_multiplier.real > 1 for o in before)
    assert all(o.stable for o in after) and len(after) >= 3
    assert np.all(np.diff([o.amplitude for o in br.orbits]) > 0)
    # at the fold: dp/ds = 0, a multiplier at +1, the smallest p on the branch
    assert abs(fold.orbit.tangent[-1]) < 1e-3
    assert abs(fold.orbit.max_multiplier - 1) < 1e-3
    assert fold.p <= br.p.min() + 1e-9
    assert 0.17 < fold.p < 0.18
    assert br.stop_reason.startswith("p = ")


def test_oscillator_criticality_routes_agree(osc_branch, osc_nf):
    hs, br = osc_branch
    crit = bf.branch_criticality(br, osc_nf.p0, alpha_sign=osc_nf.alpha_sign, n_fit=4)
    assert crit.kind == crit.kind_from_multipliers == osc_nf.criticality == "subcritical"
    # the slope itself: p - p0 = side A^2 / coefficient^2 for the measured component (y)
    a2_nf = osc_nf.side / osc_nf.amplitude_coefficient[0] ** 2
    assert crit.a2 == pytest.approx(a2_nf, rel=0.02)


def test_grazing_tag_change_is_located(osc_branch):
    hs, br = osc_branch
    tags = br.of_kind("tag_change")
    assert len(tags) == 1
    e = tags[0]
    assert e.located and e.detail == {"tag": "above_0.4", "before": False, "after": True}
    assert e.orbit.amplitude == pytest.approx(GRAZE, abs=2e-3)
    assert e.orbit.amplitude > GRAZE


@pytest.mark.slow
def test_fold_matches_brute_force_sweep(osc, osc_branch):
    """Simulate from a large orbit at 15 values of k: below the fold every run decays to the
    equilibrium, above it every run stays on the stable cycle. A run within 3e-4 below the fold
    lingers near the ghost of the cycles longer than the 1200 s simulated (measured: 1e-3 below
    decays by t = 500, 3e-4 by t = 1000), so the fold lies in (k_lo, k_hi + 3e-4]."""
    hs, br = osc_branch
    fold = br.of_kind("fold")[0].p
    ks = np.arange(0.1700, 0.17701, 5e-4)
    w = 1.06
    u0 = osc.state(lambda th: np.stack([0.6 * np.cos(w * th), -0.6 * w * np.sin(w * th)], 1))
    u, tr = osc.simulate(np.repeat(u0[None], ks.size, 0), 1200.0, ks)
    amp = 0.5 * np.ptp(tr[:, -400:, 0], axis=1)
    cycle = amp > 0.25
    assert np.all(amp[~cycle] < 1e-3)                     # decayed, not in transit
    first = int(np.argmax(cycle))                         # the first k that keeps a cycle
    assert 0 < first < ks.size and np.all(cycle[first:]) and not np.any(cycle[:first])
    k_lo, k_hi = ks[first - 1], ks[first]
    assert k_lo < fold <= k_hi + 3e-4


# ----------------------------------------------------------------------------- detection

def _unit_cycle(u, T):
    r0 = np.hypot(u[:, 0], u[:, 1])
    th0 = np.arctan2(u[:, 1], u[:, 0])
    r = 1.0 / np.sqrt(1.0 + (1.0 / r0 ** 2 - 1.0) * np.exp(-2.0 * T))
    return r, th0, th0 + T


def _rotate(th, a, b):
    return np.cos(th) * a - np.sin(th) * b, np.sin(th) * a + np.cos(th) * b


def moebius_flow(u, T, p):
    """r' = r (1 - r^2), theta' = 1; the transverse (a, b) in a frame turned by theta/2 grows
    at rates (p, -0.3): multipliers -exp(2 pi p), -exp(-0.6 pi), exp(-4 pi)."""
    r, th0, th = _unit_cycle(u, T)
    al, be = _rotate(-th0 / 2, u[:, 2], u[:, 3])
    a, b = _rotate(th / 2, al * np.exp(p * T), be * np.exp(-0.3 * T))
    return np.stack([r * np.cos(th), r * np.sin(th), a, b], 1)


def torus_flow(u, T, p):
    """The unit cycle with (a, b)' = [[p, -0.3], [0.3, p]] (a, b): exp(2 pi (p +- 0.3 i))."""
    r, th0, th = _unit_cycle(u, T)
    a, b = _rotate(0.3 * T, u[:, 2], u[:, 3])
    g = np.exp(p * T)
    return np.stack([r * np.cos(th), r * np.sin(th), g * a, g * b], 1)


@pytest.mark.parametrize("flow, kind, mu", [
    (moebius_flow, "period_doubling", -1.0),
    (torus_flow, "torus", np.exp(0.6j * math.pi)),
])
def test_period_doubling_and_torus_are_located(flow, kind, mu):
    orb = bf.periodic_orbit(flow, np.array([1.01, 0.02, 0.01, -0.01]), 6.2, -0.4)
    assert orb.converged and orb.T == pytest.approx(2 * math.pi, abs=1e-9)
    expect = sorted([-np.exp(-0.4 * 2 * math.pi), -np.exp(-0.6 * math.pi), np.exp(-4 * math.pi)]
                    if kind == "period_doubling" else
                    [np.exp(2 * math.pi * (-0.4 + 0.3j)), np.exp(2 * math.pi * (-0.4 - 0.3j)),
                     np.exp(-4 * math.pi)], key=abs)
    assert np.allclose(sorted(orb.multipliers, key=abs), expect, atol=1e-5)
    br = bf.continue_branch(flow, orb, (-0.5, 0.5), ds=0.1, ds_max=0.2)
    assert [e.kind for e in br.events] == [kind]
    e = br.events[0]
    assert e.located and abs(e.p) < 1e-5
    assert np.min(np.abs(e.orbit.multipliers - mu)) < 1e-4


# ----------------------------------------------------------------------------- mechanics

def test_batched_and_per_column_jacobians_agree(hutch):
    mu = 0.01
    u0 = hutch.state(lambda th: (math.sqrt(mu / A2_HUTCHINSON)
                                 * np.cos(0.5 * math.pi * th))[:, None])
    ref = bf.periodic_orbit(hutch, u0, 4.0, math.pi / 2 + mu, n_samples=0)
    kw = dict(n_samples=0, phase=bf.orthogonal(ref.u, ref.flow_direction))
    a = bf.periodic_orbit(hutch, ref.u, ref.T, ref.p, **kw)
    b = bf.periodic_orbit(hutch, ref.u, ref.T, ref.p, batched=False, **kw)
    assert a.converged and b.converged and a.iterations == b.iterations == 0
    assert np.allclose(a.monodromy, b.monodromy, atol=1e-9, rtol=0)
    assert np.allclose(a.multipliers[:5], b.multipliers[:5], atol=1e-8)


def test_section_phase_condition(hutch):
    mu = 0.01
    r = math.sqrt(mu / A2_HUTCHINSON)
    u0 = hutch.state(lambda th: (r * np.sin(0.5 * math.pi * th + 0.3))[:, None])
    orb = bf.periodic_orbit(hutch, u0, 4.0, math.pi / 2 + mu, phase=bf.section(u0.size, 0, 0.0))
    assert orb.converged and abs(orb.u[0]) < 1e-9
    ref = bf.periodic_orbit(hutch, u0, 4.0, math.pi / 2 + mu)
    assert orb.T == pytest.approx(ref.T, abs=1e-8)
    assert orb.amplitude == pytest.approx(ref.amplitude, rel=1e-3)   # other phase samples


def test_failure_reasons(hutch):
    u0 = hutch.state(lambda th: (0.1 * np.cos(0.5 * math.pi * th))[:, None])
    nan_flow = lambda u, T, p: np.full_like(u, np.nan)                # noqa: E731
    assert bf.periodic_orbit(nan_flow, u0, 4.0, 1.6,
                             phase=bf.section(u0.size, 0, 0.1)).reason.startswith("non_finite")
    at_rest = bf.periodic_orbit(hutch, np.zeros(u0.size), 4.0, 1.6,
                                phase=bf.section(u0.size, 0, 0.0))
    assert not at_rest.converged and at_rest.reason.startswith("collapsed")
    short = bf.periodic_orbit(hutch, u0, 4.0, 1.6, max_iter=1)
    assert not short.converged and short.reason.startswith("max_iter")
    with pytest.raises(ValueError, match="T_guess"):
        bf.periodic_orbit(hutch, u0, -1.0, 1.6)


def test_floquet_deflation_keeps_a_fold_multiplier_simple():
    """M = [[1, 1], [0, 1]] (+ a stable direction): the double 1 of a fold, v = e_0. Deflation
    reports the second 1 exactly; deleting the eigenvalue nearest 1 of a perturbed M would not."""
    M = np.array([[1.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.5]])
    M[1, 0] = -1e-10                        # a difference error: eig(M) -> 1 +- 1e-5 i
    mu, err = bf.floquet_multipliers(M, np.array([1.0, 0.0, 0.0]))
    assert np.allclose(sorted(mu.real), [0.5, 1.0]) and np.all(mu.imag == 0)
    assert abs(np.linalg.eigvals(M).imag).max() > 1e-6
    assert err == pytest.approx(1e-10)


def test_normal_form_refuses_an_equation_without_a_hopf_point():
    """x' = -p x - x(t - 1)^3 has the single root -p, which crosses at 0 with w = 0."""
    f = lambda x, xd, p: -p[:, None] * x - xd ** 3                     # noqa: E731
    with pytest.raises(ValueError, match="Hopf point"):
        bf.hopf_normal_form(f, np.zeros(1), 1.0, 1.0, 1.0)


def _forced_oscillator_flow(zeta, Om, n=400):
    """RK4 flow of x'' + 2 zeta x' + x = cos(Om t) from t = 0 (u = (x, x')), batched."""
    def flow(U, T, p):
        U = np.atleast_2d(np.array(U, float))
        T = np.broadcast_to(np.asarray(T, float), (U.shape[0],))
        h = T / n
        x, v = U[:, 0].copy(), U[:, 1].copy()

        def f(t, x, v):
            return v, np.cos(Om * t) - 2 * zeta * v - x
        t = np.zeros_like(h)
        for _ in range(n):
            k1 = f(t, x, v)
            k2 = f(t + h / 2, x + h / 2 * k1[0], v + h / 2 * k1[1])
            k3 = f(t + h / 2, x + h / 2 * k2[0], v + h / 2 * k2[1])
            k4 = f(t + h, x + h * k3[0], v + h * k3[1])
            x = x + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            v = v + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
            t = t + h
        return np.stack([x, v], axis=1)
    return flow


def test_forced_orbit_of_a_damped_oscillator_is_the_closed_form_response():
    zeta, Om = 0.1, 1.7
    T = 2 * math.pi / Om
    o = bf.forced_orbit(_forced_oscillator_flow(zeta, Om), [0.0, 0.0], T, 0.0, tol=1e-10,
                        n_samples=64)
    assert o.converged and o.iterations <= 3          # linear: one Newton step, then exact
    amp = 1.0 / math.hypot(1 - Om ** 2, 2 * zeta * Om)
    assert 2 * abs(o.harmonics[1]) == pytest.approx(amp, rel=1e-6)   # the first harmonic
    assert o.amplitude == pytest.approx(amp, rel=2e-3)               # 64 phases sampled
    # no trivial multiplier: both are exp((-zeta +- i sqrt(1 - zeta^2)) T)
    mu = np.exp((-zeta + 1j * math.sqrt(1 - zeta ** 2)) * T)
    assert np.allclose(np.sort_complex(o.multipliers), np.sort_complex([mu, np.conj(mu)]),
                       atol=1e-6)
    br = bf.forced_branch(_forced_oscillator_flow(zeta, Om), o.u, [0.0, 1.0, 2.0],
                          lambda p: T, tol=1e-10, n_samples=16)
    assert len(br.orbits) == 3 and br.stop_reason == "p_values: done" and not br.events
