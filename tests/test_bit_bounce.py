"""Bit-bounce orbits of the lumped drilling model (dfwopt.analysis.bit_bounce)."""
import math

import numpy as np
import pytest

from dfwopt.analysis import bifurcation as bf
from dfwopt.analysis import bit_bounce as bb
from dfwopt.analysis.onset import linear_onset_rpm
from dfwopt.models.bits import PDCBit
from dfwopt.models.lumped.params import BHA
from dfwopt.sim.lumped import simulate
from dfwopt.core.units import rpm_to_rad_s

BHA0 = BHA()
KC = 134.4e6


@pytest.fixture(scope="module")
def hopf():
    return bb.hopf_points(BHA0, PDCBit(), KC, onset_only=True)[0]


@pytest.fixture(scope="module")
def flow(hopf):
    return bb.BitBounceFlow(BHA0, PDCBit().with_stiffness(KC), speed_rpm=hopf.speed_rpm,
                            formation_stiffness_n_per_m=KC, period_s=2 * math.pi / hopf.omega)


def test_hopf_point_is_the_onset_of_the_linearised_delay_model_within_0_1_rpm(hopf):
    # the Stribeck-free linearisation with the state-dependent delay (an independent solve:
    # one batched Chebyshev stability grid) and the seed's axial model
    sd = linear_onset_rpm([KC], BHA0, PDCBit(), state_delay=True).onset_rpm[0]
    assert abs(hopf.speed_rpm - sd) < 0.1
    assert hopf.seed_axial_onset_rpm == pytest.approx(
        linear_onset_rpm([KC], BHA0, PDCBit()).onset_rpm[0])
    assert 0.1 < hopf.seed_axial_onset_rpm - hopf.speed_rpm < 0.5
    assert hopf.unstable_below and hopf.abscissa_slope < 0
    # the crossing frequency is near the axial frequency sqrt(k_c / m) (Hopf of bit-bounce)
    assert hopf.omega == pytest.approx(math.sqrt(KC / BHA0.mass), rel=0.5)


def test_steady_drilling_is_a_fixed_point_of_the_flow_for_any_time(flow, hopf):
    u = flow.equilibrium(hopf.speed_rpm)
    Y = flow(np.repeat(u[None], 3, 0), np.array([0.05, 0.1132, 0.2]), np.full(3, hopf.speed_rpm))
    assert np.max(np.abs(Y - u)) < 1e-10


def test_flow_equals_the_simulator_from_the_same_start(flow, hopf):
    """A kicked steady start run by the simulator for 2 s, then its state advanced 0.3 s by
    the flow and by the simulator: the same state to the interpolation error of the history."""
    w = rpm_to_rad_s(np.array([hopf.speed_rpm]))
    r, st = simulate(BHA0, flow.bit, w, formation_stiffness=[KC], t_end=2.0,
                     perturbation_m_per_s=5e-3, return_state=True, record=False,
                     dt=flow.h)
    u0 = flow.state_of(st)[0]
    r2, st2 = simulate(BHA0, flow.bit, w, formation_stiffness=[KC], t_end=2.0 + flow.steps * flow.h,
                       perturbation_m_per_s=5e-3, return_state=True, record=False, dt=flow.h)
    u1 = flow.state_of(st2)[0]
    Y = flow(u0[None], np.array([flow.steps * flow.h]), np.array([hopf.speed_rpm]))[0]
    assert np.max(np.abs(Y - u1)) < 2e-3 * max(1.0, np.max(np.abs(u1)))


def test_flow_rejects_a_history_shorter_than_a_blade_pitch(flow, hopf):
    u = flow.equilibrium(hopf.speed_rpm)
    u[flow._hist["hp"]] *= 0.2      # the bit turned a fifth as far: the delay is not covered
    assert np.all(np.isnan(flow(u[None], np.array([0.1]), np.array([hopf.speed_rpm]))))


def test_the_large_bounce_cycle_of_a_simulation_converges_and_is_stable():
    br = bb.continue_in(BHA0, PDCBit(), speed_rpm=140.0, formation_stiffness_n_per_m=KC,
                        p_range=(130.0, 141.0), max_points=3)
    o = br.branch.orbits[0]
    assert o.converged and o.stable and o.tags["off_bottom"]
    # the amplitude the brute-force simulation shows (about 26 mm/s at 140 rpm)
    assert br.amplitude_m_per_s()[0] == pytest.approx(0.0262, rel=0.05)
    rows = br.rows()
    assert set(rows[0]) == {"parameter_value", "amplitude_m_per_s", "period_s", "stable",
                            "max_multiplier_abs", "off_bottom", "label"}


def test_branch_from_the_hopf_point_starts_at_zero_amplitude_and_grows(flow, hopf):
    br = bb.bounce_branch(flow, hopf, (120.0, 160.0), max_points=8)
    A = br.amplitude_m_per_s()
    assert br.origin == "hopf" and br.rows()[0]["label"] == "hopf"
    assert A[0] < 1e-3 and np.all(np.diff(A) > 0)
    assert abs(br.branch.orbits[0].p - hopf.speed_rpm) < 0.01
    assert br.branch.orbits[0].T == pytest.approx(2 * math.pi / hopf.omega, rel=1e-3)


def test_contact_band_zero_is_the_seeds_law_and_a_band_softens_only_the_wear_flat_term():
    from dfwopt.models import bits
    b = PDCBit()
    bp0 = b.kernel_parameters()
    bp1 = PDCBit(contact_band=1e-4).kernel_parameters()
    d = 4e-5
    w0, t0, c0 = bits.pdc_forces(bp0, 0, d, 10.0)
    w1, t1, c1 = bits.pdc_forces(bp1, 0, d, 10.0)
    g = (0.4 ** 2) * (3 - 0.8)
    assert w0 == pytest.approx(b.cutting_wob_per_depth * d + b.friction_wob)
    assert w1 == pytest.approx(b.cutting_wob_per_depth * d + b.friction_wob * g)
    assert bits.pdc_forces(bp1, 0, 2e-4, 10.0) == bits.pdc_forces(bp0, 0, 2e-4, 10.0)


def test_sweep_up_from_a_bounce_keeps_bouncing_above_the_onset_and_down_from_steady_does_not(hopf):
    b = PDCBit().with_stiffness(KC)
    speeds = np.array([136.0, 140.0, 144.0])
    up, _ = bb.sweep(BHA0, b, KC, speeds, start="bounce")
    down, _ = bb.sweep(BHA0, b, KC, speeds[::-1], start="steady")
    assert np.all(up.off_bottom_fraction > 0) and np.all(up.amplitude_m_per_s > 0.015)
    assert np.all(down.amplitude_m_per_s < 1e-4)      # above the onset: steady stays steady
    assert up.last_bouncing_rpm() == 144.0 and math.isnan(down.last_bouncing_rpm())


@pytest.mark.slow
def test_bare_bha_is_subcritical_and_the_computed_end_of_bouncing_meets_the_sweep_within_1_rpm():
    r = bb.bistability(BHA0, PDCBit(), KC, small_points=40, large_points=60)
    assert r.criticality == "subcritical"
    assert abs(r.hopf.speed_rpm - 132.48) < 0.05
    # unstable cycles above the onset: the bit first leaves the bottom on them well above it
    assert r.grazing_rpm > r.hopf.speed_rpm + 10
    # the stable bounce branch ends far above the onset (the bistable band), and the
    # brute-force sweep up from a bounce stops bouncing within one 1-rpm step of it
    assert r.bistable_band_rpm is not None and r.fold_speed_rpm > r.hopf.speed_rpm + 20
    last = r.up.last_bouncing_rpm()
    assert abs(r.fold_speed_rpm - last) <= 1.0
    # sweeping down from steady drilling: steady everywhere above the onset (below it the
    # growth from a 0.1 mm/s kick is slow and may not show within the 8 s dwells)
    d = r.down
    assert np.all(d.off_bottom_fraction[d.speeds_rpm > r.hopf.speed_rpm] == 0)
    assert r.up.speeds_rpm[0] < r.hopf.speed_rpm and r.up.off_bottom_fraction[0] > 0
    # the small branch: unstable above the onset, the first orbits near the Hopf period
    assert any((not o.stable) and o.p > r.hopf.speed_rpm + 5 for o in r.small.branch.orbits)


def test_first_loss_reads_the_first_run_of_stable_orbits():
    class O:
        def __init__(self, p, stable):
            self.p, self.stable = p, stable

    class E:
        def __init__(self, kind, index, p, confirmed=True):
            self.kind, self.index, self.p, self.confirmed = kind, index, p, confirmed

    def branch(orbs, events):
        return bb.BounceBranch(flow=None, branch=bf.Branch(orbits=tuple(orbs),
                                                            events=tuple(events),
                                                            stop_reason="test"),
                               origin="simulation", wall_s=0.0)

    b = branch([O(1, True), O(2, True), O(3, False), O(2.5, True)],
               [E("torus", 1, 2.4, False), E("fold", 1, 2.6)])
    assert b.first_loss() == (2.6, "fold")
    assert branch([O(1, False)], []).first_loss()[1] == "unstable"
    assert branch([O(1, True), O(2, True)], []).first_loss() == (2.0, "budget")
    assert branch([O(1, True), O(2, False)], []).first_loss() == (1.0, "unlocated")


def test_the_unstable_cycle_above_the_onset_is_the_basin_boundary_scale(flow, hopf):
    from dfwopt.verification.basin import basin_margins
    br = bb.bounce_branch(flow, hopf, (120.0, 160.0), max_points=40)
    c = bb.boundary_cycle(br, hopf.speed_rpm + 5.0)
    assert c is not None and not c.orbit.stable
    # the cycle grazes the rock (its depth-of-cut swing is about the steady depth)
    assert 0.9 < c.depth_fraction < 1.3
    m = basin_margins(BHA0, flow.bit.__class__().with_stiffness(KC), [None],
                      (rpm_to_rad_s(c.speed_rpm), KC))
    # the cycle lies on the boundary: the bisected kick is of its size (here 3.3 vs 4.4 mm/s)
    ratio = c.velocity_amplitude_m_per_s / float(m.velocity_m_per_s[0])
    assert 0.5 < ratio < 1.0


@pytest.mark.slow
def test_lightest_globally_stable_ppmd_at_105_rpm_lies_above_the_linear_answer():
    from dfwopt.models.lumped.params import PPMD
    g = bb.lightest_globally_stable_mass(
        BHA0, PDCBit(), PPMD(mass=13050.0, stiffness=4.21e7, damping=3.44e5), speed_rpm=105.0,
        formation_stiffness_n_per_m=KC, mass_range_kg=(4000.0, 30000.0))
    # the Hopf point in the mass: steady drilling at 105 rpm is linearly stable above it
    assert 12000 < g.hopf_mass_kg < 16000
    # bouncing persists well above it (a stable bounce cycle beside stable steady drilling)
    assert g.sweep_last_bouncing_kg > g.hopf_mass_kg + 3000
    assert abs(g.mass_kg - g.sweep_last_bouncing_kg) < 1500


@pytest.mark.slow
def test_a_differently_discretised_shooting_finds_the_same_subcritical_cycle(hopf):
    """The criticality's independent route: half the step and half the history spacing."""
    out = []
    for steps, hist in ((None, 4e-3), (2 * round(2 * math.pi / hopf.omega / 1e-3), 2e-3)):
        fl = bb.BitBounceFlow(BHA0, PDCBit().with_stiffness(KC), speed_rpm=hopf.speed_rpm,
                              formation_stiffness_n_per_m=KC,
                              period_s=2 * math.pi / hopf.omega, steps=steps,
                              history_step_s=hist)
        br = bb.bounce_branch(fl, hopf, (120.0, 160.0), max_points=40)
        out.append(bb.boundary_cycle(br, hopf.speed_rpm + 5.0))
    a, b = out
    assert a is not None and b is not None
    assert not a.orbit.stable and not b.orbit.stable       # unstable above the onset: subcritical
    assert a.velocity_amplitude_m_per_s == pytest.approx(b.velocity_amplitude_m_per_s, rel=0.03)
    assert a.orbit.T == pytest.approx(b.orbit.T, rel=1e-3)


def test_roller_cone_forced_orbits_are_the_closed_form_forced_response_with_and_without_ppmd():
    from dfwopt.analysis.onset import roller_cone_forced_velocity
    from dfwopt.models.bits import RollerConeBit
    from dfwopt.models.lumped.params import PPMD
    bit = RollerConeBit()
    kc = bit.formation_stiffness
    # away from the undamped collar's resonances with the forcing (sqrt(k_c / m) T = 2 pi k:
    # 81, 108 rpm, ...), where its forced orbit is not isolated
    sp = np.array([60.0, 70.0, 95.0])
    for ratio in (0.0, 0.15):
        f = PPMD.from_ratios(BHA0.mass, ratio, 30.0, 0.3) if ratio else None
        br = bb.forced_response(BHA0, bit, kc, sp, ppmd=f)
        assert len(br.branch.orbits) == 3 and br.origin == "forced"
        lin = roller_cone_forced_velocity(BHA0.mass, bit, kc, sp, ratio, 0.0)
        # in contact the law is linear but for the friction torque and the ROP: within 1 %
        assert np.allclose(br.amplitude_m_per_s(), lin, rtol=0.01)
        assert not any(o.tags["off_bottom"] for o in br.branch.orbits)
        for o in br.branch.orbits:
            assert o.T == pytest.approx(2 * math.pi / rpm_to_rad_s(o.p), rel=1e-12)
            mu = abs(o.max_multiplier)
            # undamped collar: neutral (on the circle); with the PPMD: asymptotically stable
            assert (abs(mu - 1.0) < 1e-3) if f is None else (mu < 0.999)


@pytest.mark.parametrize("parameter, p0", [("formation_stiffness_n_per_m", KC),
                                           ("static_load_n", BHA0.static_load)])
def test_bounce_cycles_continue_in_other_scalars_of_the_problem(parameter, p0):
    br = bb.continue_in(BHA0, PDCBit(), speed_rpm=140.0, formation_stiffness_n_per_m=KC,
                        parameter=parameter, p_range=(0.8 * p0, 1.2 * p0), max_points=4)
    o = br.branch.orbits
    assert len(o) == 4 and all(x.converged for x in o)
    assert o[0].p == pytest.approx(p0) and max(abs(x.p - p0) for x in o) > 1e-3 * p0
    assert br.flow.p_reference == pytest.approx(p0)
