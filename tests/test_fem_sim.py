"""Nonlinear FEM simulator (dfwopt.sim.fem): steady drilling, the rigid-FEM limit
against the lumped simulator, lateral excitation and contact, statuses, bad input."""
from __future__ import annotations

import math

import numpy as np
import pytest

from dfwopt.models.fem import assembly as fem
from dfwopt.sim import fem as fem_sim
from dfwopt.models.lumped.params import BHA
from dfwopt.models.bits import PDCBit, RollerConeBit
from dfwopt.core.units import rpm_to_rad_s
from dfwopt.analysis.whirl import whirl_metrics
from dfwopt.analysis.onset import fem_simulated_onset_rpm


@pytest.fixture(scope="module")
def bha_model():
    """The Table 5.1-consistent FEM-BHA (16 elements, 5 % stiffness damping), bit free
    laterally so that the tilted WOB acts; unloaded (no geometric stiffness): the constructed
    whirl cases are the unloaded collar's (under 100 kN the unstabilised collar is buckled,
    docs/theory/fem.md)."""
    return fem.assemble(fem.seed_bha_spec(n_elements=16, bit_lateral="free",
                                          axial_load=fem.AxialLoad(geometric_stiffness=False)))


@pytest.fixture(scope="module")
def sm_axial(bha_model):
    return fem_sim.prepare(bha_model, lateral=False)


@pytest.fixture(scope="module")
def sm_lat(bha_model):
    return fem_sim.prepare(bha_model, lateral=True)


def test_pdc_steady_state_holds_wob_w0(sm_axial):
    """Started in steady drilling without a kick the run stays there: WOB = W_0, TOB the bit's
    steady torque, the bit turning at w_d, the string advancing at the ROP d w_d / 2 pi."""
    bit = PDCBit()
    w = rpm_to_rad_s(np.array([150.0, 220.0]))
    r = fem_sim.simulate(sm_axial, bit, w, static_load=[100e3, 120e3], perturbation_m_per_s=0.0,
                         t_end=3.0)
    assert not r.diverged.any()
    np.testing.assert_allclose(r.wob[:, -1], [100e3, 120e3], rtol=1e-9)
    np.testing.assert_allclose(r.wob.max(axis=1), r.wob.min(axis=1), rtol=1e-9)
    for i, W0 in enumerate((100e3, 120e3)):
        ss = bit.steady_state(W0, w[i])
        assert r.tob[i, -1] == pytest.approx(ss["tob_n_m"], rel=1e-9)
        assert r.metrics.mean_rop_m_per_s[i] == pytest.approx(ss["rop_m_per_s"], rel=1e-6)
    np.testing.assert_allclose(r.bit_speed[:, -1], w, rtol=1e-9)
    assert np.all(r.metrics.axial_velocity_amplitude_mm_per_s < 1e-6)


def test_kick_decays_well_above_onset(sm_axial):
    """Well above the onset (~100 rpm for this damping at 134 MN/m) a 1 mm/s kick dies away."""
    r = fem_sim.simulate(sm_axial, PDCBit(), rpm_to_rad_s(np.array([150.0, 200.0])),
                         perturbation_m_per_s=1e-3, t_end=10.0, window_s=4.0)
    assert not r.diverged.any()
    assert np.all(r.metrics.axial_velocity_amplitude_mm_per_s < 0.05)   # from 1 mm/s
    assert np.all(r.metrics.amplitude_growth < 1.0)
    assert np.all(r.metrics.off_bottom_fraction == 0.0)


def test_rigid_fem_reproduces_lumped_onset():
    """A FEM-BHA made axially and torsionally rigid (E, G x 1e4, same mass and polar inertia,
    the lumped top) has the lumped simulator's onset: batched bisection with the same brackets
    and rule, within 1 %."""
    from dfwopt.analysis.onset import simulated_onset_rpm as lumped_onset
    sec = fem.lumped_equivalent_section(n_elements=8, youngs_modulus=207e13,
                                        shear_modulus=79.3e13)
    model = fem.assemble(fem.FEMSpec(sections=(sec,), damping=fem.Damping(kind="none")))
    assert model.total_mass == pytest.approx(87e3, rel=1e-9)
    assert model.polar_inertia == pytest.approx(415.0, rel=1e-9)
    sm = fem_sim.prepare(model, lateral=False)
    k = np.array([80e6, 180e6])
    closed = 60 / (8 * math.pi) * np.sqrt(2 * k / 87e3)
    lump = lumped_onset(BHA(), PDCBit(), k, 0.8 * closed, 1.2 * closed, tol_rpm=0.5,
                        per_round=5, t_end=20.0, settle_s=5.0)
    femo = fem_simulated_onset_rpm(sm, PDCBit(), k, 0.8 * closed, 1.2 * closed,
                                       tol_rpm=0.5, per_round=5, t_end=20.0)
    assert lump.bracket_ok.all() and femo.bracket_ok.all()
    dev = np.abs(femo.onset_rpm - lump.onset_rpm) / lump.onset_rpm
    assert np.all(dev < 0.01), dev
    assert np.all(np.abs(femo.onset_rpm - closed) / closed < 0.02)


def test_no_lateral_motion_without_excitation(sm_axial, sm_lat):
    """Zero tilt, zero unbalance and a centred start excite nothing laterally, and the axial and
    torsional histories are those of the run without the lateral block."""
    bit = PDCBit()
    w = rpm_to_rad_s(np.array([60.0, 150.0]))
    kw = dict(perturbation_m_per_s=2e-2, t_end=4.0)
    a = fem_sim.simulate(sm_axial, bit, w, **kw)
    b = fem_sim.simulate(sm_lat, bit, w, lateral=True, eccentricity=0.0, wob_inclination=0.0,
                         **kw)
    assert np.all(b.max_lateral_m == 0.0)
    assert np.all(b.contact_fraction == 0.0)
    assert np.all(b.lateral_x == 0.0) and np.all(b.lateral_y == 0.0)
    np.testing.assert_allclose(b.wob, a.wob, rtol=0, atol=1e-6 * 1e5)
    np.testing.assert_allclose(b.bit_speed, a.bit_speed, rtol=0, atol=1e-9)


def test_whirl_forward_without_friction_backward_with_it(sm_lat):
    """Constructed whirl case: unbalance 3 mm on every node of an unstabilised 532 m collar at
    150 rpm (no WOB tilt) throws the mid-BHA node onto the wall (60 mm clearance). On a
    frictionless wall it whirls forward (with the spin); with mu_w = 0.3 the wall friction
    drives it backward (partly rolling) and stays in contact, and the friction torque at the
    wall loads the torsion: the bit torque drops (lateral -> torsion coupling)."""
    bit = PDCBit()
    w = rpm_to_rad_s(150.0)
    node = 8
    rad = 0.5 * sm_lat.model.node_outer_diameters[node]
    out = {}
    for mu in (0.0, 0.3):
        r = fem_sim.simulate(sm_lat, bit, [w], lateral=fem_sim.FEMLateral(wall_friction=mu),
                             eccentricity=3e-3, wob_inclination=0.0, t_end=6.0,
                             record_nodes=[node], record_dt=1e-3)
        assert not r.diverged.any()
        win = r.t >= 3.0
        wm = whirl_metrics(r.t[win], r.lateral_x[0, 0, win], r.lateral_y[0, 0, win], w,
                           clearance=bit.radius - rad, outer_radius=rad,
                           contact_force=r.contact_force[0, 0, win])
        out[mu] = (wm, r)
    wm0, r0 = out[0.0]
    wm1, r1 = out[0.3]
    assert wm0.whirl == "forward" and wm0.whirl_ratio > 0
    assert wm0.orbit_max_m > bit.radius - rad                       # it reaches the wall
    assert wm1.whirl == "backward" and wm1.whirl_ratio < -0.5
    assert wm1.contact_fraction > 0.5 and r1.peak_contact_force_n[0] > 1e3
    assert r1.peak_friction_torque_n_m[0] > 100.0
    assert r0.peak_friction_torque_n_m[0] == 0.0
    tob0 = np.mean(r0.tob[0, r0.t >= 3.0])
    tob1 = np.mean(r1.tob[0, r1.t >= 3.0])
    assert abs(tob1 - tob0) > 0.05 * tob0


def test_lateral_forces_scale(sm_lat):
    """Tilt alone (no unbalance) pushes the bit node sideways by WOB sin(alpha); the bit's gauge
    contact carries it (normal force of order W_0 sin 3 deg = 5.2 kN)."""
    r = fem_sim.simulate(sm_lat, PDCBit(), rpm_to_rad_s(np.array([150.0])), lateral=True,
                         eccentricity=0.0, wob_inclination=math.radians(3.0), t_end=4.0,
                         record_nodes=[0])
    assert not r.diverged.any()
    fn = r.contact_force[0, 0, -500:]
    assert 0.3 * 5.2e3 < np.max(fn) < 30 * 5.2e3


def test_roller_cone_runs(sm_axial):
    """Roller cone: WOB oscillates about W_0 on the wavy surface, the bit advances at the ROP."""
    bit = RollerConeBit()
    w = rpm_to_rad_s(np.array([180.0]))
    r = fem_sim.simulate(sm_axial, bit, w, perturbation_m_per_s=0.0, t_end=6.0)
    assert not r.diverged.any()
    assert np.mean(r.wob[0, -2000:]) == pytest.approx(100e3, rel=0.1)
    assert r.metrics.mean_rop_m_per_s[0] == pytest.approx(bit.rop(100e3, w[0]), rel=0.1)


def test_diverged_runs_have_status_not_nan(sm_axial):
    """A step far beyond RK4's stability limit blows up: status 1 and inf metrics, no NaN."""
    r = fem_sim.simulate(sm_axial, PDCBit(), rpm_to_rad_s(np.array([150.0, 150.0])),
                         dt=2e-2, t_end=5.0)
    assert r.diverged.all()
    assert np.all(r.status > 0)
    for name in ("axial_velocity_amplitude_mm_per_s", "stick_slip_severity", "mean_rop_m_per_s"):
        v = getattr(r.metrics, name)
        assert not np.any(np.isnan(v)) and np.all(np.isinf(v))
    assert not np.any(np.isnan(r.bit_velocity_amplitude_mm_per_s))


def test_stick_slip_no_backward_spin(sm_axial):
    """Low speed start-up on a Coulomb bit: the bit sticks and slips and never spins backwards."""
    bit = PDCBit(friction_law="coulomb")
    r = fem_sim.simulate(sm_axial, bit, rpm_to_rad_s(np.array([20.0])), initial="startup",
                         t_end=20.0, perturbation_m_per_s=0.0)
    assert not r.diverged.any()
    assert np.all(r.bit_speed[0] >= 0.0)
    assert np.all(np.diff(r.bit_angle[0]) >= 0.0)
    assert r.metrics.stick_slip_severity[0] > 1.0      # sticks: w from 0 to > 2 w_d


def test_step_halving_converges(bha_model):
    """Bit-bounce limit cycles below the onset (40 and 90 rpm, 134 MN/m): the axial amplitude
    changes by under 3 % when the default step is halved (near the onset, ~95 rpm, the
    bouncing is irregular and no step converges a single run's amplitude).

    On the 40 Hz reduction, whose cycles are regular: with the default 120 Hz cut-off the
    bit-bounce cycles pick up the higher modes and turn irregular (the window amplitude then
    moves by about 5 % from step to step, with no trend), which tests the model, not the
    integrator."""
    sm_axial = fem_sim.prepare(bha_model, lateral=False, cutoff_hz=40.0)
    w = rpm_to_rad_s(np.array([40.0, 90.0]))
    kw = dict(perturbation_m_per_s=5e-3, t_end=20.0, window_s=5.0, record=False)
    dt = fem_sim.default_step(sm_axial, PDCBit().k_c)
    a = fem_sim.simulate(sm_axial, PDCBit(), w, dt=dt, **kw)
    b = fem_sim.simulate(sm_axial, PDCBit(), w, dt=dt / 2, **kw)
    amp_a = a.metrics.axial_velocity_amplitude_mm_per_s
    amp_b = b.metrics.axial_velocity_amplitude_mm_per_s
    assert np.all(amp_a > 5.0)                            # real limit cycles (mm/s)
    assert np.all(a.metrics.off_bottom_fraction > 0.05)   # with bit-bounce
    assert np.all(np.abs(amp_a - amp_b) / amp_b < 0.03)


def test_bad_input_names_the_key(sm_axial, sm_lat):
    bit = PDCBit()
    with pytest.raises(ValueError, match="speed_rad_s"):
        fem_sim.simulate(sm_axial, bit, [-1.0])
    with pytest.raises(ValueError, match="static_load"):
        fem_sim.simulate(sm_axial, bit, [10.0], static_load=50e3)   # below W_f = 84 kN
    with pytest.raises(ValueError, match="initial"):
        fem_sim.simulate(sm_axial, bit, [10.0], initial="flying")
    with pytest.raises(ValueError, match="lateral"):
        fem_sim.simulate(sm_axial, bit, [10.0], lateral=True)
    with pytest.raises(ValueError, match="formation_stiffness"):
        fem_sim.simulate(sm_axial, bit, [10.0, 11.0], formation_stiffness=[1e8, 2e8, 3e8])
    with pytest.raises(ValueError, match="record_nodes"):
        fem_sim.simulate(sm_lat, bit, [10.0], record_nodes=[999])
    with pytest.raises(ValueError, match="model"):
        fem_sim.prepare("not a model")


def test_chebyshev_fem_onset_matches_fem_simulation():
    """Acceptance: the Chebyshev/D-subdivision onset of the FEM-BHA linear delay
    model (state-dependent delay linearised) and the FEM simulator's onset agree within 3 % at
    W_0 = 120 kN; the deviation at 100 kN is printed (and held to the same bound)."""
    from dfwopt.models.fem import linear as fem_linear
    from dfwopt.core.units import rad_s_to_rpm
    model = fem.assemble(fem.seed_bha_spec(n_elements=16))
    bit = PDCBit()
    sm = fem_sim.prepare(model, lateral=False, cutoff_hz=40.0)
    red = fem_linear.bit_reduction(model, cutoff_hz=40.0)
    k = np.array([67e6, 134.4e6])
    for W0 in (120e3, 100e3):
        ch = fem_linear.stability_chart(red, bit, [1.0], k_c=k, static_load=W0,
                                        linearise_delay=True)
        lin = rad_s_to_rpm(ch.onset_speed_rad_s)
        on = fem_simulated_onset_rpm(sm, bit, k, 0.95 * lin, 1.08 * lin, static_load=W0,
                                         tol_rpm=0.5, per_round=5, t_end=20.0)
        assert on.bracket_ok.all()
        dev = 100 * (on.onset_rpm - lin) / lin
        print(f"W_0 = {W0 / 1e3:g} kN: Chebyshev {lin}, simulation {on.onset_rpm}, "
              f"deviation {dev} %")
        assert np.all(np.abs(dev) < 3.0)


def test_onset_converged_in_the_cutoff(bha_model):
    """The simulated FEM-BHA onset at 134.4 MN/m with the default 40 Hz Craig-Bampton cut-off
    and with 100 Hz agree to the bisection bracket (0.5 rpm)."""
    bit = PDCBit()
    on = []
    for cut in (40.0, 100.0):
        sm = fem_sim.prepare(bha_model, lateral=False, cutoff_hz=cut)
        r = fem_simulated_onset_rpm(sm, bit, [134.4e6], [90.0], [110.0], tol_rpm=0.5,
                                        per_round=5, t_end=20.0)
        assert r.bracket_ok.all()
        on.append(r.onset_rpm[0])
    assert abs(on[0] - on[1]) <= 0.5
    assert 95.0 < on[0] < 105.0          # docs/theory/fem.md: ~90-100 rpm with 5 % damping


def test_stabilisers_with_clearance_hold_the_string_off_the_wall():
    """Three stabilisers with 3 mm clearance (contact elements, 50 MN/m, 600 N s/m each) at the
    bottom, middle and top of the BHA keep the unbalanced collar's mid node off the wall that
    it hits without them."""
    bit = PDCBit()
    L = fem.lumped_equivalent_section(n_elements=16).length
    stabs = tuple(fem.Stabiliser(depth=d, stiffness=5e7, damping=600.0, clearance=3e-3)
                  for d in (0.05 * L, 0.5 * L, 0.95 * L))
    model = fem.assemble(fem.seed_bha_spec(n_elements=16, bit_lateral="free",
                                           stabilisers=stabs))
    assert np.all(model.stabiliser_clearance == 3e-3)
    sm = fem_sim.prepare(model)
    mid = model.node_at(0.5 * L)
    r = fem_sim.simulate(sm, bit, [rpm_to_rad_s(150.0)], lateral=True, eccentricity=3e-3,
                         wob_inclination=0.0, t_end=4.0, record_nodes=[mid])
    assert not r.diverged.any()
    clear = bit.radius - 0.5 * model.node_outer_diameters[mid]
    orbit = np.hypot(r.lateral_x[0, 0], r.lateral_y[0, 0])
    assert orbit.max() < 0.5 * clear
    assert orbit.max() > 3e-3                  # it did reach its stabiliser's clearance


# ------------------------------------------------- verification inputs
def test_off_bottom_time_counts_from_judge_time_to_the_end(sm_axial):
    """The FEM kernel fills A_NOFFRUN (metrics.off_bottom_time_s) as the lumped kernel does:
    off-bottom steps from ``judge_from_s`` to the end, not only in the window. Below the onset a
    large kick ends in bit-bounce: time off bottom > 0, at least the window's share, and 0 when
    judged from the end of the run; a steady run well above the onset never leaves bottom."""
    w = rpm_to_rad_s(np.array([60.0, 60.0, 200.0]))
    r = fem_sim.simulate(sm_axial, PDCBit(), w, perturbation_m_per_s=[2e-2, 2e-2, 1e-3],
                         judge_from_s=[0.0, 8.0, 0.0], t_end=8.0, window_s=4.0, record=False)
    assert not r.diverged.any()
    m = r.metrics
    assert m.off_bottom_fraction[0] > 0.0
    assert m.off_bottom_time_s[0] >= m.off_bottom_fraction[0] * 4.0 - 2 * r.dt
    assert m.off_bottom_time_s[0] <= 8.0 + r.dt
    assert m.off_bottom_time_s[1] <= r.dt            # judged from the last step only
    assert m.off_bottom_time_s[2] == 0.0
    # start-up: judged from the end of the ramp by default
    s = fem_sim.simulate(sm_axial, PDCBit(), w[:1], initial="startup", ramp_s=2.0, t_end=4.0,
                         record=False)
    assert np.isfinite(s.metrics.off_bottom_time_s).all()


def test_scenario_inputs_start_where_they_say():
    """depth_of_cut_step, prior k_c (formation change) and the sprung-mass kick on the FEM:
    the depth of cut at t = 0 is (1 + f) d_ss, the prior formation's steady depth of cut acts
    in the new one, and an attachment kick of -1 mm/s moves the centre of mass by
    -1 mm/s x m_f / m_tot."""
    from dfwopt.models.lumped.params import PPMD
    pp = PPMD.from_ratios(87e3, 0.15, 30.0, 0.3)
    m = fem.assemble(fem.seed_bha_spec(n_elements=8,
                                       attachments=(fem.Attachment.from_ppmd(265.8, pp),)))
    sm = fem_sim.prepare(m, lateral=False)
    w = rpm_to_rad_s(np.full(4, 140.0))
    r = fem_sim.simulate(sm, PDCBit(), w, formation_stiffness=80e6, perturbation_m_per_s=0.0,
                         sprung_kick_m_per_s=[0, 0, 0, -1e-3], depth_of_cut_step=[0, 0.5, 0, 0],
                         prior_formation_stiffness=[80e6, 80e6, 120e6, 80e6], t_end=0.5,
                         record_dt=1e-3)
    d_ss = (100e3 - 0.15 * 5e-3 * 112e6) / (80e6 / 8)
    assert r.depth_of_cut[0, 0] == pytest.approx(d_ss, rel=1e-9)
    assert r.depth_of_cut[1, 0] == pytest.approx(1.5 * d_ss, rel=1e-6)
    assert r.depth_of_cut[2, 0] == pytest.approx((100e3 - 84e3) / (120e6 / 8), rel=1e-6)
    v0 = r.axial_velocity[0, 0]
    assert r.axial_velocity[3, 0] - v0 == pytest.approx(-1e-3 * pp.mass / m.total_mass,
                                                        rel=1e-3)
    with pytest.raises(ValueError, match="only with initial='steady'"):
        fem_sim.simulate(sm, PDCBit(), w[:1], initial="startup", depth_of_cut_step=0.1,
                         t_end=0.1)
