"""Tests of dfwopt.models.timoshenko: ROSS golden matrices, closed-form frequencies, gyroscopics,
the one assembler, the distributed (mud) matrix and the axial-load (geometric) stiffness
(Euler's and Engesser's buckling loads, frequencies under axial load).

DOF mapping to ROSS: ROSS 2.3.0's ``ShaftElement`` orders each node ``x, y, z, alpha, beta,
theta`` (alpha about x, beta about y, theta torsion), node 0 then node 1, with the same signs
(``beta = du_x/dz``, ``alpha = -du_y/dz``, gyroscopic term ``+Omega G q'``). That is exactly
:data:`dfwopt.models.timoshenko.DOF_NAMES`, so the mapping is the identity permutation with no sign
changes, and every entry agrees (no term differs by formulation for a uniform element: both
are Nelson's element with Cowper's shear coefficient; ROSS's taper terms vanish).
"""
import json
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

from dfwopt.models.timoshenko import (DOF_NAMES, ElementMatrices, assemble, distributed_matrix,
    element_matrices, geometric_stiffness, section_properties, shear_coefficient)

GOLDEN = Path(__file__).parent / "data" / "ross_shaft_element.json"
E, G_S, RHO = 207e9, 79.3e9, 7850.0
IN = 0.0254


def _dense(triplets):
    a = np.zeros((12, 12))
    for i, j, v in triplets:
        a[i, j] = v
    return a


def _golden():
    return json.loads(GOLDEN.read_text())


@pytest.mark.parametrize("case", [c["name"] for c in _golden()["cases"]])
def test_matches_ross_shaft_element(case):
    data = _golden()
    assert data["ross_version"] == "2.3.0"
    assert tuple(data["dof_order"]) == ("x", "y", "z", "alpha", "beta", "theta")
    assert DOF_NAMES == ("u_x", "u_y", "u_z", "theta_x", "theta_y", "theta_z")
    c = next(c for c in data["cases"] if c["name"] == case)
    m = data["material"]
    kappa = math.inf
    if c["shear_effects"]:
        kappa = shear_coefficient(c["outer_diameter_m"], c["inner_diameter_m"],
                                  m["poisson_ratio"])
        assert kappa == pytest.approx(c["kappa"], rel=1e-13)      # ROSS: Cowper too
    # default kappa (from nu = E/(2G) - 1) is the one ROSS used
    el = element_matrices(c["length_m"], c["outer_diameter_m"], c["inner_diameter_m"],
                          m["youngs_modulus_pa"], m["shear_modulus_pa"],
                          m["density_kg_per_m3"], None if c["shear_effects"] else kappa)
    for key, ours in (("M", el.mass), ("K", el.stiffness), ("G", el.gyroscopic)):
        ref = _dense(c[key])
        scale = np.abs(ref).max()
        nz = ref != 0
        # every non-zero entry to 1e-8 relative, and nothing where ROSS has zeros
        rel = np.abs(ours[nz] - ref[nz]) / np.abs(ref[nz])
        assert rel.max() < 1e-8, (key, rel.max())
        assert np.abs(ours[~nz]).max() <= 1e-14 * scale, key


def test_element_structure():
    el = element_matrices(0.8, 0.18, 0.076, E, G_S, RHO)
    assert isinstance(el, ElementMatrices)
    for a in (el.mass, el.stiffness, el.gyroscopic):
        assert a.shape == (12, 12) and a.dtype == np.float64
    np.testing.assert_array_equal(el.mass, el.mass.T)
    np.testing.assert_array_equal(el.stiffness, el.stiffness.T)
    np.testing.assert_array_equal(el.gyroscopic, -el.gyroscopic.T)
    assert np.linalg.eigvalsh(el.mass).min() > 0
    ev = np.linalg.eigvalsh(el.stiffness)
    assert np.sum(np.abs(ev) < 1e-9 * ev.max()) == 6              # six rigid-body modes
    A, I, J = section_properties(0.18, 0.076)
    # rigid translations carry the element mass, rigid spin its polar inertia
    for k in (0, 1, 2):
        e = np.zeros(12)
        e[[k, k + 6]] = 1.0
        assert e @ el.mass @ e == pytest.approx(RHO * A * 0.8, rel=1e-13)
        assert np.abs(el.stiffness @ e).max() < 1e-6
    e = np.zeros(12)
    e[[5, 11]] = 1.0
    assert e @ el.mass @ e == pytest.approx(RHO * J * 0.8, rel=1e-13)
    # rigid rotation about x: u_y = -theta z, theta_x = theta -> rho (A L^3/3 + I L)
    e = np.zeros(12)
    e[[3, 9]] = 1.0
    e[7] = -0.8
    assert e @ el.mass @ e == pytest.approx(RHO * (A * 0.8**3 / 3 + I * 0.8), rel=1e-12)
    assert np.abs(el.stiffness @ e).max() < 1e-12 * np.abs(el.stiffness).max()


def test_shear_coefficient_limits():
    assert shear_coefficient(1.0, 0.0, 0.3) == pytest.approx(6 * 1.3 / 8.8, rel=1e-15)
    # thin tube: 2 (1 + nu)/(4 + 3 nu)   (Cowper 1966)
    assert shear_coefficient(1.0, 0.99999, 0.3) == pytest.approx(2 * 1.3 / 4.9, rel=1e-8)
    # scale-free, decreasing with the bore
    assert shear_coefficient(7.08, 3.0, 0.3) == shear_coefficient(7.08 * IN, 3.0 * IN, 0.3)
    assert shear_coefficient(1, 0.8, 0.3) < shear_coefficient(1, 0.4, 0.3) < 0.8864


# --------------------------------------------------------------------------------------------
# closed-form frequencies of uniform beams
# --------------------------------------------------------------------------------------------

def _assemble(n, L, D, d, kappa=None, E_=E, G_=G_S):
    """n equal elements through the one assembler (element e from node e to node e + 1)."""
    el = element_matrices(L / n, D, d, E_, G_, RHO, kappa)
    return assemble(6 * (n + 1), [(e, e + 1) for e in range(n)],
                    [(el.mass, el.stiffness, el.gyroscopic)] * n)


def _freqs(M, K, keep, n_rigid=0, k=5):
    w2 = sla.eigh(K[np.ix_(keep, keep)], M[np.ix_(keep, keep)], eigvals_only=True)
    return np.sqrt(np.abs(w2[n_rigid:n_rigid + k]))


def _dofs(n, names, drop=()):
    idx = [6 * i + DOF_NAMES.index(nm) for i in range(n + 1) for nm in names]
    return sorted(set(idx) - set(drop))


@pytest.mark.parametrize("bc", ["free-free", "clamped-free"])
def test_axial_and_torsional_closed_form(bc):
    n, L, D, d = 100, 30.0, 0.18, 0.076        # linear bar elements: error ~ (k h)^2/24
    M, K, _ = _assemble(n, L, D, d)
    j = np.arange(1, 6)
    for name, c in (("u_z", math.sqrt(E / RHO)), ("theta_z", math.sqrt(G_S / RHO))):
        if bc == "free-free":
            f = _freqs(M, K, _dofs(n, [name]), n_rigid=1)
            exact = j * math.pi * c / L
        else:
            f = _freqs(M, K, _dofs(n, [name], drop=[DOF_NAMES.index(name)]))
            exact = (2 * j - 1) * math.pi * c / (2 * L)
        np.testing.assert_allclose(f, exact, rtol=5e-3)
        assert abs(f[0] / exact[0] - 1) < 1e-4


# Euler-Bernoulli beta_n L (Blevins, Formulas for natural frequency, Table 8-1)
BETA_L = {"free-free": [4.730040745, 7.853204624, 10.99560784, 14.13716549],
          "clamped-free": [1.875104069, 4.694091133, 7.854757438, 10.99554073]}


@pytest.mark.parametrize("bc", ["free-free", "clamped-free"])
def test_bending_euler_bernoulli_slender(bc):
    n, L, D, d = 60, 36.0, 0.18, 0.076        # L/D = 200: shear and rotary inertia < 0.1 %
    M, K, _ = _assemble(n, L, D, d)
    A, I, _ = section_properties(D, d)
    exact = np.array(BETA_L[bc]) ** 2 * math.sqrt(E * I / (RHO * A * L**4))
    keep = _dofs(n, ["u_x", "theta_y"], drop=[0, 4] if bc == "clamped-free" else [])
    f = _freqs(M, K, keep, n_rigid=2 if bc == "free-free" else 0, k=4)
    np.testing.assert_allclose(f, exact, rtol=5e-3)
    # the y-z plane (u_y, theta_x, rotations with the opposite sign) is the same
    keep_y = _dofs(n, ["u_y", "theta_x"], drop=[1, 3] if bc == "clamped-free" else [])
    fy = _freqs(M, K, keep_y, n_rigid=2 if bc == "free-free" else 0, k=4)
    np.testing.assert_allclose(fy, f, rtol=1e-7)


def _timoshenko_ss(k, A, I, kappa, rho=RHO, E_=E, G_=G_S):
    """Exact Timoshenko frequency of a simply supported beam with wavenumber k = n pi/L."""
    a = rho**2 * I / (kappa * G_)
    b = -(rho * A + rho * I * k**2 * (1.0 + E_ / (kappa * G_)))
    c = E_ * I * k**4
    return math.sqrt((-b - math.sqrt(b * b - 4 * a * c)) / (2 * a))


def test_bending_timoshenko_stubby_simply_supported():
    n, L, D, d = 40, 1.2, 0.18, 0.076         # L/D = 6.7: shear lowers mode 3 by ~30 %
    M, K, _ = _assemble(n, L, D, d)
    A, I, _ = section_properties(D, d)
    kappa = shear_coefficient(D, d, E / (2 * G_S) - 1)
    keep = _dofs(n, ["u_x", "theta_y"], drop=[0, 6 * n])
    f = _freqs(M, K, keep, k=3)
    exact = np.array([_timoshenko_ss(j * math.pi / L, A, I, kappa) for j in (1, 2, 3)])
    eb = np.array([(j * math.pi / L) ** 2 * math.sqrt(E * I / (RHO * A)) for j in (1, 2, 3)])
    assert exact[2] < 0.8 * eb[2]             # a real Timoshenko check, not a slender one
    np.testing.assert_allclose(f, exact, rtol=5e-3)
    assert abs(f[0] / exact[0] - 1) < 1e-4


def test_gyroscopic_whirl_of_spinning_rayleigh_shaft():
    """Simply supported Rayleigh shaft: ``E I k^4 = rho A w^2 + rho I k^2 w^2 -/+ rho I_p k^2
    Omega w``; forward whirl (orbit turning with the spin) is stiffened."""
    n, L, D, d = 30, 1.2, 0.18, 0.0
    M, K, G = _assemble(n, L, D, d, kappa=math.inf)
    A, I, J = section_properties(D, d)
    Omega = 3000.0                            # rad/s
    keep = _dofs(n, ["u_x", "u_y", "theta_x", "theta_y"], drop=[0, 1, 6 * n, 6 * n + 1])
    m_, k_, g_ = (a[np.ix_(keep, keep)] for a in (M, K, G))
    nq = len(keep)
    Z, Id = np.zeros((nq, nq)), np.eye(nq)
    lam, V = sla.eig(np.block([[Z, Id], [-k_, -Omega * g_]]), np.block([[Id, Z], [Z, m_]]))
    pos = lam.imag > 0
    lam, V = lam[pos], V[:nq, pos]
    order = np.argsort(lam.imag)
    lam, V = lam[order], V[:, order]
    assert np.abs(lam.real).max() < 1e-6 * np.abs(lam).max()       # conservative
    k = math.pi / L
    # roots of (rho A + rho I k^2) w^2 -/+ rho J k^2 Omega w - E I k^4 = 0
    a, b, c = RHO * A + RHO * I * k**2, RHO * J * k**2 * Omega, E * I * k**4
    w_f = (b + math.sqrt(b * b + 4 * a * c)) / (2 * a)
    w_b = (-b + math.sqrt(b * b + 4 * a * c)) / (2 * a)
    assert w_f / w_b > 1.05
    np.testing.assert_allclose(lam.imag[:2], [w_b, w_f], rtol=5e-4)
    ix, iy = keep.index(6 * (n // 2)), keep.index(6 * (n // 2) + 1)
    # forward: u_x + i u_y ~ e^{i w t}, so v_y = -i v_x; backward: v_y = +i v_x
    assert V[iy, 1] / V[ix, 1] == pytest.approx(-1j, abs=1e-6)
    assert V[iy, 0] / V[ix, 0] == pytest.approx(1j, abs=1e-6)


# --------------------------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("kwargs,key", [
    (dict(inner_diameter=0.2), "inner_diameter"),
    (dict(inner_diameter=0.18), "inner_diameter"),
    (dict(length=0.0), "length"),
    (dict(length=-1.0), "length"),
    (dict(outer_diameter=math.nan), "outer_diameter"),
    (dict(density=0.0), "density"),
    (dict(youngs_modulus=-1.0), "youngs_modulus"),
    (dict(shear_modulus=1e9), "shear_modulus"),       # nu = E/2G - 1 >> 0.5
    (dict(shear_coefficient=0.0), "shear_coefficient"),
])
def test_bad_input_names_the_key(kwargs, key):
    args = dict(length=1.0, outer_diameter=0.18, inner_diameter=0.076, youngs_modulus=E,
                shear_modulus=G_S, density=RHO)
    args.update(kwargs)
    with pytest.raises(ValueError, match=f"^{key}:"):
        element_matrices(**args)


def test_shear_coefficient_bad_poisson():
    with pytest.raises(ValueError, match="^poisson_ratio:"):
        shear_coefficient(0.18, 0.076, 0.7)


# --------------------------------------------------------------------------------------------
# the one assembler and the distributed matrix
# --------------------------------------------------------------------------------------------

def test_assemble_places_each_element_by_its_connectivity():
    """Element node 1 -> the first node of its connectivity row: an element run downwards
    ((e + 1, e), the drillstring's orientation) is the mirror image of the same elements run
    upwards, and both have the same frequencies; extra DOFs past the nodes stay zero."""
    n, L, D, d = 6, 3.0, 0.18, 0.076
    el = element_matrices(L / n, D, d, E, G_S, RHO)
    mats = [(el.mass, el.stiffness)] * n
    M_up, K_up = assemble(6 * (n + 1), [(e, e + 1) for e in range(n)], mats)
    M_dn, K_dn = assemble(6 * (n + 1) + 2, [(e + 1, e) for e in range(n)], mats)
    assert np.all(M_dn[-2:] == 0) and np.all(K_dn[:, -2:] == 0)
    M_dn, K_dn = M_dn[:-2, :-2], K_dn[:-2, :-2]
    # node i of one is node n - i of the other: same diagonal blocks in reverse node order
    for i in range(n + 1):
        j = n - i
        np.testing.assert_array_equal(M_up[6 * i:6 * i + 6, 6 * i:6 * i + 6],
                                      M_dn[6 * j:6 * j + 6, 6 * j:6 * j + 6])
    free = _dofs(n, ["u_x", "theta_y"])
    np.testing.assert_allclose(_freqs(M_up, K_up, free, n_rigid=2),
                               _freqs(M_dn, K_dn, free, n_rigid=2), rtol=1e-10)
    # a node shared by two elements sums both: the axial mass there is rho A h (2/6 + 2/6)
    A, _, _ = section_properties(D, d)
    uz = 6 * 3 + DOF_NAMES.index("u_z")
    assert M_up[uz, uz] == pytest.approx(RHO * A * L / n * 4 / 6, rel=1e-14)
    with pytest.raises(ValueError, match="^n_dof"):
        assemble(6 * n, [(e, e + 1) for e in range(n)], mats)
    with pytest.raises(ValueError, match="^matrices"):
        assemble(6 * (n + 1), [(0, 1)], mats)


def test_distributed_matrix_integrates_rigid_motions_exactly():
    """A coefficient c per unit length: a unit translation sees c L in every direction, a unit
    rotation about the element's centre sees c L^3 / 12 laterally (exact: the shape functions
    hold rigid motion exactly); zero coefficients leave their blocks zero."""
    L, c = 2.5, 7.0
    D = distributed_matrix(L, axial=c, torsional=2 * c, lateral=3 * c)
    np.testing.assert_allclose(D, D.T, atol=0)
    for name, cc in (("u_z", c), ("theta_z", 2 * c), ("u_x", 3 * c), ("u_y", 3 * c)):
        q = np.zeros(12)
        q[[DOF_NAMES.index(name), 6 + DOF_NAMES.index(name)]] = 1.0
        assert q @ D @ q == pytest.approx(cc * L, rel=1e-14)
    # rotation about y through the centre: u_x = (z - L/2), theta_y = 1 (beta = +theta_y)
    q = np.zeros(12)
    q[[0, 4, 6, 10]] = [-L / 2, 1.0, L / 2, 1.0]
    assert q @ D @ q == pytest.approx(3 * c * L**3 / 12, rel=1e-13)
    # about x: u_y = -(z - L/2), theta_x = 1 (beta = -theta_x in the y-z plane)
    q = np.zeros(12)
    q[[1, 3, 7, 9]] = [L / 2, 1.0, -L / 2, 1.0]
    assert q @ D @ q == pytest.approx(3 * c * L**3 / 12, rel=1e-13)
    only = distributed_matrix(L, torsional=c)
    t = [DOF_NAMES.index("theta_z"), 6 + DOF_NAMES.index("theta_z")]
    assert np.count_nonzero(only) == 4 and np.all(only[np.ix_(t, t)] > 0)
    with pytest.raises(ValueError, match="^lateral"):
        distributed_matrix(L, lateral=-1.0)


# --------------------------------------------------------------------------------------------
# axial-load (geometric, P-delta) stiffness
# --------------------------------------------------------------------------------------------

def _shape_derivatives(xi, L, p):
    """d/dz of the interdependent Timoshenko translation shape functions (Friswell et al.
    2010, eq 5.104: the same functions give the element's translational mass)."""
    return np.array([(-6 * xi + 6 * xi**2 - p) / L, 1 - 4 * xi + 3 * xi**2 + p * (1 - 2 * xi) / 2,
                     (6 * xi - 6 * xi**2 + p) / L, -2 * xi + 3 * xi**2 + p * (-1 + 2 * xi) / 2]
                    ) / (1 + p)


def test_geometric_stiffness_closed_form_and_structure():
    L, D, d = 2.0, 0.18, 0.076
    # Phi = 0: the classical N/(30 L) [[36, 3L, -36, 3L], [3L, 4L^2, -3L, -L^2], ...]
    kg = geometric_stiffness(L, D, d, E, G_S, 1.0, math.inf)
    xz = np.ix_([0, 4, 6, 10], [0, 4, 6, 10])
    ref = np.array([[36, 3 * L, -36, 3 * L], [3 * L, 4 * L**2, -3 * L, -L**2],
                    [-36, -3 * L, 36, -3 * L], [3 * L, -L**2, -3 * L, 4 * L**2]]) / (30 * L)
    np.testing.assert_allclose(kg[xz], ref, rtol=1e-14, atol=1e-16)
    # with shear: N integral of N_w'^T N_w' (Gauss, exact for the quartic integrand)
    A, I, _ = section_properties(D, d)
    kappa = shear_coefficient(D, d, E / (2 * G_S) - 1)
    p = 12 * E * I / (kappa * G_S * A * L * L)
    x, w = np.polynomial.legendre.leggauss(6)
    dN = [_shape_derivatives(0.5 * (xi + 1), L, p) for xi in x]
    exact = sum(0.5 * wi * L * np.outer(n, n) for wi, n in zip(w, dN))
    kg = geometric_stiffness(L, D, d, E, G_S, 3.5e4)
    np.testing.assert_allclose(kg[xz], 3.5e4 * exact, rtol=1e-12)
    # the y-z plane is the same with the rotations negated; nothing axially or torsionally
    S = np.diag([1.0, -1.0, 1.0, -1.0])
    yz = np.ix_([1, 3, 7, 9], [1, 3, 7, 9])
    np.testing.assert_allclose(kg[yz], S @ kg[xz] @ S, rtol=1e-15)
    assert np.abs(kg[[2, 5, 8, 11]]).max() == 0 and np.abs(kg[:, [2, 5, 8, 11]]).max() == 0
    np.testing.assert_array_equal(kg, kg.T)
    # linear in N; rigid translations unstrained, a rigid rotation about node 1 is not: the
    # end shear of the P-delta moment N theta
    np.testing.assert_allclose(geometric_stiffness(L, D, d, E, G_S, -2.0), -2.0 * kg / 3.5e4,
                               rtol=1e-15)
    t = np.zeros(12)
    t[[0, 6]] = 1.0
    assert np.abs(kg @ t).max() < 1e-9
    r = np.zeros(12)
    r[[4, 10]], r[6] = 1.0, L                               # theta_y = 1, u_x = z
    f = geometric_stiffness(L, D, d, E, G_S, 1.0) @ r
    assert f[6] == pytest.approx(1.0, rel=1e-12) and f[0] == pytest.approx(-1.0, rel=1e-12)
    with pytest.raises(ValueError, match="^axial_force"):
        geometric_stiffness(L, D, d, E, G_S, math.nan)


def _column(n, L, D, d, kappa=None):
    """A column of n elements (the x-z plane), pinned-pinned: (K, K_g per N of tension, M)."""
    M, K, _ = _assemble(n, L, D, d, kappa)
    kg = geometric_stiffness(L / n, D, d, E, G_S, 1.0, kappa)
    (Kg,) = assemble(6 * (n + 1), [(e, e + 1) for e in range(n)], [(kg,)] * n)
    keep = _dofs(n, ["u_x", "theta_y"], drop=[0, 6 * n])
    sub = np.ix_(keep, keep)
    return K[sub], Kg[sub], M[sub]


@pytest.mark.parametrize("kappa, L", [(math.inf, 12.0), (None, 12.0), (None, 0.8)])
def test_pinned_pinned_buckling_load(kappa, L):
    """Euler's P_E = pi^2 E I / L^2 (no shear) and Engesser's P_E / (1 + P_E/(kappa G A)) with
    shear (a stubby column: 13 % below Euler), within 0.5 % on 16 elements."""
    D, d = 0.18, 0.076
    K, Kg, _ = _column(16, L, D, d, kappa)
    P = 1.0 / sla.eigh(Kg, K, eigvals_only=True)[-1]    # K - P Kg singular: compression P
    A, I, _ = section_properties(D, d)
    PE = math.pi**2 * E * I / L**2
    k = math.inf if kappa is not None else shear_coefficient(D, d, E / (2 * G_S) - 1)
    exact = PE / (1 + PE / (k * G_S * A))
    assert P == pytest.approx(exact, rel=5e-3)
    if L < 2:
        assert exact < 0.9 * PE                          # a real shear check
    assert P > exact * (1 - 1e-9)                        # consistent elements: from above


@pytest.mark.parametrize("load", [0.25, 0.5, 0.75])
def test_frequency_under_axial_load(load):
    """The first bending frequency of a pinned-pinned Rayleigh beam under compression P:
    f^2 = f0^2 (1 - P/P_cr) (the mode is the same sine; rotary inertia cancels), within 0.5 %,
    and tension raises it by the same law."""
    n, L, D, d = 24, 12.0, 0.18, 0.076
    K, Kg, M = _column(n, L, D, d, math.inf)
    A, I, _ = section_properties(D, d)
    Pcr = math.pi**2 * E * I / L**2
    f0 = sla.eigh(K, M, eigvals_only=True)[0]
    for sign in (-1.0, 1.0):                              # compression, tension
        f = sla.eigh(K + sign * load * Pcr * Kg, M, eigvals_only=True)[0]
        assert f / f0 == pytest.approx(1 + sign * load, rel=5e-3)
