"""Tests of dfwopt.models.fem.assembly (assembly, reduction) and dfwopt.models.fem.linear (delay
model, the bit's delay gain, charts)."""
import math
import warnings
from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg as sla

from dfwopt.numerics import dde
from dfwopt.core.errors import ProblemError
from dfwopt.core.schema import build
from dfwopt.models.fem.assembly import (IN, AXIAL, LATERAL, TORSIONAL, Attachment, AxialLoad,
    Damping, FEMSpec, PointMass, ReducedModel, Section, Stabiliser, assemble, default_cutoff_hz,
    drill_pipe_length, first_flexible_hz, lumped_equivalent_section, seed_bha_spec,
    seed_drillstring_spec)
from dfwopt.models.fem.linear import (bit_reduction, bit_transfer, onset_speed, pdc_model,
    stability_chart)
from dfwopt.models.lumped.linear import onset_speed_rpm
from dfwopt.models.lumped.linear import pdc_model as lumped_pdc_model
from dfwopt.models.lumped.params import BHA, PPMD
from dfwopt.models.bits import PDCBit
from dfwopt.core.units import rpm_to_rad_s
from dfwopt.models.timoshenko import section_properties

BIT = PDCBit()
#: the unloaded string (no geometric stiffness): for the closed forms of an unloaded beam
UNLOADED = AxialLoad(geometric_stiffness=False)


def _rpm(w):
    return w * 30.0 / math.pi


# --------------------------------------------------------------------------------------------
# geometry and assembly
# --------------------------------------------------------------------------------------------

def test_lumped_equivalent_geometry():
    sec = lumped_equivalent_section()
    assert sec.outer_diameter / IN == pytest.approx(7.0816, abs=1e-3)      # "7.1 in"
    assert sec.length == pytest.approx(531.53, abs=0.05)                    # "about 530 m"
    m = assemble(seed_bha_spec(16))
    assert m.total_mass == pytest.approx(87_000.0, rel=1e-12)
    assert m.polar_inertia == pytest.approx(415.0, rel=1e-12)
    # G J / L of 5 x 4.276 in drill pipe equals the lumped K_T = 600 N m/rad at 1,570 m
    L = drill_pipe_length()
    assert L == pytest.approx(1570.0, abs=2.0)
    _, _, J = section_properties(5 * IN, 4.276 * IN)
    assert 79.3e9 * J / L == pytest.approx(600.0, rel=1e-12)
    ds = assemble(seed_drillstring_spec(16, 24))
    assert ds.node_depths[-1] == pytest.approx(sec.length + L, rel=1e-12)
    A, _, _ = section_properties(5 * IN, 4.276 * IN)
    assert ds.total_mass == pytest.approx(87_000 + 7850 * A * L, rel=1e-12)


def test_dof_conventions_and_boundaries():
    m = assemble(seed_bha_spec(8))
    assert m.n_nodes == 9 and m.node_depths[0] == 0.0 and m.top_node == 8
    assert np.all(np.diff(m.node_depths) > 0)
    # bit and top pinned laterally (eliminated), bit free axially/torsionally
    assert m.lateral_dofs[0].tolist() == [-1, -1] and m.lateral_dofs[8].tolist() == [-1, -1]
    assert np.all(m.lateral_dofs[1:8] >= 0)
    assert m.bit_axial == m.dof(0, "u_z") and m.bit_torsional == m.dof(0, "theta_z")
    assert m.dof_labels[m.dof(3, "theta_y")] == "node3.theta_y"
    assert m.n_dof == 9 * 6 - 4
    with pytest.raises(ValueError, match="^node: DOF u_x of node 0 is constrained"):
        m.dof(0, "u_x")
    with pytest.raises(ValueError, match="^name:"):
        m.dof(1, "w")
    assert m.dof_direction[m.bit_axial] == AXIAL
    assert m.dof_direction[m.bit_torsional] == TORSIONAL
    assert m.dof_direction[m.dof(4, "theta_x")] == LATERAL
    for a in (m.M, m.K, m.C, m.G):
        assert a.dtype == np.float64 and a.flags.c_contiguous
    np.testing.assert_allclose(m.M, m.M.T, atol=0)
    np.testing.assert_allclose(m.G, -m.G.T, atol=0)
    # the hook free: exactly one rigid mode, the axial translation
    assert m.n_rigid == 1
    r = m.rigid_modes[:, 0]
    assert np.abs(r[m.dof_direction != AXIAL]).max() == 0
    assert r @ m.M @ r == pytest.approx(1.0, rel=1e-12)
    # the drill pipe's top drive clamps the top torsionally; a hook spring removes the rigid mode
    ds = assemble(seed_drillstring_spec(8, 8))
    assert ds.dof_map[ds.top_node, 5] == -1 and ds.n_rigid == 1
    assert assemble(seed_bha_spec(8, hook_stiffness=1e5)).n_rigid == 0
    # unloaded, a laterally free end adds tilts about the other (and translations); under the
    # static axial load a tilt is no rigid motion (the P-delta moment), a translation is
    free = dict(top_lateral="free", axial_load=UNLOADED)
    assert assemble(seed_bha_spec(8, **free)).n_rigid == 3                 # + tilts about bit
    assert assemble(seed_bha_spec(8, bit_lateral="free", **free)).n_rigid == 5
    assert assemble(seed_bha_spec(8, top_lateral="free")).n_rigid == 1
    assert assemble(seed_bha_spec(8, top_lateral="free", bit_lateral="free")).n_rigid == 3


def test_axial_torsional_frequencies_closed_form():
    """Free-free axial bar (hook free): n c/(2L); torsion free-free: n c_T/(2L); torsion on
    the top spring K_T: the exact root of G J k tan(k L) = K_T, near the lumped sqrt(K_T/J)."""
    sec = lumped_equivalent_section()
    spec = seed_bha_spec(64, top=replace(FEMSpec(sections=(sec,)).top, torsional_stiffness=0.0,
                                         torsional_damping=0.0))
    m = assemble(spec)
    L = sec.length
    c_a, c_t = math.sqrt(207e9 / 7850), math.sqrt(79.3e9 / 7850)
    fa = m.natural_frequencies_hz(("axial",), k=6)
    ft = m.natural_frequencies_hz(("torsional",), k=6)
    j = np.arange(1, 6)
    np.testing.assert_allclose(fa[1:], j * c_a / (2 * L), rtol=5e-3)
    np.testing.assert_allclose(ft[1:], j * c_t / (2 * L), rtol=5e-3)
    assert fa[0] == 0 and ft[0] == 0
    assert fa[1] == pytest.approx(4.84, abs=0.01)            # docs/theory/fem.md: 4.8 Hz
    # with K_T = 600 N m/rad at the top (bit end free): G J k tan(k L) = K_T, k = w/c_T
    from scipy.optimize import brentq
    m2 = assemble(seed_bha_spec(32))
    _, _, J = section_properties(sec.outer_diameter, sec.inner_diameter)
    k1 = brentq(lambda k: 79.3e9 * J * k * math.tan(k * L) - 600.0, 1e-9, 0.5 * math.pi / L)
    f0 = m2.natural_frequencies_hz(("torsional",), k=1)[0]
    assert f0 == pytest.approx(k1 * c_t / (2 * math.pi), rel=1e-5)
    assert f0 == pytest.approx(math.sqrt(600 / 415) / (2 * math.pi), rel=1e-2)   # ~ lumped


def test_features_on_nodes_and_attachments():
    ppmd = PPMD.from_ratios(87_000, 0.15, 30.0, 0.3)
    spec = seed_bha_spec(
        8, stabilisers=(Stabiliser(depth=100.0, stiffness=1e6, damping=600.0),
                        Stabiliser(depth=3 * 531.52936016 / 8, stiffness=1e6, clearance=5e-3)),
        point_masses=(PointMass(depth=250.0, mass=500.0, polar_inertia=4.0),),
        attachments=(Attachment.from_ppmd(20.0, ppmd),
                     Attachment(depth=400.0, mass=100.0, lateral_stiffness=1e5,
                                lateral_damping=50.0, inertia=2.0)))
    m = assemble(spec)
    L = spec.length
    # 100 m, 250 m and 20 m are not on the 8-element mesh (66.4 m): they split elements;
    # 3 L/8 is a node already and 400 m is within 5 % of an element of the node at L/2 + L/8
    for d in (100.0, 250.0, 20.0):
        assert np.min(np.abs(m.node_depths - d)) < 1e-9 * L
    assert m.n_nodes == 9 + 3
    assert m.node_depths[m.attachment_nodes[1]] == pytest.approx(6 * L / 8)
    # the damping reference is the string's own first axial mode, not the PPMD's
    assert m.damping_reference_hz == pytest.approx(
        assemble(seed_bha_spec(8)).damping_reference_hz, rel=1e-2)
    n1, n2 = m.stabiliser_nodes
    assert m.node_depths[n1] == pytest.approx(100.0)
    assert m.stabiliser_clearance.tolist() == [0.0, 5e-3]
    # the engaged stabiliser is in K and C, the one with clearance is not
    base = assemble(replace(spec, stabilisers=tuple(replace(x, stiffness=0.0, damping=0.0)
                                                    for x in spec.stabilisers)))
    ix = m.dof(n1, "u_x")
    assert m.K[ix, ix] - base.K[base.dof(n1, "u_x"), base.dof(n1, "u_x")] == pytest.approx(1e6)
    assert m.C[ix, ix] - base.C[base.dof(n1, "u_x"), base.dof(n1, "u_x")] == pytest.approx(
        600.0, rel=1e-9)
    iy = m.dof(n2, "u_y")
    assert m.K[iy, iy] == pytest.approx(base.K[base.dof(n2, "u_y"), base.dof(n2, "u_y")])
    # the PPMD has its own axial DOF on k_f, c_f; its ring rides torsionally (no k_fT)
    a0, a1 = m.attachment_dofs
    assert set(a0) == {"u_z"} and set(a1) == {"u_x", "u_y"}
    i, j = m.dof(m.attachment_nodes[0], "u_z"), a0["u_z"]
    assert m.K[i, j] == pytest.approx(-ppmd.stiffness) and m.C[j, j] == pytest.approx(
        ppmd.damping)
    assert m.M[j, j] == pytest.approx(ppmd.mass)
    assert m.total_mass == pytest.approx(87_000 + 500 + ppmd.mass + 100, rel=1e-12)
    assert m.polar_inertia == pytest.approx(415 + 4 + 2, rel=1e-12)
    # point-mass gyroscopics: I_p on theta_x/theta_y
    k = m.point_mass_nodes[0]
    gx, gy = m.dof(k, "theta_x"), m.dof(k, "theta_y")
    nopm = assemble(replace(spec, point_masses=(PointMass(depth=250.0, mass=500.0),)))
    assert m.G[gx, gy] - nopm.G[gx, gy] == pytest.approx(4.0)
    assert m.G[gy, gx] - nopm.G[gy, gx] == pytest.approx(-4.0)
    # the static loads: gravity plus the hook, W_0 left for the bit
    f = m.static_forces(100e3)
    assert f.sum() == pytest.approx(100e3, rel=1e-12)
    assert f[m.bit_axial] > 0 and f[m.dof(m.top_node, "u_z")] < 0
    assert m.static_forces(100e3, gravity=0.0)[m.dof(m.top_node, "u_z")] == pytest.approx(100e3)


def test_structural_damping_is_stated_ratio():
    m = assemble(seed_bha_spec(32))                               # 5 % stiffness-proportional
    idx = m.dofs_in(("axial",))
    Ms, Cs, Ks = (a[np.ix_(idx, idx)] for a in (m.M, m.C, m.K))
    n = len(idx)
    A = np.block([[np.zeros((n, n)), np.eye(n)],
                  [-np.linalg.solve(Ms, Ks), -np.linalg.solve(Ms, Cs)]])
    lam = np.linalg.eigvals(A)
    lam = lam[lam.imag > 1e-6]
    lam = lam[np.argsort(lam.imag)]
    f1 = m.damping_reference_hz
    assert abs(lam[0]) / (2 * math.pi) == pytest.approx(f1, rel=2e-3)
    assert -lam[0].real / abs(lam[0]) == pytest.approx(0.05, rel=1e-3)
    assert -lam[1].real / abs(lam[1]) == pytest.approx(0.10, rel=5e-3)   # grows with w
    # Rayleigh: the same ratio at both frequencies; modal: on every flexible mode
    for dmp, check in ((Damping(kind="rayleigh", ratio=0.02, frequency_hz=5.0,
                                second_frequency_hz=20.0), {5.0: 0.02, 20.0: 0.02}),
                       (Damping(kind="modal", ratio=0.03), None)):
        mm = assemble(seed_bha_spec(32, damping=dmp))
        Ms, Cs, Ks = (a[np.ix_(idx, idx)] for a in (mm.M, mm.C, mm.K))
        if check:
            a, b = mm.rayleigh
            for f, z in check.items():
                w = 2 * math.pi * f
                assert a / (2 * w) + b * w / 2 == pytest.approx(z, rel=1e-12)
        else:
            w2, V = sla.eigh(Ks, Ms)
            c = np.diag(V.T @ Cs @ V)[1:6]
            np.testing.assert_allclose(c / (2 * np.sqrt(w2[1:6])), 0.03, rtol=1e-8)
    assert np.abs(assemble(seed_bha_spec(8, damping=Damping(kind="none"))).C).max() == 500.0


# --------------------------------------------------------------------------------------------
# the static axial load: geometric stiffness, neutral point, buckling
# --------------------------------------------------------------------------------------------

def test_geometric_stiffness_is_on_by_default_and_lateral_only():
    """Every FEM model carries the geometric stiffness of its static load (W_0 = 100 kN by
    default, 1,200 kg/m^3 mud); it changes only the lateral block: M, C, G and the axial and
    torsional blocks of K are those of the unloaded string, bit for bit."""
    m = assemble(seed_bha_spec(16))
    m0 = assemble(seed_bha_spec(16, axial_load=UNLOADED))
    assert m.has_geometric_stiffness and not m0.has_geometric_stiffness
    assert m.static_load == 100e3 and m.spec.axial_load.mud_density == 1200.0
    for a, b in ((m.M, m0.M), (m.C, m0.C), (m.G, m0.G)):
        np.testing.assert_array_equal(a, b)
    at = m.dofs_in(("axial", "torsional"))
    np.testing.assert_array_equal(m.K[np.ix_(at, at)], m0.K[np.ix_(at, at)])
    np.testing.assert_allclose(m.K - m0.K, m.geometric_stiffness, rtol=0, atol=1e-9)
    assert np.abs(m0.geometric_stiffness).max() == 0
    lat = m.dofs_in(("lateral",))
    assert np.abs(m.geometric_stiffness[np.ix_(lat, lat)]).max() > 0
    # the two parts: per newton of WOB (compression, negative semi-definite) and the buoyed
    # weight's tension (positive semi-definite)
    assert np.linalg.eigvalsh(m.geometric_per_wob).max() < 1e-12
    assert np.linalg.eigvalsh(m.geometric_weight).min() > -1e-6
    # a proof mass's weight is one matrix away: re-assembly equals the update
    node = 5
    pm = assemble(seed_bha_spec(16, point_masses=(PointMass(m.node_depths[node], 2000.0),)))
    dK = m.buoyed_weight(2000.0, node) * m.geometric_per_weight_at(node)
    np.testing.assert_allclose(pm.K, m.K + dK, rtol=0, atol=1e-9 * np.abs(m.K).max())


@pytest.mark.parametrize("mud", [0.0, 1200.0, 1800.0])
def test_neutral_point_is_wob_over_buoyed_weight(mud):
    """Compression W_0 at the bit falls by the buoyed weight per metre w_b = g (rho - rho_mud) A:
    the neutral point is at W_0 / w_b (Lubinski 1950); a point mass below it moves it down by
    its own buoyed weight over w_b (the bit carries it), one above it does not."""
    sec = lumped_equivalent_section(n_elements=32)
    A, _, _ = section_properties(sec.outer_diameter, sec.inner_diameter)
    wb = 9.81 * (7850.0 - mud) * A
    for W0 in (60e3, 100e3, 150e3):
        m = assemble(seed_bha_spec(32, axial_load=AxialLoad(static_load=W0, mud_density=mud)))
        assert m.neutral_point() == pytest.approx(W0 / wb, rel=1e-12)
        assert m.axial_compression[0, 0] == W0
        np.testing.assert_allclose(np.diff(m.axial_compression, axis=1)[:, 0],
                                   -wb * np.diff(m.node_depths), rtol=1e-12)
        assert m.neutral_point(2 * W0) == pytest.approx(2 * W0 / wb, rel=1e-12)
    W0 = 100e3
    for depth, shift in ((20.0, -3000.0 * 9.81 * (1 - mud / 7850.0) / wb), (300.0, 0.0)):
        m = assemble(seed_bha_spec(32, point_masses=(PointMass(depth, 3000.0),),
                                   axial_load=AxialLoad(static_load=W0, mud_density=mud)))
        assert m.neutral_point() == pytest.approx(W0 / wb + shift, rel=1e-12)
    assert math.isinf(assemble(seed_bha_spec(8, axial_load=AxialLoad(
        static_load=1e7))).neutral_point())


def _weightless_column(n_el, W0, length=30.0):
    """A 7.08 x 3 in collar pinned at both ends in mud of its own density (no buoyed weight):
    uniform compression W_0; the lumped top's torsion does not matter laterally."""
    sec = replace(lumped_equivalent_section(n_elements=n_el), length=length)
    return assemble(FEMSpec(sections=(sec,), damping=Damping(kind="none"),
                            axial_load=AxialLoad(static_load=W0, mud_density=7850.0)))


def test_buckling_of_a_weightless_pinned_column_is_euler():
    from dfwopt.models.fem.buckling import buckling_margin
    m = _weightless_column(20, 100e3)
    sec = m.spec.sections[0]
    A, I, _ = section_properties(sec.outer_diameter, sec.inner_diameter)
    PE = math.pi**2 * 207e9 * I / sec.length**2
    b = buckling_margin(m)
    assert b.critical_wob_n == pytest.approx(PE, rel=5e-3)
    assert b.margin_ratio == pytest.approx(b.critical_wob_n / 100e3, rel=1e-12)
    assert math.isinf(b.neutral_point_m)                  # compressed end to end
    assert b.mode_peak_depth_m == pytest.approx(sec.length / 2, abs=sec.length / 20)
    # the same whether K carries the geometric stiffness or not
    m0 = assemble(replace(m.spec, axial_load=replace(m.spec.axial_load,
                                                     geometric_stiffness=False)))
    assert buckling_margin(m0).critical_wob_n == pytest.approx(b.critical_wob_n, rel=1e-10)
    # nothing to hold it laterally: it tips over under any compression
    free = assemble(replace(m.spec, bit_lateral="free", top_lateral="free"))
    assert free.n_rigid == 3 and buckling_margin(free).critical_wob_n < 1e-9 * PE
    # a stabiliser at mid-span: the second Euler load, 4 P_E
    mid = assemble(replace(m.spec, stabilisers=(Stabiliser(sec.length / 2, 1e12),)))
    assert buckling_margin(mid).critical_wob_n == pytest.approx(4 * PE, rel=5e-3)


@pytest.mark.parametrize("load", [0.25, 0.5, 0.75])
def test_lateral_frequency_under_axial_load(load):
    """The FEM string's first lateral frequency under uniform compression P (weightless pinned
    column): f^2 = f0^2 (1 - P/P_cr), within 0.5 %."""
    sec = lumped_equivalent_section()
    A, I, _ = section_properties(sec.outer_diameter, sec.inner_diameter)
    Pcr = math.pi**2 * 207e9 * I / 30.0**2
    f0 = _weightless_column(24, 0.0).natural_frequencies_hz(("lateral",), k=1)[0]
    f = _weightless_column(24, load * Pcr).natural_frequencies_hz(("lateral",), k=1)[0]
    assert (f / f0) ** 2 == pytest.approx(1 - load, rel=5e-3)


def test_seed_collar_buckles_at_table_5_1_wob():
    """The 531.5 m, 7.08 in collar of Table 5.1 pinned at both ends, no stabiliser: first-order
    buckling at 44-46 kN (Lubinski's neutral point 33 m above the bit), so the seed's 100 kN
    has it buckled (margin 0.46): one pair of lateral eigenvalues is negative at W_0."""
    from dfwopt.models.fem.buckling import buckling_margin
    b = {n: buckling_margin(assemble(seed_bha_spec(n))) for n in (32, 64)}
    assert 44e3 < b[64].critical_wob_n < b[32].critical_wob_n < 47e3
    assert b[32].critical_wob_n == pytest.approx(b[64].critical_wob_n, rel=0.03)
    assert b[32].buckled and b[32].margin_ratio == pytest.approx(0.46, abs=0.005)
    assert 30.0 < b[32].critical_neutral_point_m < 36.0
    m = assemble(seed_bha_spec(32))
    lat = m.dofs_in(("lateral",))
    ev = np.linalg.eigvalsh(m.K[np.ix_(lat, lat)])
    assert (ev < 0).sum() == 2
    d = b[32].to_dict()
    assert d["critical_wob_n"] == b[32].critical_wob_n and d["buckled"] is True


def test_mud_density_in_the_drilling_section():
    """[drilling] mud_density (kg/m^3, default 10 lb/gal) and [drilling.fem]
    geometric_stiffness reach the FEM models; a bare number far outside 500-3000 kg/m^3 warns."""
    from dfwopt.core.schema import PlausibilityWarning
    from dfwopt.models.drilling import Drilling
    d = build(Drilling, {"model": "fem_bha", "mud_density": "12 lb/gal",
                         "bha": {"static_load": "120 kN"}}, "p.toml", "drilling")
    assert d.mud_density == pytest.approx(12 * 119.826, rel=1e-4)
    m = d.fem_model()
    assert m.has_geometric_stiffness and m.static_load == pytest.approx(120e3)
    assert m.spec.axial_load.mud_density == d.mud_density
    off = build(Drilling, {"model": "fem_bha", "fem": {"geometric_stiffness": False}},
                "p.toml", "drilling")
    assert not off.fem_model().has_geometric_stiffness
    assert build(Drilling, {}, "p.toml", "drilling").mud_density == 1200.0
    with pytest.warns(PlausibilityWarning, match="drilling.mud_density"):
        build(Drilling, {"mud_density": 10}, "p.toml", "drilling")
    with pytest.raises(ProblemError) as e:
        build(Drilling, {"mud_density": "-1 kg/m^3"}, "p.toml", "drilling")
    assert e.value.key == "drilling.mud_density"


# --------------------------------------------------------------------------------------------
# reduction
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("method", ["craig_bampton", "modal"])
def test_reduction_exact_when_complete(method):
    m = assemble(seed_bha_spec(16, stabilisers=(Stabiliser(200.0, 2e6, 100.0),),
                               axial_load=UNLOADED))
    r = m.reduce(cutoff_hz=1e9, method=method)
    assert isinstance(r, ReducedModel) and r.size == m.n_dof
    f_full = m.natural_frequencies_hz(k=12)
    # (the lateral modes are 1e-13 of the largest eigenvalue: rounding at 1e-8)
    np.testing.assert_allclose(r.natural_frequencies_hz(12)[1:], f_full[1:], rtol=1e-6)
    for a in (r.M, r.C, r.K, r.G, r.T, r.bit_rows, r.lateral_rows):
        assert a.dtype == np.float64 and a.flags.c_contiguous
    np.testing.assert_allclose(r.bit_rows, r.T[[m.bit_axial, m.bit_torsional]], atol=0)
    k = 5
    np.testing.assert_allclose(r.lateral_rows[k, 1], r.T[m.dof(k, "u_y")], atol=0)
    assert np.abs(r.lateral_rows[0]).max() == 0                  # the pinned bit
    assert r.n_rigid == 1
    np.testing.assert_allclose(r.T @ r.rigid_modes, m.rigid_modes, atol=1e-12)
    if method == "craig_bampton":
        np.testing.assert_array_equal(r.boundary, [m.bit_axial, m.bit_torsional])
        np.testing.assert_allclose(r.T[r.boundary][:, :2], np.eye(2), atol=0)


def test_reduction_keeps_contact_dofs():
    m = assemble(seed_bha_spec(8, stabilisers=(Stabiliser(300.0, 1e6),)))
    r = m.reduce(n_modes=4, keep=("bit", "stabilisers"))
    k = m.stabiliser_nodes[0]
    assert r.size == 4 + 4
    for j in range(2):
        e = np.zeros(r.size)
        e[list(r.boundary).index(m.lateral_dofs[k, j])] = 1.0
        np.testing.assert_allclose(r.lateral_rows[k, j], e, atol=0)
    # a free-floating interior needs the boundary to hold it
    mf = assemble(seed_bha_spec(8, top_lateral="free", bit_lateral="free", axial_load=UNLOADED))
    with pytest.raises(ValueError, match="^keep:"):
        mf.reduce(n_modes=4)
    assert mf.reduce(n_modes=4, method="modal").n_rigid == 5
    # loaded beyond its buckling load (it tips over: negative eigenvalues below the rigid
    # translations), the modal basis still holds the rigid modes exactly once
    ml = assemble(seed_bha_spec(8, top_lateral="free", bit_lateral="free"))
    assert np.linalg.eigvalsh(ml.K[np.ix_(*[ml.dofs_in(("lateral",))] * 2)]).min() < 0
    rl = ml.reduce(n_modes=4, method="modal")
    assert rl.n_rigid == 3
    np.testing.assert_allclose(rl.T @ rl.rigid_modes, ml.rigid_modes, atol=1e-12)
    with pytest.raises(ValueError, match="^method:"):
        m.reduce(method="guyan")
    with pytest.raises(ValueError, match="^directions:"):
        m.reduce(directions=("bending",))


def test_convergence_in_elements_and_modes():
    """Onset speed (k_c = 134.4 MN/m) and the first five axial/torsional frequencies converge
    to 0.5 % in element count (32 vs 64) and in mode count (Craig-Bampton at the default
    120 Hz cut-off vs all modes). Modal truncation lacks the static correction at the bit and
    converges more slowly: it is still 1.5-2 % off at 120 Hz."""
    onsets, freqs = {}, {}
    for ne in (16, 32, 64):
        m = assemble(seed_bha_spec(ne))                  # 5 % stiffness-proportional
        for cut in (60.0, default_cutoff_hz(), 1e9):
            for meth in ("craig_bampton", "modal"):
                r = bit_reduction(m, cutoff_hz=cut, method=meth)
                onsets[ne, cut, meth] = _rpm(onset_speed(r, BIT))
                freqs[ne, cut, meth] = r.natural_frequencies_hz(6)[1:]
    ref, fref = onsets[64, 1e9, "craig_bampton"], freqs[64, 1e9, "craig_bampton"]
    assert 95.0 < ref < 102.0                           # docs/theory/fem.md: ~90-100 rpm
    assert onsets[64, 1e9, "modal"] == pytest.approx(ref, rel=1e-9)     # complete: the same
    for ne in (32, 64):
        for cut in (60.0, 120.0):
            assert onsets[ne, cut, "craig_bampton"] == pytest.approx(ref, rel=5e-3)
        for meth in ("craig_bampton", "modal"):
            np.testing.assert_allclose(freqs[ne, 120.0, meth], fref, rtol=5e-3)
    assert abs(onsets[16, 1e9, "craig_bampton"] / ref - 1) > 5e-3      # 16 elements: ~1 %
    assert abs(onsets[64, 120.0, "modal"] / ref - 1) > 5e-3
    # 1 % damping: the lightly damped high modes need the 120 Hz cut-off (60 Hz fails)
    m = assemble(seed_bha_spec(64, damping=Damping(ratio=0.01)))
    on = {c: _rpm(onset_speed(bit_reduction(m, cutoff_hz=c), BIT)) for c in (60.0, 120.0, 1e9)}
    assert 185.0 < on[1e9] < 200.0
    assert on[120.0] == pytest.approx(on[1e9], rel=5e-3)
    assert on[60.0] > 2 * on[1e9]


def test_lateral_frequencies_converge():
    f = {ne: assemble(seed_bha_spec(ne, axial_load=UNLOADED)).natural_frequencies_hz(
        ("lateral",), k=10)[::2] for ne in (16, 32)}
    np.testing.assert_allclose(f[16], f[32], rtol=5e-3)
    # pinned-pinned collar without axial load: (j pi/L)^2 sqrt(EI/rho A)/(2 pi)
    sec = lumped_equivalent_section()
    A, I, _ = section_properties(sec.outer_diameter, sec.inner_diameter)
    j = np.arange(1, 6)
    exact = (j * math.pi / sec.length) ** 2 * math.sqrt(207e9 * I / (7850 * A)) / (2 * math.pi)
    np.testing.assert_allclose(f[32], exact, rtol=5e-3)


def test_first_flexible_hz_is_one_function_past_the_rigid_modes():
    """The model's first flexible frequency per direction skips exactly its rigid modes: the
    free-free axial bar (one rigid mode) gives c / (2 L); torsion on the top spring K_T (no
    rigid mode) gives the lowest torsional frequency; the bare function checks n_rigid."""
    m = assemble(seed_bha_spec(32))
    L = m.spec.bha_length
    assert m.first_flexible_hz("axial") == pytest.approx(math.sqrt(207e9 / 7850) / (2 * L),
                                                         rel=1e-3)
    assert m.first_flexible_hz("axial") == m.natural_frequencies_hz(("axial",))[1]
    assert m.first_flexible_hz("torsional") == pytest.approx(
        m.natural_frequencies_hz(("torsional",))[0], rel=1e-12)
    M, K = np.diag([1.0, 2.0]), np.array([[1.0, -1.0], [-1.0, 1.0]])
    assert first_flexible_hz(M, K, 1) == pytest.approx(math.sqrt(1.5) / (2 * math.pi))
    with pytest.raises(ValueError, match="^n_rigid"):
        first_flexible_hz(M, K, 2)


def test_fem_string_and_flexible_rotor_share_the_assembler():
    """The same uniform tube meshed as a FEM string (elements run downhole, node 1 the upper
    node) and as the flexible rotor (elements run upwards) through the one assembler: the axial
    and torsional matrices are identical, the free-free bending frequencies equal."""
    from dfwopt.models.rotor.flexible import BOTTOM, FlexibleRotor
    sec = Section(outer_diameter=0.25, inner_diameter=0.12, length=3.0, n_elements=10)
    free = FEMSpec(sections=(sec,), top=replace(FEMSpec(sections=(sec,)).top,
                                                 torsional_stiffness=0.0, torsional_damping=0.0),
                   bit_lateral="free", top_lateral="free", damping=Damping(kind="none"),
                   axial_load=UNLOADED)
    m = assemble(free)
    st = {"actuator_a": 8, "actuator_b": 2, "sensor_a": 9, "sensor_b": 1, BOTTOM: 0}
    rot = FlexibleRotor.from_nodes(m.node_depths, 0.125, 0.06, youngs_modulus=207e9,
                                   shear_modulus=79.3e9, density=7850.0, stations=st)
    assert m.n_dof == rot.mass_matrix.shape[0]
    for name in ("u_z", "theta_z"):
        idx = np.array([m.dof(i, name) for i in range(m.n_nodes)])
        sub = np.ix_(idx, idx)
        np.testing.assert_array_equal(m.M[sub], rot.mass_matrix[sub])
        np.testing.assert_array_equal(m.K[sub], rot.stiffness_matrix[sub])
    idx = np.array([m.dof(i, nm) for i in range(m.n_nodes) for nm in ("u_x", "theta_y")])
    f = [sla.eigh(K[np.ix_(idx, idx)], M[np.ix_(idx, idx)], eigvals_only=True)[2:6]
         for M, K in ((m.M, m.K), (rot.mass_matrix, rot.stiffness_matrix))]
    np.testing.assert_allclose(f[0], f[1], rtol=1e-10)


# --------------------------------------------------------------------------------------------
# linear delay model
# --------------------------------------------------------------------------------------------

def test_delay_model_structure_and_lowrank_generator_matches_dense_dde():
    m = assemble(seed_bha_spec(4))
    r = bit_reduction(m, cutoff_hz=1e9)
    dm = pdc_model(r, BIT, rpm_to_rad_s(120.0))
    A1 = dm.A1[0]
    assert np.linalg.matrix_rank(A1) == 1
    np.testing.assert_allclose(A1, dm.B @ dm.Ct, atol=0)
    assert dm.tau[0] == pytest.approx(BIT.delay(rpm_to_rad_s(120.0)))
    assert np.abs((dm.A0 + A1) @ dm.rigid_modes).max() < 1e-9 * np.abs(dm.A0).max()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", dde.ConvergenceWarning)
        ref = dde.eigenvalues(dm.A0, A1, dm.tau[0], n_rigid=dm.n_rigid,
                              rigid_modes=dm.rigid_modes, N=40, n_roots=4)
    ours = dm.eigenvalues(n_roots=4, return_info=True)
    assert ours.converged
    np.testing.assert_allclose(ours.values[:2], ref[:2], rtol=1e-9)


def test_delay_gain_is_the_bit_law():
    """The FEM delay model reads the bit's linearised law (PDCBit.depth_of_cut_gains), as the
    lumped model does: kappa = n (W_0 - W_f) / (2 pi k_c) = V / Omega, and the rank-one delay
    term carries k_c on the bit's axial row and T_k on its torsional row."""
    W0 = 120e3
    g = BIT.depth_of_cut_gains(W0, linearise_delay=True)
    kappa = BIT.n_blades * (W0 - BIT.friction_wob) / (2 * math.pi * BIT.k_c)
    assert g.kappa == pytest.approx(kappa, rel=1e-14)
    assert g.kappa == pytest.approx(BIT.steady_state(W0, 10.0)["rop_m_per_s"] / 10.0,
                                    rel=1e-14)
    assert (g.k_c, g.torque_per_depth) == (BIT.k_c, BIT.torque_per_depth)
    assert BIT.depth_of_cut_gains().kappa == 0.0
    r = bit_reduction(assemble(seed_bha_spec(8)))
    dm = pdc_model(r, BIT, 10.0, static_load=W0, linearise_delay=True)
    lm = lumped_pdc_model(replace(BHA(), static_load=W0), BIT, 10.0, linearise_delay=True)
    assert dm.kappa == g.kappa
    a, t = r.bit_rows
    np.testing.assert_allclose(dm.Ct[0, :r.size], a - g.kappa * t, rtol=0, atol=0)
    np.testing.assert_allclose(r.M @ dm.B[r.size:, 0], g.k_c * a + g.torque_per_depth * t,
                               rtol=1e-12, atol=1e-12 * g.k_c)
    i = lm.state_names.index("x_dot"), lm.state_names.index("psi")
    assert -lm.A1[0][i] * BHA().mass == pytest.approx(g.k_c * g.kappa, rel=1e-14)
    with pytest.raises(ValueError, match="^static_load"):
        BIT.depth_of_cut_gains(None, linearise_delay=True)
    with pytest.raises(ValueError, match="^linearise_delay: the static load"):
        BIT.depth_of_cut_gains(80e3, linearise_delay=True)


def test_seed_reference_damping_decides_the_onset():
    """docs/theory/fem.md's reference: 532 m 7.08 x 3 in collar, 16 elements, k_c = 134.4
    MN/m."""
    on = {}
    for z in (0.01, 0.05):
        m = assemble(seed_bha_spec(16, damping=Damping(ratio=z)))
        on[z] = _rpm(onset_speed(bit_reduction(m), BIT))
    assert 190.0 <= on[0.01] <= 201.0
    assert 90.0 <= on[0.05] <= 100.0
    # checked by the Chebyshev path on both sides of the onset
    m = assemble(seed_bha_spec(16, damping=Damping(ratio=0.05)))
    r = bit_reduction(m)
    assert pdc_model(r, BIT, rpm_to_rad_s(0.97 * on[0.05])).spectral_abscissa() > 0
    assert pdc_model(r, BIT, rpm_to_rad_s(1.03 * on[0.05])).spectral_abscissa() < 0
    # no structural damping: the higher axial modes make it unstable at every speed
    m0 = assemble(seed_bha_spec(16, damping=Damping(kind="none")))
    r0 = bit_reduction(m0)
    for rpm in (60.0, 200.0, 400.0):
        assert pdc_model(r0, BIT, rpm_to_rad_s(rpm)).spectral_abscissa() > 0.1
    with pytest.raises(ValueError, match="^reduced: a flexible mode is undamped"):
        onset_speed(bit_reduction(assemble(seed_bha_spec(
            16, damping=Damping(kind="none"), top=replace(FEMSpec(sections=(
                lumped_equivalent_section(),)).top, torsional_damping=0.0)))), BIT)


def _stiff_spec(factor=1e4, n_elements=16):
    sec = lumped_equivalent_section(n_elements=n_elements)
    sec = replace(sec, youngs_modulus=sec.youngs_modulus * factor,
                  shear_modulus=sec.shear_modulus * factor)
    return FEMSpec(sections=(sec,))


@pytest.mark.parametrize("k_c", [67.2e6, 134.4e6, 200e6])
def test_rigid_fem_reproduces_lumped_onset(k_c):
    """A FEM-BHA made axially and torsionally rigid (E, G x 1e4, same mass and inertia)."""
    m = assemble(_stiff_spec())
    assert m.total_mass == pytest.approx(87_000, rel=1e-12)
    assert m.polar_inertia == pytest.approx(415, rel=1e-12)
    lumped = onset_speed_rpm(k_c, 87_000, 8)
    bit = BIT.with_stiffness(k_c)
    full = bit_reduction(m, cutoff_hz=1e9)                 # every mode, chart path
    assert _rpm(onset_speed(full, bit)) == pytest.approx(lumped, rel=1e-2)
    red = bit_reduction(m)                                  # default cut-off, Chebyshev path
    assert pdc_model(red, bit, rpm_to_rad_s(0.99 * lumped)).spectral_abscissa() > 0
    assert pdc_model(red, bit, rpm_to_rad_s(1.01 * lumped)).spectral_abscissa() < 0


def test_rigid_fem_matches_lumped_roots_with_torsion_and_stribeck():
    m = assemble(_stiff_spec())
    red = bit_reduction(m)
    w = rpm_to_rad_s(140.0)
    fem = pdc_model(red, BIT, w, static_load=100e3, linearise_delay=True, stribeck=True)
    lum = lumped_pdc_model(BHA(), BIT, w, linearise_delay=True, stribeck=True)
    a = fem.eigenvalues(n_roots=4)
    b = lum.eigenvalues(n_roots=4)
    np.testing.assert_allclose(a[:4], b[:4], rtol=2e-3)


def test_chart_matches_refined_abscissas_on_random_sample():
    m = assemble(seed_bha_spec(16))
    r = bit_reduction(m)
    speeds = rpm_to_rad_s(np.linspace(50.0, 300.0, 120))
    kcs = np.linspace(67e6, 200e6, 30)
    tf = bit_transfer(r)
    rng = np.random.default_rng(11)
    for lin in (False, True):
        ch = stability_chart(r, BIT, speeds, kcs, static_load=100e3, linearise_delay=lin,
                             transfer=tf)
        assert ch.stable.shape == (30, 120) and np.all(ch.n_unstable >= 0)
        assert ch.stable.any() and (~ch.stable).any()
        # stable at every grid speed above the onset, unstable just below it
        above = speeds[None, :] > ch.onset_speed_rad_s[:, None] * (1 + 1e-9)
        assert np.all(ch.stable[above])
        # just below the onset the first crossing has brought two roots over (there can be
        # stable pockets further down: a high mode's narrow lobe can set the onset)
        for i in (0, 15, 29):
            w1 = ch.onset_speed_rad_s[i]
            c1 = stability_chart(r, BIT, [w1 * (1 - 1e-7), w1 * (1 + 1e-7)], [kcs[i]],
                                 static_load=100e3, linearise_delay=lin, transfer=tf)
            assert c1.n_unstable[0].tolist() == [2, 0]
        n_bad = n_checked = 0
        for _ in range(10 if lin else 16):
            i, j = rng.integers(30), rng.integers(120)
            dmod = pdc_model(r, BIT.with_stiffness(kcs[i]), speeds[j], static_load=100e3,
                             linearise_delay=lin)
            alpha = dmod.spectral_abscissa()
            if abs(alpha) < 1e-3:                     # on the boundary: either answer is fine
                continue
            n_checked += 1
            n_bad += (alpha < 0) != ch.stable[i, j]
        assert n_bad == 0 and n_checked >= 7


def test_chart_onset_is_a_root_on_the_axis():
    r = bit_reduction(assemble(seed_bha_spec(32)))
    w = onset_speed(r, BIT)
    ri = pdc_model(r, BIT, w).eigenvalues(return_info=True)
    assert ri.converged
    assert abs(ri.values[0].real) < 1e-7 * abs(ri.values[0])


# --------------------------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------------------------

SEC = Section(outer_diameter=7.08 * IN, inner_diameter=3 * IN, length=530.0, n_elements=8)


@pytest.mark.parametrize("spec,key", [
    (FEMSpec(sections=(replace(SEC, inner_diameter=8 * IN),)), "sections[0].inner_diameter"),
    (FEMSpec(sections=(SEC, replace(SEC, inner_diameter=SEC.outer_diameter))),
     "sections[1].inner_diameter"),
    (FEMSpec(sections=(replace(SEC, length=0.0),)), "sections[0].length"),
    (FEMSpec(sections=(replace(SEC, n_elements=0),)), "sections[0].n_elements"),
    (FEMSpec(sections=(replace(SEC, n_elements=2.5),)), "sections[0].n_elements"),
    (FEMSpec(sections=(replace(SEC, n_elements=True),)), "sections[0].n_elements"),
    (FEMSpec(sections=(SEC,), drill_pipe=(replace(SEC, outer_diameter=-1.0),)),
     "drill_pipe[0].outer_diameter"),
    (FEMSpec(sections=(SEC,), stabilisers=(Stabiliser(depth=-1.0, stiffness=1e6),)),
     "stabilisers[0].depth"),
    (FEMSpec(sections=(SEC,), stabilisers=(Stabiliser(depth=10.0, stiffness=1e6),
                                           Stabiliser(depth=531.0, stiffness=1e6))),
     "stabilisers[1].depth"),
    (FEMSpec(sections=(SEC,), attachments=(Attachment(depth=600.0, mass=10.0),)),
     "attachments[0].depth"),
    (FEMSpec(sections=(SEC,), point_masses=(PointMass(depth=-0.5, mass=10.0),)),
     "point_masses[0].depth"),
    (FEMSpec(sections=(SEC,), attachments=(Attachment(depth=5.0, mass=10.0,
                                                      torsional_stiffness=1.0),)),
     "attachments[0].inertia"),
    (FEMSpec(sections=()), "sections"),
    (FEMSpec(sections=(SEC,), bit_lateral="clamped"), "bit_lateral"),
    (FEMSpec(sections=(SEC,), damping=Damping(kind="viscous")), "damping.kind"),
])
def test_bad_geometry_names_the_key(spec, key):
    with pytest.raises(ValueError, match=f"^{re_escape(key)}: "):
        assemble(spec)


def re_escape(s):
    import re
    return re.escape(s)


def test_problem_file_section_errors_name_the_key():
    table = {"sections": [{"outer_diameter": "7.08 in", "inner_diameter": "3 in",
                           "length": "530 m", "n_elements": 16}],
             "stabilisers": [{"depth": "110 m", "stiffness": "2 MN/m"}],
             "damping": {"ratio": 0.01}}
    spec = build(FEMSpec, table, "p.toml", "drilling.fem")
    assert spec.sections[0].outer_diameter == pytest.approx(7.08 * IN)
    assert spec.stabilisers[0].stiffness == pytest.approx(2e6)
    assert assemble(spec).n_nodes == 18
    bad = dict(table, sections=[dict(table["sections"][0], inner_diameter="8 in")])
    with pytest.raises(ProblemError) as e:
        build(FEMSpec, bad, "p.toml", "drilling.fem")
    assert e.value.key == "drilling.fem.sections[0].inner_diameter"
    bad = dict(table, stabilisers=[{"depth": "600 m", "stiffness": "2 MN/m"}])
    with pytest.raises(ProblemError) as e:
        build(FEMSpec, bad, "p.toml", "drilling.fem")
    assert e.value.key == "drilling.fem.stabilisers[0].depth"
    bad = dict(table, sections=[dict(table["sections"][0], n_elements=0)])
    with pytest.raises(ProblemError) as e:
        build(FEMSpec, bad, "p.toml", "drilling.fem")
    assert e.value.key == "drilling.fem.sections[0].n_elements"


def test_delay_model_bad_input():
    r = bit_reduction(assemble(seed_bha_spec(8)))
    with pytest.raises(ValueError, match="^speed_rad_s:"):
        pdc_model(r, BIT, 0.0)
    with pytest.raises(ValueError, match="^static_load:"):
        pdc_model(r, BIT, 10.0, linearise_delay=True)
    with pytest.raises(ValueError, match="^linearise_delay:"):
        pdc_model(r, BIT, 10.0, linearise_delay=True, static_load=50e3)
    with pytest.raises(ValueError, match="^k_c:"):
        stability_chart(r, BIT, [10.0], [-1.0])
    with pytest.raises(ValueError, match="^reduced: has gyroscopic"):
        stability_chart(assemble(seed_bha_spec(8)).reduce(n_modes=10), BIT, [10.0])
