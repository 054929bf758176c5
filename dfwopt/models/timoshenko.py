"""The 2-node, 12-DOF Timoshenko shaft element (one implementation for every beam in dfwopt).

Used by the finite-element BHA/drillstring (:mod:`dfwopt.models.fem.assembly`) and by the flexible
flywheel rotor (:mod:`dfwopt.models.rotor.flexible`), which both assemble their elements through
:func:`assemble` (one assembler). Uniform hollow circular section, linear-elastic isotropic
material.

Degrees of freedom
------------------
Per node ``[u_x, u_y, u_z, theta_x, theta_y, theta_z]`` (:data:`DOF_NAMES`): two lateral
translations, the axial translation along the element axis z, two bending rotations (right-hand
rule about x and y) and the torsion angle about z; node 1 (z = 0) then node 2 (z = L), so the
element vector is ``q = [node-1 six, node-2 six]`` (12 DOF). Units: m and rad.

With these signs a small rotation about y tilts the axis towards +x and one about x towards -y:
``theta_y = du_x/dz`` and ``theta_x = -du_y/dz`` for a slender (Euler-Bernoulli) beam. The x-z
plane ``(u_x, theta_y)`` therefore has the textbook beam signs, and the y-z plane
``(u_y, theta_x)`` is the same plane with the rotations negated, ``S = diag(1, -1, 1, -1)``.

Equations of motion (the rotor-dynamic convention of Friswell et al. 2010, eq 5.93)
------------------------------------------------------------------------------------
``M q'' + (C + Omega G) q' + K q = f`` with ``Omega`` the spin speed about +z [rad/s]; ``G``
is the gyroscopic matrix per unit spin speed [kg m^2], skew-symmetric. (Damping C is not an
element property; the assemblies add it.)

Element matrices (Nelson 1980; Friswell, Penny, Garvey & Lees 2010, sec 5.4.5, eqs 5.102-5.108)
-----------------------------------------------------------------------------------------------
In the canonical plane ``[w_1, beta_1, w_2, beta_2]`` (beta = rotation, dw/dz for a slender
beam), with ``Phi = 12 E I / (kappa G A L^2)`` the shear-deformation parameter (Friswell eq
5.102), the interdependent (Timoshenko) cubic/quadratic shape functions give

* stiffness ``E I / ((1 + Phi) L^3) [[12, 6L, -12, 6L], [6L, (4+Phi)L^2, -6L, (2-Phi)L^2], ...]``
  (bending plus shear, exact for a uniform beam under end loads);
* translational mass ``rho A L / (1 + Phi)^2 [m_1 .. m_6]`` (consistent mass, eq 5.106);
* rotary inertia ``rho I / (L (1 + Phi)^2) [r_1 .. r_4]`` (eq 5.107);
* gyroscopic ``rho I_p`` times the rotary-inertia shape integral, coupling the two planes (eq
  5.108): ``G[c, a] = -rho I_p S R``, ``G[a, c] = rho I_p R S`` with ``R`` the rotary shape
  integral, a = x-z plane DOFs, c = y-z plane DOFs. For a disc this reduces to
  ``I_d theta_x'' + Omega I_p theta_y' = M_x``, ``I_d theta_y'' - Omega I_p theta_x' = M_y``
  (the angular momentum of a spinning body whose axis is tilted by theta_x, theta_y).

Axially the bar element (linear shape functions: ``E A / L [[1, -1], [-1, 1]]``, consistent
mass ``rho A L / 6 [[2, 1], [1, 2]]``); torsionally the shaft element (``G J / L``,
``rho J L / 6 [[2, 1], [1, 2]]``), J = I_p the polar second moment. Axial, torsional and the two
bending planes are uncoupled in M and K (uniform straight beam, no prestress); G couples only
the planes. ``Phi = 0`` (``shear_coefficient=math.inf``) gives the Euler-Bernoulli element with
rotary inertia (Rayleigh beam).

Axial-load (geometric, P-delta) stiffness (:func:`geometric_stiffness`)
-----------------------------------------------------------------------
A static axial force N (tension > 0) adds ``N K_g`` to the bending stiffness of both planes:
the consistent geometric stiffness ``K_g = integral N_w'^T N_w' dz`` of the element's own
interdependent (Timoshenko) translation shape functions (the work of N on the slope of the
centreline; Przemieniecki 1968, *Theory of Matrix Structural Analysis*, ch. 15, the formula the
seed's sec 3.3 cites through Khulief et al.)::

    N / ((1 + Phi)^2 L) [[ a,     L/10,  -a,    L/10 ],
                         [ L/10,  b L^2, -L/10, -c L^2],
                         [ -a,   -L/10,   a,   -L/10 ],
                         [ L/10, -c L^2, -L/10,  b L^2]]

with ``a = 6/5 + 2 Phi + Phi^2``, ``b = 2/15 + Phi/6 + Phi^2/12``, ``c = 1/30 + Phi/6 +
Phi^2/12``; ``Phi = 0`` is the classical ``N/(30 L) [[36, 3L, -36, 3L], ...]``. Rigid
translations leave it unstrained, a rigid rotation does not (the P-delta moment). Its buckling
load is Engesser's ``P_E / (1 + P_E / (kappa G A))`` in the limit of a fine mesh. Only the
bending planes get it: the torsional (Wagner) term ``N I_p / (A L)`` is of order
``N / (G A)`` (< 1e-4 of the torsional stiffness for a drill collar) and is left out, so
the axial and torsional blocks stay those of the unloaded element.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["DOF_NAMES", "ElementMatrices", "shear_coefficient", "element_matrices",
           "geometric_stiffness", "section_properties", "distributed_matrix", "assemble"]

#: Names of the six DOFs of a node, in their order.
DOF_NAMES = ("u_x", "u_y", "u_z", "theta_x", "theta_y", "theta_z")

# positions of each bending plane's [w1, beta1, w2, beta2] in the 12-DOF element vector
_XZ = np.array([0, 4, 6, 10])        # u_x1, theta_y1, u_x2, theta_y2   (beta = +theta_y)
_YZ = np.array([1, 3, 7, 9])         # u_y1, theta_x1, u_y2, theta_x2   (beta = -theta_x)
_AX = np.array([2, 8])
_TO = np.array([5, 11])
_S = np.diag([1.0, -1.0, 1.0, -1.0])


def _real(x, name: str, *, positive: bool = True, allow_zero: bool = False) -> float:
    try:
        x = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: must be a real number, got {x!r}") from None
    if math.isnan(x) or (positive and (x < 0 if allow_zero else x <= 0)):
        raise ValueError(f"{name}: must be {'>= 0' if allow_zero else '> 0'}, got {x!r}")
    return x


def _diameters(outer_diameter, inner_diameter):
    D = _real(outer_diameter, "outer_diameter")
    d = _real(inner_diameter, "inner_diameter", allow_zero=True)
    if not math.isfinite(D):
        raise ValueError(f"outer_diameter: must be finite, got {D!r}")
    if not d < D:
        raise ValueError(f"inner_diameter: must be < outer_diameter ({D:g} m), got {d:g} m")
    return D, d


def shear_coefficient(outer_diameter, inner_diameter, poisson_ratio) -> float:
    """Timoshenko shear coefficient of a hollow circular section (Cowper 1966, Table 1).

    ``kappa = 6 (1 + nu) (1 + m^2)^2 / ((7 + 6 nu) (1 + m^2)^2 + (20 + 12 nu) m^2)`` with
    ``m = d/D``; the solid section gives ``6 (1 + nu)/(7 + 6 nu)`` (0.886 for steel), a thin tube
    tends to ``2 (1 + nu)/(4 + 3 nu)`` (0.53). This is also the formula ROSS uses.

    Parameters
    ----------
    outer_diameter, inner_diameter : float
        D > d >= 0 [m].
    poisson_ratio : float
        nu, in (-1, 0.5].

    Returns
    -------
    float
        kappa [-].
    """
    D, d = _diameters(outer_diameter, inner_diameter)
    nu = _real(poisson_ratio, "poisson_ratio", positive=False)
    if not -1.0 < nu <= 0.5:
        raise ValueError(f"poisson_ratio: must be in (-1, 0.5], got {nu!r}")
    return _cowper(D, d, nu)


def _cowper(D, d, nu):
    m2 = (d / D) ** 2
    a = (1.0 + m2) ** 2
    return 6.0 * (1.0 + nu) * a / ((7.0 + 6.0 * nu) * a + (20.0 + 12.0 * nu) * m2)


def section_properties(outer_diameter, inner_diameter):
    """Area A [m^2], diametral second moment I [m^4] and polar second moment J = 2 I [m^4]."""
    D, d = _diameters(outer_diameter, inner_diameter)
    A = math.pi / 4.0 * (D * D - d * d)
    I = math.pi / 64.0 * (D**4 - d**4)
    return A, I, 2.0 * I


@dataclass(frozen=True, eq=False)
class ElementMatrices:
    """Element matrices in the 12-DOF order of the module docstring.

    Attributes
    ----------
    mass : (12, 12) ndarray
        Consistent mass with rotary inertia [kg, kg m, kg m^2].
    stiffness : (12, 12) ndarray
        Bar + shaft + Timoshenko bending stiffness [N/m, N, N m].
    gyroscopic : (12, 12) ndarray
        Gyroscopic matrix per unit spin speed [kg m^2] (skew-symmetric); the term is
        ``Omega G q'``.
    """

    mass: np.ndarray
    stiffness: np.ndarray
    gyroscopic: np.ndarray


def _plane_matrices(L, EI, rhoA, rhoI, phi):
    """Canonical-plane stiffness, translational mass and rotary shape integral R (no rho I).

    Friswell et al. (2010) eqs 5.103-5.107; ``R`` is such that the rotary inertia is rho I R.
    """
    p = phi
    k = EI / ((1.0 + p) * L**3)
    K = k * np.array([[12.0, 6 * L, -12.0, 6 * L],
                      [6 * L, (4 + p) * L**2, -6 * L, (2 - p) * L**2],
                      [-12.0, -6 * L, 12.0, -6 * L],
                      [6 * L, (2 - p) * L**2, -6 * L, (4 + p) * L**2]])
    m1 = 13 / 35 + 7 / 10 * p + p * p / 3
    m2 = (11 / 210 + 11 / 120 * p + p * p / 24) * L
    m3 = 9 / 70 + 3 / 10 * p + p * p / 6
    m4 = -(13 / 420 + 3 / 40 * p + p * p / 24) * L
    m5 = (1 / 105 + p / 60 + p * p / 120) * L**2
    m6 = -(1 / 140 + p / 60 + p * p / 120) * L**2
    Mt = rhoA * L / (1.0 + p) ** 2 * np.array([[m1, m2, m3, m4],
                                              [m2, m5, -m4, m6],
                                              [m3, -m4, m1, -m2],
                                              [m4, m6, -m2, m5]])
    r1 = 6 / 5
    r2 = (1 / 10 - p / 2) * L
    r3 = (2 / 15 + p / 6 + p * p / 3) * L**2
    r4 = (-1 / 30 - p / 6 + p * p / 6) * L**2
    R = 1.0 / (L * (1.0 + p) ** 2) * np.array([[r1, r2, -r1, r2],
                                               [r2, r3, -r2, r4],
                                               [-r1, -r2, r1, -r2],
                                               [r2, r4, -r2, r3]])
    return K, Mt, R


def _shear_parameter(length, outer_diameter, inner_diameter, youngs_modulus, shear_modulus,
                     shear_coefficient):
    """Checked ``(L, D, d, E, G, Phi)`` of an element: Phi = 12 E I / (kappa G A L^2) (Friswell
    et al. 2010 eq 5.102), kappa Cowper's from ``nu = E/(2G) - 1`` unless given (``math.inf``:
    Phi = 0)."""
    L = _real(length, "length")
    if not math.isfinite(L):
        raise ValueError(f"length: must be finite, got {L!r}")
    D, d = _diameters(outer_diameter, inner_diameter)
    E = _real(youngs_modulus, "youngs_modulus")
    Gs = _real(shear_modulus, "shear_modulus")
    if shear_coefficient is None:
        nu = E / (2.0 * Gs) - 1.0
        if not -1.0 < nu <= 0.5:
            raise ValueError(f"shear_modulus: E/(2G) - 1 = {nu:.4g} is not a Poisson ratio in "
                             "(-1, 0.5]; give shear_coefficient explicitly")
        kappa = _cowper(D, d, nu)
    else:
        kappa = _real(shear_coefficient, "shear_coefficient")
    A, I, _ = section_properties(D, d)
    phi = 0.0 if math.isinf(kappa) or math.isinf(Gs) else 12.0 * E * I / (kappa * Gs * A * L * L)
    return L, D, d, E, Gs, phi


def element_matrices(length, outer_diameter, inner_diameter, youngs_modulus, shear_modulus,
                     density, shear_coefficient=None) -> ElementMatrices:
    """Mass, stiffness and gyroscopic matrices of one uniform Timoshenko shaft element.

    Parameters
    ----------
    length : float
        Element length L [m] > 0.
    outer_diameter, inner_diameter : float
        D > d >= 0 [m].
    youngs_modulus, shear_modulus : float
        E, G [Pa] > 0 (an isotropic material has nu = E/(2G) - 1).
    density : float
        rho [kg/m^3] > 0.
    shear_coefficient : float, optional
        kappa; default Cowper's hollow-circle value (:func:`shear_coefficient`) with
        ``nu = E/(2G) - 1``. ``math.inf`` removes shear deformation (Phi = 0, Rayleigh beam).

    Returns
    -------
    ElementMatrices
        (12, 12) arrays in the DOF order of :data:`DOF_NAMES`, node 1 then node 2.
    """
    L, D, d, E, Gs, phi = _shear_parameter(length, outer_diameter, inner_diameter,
                                           youngs_modulus, shear_modulus, shear_coefficient)
    rho = _real(density, "density")
    A, I, J = section_properties(D, d)
    Kb, Mt, R = _plane_matrices(L, E * I, rho * A, rho * I, phi)

    M = np.zeros((12, 12))
    K = np.zeros((12, 12))
    G = np.zeros((12, 12))
    Mb = Mt + rho * I * R
    for idx, S in ((_XZ, np.eye(4)), (_YZ, _S)):
        M[np.ix_(idx, idx)] = S @ Mb @ S
        K[np.ix_(idx, idx)] = S @ Kb @ S
    bar = np.array([[1.0, -1.0], [-1.0, 1.0]])
    cons = np.array([[2.0, 1.0], [1.0, 2.0]]) / 6.0
    K[np.ix_(_AX, _AX)] = E * A / L * bar
    M[np.ix_(_AX, _AX)] = rho * A * L * cons
    K[np.ix_(_TO, _TO)] = Gs * J / L * bar
    M[np.ix_(_TO, _TO)] = rho * J * L * cons
    # gyroscopic coupling of the planes: theta_x = -N_beta S c, theta_y = N_beta a
    G[np.ix_(_YZ, _XZ)] = -rho * J * (_S @ R)
    G[np.ix_(_XZ, _YZ)] = rho * J * (R @ _S)
    return ElementMatrices(mass=M, stiffness=K, gyroscopic=G)


def geometric_stiffness(length, outer_diameter, inner_diameter, youngs_modulus, shear_modulus,
                        axial_force=1.0, shear_coefficient=None) -> np.ndarray:
    """Axial-load (geometric, P-delta) stiffness of one element under a constant axial force.

    The consistent geometric stiffness of the element's interdependent Timoshenko shape
    functions, ``N integral N_w'^T N_w' dz`` in each bending plane (module docstring:
    Przemieniecki 1968, ch. 15, with shear; seed sec 3.3), zero in the axial and torsional
    blocks. Added to :attr:`ElementMatrices.stiffness` it gives the stiffness of the loaded
    element: tension (N > 0) stiffens it, compression (N < 0) softens it; ``K + N K_g`` is
    singular at the buckling load.

    Parameters
    ----------
    length : float
        Element length L [m] > 0.
    outer_diameter, inner_diameter : float
        D > d >= 0 [m].
    youngs_modulus, shear_modulus : float
        E, G [Pa] > 0 (only for the shear parameter Phi).
    axial_force : float
        Static axial force N [N], tension positive (default 1: the matrix per newton).
    shear_coefficient : float, optional
        kappa, as in :func:`element_matrices` (``math.inf``: Phi = 0, the Euler-Bernoulli
        ``N/(30 L) [[36, 3L, -36, 3L], ...]``).

    Returns
    -------
    (12, 12) ndarray
        Symmetric, in the DOF order of :data:`DOF_NAMES` [N/m, N, N m].
    """
    L, _, _, _, _, p = _shear_parameter(length, outer_diameter, inner_diameter, youngs_modulus,
                                        shear_modulus, shear_coefficient)
    N = _real(axial_force, "axial_force", positive=False)
    if not math.isfinite(N):
        raise ValueError(f"axial_force: must be finite, got {N!r}")
    a = 6.0 / 5.0 + 2.0 * p + p * p
    b = (2.0 / 15.0 + p / 6.0 + p * p / 12.0) * L * L
    c = -(1.0 / 30.0 + p / 6.0 + p * p / 12.0) * L * L
    h = L / 10.0
    Kg = N / ((1.0 + p) ** 2 * L) * np.array([[a, h, -a, h],
                                              [h, b, -h, c],
                                              [-a, -h, a, -h],
                                              [h, c, -h, b]])
    out = np.zeros((12, 12))
    for idx, S in ((_XZ, np.eye(4)), (_YZ, _S)):
        out[np.ix_(idx, idx)] = S @ Kg @ S
    return out


def distributed_matrix(length, axial=0.0, torsional=0.0, lateral=0.0) -> np.ndarray:
    """Consistent (12, 12) element matrix of a coefficient distributed uniformly along it.

    A viscous damper per unit length (mud damping: ``axial`` [N s/m^2], ``torsional``
    [N m s/(rad m)], ``lateral`` [N s/m^2] in each of x and y) is distributed with the element's
    own shape functions, as its mass is: linear axially and torsionally,
    ``c L/6 [[2, 1], [1, 2]]``; cubic (Hermite, Phi = 0: the translational-mass shape integral
    of Friswell et al. 2010 eq 5.106, without rotary terms) laterally in both planes. Same DOF
    order as :func:`element_matrices`.

    Parameters
    ----------
    length : float
        Element length L [m] > 0.
    axial, torsional, lateral : float
        Coefficients per unit length (>= 0; 0 leaves that block zero).

    Returns
    -------
    (12, 12) ndarray
    """
    L = _real(length, "length")
    out = np.zeros((12, 12))
    bar = np.array([[2.0, 1.0], [1.0, 2.0]]) * L / 6.0
    for idx, c, name in ((_AX, axial, "axial"), (_TO, torsional, "torsional")):
        c = _real(c, name, allow_zero=True)
        if c > 0:
            out[np.ix_(idx, idx)] = c * bar
    c = _real(lateral, "lateral", allow_zero=True)
    if c > 0:
        _, Mt, _ = _plane_matrices(L, 1.0, c, 0.0, 0.0)
        for idx, S in ((_XZ, np.eye(4)), (_YZ, _S)):
            out[np.ix_(idx, idx)] = S @ Mt @ S
    return out


def assemble(n_dof: int, connectivity, matrices):
    """Global matrices from element matrices: the one assembler of Timoshenko elements.

    Element ``e`` joins global nodes ``connectivity[e] = (first, second)``: its node-1 DOFs
    (the first six of the 12-DOF element vector, :data:`DOF_NAMES` order) land on the six DOFs
    ``6 first ...`` of the global vector and its node-2 DOFs on ``6 second ...``; the element's
    z axis runs from its node 1 to its node 2, so the caller chooses the orientation (the rotor:
    upwards, ``(e, e + 1)``; the drillstring, whose z points downhole: ``(e + 1, e)``). Global
    DOFs past the last node's (``n_dof > 6 n_nodes``: a proof mass's own DOFs) stay zero.

    Parameters
    ----------
    n_dof : int
        Size of the global matrices (>= 6 x the largest node index + 6).
    connectivity : (n_el, 2) array_like of int
        Global node of each element's node 1 and node 2.
    matrices : sequence of tuples of (12, 12) ndarray
        Per element, the matrices to assemble (e.g. ``(em.mass, em.stiffness,
        em.gyroscopic)`` of an :class:`ElementMatrices`); every element gives the same number.

    Returns
    -------
    tuple of (n_dof, n_dof) ndarray
        One global matrix per position of the per-element tuples.
    """
    conn = np.asarray(connectivity, dtype=np.intp).reshape(-1, 2)
    mats = list(matrices)
    if len(mats) != conn.shape[0]:
        raise ValueError(f"matrices: {len(mats)} elements for {conn.shape[0]} connectivity rows")
    n_dof = int(n_dof)
    if conn.size and 6 * int(conn.max()) + 6 > n_dof:
        raise ValueError(f"n_dof: {n_dof} is too small for node {int(conn.max())}")
    k = len(mats[0]) if mats else 0
    out = tuple(np.zeros((n_dof, n_dof)) for _ in range(k))
    six = np.arange(6)
    for (a, b), em in zip(conn, mats):
        idx = np.r_[6 * a + six, 6 * b + six]
        ix = np.ix_(idx, idx)
        for glob, loc in zip(out, em):
            glob[ix] += loc
    return out
