"""Tests of dfwopt.amb: the seed's Table 5.7 loop, its blocks, NLP, certificate and simulator."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from dfwopt.models.rotor import blocks
from dfwopt.amb.certificate import certify_decay_rate
from dfwopt.amb.gains import (SENSITIVITY_OMEGA, noise_rms, select_gains, smoothed_abscissa,
                              smoothed_sensitivity_peak, subsystem_affine)
from dfwopt.sim.levitation import BHAMotion, discretise, harmonic_bha_motion, simulate
from dfwopt.models.rotor.loop import (AXIAL, RADIAL, axis_params, closed_loop, equivalent_damping,
    equivalent_stiffness, iso_zone, spectral_abscissa)
from dfwopt.models.rotor.rigid import FlywheelRotor, radial_rotor_matrices
from dfwopt.amb.spec import AMBSpec
from dfwopt.core.errors import InfeasibleError, ProblemError, VerificationError
from dfwopt.core.schema import build

SPEC = AMBSpec()
ROTOR = FlywheelRotor.seed()


def table_loop(spec=SPEC, **kw):
    return closed_loop(ROTOR, axis_params(spec, "radial"), axis_params(spec, "axial"),
                       spec.spin_speed, **kw)


# ----------------------------------------------------------------------------- seed numbers
@pytest.mark.parametrize("which, k_ref, c_ref", [("radial", 6.23e5, 2.63e4),
                                                  ("axial", 5.82e7, 2.06e4)])
def test_equivalent_stiffness_and_damping_match_seed(which, k_ref, c_ref):
    """(5.2), (5.3) with Table 5.7 give the seed's section 5.4/5.5 values (3 digits)."""
    ax = getattr(SPEC, which)
    K = equivalent_stiffness(ax.proportional_gain, ax.current_stiffness,
                             SPEC.amplifier_overall_gain, SPEC.sensor_gain, ax.position_stiffness)
    C = equivalent_damping(ax.derivative_gain, ax.current_stiffness,
                           SPEC.amplifier_overall_gain, SPEC.sensor_gain)
    assert K == pytest.approx(k_ref, rel=2e-3)
    assert C == pytest.approx(c_ref, rel=2e-3)
    assert ax.position_stiffness < 0


def test_table_5_7_loop_is_stable_radially_and_axially_at_30000_rpm():
    loop = table_loop()
    assert SPEC.spin_speed == pytest.approx(30000 * math.pi / 30)
    radial = spectral_abscissa(loop.subsystem_matrix(RADIAL))
    axial = spectral_abscissa(loop.subsystem_matrix(AXIAL))
    assert radial < -20.0 and axial < -5.0
    # the subsystems are exactly the uncoupled blocks of the full loop
    full = np.sort_complex(np.linalg.eigvals(loop.A))
    parts = np.sort_complex(np.concatenate([np.linalg.eigvals(loop.subsystem_matrix(RADIAL)),
                                            np.linalg.eigvals(loop.subsystem_matrix(AXIAL))]))
    assert np.allclose(full, parts, rtol=1e-8, atol=1e-6)


def test_reversed_or_too_small_gains_destabilise():
    """The sign convention matters: negative gains, or G_p below -K_x/(K_i K_s), are unstable."""
    for gp, gd in ((-0.75, -0.0024), (0.6, 0.0024)):
        loop = closed_loop(ROTOR, axis_params(SPEC, "radial", gp, gd), axis_params(SPEC, "axial"),
                           SPEC.spin_speed)
        assert spectral_abscissa(loop.subsystem_matrix(RADIAL)) > 0


def test_axial_loop_matches_python_control_interconnection():
    """The hand-assembled axial loop has the poles of control.feedback(plant, controller)."""
    control = pytest.importorskip("control")
    p = axis_params(SPEC, "axial")
    sens = control.ss(*blocks.position_sensor(p.k_s, p.tau_s))
    ctrl = control.ss(*p.controller())
    amp = control.ss(*blocks.power_amplifier(p.k_pa, p.gamma, p.inductance, p.resistance))
    plant = control.tf([-p.k_i], [ROTOR.mass, 0.0, p.k_x])   # z / i with f = -K_i i - K_x z
    loop = control.feedback(plant, amp * ctrl * sens, sign=+1)  # e = +v_s (module docstring)
    ref = np.sort_complex(control.poles(loop))
    ours = np.sort_complex(np.linalg.eigvals(table_loop().subsystem_matrix(AXIAL)))
    assert ref.size == ours.size
    assert np.allclose(ref, ours, rtol=1e-6)


# ----------------------------------------------------------------------------- blocks
def test_pd_rolloff_is_eq_2_7():
    gp, gd, tau = 0.75, 0.0024, 1 / 13000
    w = np.array([1.0, 300.0, 5000.0, 4e4])
    s = 1j * w
    ref = ((gd / tau**2 + gp / tau) * s + gp / tau**2) / (s**2 + 2 / tau * s + 1 / tau**2)
    assert np.allclose(blocks.freqresp(blocks.pd_rolloff(gp, gd, tau), w), ref, rtol=1e-12)


def test_notch_lead_lag_amplifier_sensor_closed_forms():
    wf = 2 * math.pi * 500
    nf = blocks.notch(wf, 20.0)
    assert abs(blocks.freqresp(nf, wf)[0]) < 1e-9
    assert blocks.freqresp(nf, 0.0)[0] == pytest.approx(1.0, abs=1e-12)
    # -3 dB width of the notch is wf / Q
    assert abs(blocks.freqresp(nf, wf * (math.sqrt(1 + 1 / 1600) + 1 / 40))[0]) == \
        pytest.approx(1 / math.sqrt(2), rel=1e-6)
    ll = blocks.lead_lag(2.0, 100.0, 400.0)
    assert blocks.freqresp(ll, 0.0)[0].real == pytest.approx(0.5)
    pa = blocks.power_amplifier(942.0, 0.997, 0.15, 2.0)
    assert blocks.freqresp(pa, 0.0)[0].real == pytest.approx(942 / (2 + 0.997 * 942))
    ps = blocks.position_sensor(7840.0, 1 / 31000)
    assert abs(blocks.freqresp(ps, 31000.0)[0]) == pytest.approx(7840 / math.sqrt(2))
    assert blocks.actuator_force(1.0, 1e-4, 1400.0, -7.609e6) == pytest.approx(-1400 + 760.9)
    with pytest.raises(ValueError, match="tau"):
        blocks.pd_rolloff(1.0, 1.0, -1.0)


def test_axial_sensitivity_at_low_frequency_is_static_closed_form():
    """|S(0)| = 1/|1 - beta|, beta = -G_p K_s K_i k_PA/(R + gamma k_PA) / K_x (ISO 14839-3)."""
    loop = table_loop()
    p = axis_params(SPEC, "axial")
    H = loop.freqresp("v_c", "d", [1e-3])[0, 4, 4]
    S = abs(1 + H * p.k_pa)
    beta = -p.gp * p.k_s * p.k_i * (p.k_pa / (p.resistance + p.gamma * p.k_pa)) / p.k_x
    assert S == pytest.approx(1 / abs(1 - beta), rel=1e-4)
    assert [iso_zone(x) for x in (2.9, 3.5, 4.5, 5.1)] == ["A", "B", "C", "D"]


# ----------------------------------------------------------------------------- rotor
def test_hollow_cylinder_inertias_and_conical_whirl_closed_form():
    r = FlywheelRotor.from_hollow_cylinder(0.1, 0.05, 1.0, 8000.0, bearing_offset=0.1)
    m = 8000 * math.pi * (0.01 - 0.0025)
    assert r.mass == pytest.approx(m)
    assert r.polar_inertia == pytest.approx(m * 0.0125 / 2)
    assert r.transverse_inertia == pytest.approx(m * (3 * 0.0125 + 1) / 12)
    assert r.bearing_a_position == pytest.approx(0.4) and r.bearing_b_position == -0.4
    # springs k at A and B: conical whirl It w^2 -+ Ip W w - 2 k a^2 = 0
    k, spin = 1e6, 3000.0
    M, G = radial_rotor_matrices(r, spin)
    T = r.bearing_matrix()
    K = T.T @ (k * np.eye(4)) @ T
    A = np.block([[np.zeros((4, 4)), np.eye(4)],
                  [-np.linalg.solve(M, K), -np.linalg.solve(M, G)]])
    w = np.sort(np.abs(np.linalg.eigvals(A).imag))[::2]
    kt, it, ip = 2 * k * 0.16, r.transverse_inertia, r.polar_inertia
    conical = sorted([(ip * spin + math.sqrt((ip * spin)**2 + 4 * it * kt)) / (2 * it),
                      (-ip * spin + math.sqrt((ip * spin)**2 + 4 * it * kt)) / (2 * it)])
    assert np.allclose(sorted([w[0], w[2], w[3]]), sorted(conical + [math.sqrt(2 * k / m)]),
                       rtol=1e-9)
    with pytest.raises(ValueError, match="inner_radius"):
        FlywheelRotor.from_hollow_cylinder(0.05, 0.1, 1.0, 8000.0)


def test_seed_rotor_is_table_5_6():
    assert ROTOR.mass == 132.0
    assert 2 * ROTOR.outer_radius / 0.0254 == pytest.approx(6.9)
    assert 2 * ROTOR.inner_radius / 0.0254 == pytest.approx(4.9)
    assert ROTOR.length / 0.3048 == pytest.approx(4.4)


# ----------------------------------------------------------------------------- spec
def test_spec_builds_from_toml_with_units_and_rejects_bad_keys():
    s = build(AMBSpec, {"spin_speed": "30000 rpm", "catcher_clearance": "0.35 mm",
                        "radial": {"derivative_gain": "2.4 ms"}, "objective": "min_displacement"},
              "x.toml", "amb")
    assert s.spin_speed == pytest.approx(3141.5926535)
    assert s.radial.derivative_gain == pytest.approx(0.0024)
    assert s.axial.proportional_gain == 6.0 and s.catcher_clearance == pytest.approx(3.5e-4)
    # the optional lead/lag defaults to a pure lead (unit DC gain, so (5.2) still holds)
    assert s.lead_lag_gain * s.lead_lag_zero / s.lead_lag_pole == pytest.approx(1.0)
    with pytest.raises(ProblemError, match="amb.radial.position_stiffness"):
        build(AMBSpec, {"radial": {"position_stiffness": "7e6 N/m"}}, "x.toml", "amb")
    with pytest.raises(ProblemError, match="did you mean 'decay_rate'"):
        build(AMBSpec, {"decay_rat": 10}, "x.toml", "amb")
    with pytest.raises(ProblemError, match="unknown scenario"):
        build(AMBSpec, {"scenarios": ["nominal", "earthquake"]}, "x.toml", "amb")


# ----------------------------------------------------------------------------- NLP pieces
def test_eigenvalue_and_noise_gradients_match_finite_differences():
    aff = subsystem_affine(SPEC, ROTOR, AXIAL)
    g0 = np.array([6.0, 0.00181])
    Bn = aff.B["n"][:, [4]]
    for k, h in ((0, 1e-6), (1, 1e-9)):
        g1 = g0.copy()
        g1[k] += h
        v0, d0 = smoothed_abscissa(aff.A(g0), list(aff.dA), 2.0)
        v1, _ = smoothed_abscissa(aff.A(g1), list(aff.dA), 2.0)
        assert d0[k] == pytest.approx((v1 - v0) / h, rel=1e-4)
        f = lambda g: noise_rms(aff.A(g), list(aff.dA), Bn, aff.C("v_pa", g)[4],  # noqa: E731
                                [aff.dC["v_pa"][j][4] for j in (0, 1)], 1e-9)
        n0, dn = f(g0)
        assert dn[k] == pytest.approx((f(g1)[0] - n0) / h, rel=1e-3)
        fs = lambda g: smoothed_sensitivity_peak(  # noqa: E731
            aff.A(g), list(aff.dA), aff.C("v_c", g)[4], [aff.dC["v_c"][j][4] for j in (0, 1)],
            aff.B["d"][:, 4], SPEC.amplifier_forward_gain, SENSITIVITY_OMEGA)
        s0, ds = fs(g0)
        assert ds[k] == pytest.approx((fs(g1)[0] - s0) / h, rel=1e-3)
    assert smoothed_abscissa(aff.A(g0), list(aff.dA), 2.0)[0] >= \
        spectral_abscissa(aff.A(g0))


def test_gain_nlp_meets_its_constraints():
    d = select_gains(SPEC, ROTOR)
    assert d.status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    loop = closed_loop(ROTOR, axis_params(SPEC, "radial", d.radial_gp, d.radial_gd),
                       axis_params(SPEC, "axial", d.axial_gp, d.axial_gd), SPEC.spin_speed)
    for part in (RADIAL, AXIAL):
        assert -spectral_abscissa(loop.subsystem_matrix(part)) >= SPEC.decay_rate * (1 - 1e-6)
    for name, c in d.constraints.items():
        if c.get("sense", "<=") == "<=":
            assert c["value"] <= c["bound"] + 1e-6 * max(1.0, abs(c["bound"])), name
        else:
            assert c["value"] >= c["bound"] * (1 - 1e-6), name
    assert d.constraints["sensitivity_z"]["value"] <= SPEC.max_sensitivity + 1e-6
    # the objective moved the design: stiffer than Table 5.7 in both subsystems
    assert d.radial_gp > SPEC.radial.proportional_gain
    assert d.axial_gd > SPEC.axial.derivative_gain  # Table 5.7 axial decays at 7 1/s only
    # max stiffness is held back by the damping asked of the rigid-body modes (AF <= 2.5,
    # critically damped in API's sense), at the design speed and with the notch held at the
    # bottom of the operating range: some decay-rate constraint binds, and every rotor mode
    # of the radial loop at the design speed is at least that damped
    assert any(c["binding"] for n, c in d.constraints.items() if n.startswith("decay_rate_"))
    lam = np.linalg.eigvals(loop.subsystem_matrix(RADIAL))
    rotor_modes = lam[np.abs(lam) < 2 * np.pi * 400]       # the rigid modes: < 400 Hz
    zeta = -rotor_modes.real / np.abs(rotor_modes)
    assert zeta.min() >= SPEC.rotordynamics.rigid_mode_damping_ratio * (1 - 1e-3)


def test_dominant_component_of_a_whirl_and_of_a_drifting_vibration():
    from dfwopt.amb.gains import dominant_component
    t = np.linspace(0, 2, 4001)
    w, r = dominant_component(t, 3e-3 * np.exp(-1j * 20.0 * t) + 1e-4 * np.exp(1j * 90 * t))
    assert w == pytest.approx(-20.0, abs=np.pi)  # backward whirl, 0.5 Hz bins
    assert 3.1e-3 <= r <= 3.1e-3 * 1.05  # peak deviation from the (partial-cycle) mean
    w, a = dominant_component(t, 0.005 * t + 1e-3 * np.sin(40.0 * t))
    assert w == pytest.approx(40.0, abs=np.pi) and a == pytest.approx(1e-3, rel=0.05)


def test_gain_nlp_reports_an_infeasible_decay_rate():
    with pytest.raises(InfeasibleError, match="decay_rate") as exc:
        select_gains(dataclasses.replace(SPEC, decay_rate=2000.0, max_sensitivity=None), ROTOR,
                     max_iter=40)
    assert exc.value.exit_code == 3
    assert any(v.name.startswith("decay_rate") and v.amount > 0 for v in exc.value.violations)


# ----------------------------------------------------------------------------- certificate
def test_lmi_certificate_brackets_the_axial_decay_rate():
    A = table_loop().subsystem_matrix(AXIAL)
    decay = -spectral_abscissa(A)  # 7.07 1/s
    ok = certify_decay_rate(A, 0.7 * decay)
    assert ok.passed and ok.lmi_max_eig <= -0.5 and ok.p_min_eig >= 0.5
    assert 0.7 * decay < ok.certified_decay_rate_per_s <= decay + 1e-6
    assert not certify_decay_rate(A, 1.2 * decay).passed


# ----------------------------------------------------------------------------- simulation
def test_discretisation_is_exact_zoh_and_foh():
    loop = table_loop()
    h = 2e-5
    d = discretise(loop, h)
    Phi = scipy.linalg.expm(loop.A * h)
    assert np.linalg.norm(d.Phi - Phi) <= 1e-10 * np.linalg.norm(Phi)
    Bz = np.hstack([loop.B["n"], loop.B["d"]])
    zoh = scipy.signal.cont2discrete((loop.A, Bz, np.eye(loop.n), 0), h, "zoh")[1]
    assert np.linalg.norm(np.hstack([d.Gn, d.Gd]) - zoh) <= 1e-9 * np.linalg.norm(zoh)
    # FOH weights sum to the ZOH matrix of the same input
    Bw = np.hstack([loop.B["u"], loop.B["f"]])
    zw = scipy.signal.cont2discrete((loop.A, Bw, np.eye(loop.n), 0), h, "zoh")[1]
    assert np.linalg.norm(d.G0 + d.G1 - zw) <= 1e-9 * np.linalg.norm(zw)


def _run(duration, motion=None, **kw):
    motion = motion or harmonic_bha_motion(duration, SPEC.top_drive_speed, 0.0, 0.0)
    args = dict(eccentricity=SPEC.eccentricity, v_sat=SPEC.voltage_limit,
                i_sat=SPEC.current_limit, duration=duration, h=SPEC.time_step)
    args.update(kw)
    return simulate(ROTOR, axis_params(SPEC, "radial"), axis_params(SPEC, "axial"),
                    SPEC.spin_speed, motion, **args)


def test_unbalance_orbit_equals_linear_steady_state():
    """Started in the steady whirl, the nonlinear run (unsaturated) keeps its amplitude."""
    run = _run(0.02)
    loop = table_loop()
    F = ROTOR.mass * SPEC.eccentricity * SPEC.spin_speed**2 * np.array([1, -1j, 0, 0, 0])
    H = loop.freqresp("y_rel", "f", [SPEC.spin_speed])[0] @ F
    # 100 steps per revolution: first-order hold of the sinusoidal force, sampled peaks
    assert run.peak_orbit_m[0] == pytest.approx(abs(H[0]), rel=5e-3)
    assert run.saturation_time_s == 0.0 and not run.diverged


def test_bha_whirl_response_and_voltage_saturation():
    lat = 2e-3
    mo = harmonic_bha_motion(0.6, SPEC.top_drive_speed, lat, 0.0)
    run = _run(0.6, mo, eccentricity=0.0)
    loop = table_loop()
    U = lat * np.array([1, -1j, 1, -1j, 0])
    H = loop.freqresp("y_rel", "u", [SPEC.top_drive_speed])[0] @ U
    assert run.peak_orbit_m[0] == pytest.approx(abs(H[0]), rel=0.05)  # after a short transient
    # the spin-frequency notch removes the unbalance from the radial amplifiers exactly (the
    # step's unbalance is exact; a first-order hold of it asked for 0.09 V at 2e-5 s, 0.01 V
    # at 1e-5 s: a discretisation artefact)
    assert _run(0.05).peak_voltage_demand_v.max() < 1e-6
    whirl = harmonic_bha_motion(0.05, SPEC.top_drive_speed, lat, 0.0)  # asks for 2.2 V
    sat = _run(0.05, whirl, v_sat=1.0)
    assert sat.peak_voltage_v.max() == pytest.approx(1.0)
    assert sat.saturation_time_s > 0 and sat.peak_voltage_demand_v.max() > 1.0


def test_unstable_gains_touch_down_in_time_domain():
    run = simulate(ROTOR, axis_params(SPEC, "radial", 0.6, 0.0024), axis_params(SPEC, "axial"),
                   SPEC.spin_speed, harmonic_bha_motion(0.5, SPEC.top_drive_speed, 1e-4, 0),
                   eccentricity=SPEC.eccentricity, v_sat=150, i_sat=20, duration=0.5,
                   h=SPEC.time_step, stop_at=3.5e-3)
    assert run.touchdown and not run.diverged and run.simulated_time_s < 0.5
    assert run.peak_relative_displacement_m.max() >= 3.5e-3


def test_bha_motion_from_drillstring_histories():
    from types import SimpleNamespace
    t = np.linspace(0.0, 1.0, 101)
    res = SimpleNamespace(t=t, axial_position=np.stack([5.0 + 0.01 * t, t]),
                          lateral_y=np.stack([np.sin(t), t]), lateral_z=None,
                          bha_acceleration=np.zeros((2, t.size)))
    mo = BHAMotion.from_drillstring(res, run=0)
    assert mo.axial[0] == 0.0 and mo.axial[-1] == pytest.approx(0.01)
    assert np.allclose(mo.lateral_b[:, 0], np.sin(t)) and not mo.lateral_a[:, 1].any()
    assert mo.window(0.2, 0.5).t[0] == pytest.approx(0.2)
    assert np.allclose(mo.stator([0.5])[0], [np.sin(0.5), 0, np.sin(0.5), 0, 0.005])


def test_bha_motion_validates_its_arrays():
    t = np.linspace(0, 1, 5)
    with pytest.raises(ValueError, match="lateral_a"):
        BHAMotion(t=t, axial=np.zeros(5), lateral_a=np.zeros(5), lateral_b=np.zeros((5, 2)))
    with pytest.raises(ValueError, match="increasing"):
        BHAMotion(t=t[::-1], axial=np.zeros(5), lateral_a=np.zeros((5, 2)),
                  lateral_b=np.zeros((5, 2)))


# ----------------------------------------------------------------------------- stage
def test_stage_quick_accepts_a_certified_verified_design():
    from dfwopt.amb.stage import run_amb_stage
    res = run_amb_stage(SPEC, ROTOR, quick=True)
    d = res.to_dict()
    for k in ("radial", "axial"):
        assert set(d[k]) == {"gp", "gd_s", "stiffness_n_per_m", "damping_n_s_per_m"}
    assert d["certificate"]["passed"] and d["certificate"]["margin_per_s"] > 0
    assert d["decay_rate_per_s"] >= SPEC.decay_rate * (1 - 1e-6)
    v = d["verification"]
    assert v["peak_relative_displacement_m"] < SPEC.catcher_clearance
    assert v["peak_current_a"] <= SPEC.current_limit and v["peak_voltage_v"] <= 150.0 + 1e-9
    names = [c["name"] for c in d["candidates"]]
    assert names == ["nlp", "table_5_7"]
    ref = d["candidates"][1]
    assert not ref["accepted"] and "decay_rate_axial" in ref["verdict"]["reason"]
    assert d["candidates"][0]["verdict"]["passed"]
    assert [v.candidate for v in res.verdicts] == names and res.verdicts[0].passed
    assert res.design.name == "nlp" and res.design.radial_gp == d["radial"]["gp"]
    assert res.design.axial_stiffness_n_per_m == d["axial"]["stiffness_n_per_m"]
    assert v["voltage_limit_v"] == SPEC.voltage_limit and v["current_limit_a"] == 20.0


def test_stage_raises_verification_error_when_no_candidate_survives_a_shock():
    from dfwopt.amb.stage import run_amb_stage
    t = np.linspace(0.0, 0.06, 601)
    step = np.where(t > 0.01, 2e-3, 0.0)  # 2 mm lateral jolt of the BHA, far past 0.35 mm
    mo = BHAMotion(t=t, axial=np.zeros_like(t), lateral_a=np.stack([step, 0 * t], 1),
                   lateral_b=np.stack([step, 0 * t], 1))
    with pytest.raises(VerificationError, match="peak_relative_displacement_a.*FAILS") as exc:
        run_amb_stage(SPEC, ROTOR, mo, quick=True)
    assert exc.value.exit_code == 1


def test_stage_record_keeps_every_failed_candidate_and_renders_without_raising(tmp_path):
    """The stage contract: no candidate survives the 2 mm jolt, yet the record comes back
    (no design, every verdict), serialises and renders its section saying so."""
    from dfwopt.amb.render import render_section
    from dfwopt.amb.stage import tune_and_verify
    from dfwopt.core.document import Doc
    t = np.linspace(0.0, 0.06, 601)
    step = np.where(t > 0.01, 2e-3, 0.0)
    mo = BHAMotion(t=t, axial=np.zeros_like(t), lateral_a=np.stack([step, 0 * t], 1),
                   lateral_b=np.stack([step, 0 * t], 1))
    res = tune_and_verify(SPEC, ROTOR, mo, quick=True)
    assert res.accepted is None and res.design is None and res.rotordynamics is None
    assert [v.candidate for v in res.verdicts] == ["nlp", "table_5_7"]
    assert not any(v.passed for v in res.verdicts)
    d = res.to_dict()
    assert d["accepted_candidate"] is None and len(d["candidates"]) == 2
    doc = Doc("t")
    render_section(doc, res, tmp_path)
    md = doc.to_markdown()
    assert "No gain set passed verification: nlp: " in md and "dfwopt (none accepted)" in md
    assert res.summary().startswith("no gain set verified")


def test_gain_region_study_writes_csv_and_png(tmp_path):
    from dfwopt.studies import amb_gain_region
    out = amb_gain_region.run(tmp_path, {}, quick=True)
    assert (tmp_path / "gain_region_radial.csv").exists()
    assert (tmp_path / "gain_region_axial.png").exists()
    assert out["radial"]["table_5_7_decay_rate_per_s"] > 20
    assert 0 < out["axial"]["stable_fraction"] < 1


@pytest.mark.slow
def test_levitation_study_reproduces_the_seed_scenarios(tmp_path):
    """Table 5.7 gains keep every relative orbit inside 0.35 mm (Figs 5.50-5.65); doubled
    radial gains shrink the orbit (Figs 5.64, 5.65)."""
    from dfwopt.studies import levitation
    out = levitation.run(tmp_path, {"duration_s": 1.0}, quick=False)
    sc = out["scenarios"]
    assert all(m["inside_clearance"] for m in sc.values())
    assert sc["doubled_radial_gains"]["peak_relative_displacement_a_m"] < \
        0.5 * sc["cross_coupled"]["peak_relative_displacement_a_m"]
    assert (tmp_path / "nominal_relative_orbits.png").exists()
    assert (tmp_path / "levitation_metrics.csv").read_text().count("\n") == 5


def test_levitation_study_on_the_fem_bha_writes_both_collars(tmp_path):
    from dfwopt.studies import levitation
    out = levitation.run(tmp_path, {"model": "fem_bha", "scenarios": ["nominal"],
                                    "module_depth_m": 20.0}, quick=True)
    fl = out["fem_levitation"]
    assert fl["module_depth_m"] == 20.0 and set(fl["scenarios"]) == {"nominal"}
    assert (tmp_path / "fem_levitation.csv").read_text().count("\n") == 3  # header + 2 collars
    report = (tmp_path / "report.md").read_text()
    assert "FEM collar A [mm]" in report and "rigid collar" in report
    with pytest.raises(ValueError, match="params.model"):
        levitation.run(tmp_path, {"model": "fem"}, quick=True)


@pytest.mark.slow
def test_stage_default_mode_with_certificate_of_every_subsystem():
    from dfwopt.amb.stage import run_amb_stage
    res = run_amb_stage(SPEC, ROTOR)
    assert res.accepted == "nlp"
    assert res.certificate["radial"]["passed"] and res.certificate["axial"]["passed"]
    assert res.sensitivity["iso_14839_zone_radial"] in ("A", "B")
    assert res.verification["simulated_time_s"] == SPEC.duration


def test_split_certificate_certifies_two_groups_at_their_own_rates():
    """A lightly damped pair (decay 2 1/s at 8,000 rad/s) coupled to fast well-damped modes:
    certified as decoupled subsystems, the whole loop gets min(alpha_1, alpha_2), re-checked
    on the whole matrix; asking more than the slow pair's decay fails."""
    from dfwopt.amb.certificate import certify_decay_rate_split
    rng = np.random.default_rng(3)
    blocks_ = [np.array([[-2.0, 8000.0], [-8000.0, -2.0]])]
    for _ in range(6):
        s, w = -rng.uniform(60, 400), rng.uniform(50, 3000)
        blocks_.append(np.array([[s, w], [-w, s]]))
    D = scipy.linalg.block_diag(*blocks_)
    T = np.eye(D.shape[0]) + 0.2 * rng.standard_normal(D.shape)
    A = T @ D @ np.linalg.inv(T)
    slow = lambda z: abs(abs(z.imag) - 8000.0) < 1.0  # noqa: E731
    c = certify_decay_rate_split(A, slow, (1.5, 40.0))
    assert c.passed and c.alpha_per_s == 1.5 and c.certified_decay_rate_per_s >= 1.5
    assert c.n_states == A.shape[0] and "2 states" in c.solver_status
    assert not certify_decay_rate_split(A, slow, (2.5, 40.0)).passed


# ----------------------------------------------------------------------------- the record's words
def _axis(which, gp, gd):
    from dfwopt.amb.model import axis_summary
    return axis_summary(SPEC, which, (gp, gd))


def _gain_record(voltage_binds=True):
    """An AMB record with the 1 kWh design's accepted gains and the gain NLP's constraints as
    it reported them (the radial decay floor at 10,000 rpm and, axially, the voltage limit and
    the decay floor active); ``voltage_binds=False`` frees the voltage."""
    from dfwopt.amb.result import AMBResult

    def con(value, bound, sense, unit, binding, mult):
        return {"value": value, "bound": bound, "sense": sense, "unit": unit,
                "binding": binding, "multiplier": mult}

    cons = {"decay_rate_radial": con(25.3, 20.0, ">=", "per_s", False, 3.7e-11),
            "decay_rate_radial_at_10000_rpm": con(20.0, 20.0, ">=", "per_s", True, 1.141),
            "voltage_xA": con(110.2, 150.0, "<=", "v", False, 2.3e-10),
            "decay_rate_axial": con(20.0, 20.0, ">=", "per_s", True, 0.01293),
            "voltage_z": con(150.0 if voltage_binds else 120.0, 150.0, "<=", "v",
                             voltage_binds, 0.5348 if voltage_binds else 1e-11),
            "gain_range_radial_gp": {"value": 3.09, "bound": 4.0, "unit": "1", "sense": "<=",
                                     "binding": False}}
    seed = {"name": "table_5_7", "radial": _axis("radial", 0.75, 0.0024),
            "axial": _axis("axial", 6.0, 0.00181), "decay_rate_radial_per_s": 27.14,
            "decay_rate_axial_per_s": 10.1,
            "verdict": {"passed": False, "checks": [{"name": "decay_rate_axial",
                                                     "passed": False}]}}
    nlp = {"name": "nlp", "radial": _axis("radial", 2.3178, 0.0017914),
           "axial": _axis("axial", 3.3128, 0.0025145), "decay_rate_radial_per_s": 93.19,
           "decay_rate_axial_per_s": 127.9, "verdict": {"passed": True, "checks": []}}
    return AMBResult(accepted="nlp", radial=nlp["radial"], axial=nlp["axial"],
                     decay_rate_per_s=93.19, certificate={"alpha_per_s": 20.0},
                     verification={}, candidates=(nlp, seed), sensitivity={},
                     nlp={"objective": "max_stiffness", "constraints": cons}, spec=SPEC)


def test_gain_reasons_read_the_nlps_active_constraints_and_eq_5_2():
    """Radially the NLP raises G_p x 3.09 until the 20 1/s decay floor at 10,000 rpm holds it,
    and eq 5.2's negative K_x (-7.61e6 N/m, 92 % of Table 5.7's G_p term) makes that K x 28.6;
    axially the 150 V limit (the larger multiplier) and the decay floor hold the gains; with
    the voltage free, the axial reason no longer names it."""
    from dfwopt.amb.render import gain_reasons
    res = _gain_record()
    r = gain_reasons(res, "radial")
    assert r["gp"].startswith("x 3.09 of Table 5.7's: the gain NLP raising K and C "
                              "(max_stiffness) until its active radial constraints hold it: "
                              "the 20 1/s decay-rate floor at 10,000 rpm (multiplier 1.14)")
    assert "voltage" not in r["gp"] and "search box" not in r["gp"]
    k_ratio = res.radial["stiffness_n_per_m"] / 6.23e5
    assert f"gives K x {k_ratio:.3g}" in r["stiffness_n_per_m"] and 28 < k_ratio < 29
    assert "K_x = -7.61e+06 N/m cancels 92 % of Table 5.7's G_p term" in r["stiffness_n_per_m"]
    a = gain_reasons(res, "axial")
    assert a["gp"].startswith("0.552 x Table 5.7's")
    assert a["gp"].index("150 V amplifier limit") < a["gp"].index("decay-rate floor")
    assert "cancels" not in a["stiffness_n_per_m"]          # K moves about as G_p does
    assert a["decay"] == "Table 5.7's 10.1 1/s misses the 20 1/s floor; dfwopt's meets it"
    assert r["decay"] == "both meet the 20 1/s floor"
    free = gain_reasons(_gain_record(voltage_binds=False), "axial")
    assert "150 V" not in free["gp"] and "decay-rate floor at the design speed" in free["gp"]


def test_actuator_limits_name_the_scenario_at_the_amplifier_limit():
    from dfwopt.amb.render import _limits_paragraph, actuator_limits
    sc = {"peak_voltage_v": 150.0, "peak_voltage_demand_v": 214.9, "peak_current_a": 0.91,
          "saturation_time_s": 0.00284, "simulated_time_s": 1.0}
    calm = {**sc, "peak_voltage_v": 13.7, "peak_voltage_demand_v": 13.7,
            "saturation_time_s": 0.0}
    v = {"voltage_limit_v": 150.0, "current_limit_a": 20.0,
         "saturation_time_limit_fraction": 0.1, "peak_voltage_v": 150.0,
         "peak_current_a": 0.91, "scenarios": {"nominal": calm, "sensor_noise": sc}}
    (s,) = actuator_limits(v)
    assert s == ("sensor_noise reaches the amplifier's 150 V limit (demand up to 215 V), "
                 "saturated 2.84 ms, 0.28 % of the 1 s run (allowed 10 %)")
    assert _limits_paragraph(v).startswith("Actuator limits: sensor_noise reaches")
    quiet = {**v, "peak_voltage_v": 13.7, "scenarios": {"nominal": calm, "sensor_noise": calm}}
    assert actuator_limits(quiet) == []
    assert _limits_paragraph(quiet) == ("No scenario reaches the amplifier's 150 V or the "
                                        "coil's 20 A limit (peaks 13.7 V, 0.91 A).")
    hot = {**v, "scenarios": {"nominal": {**calm, "peak_current_a": 20.0}}}
    assert actuator_limits(hot) == ["nominal reaches the 20 A current limit"]


# ----------------------------------------------------------------------------- inside the FEM
@pytest.fixture(scope="module")
def fem_levitation_record():
    from dfwopt.amb.coupled import fem_levitation
    from dfwopt.amb.search import Candidate
    from dfwopt.models.drilling import Drilling
    spec = dataclasses.replace(SPEC, scenarios=("nominal", "doubled_radial_gains"))
    cand = Candidate("table_5_7", (SPEC.radial.proportional_gain, SPEC.radial.derivative_gain),
                     (SPEC.axial.proportional_gain, SPEC.axial.derivative_gain))
    return spec, fem_levitation(spec, ROTOR, cand, Drilling(model="fem_bha"), quick=True)


def test_the_scenarios_run_on_the_rotor_inside_the_fem_bha(fem_levitation_record):
    spec, fl = fem_levitation_record
    assert fl["stations_m"]["a"] == pytest.approx(spec.module_depth + ROTOR.bearing_a_position)
    assert fl["stations_m"]["b"] == pytest.approx(spec.module_depth + ROTOR.bearing_b_position)
    assert list(fl["scenarios"]) == ["nominal", "doubled_radial_gains"]
    assert fl["simulated_time_s"] == pytest.approx(0.2, rel=0.01)
    for m in fl["scenarios"].values():
        f, r = m["fem_collar"], m["rigid_collar"]
        # the rigid collar moves both bearings alike; the FEM collar tilts and bends
        assert r["peak_relative_displacement_a_m"] == pytest.approx(
            r["peak_relative_displacement_b_m"], rel=1e-6)
        assert abs(f["peak_relative_displacement_a_m"] - f["peak_relative_displacement_b_m"]) \
            > 1e-3 * f["peak_relative_displacement_a_m"]
        assert f["inside_clearance"] == (f["peak_relative_displacement_m"]
                                         < spec.catcher_clearance and not f["touchdown"])
    # doubled gains hold the rotor closer to its stator than the nominal gains (seed sec 5.4)
    nom, dbl = (fl["scenarios"][k]["fem_collar"]["peak_relative_displacement_a_m"]
                for k in ("nominal", "doubled_radial_gains"))
    assert dbl < nom


def test_the_report_reads_the_fem_levitation_from_its_record(fem_levitation_record):
    from dfwopt.amb.render import fem_levitation_paragraphs
    from dfwopt.core.document import Doc
    spec, fl = fem_levitation_record
    doc = Doc("t")
    fem_levitation_paragraphs(doc, fl, {})
    md = doc.to_markdown()
    m = fl["scenarios"]["nominal"]
    a = m["fem_collar"]["peak_relative_displacement_a_m"] / \
        m["rigid_collar"]["peak_relative_displacement_a_m"] - 1
    assert f"{100 * a:+.3g} % at A" in md
    n_in = sum(s["fem_collar"]["inside_clearance"] for s in fl["scenarios"].values())
    assert f"{n_in} of 2 scenarios stay inside" in md


def test_a_module_outside_the_string_names_its_key():
    from dfwopt.amb.coupled import fem_levitation
    from dfwopt.amb.search import Candidate
    from dfwopt.models.drilling import Drilling
    cand = Candidate("t", (SPEC.radial.proportional_gain, SPEC.radial.derivative_gain),
                     (SPEC.axial.proportional_gain, SPEC.axial.derivative_gain))
    with pytest.raises(ValueError, match="amb.module_depth"):
        fem_levitation(dataclasses.replace(SPEC, module_depth=1e4), ROTOR, cand,
                       Drilling(model="fem_bha"), quick=True)


def test_a_module_above_the_fem_string_is_exit_2_naming_its_key(tmp_path):
    from dfwopt.cli import main
    from dfwopt.core.data import shipped
    src = shipped("problems")["flywheel_1kwh"].read_text()
    src = src.replace('model = "lumped"', 'model = "fem_bha"', 1)
    src = src.replace("[amb]", '[amb]\nmodule_depth = "1 km"', 1)
    f = tmp_path / "fem_amb.toml"
    f.write_text(src)
    with pytest.raises(ProblemError, match=r"amb\.module_depth: 1000 m is above the top"):
        from dfwopt.problem import load_problem
        load_problem(f)
    assert main(["solve", str(f), "--out", str(tmp_path / "o"), "--quick"]) == 2
