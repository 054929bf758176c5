"""APMD: the module loop against eqs 5.2-5.3, the delay model's structure, the seed's design."""
import math

import numpy as np
import pytest

from dfwopt import apmd
from dfwopt.numerics import dde
from dfwopt.amb.spec import AMBSpec
from dfwopt.models.lumped.linear import onset_speed_rpm

AMB = AMBSpec()
MB, KC, NB = 8500.0, 25e6, 8
W170 = 170 * math.pi / 30
TAU = 2 * math.pi / (NB * W170)


def test_table_5_7_axial_gains_give_the_seeds_equivalent_bearing():
    loop = apmd.module_loop(AMB, 6.0, 0.00181)
    assert loop.stiffness == pytest.approx(5.82e7, rel=1e-3)     # 6*1450*7840 - 1e7
    assert loop.damping == pytest.approx(2.06e4, rel=2e-3)       # 0.00181*1450*7840


def test_gains_for_inverts_5_2_and_5_3():
    gp, gd = apmd.gains_for(AMB, 132.0, 80.0, 0.3)
    loop = apmd.module_loop(AMB, gp, gd)
    assert loop.stiffness == pytest.approx(132.0 * 80.0**2, rel=1e-12)
    assert loop.damping == pytest.approx(2 * 0.3 * 132.0 * 80.0, rel=1e-12)


def test_loop_dc_stiffness_matches_5_2():
    # the loop's static force per displacement, -K_x - K_i * i/r at s = 0, is K_AMB
    loop = apmd.module_loop(AMB, 1.2, 1e-3)
    i_per_r = loop.C_i @ np.linalg.solve(-loop.A, loop.B)
    k_static = loop.k_x + loop.k_i * i_per_r
    # K_PA = 1 A/V nominally; the amplifier's exact DC gain is k_PA/(R + gamma k_PA)
    exact_kpa = 942.0 / (2.4 + 0.997 * 942.0)
    assert k_static == pytest.approx(1.2 * 1450 * 7840 * exact_kpa - 1e7, rel=1e-9)
    assert exact_kpa == pytest.approx(1.0, abs=0.003)


def test_model_has_exactly_one_rigid_mode_and_bare_case_is_the_pdc_model():
    loop = apmd.module_loop(AMB, 1.0, 1e-3)
    A0, A1, tau, rigid = apmd.apmd_model(MB, KC, TAU, 3, 132.0, loop)
    assert np.allclose((A0 + A1) @ rigid, 0.0)
    # a static relative displacement is not rigid: the loop pushes back with K_AMB per module
    z_eq = -np.linalg.solve(loop.A, loop.B)          # loop states at r = 1 m, at rest
    x = np.concatenate([[0.0, 0.0, 1.0, 0.0], z_eq])
    assert (A0 + A1)[3] @ x < 0 and (A0 + A1)[1] @ x > 0
    # no modules: abscissa of m x'' + k_c (x - x(t - tau)) = 0; unstable below rpm* ~ 183 rpm
    assert onset_speed_rpm(KC, MB, NB) == pytest.approx(183.1, abs=0.2)
    assert apmd.apmd_abscissa(MB, KC, TAU, 0, 132.0, None) > 0


def test_refined_roots_solve_the_full_characteristic_equation():
    gp, gd = apmd.gains_for(AMB, 132.0, 75.0, 0.3)
    loop = apmd.module_loop(AMB, gp, gd)
    A0, A1, tau, _ = apmd.apmd_model(MB, KC, TAU, 7, 132.0, loop)
    r = apmd.apmd_roots(MB, KC, TAU, 7, 132.0, loop)
    assert r.newton_converged[:2].all()
    for lam in r.values[:2]:
        M = lam * np.eye(A0.shape[0]) - A0 - A1 * np.exp(-lam * tau)
        s = np.linalg.svd(M, compute_uv=False)
        assert s[-1] / s[0] < 1e-10


def test_seed_design_does_not_stabilise_but_a_tuned_one_does():
    seed = apmd.module_loop(AMB, 6.0, 0.00181)
    assert apmd.apmd_abscissa(MB, KC, TAU, 4, 132.0, seed) > 0.5
    gp, gd = apmd.gains_for(AMB, 132.0, 75.0, 0.3)
    tuned = apmd.module_loop(AMB, gp, gd)
    assert apmd.apmd_abscissa(MB, KC, TAU, 7, 132.0, tuned) < -0.5


def test_seed_modules_act_like_unsprung_mass():
    # Table 5.7's stiff axial loop (about 660 rad/s per module, 10x the bounce frequency): the
    # abscissa is that of the collar with the modules' 528 kg added rigidly
    stiff = apmd.module_loop(AMB, 6.0, 0.00181)
    a = apmd.apmd_abscissa(MB, KC, TAU, 4, 132.0, stiff)
    rigid = dde.spectral_abscissa(np.array([[0, 1], [-KC / (MB + 528), 0]]),
                                  np.array([[0, 0], [KC / (MB + 528), 0]]), TAU, n_rigid=1)
    assert a == pytest.approx(rigid, abs=0.05)


def test_transmissibility_of_a_module_on_a_moving_base():
    loop = apmd.module_loop(AMB, 1.0, 1e-3)
    r_lo, _, _ = apmd.transmissibility(loop, 132.0, 1.0)
    r_hi, _, _ = apmd.transmissibility(loop, 132.0, 1e4)
    assert r_lo < 1e-3          # slow base motion: the module follows
    assert r_hi == pytest.approx(1.0, rel=0.05)   # fast: the module stays, r = -x


# ----------------------------------------------------------------------------- the report
def _record(scenarios):
    """An APMD result verified under ``scenarios`` ((name, required), ...): the seed's design
    fails the first scenario, a tuned design passes everything."""
    from dfwopt.apmd.result import APMDCandidate, APMDResult
    from dfwopt.core.verdict import Check, Verdict
    seed_loop = apmd.module_loop(AMB, 6.0, 0.00181)
    gp, gd = apmd.gains_for(AMB, 132.0, 75.0, 0.3)
    tuned_loop = apmd.module_loop(AMB, gp, gd)
    seed = APMDCandidate("seed_design", 4, 6.0, 0.00181, 132.0,
                         apmd.apmd_abscissa(MB, KC, TAU, 4, 132.0, seed_loop), "seed", seed_loop)
    tuned = APMDCandidate("trial_7", 7, gp, gd, 132.0,
                          apmd.apmd_abscissa(MB, KC, TAU, 7, 132.0, tuned_loop), "trial 7",
                          tuned_loop)
    names = [n for n, _ in scenarios]

    def sim(amp):
        return {n: {"axial_velocity_amplitude_m_per_s": amp, "peak_relative_displacement_m":
                    1e-4, "peak_current_a": 1.0} for n in names}

    def verdict(c, amp):
        return Verdict("apmd", c.name, tuple(
            Check(f"axial_velocity_amplitude @ 170 rpm, k_c 25 MN/m", amp if req else 0.0,
                  1e-3, "m_per_s", scenario=n) for n, req in scenarios))

    return APMDResult(tuned, (tuned, seed), (verdict(tuned, 1e-5), verdict(seed, 2e-2)),
                      0.8, 2e-2, 60.0, (W170, KC), MB,
                      {"trial_7": {"simulated": sim(1e-5)}, "seed_design": {"simulated":
                                                                             sim(2e-2)}},
                      {}, 1e-3, margin=0.2, onset_speed=rpm_to_rad(183.0),
                      onset_speed_seed_rigid=rpm_to_rad(178.0), catcher_clearance=3.5e-4,
                      current_limit=10.0, voltage_limit=150.0, scenarios=tuple(scenarios))


def rpm_to_rad(rpm):
    return rpm * math.pi / 30


@pytest.mark.parametrize("scenarios", [
    (("steady", True), ("kick", True), ("startup", False)),               # the default set
    (("kick", True), ("depth_of_cut_step", True), ("startup", True)),     # a custom table
])
def test_section_names_the_scenarios_the_result_was_verified_under(scenarios):
    from dfwopt.core.document import Doc
    from dfwopt.apmd.render import render_section
    from dfwopt.core.stage import StageResult
    res = _record(scenarios)
    assert isinstance(res, StageResult)                  # the contract every stage keeps
    required = [n for n, r in scenarios if r]
    assert res.required_scenarios == tuple(required)
    assert res.primary_scenario == ("steady" if "steady" in required else required[0])
    assert res.design.n_modules == 7 and res.design.stiffness_n_per_m == pytest.approx(
        res.best.loop.stiffness)
    doc = Doc("t")
    render_section(doc, res, ".")
    md = doc.to_markdown()
    assert f"| verified ({' + '.join(required)}) |" in md
    assert ("steady" in md) == ("steady" in required)
    rows = [ln.split(" | ")[0].strip("| ") for ln in md.splitlines() if ": axial velocity" in ln]
    assert rows == [f"{n}: axial velocity amplitude [mm/s]" for n, _ in scenarios]
    assert f"the simulated bounce persists ({res.primary_scenario})" in md
    start = md[md.index("Start-up with the bit on bottom"):].split("\n")[0]
    assert ("(a required scenario)" in start) == ("startup" in required)
    reported = [n for n, r in scenarios if not r]
    assert ("simulated and reported only" in md) == bool(reported)


@pytest.mark.slow
def test_stage_finds_and_verifies_a_design(tmp_path):
    import dfwopt
    p = dfwopt.load_problem("apmd_light_bha").updated({"apmd.n_trials": 60,
                                                       "apmd.startup_check": False})
    r = dfwopt.solve(p, out_dir=tmp_path, quick=True)
    assert r.exit_code == 0, r.to_dict().get("error")
    a = r.to_dict()["apmd"]
    assert a["best"]["abscissa_per_s"] <= -0.2
    assert a["best"]["total_mass_kg"] <= 0.15 * 8500
    seed = next(c for c in a["candidates"] if c["name"] == "seed_design")
    assert seed["verified"] is False and seed["abscissa_per_s"] > 0


def test_summary_says_what_the_verdict_rests_on_and_how_many_pass():
    from dfwopt.apmd.render import summary_lines
    res = _record((("steady", True), ("kick", True)))
    (label, text), = summary_lines(res)
    assert label == "rests on" and "lumped BHA model" in text
    assert "at 170 rpm and 25.0 MN/m: 1 of 2 candidates pass" in text


# ----------------------------------------------------------------------------- the FEM
def _fem_copy(tmp_path, tables="", **apmd_keys):
    """The shipped apmd_light_bha with ``[drilling] model = "fem_bha"`` (and ``[apmd]`` keys,
    then the TOML ``tables``) as a file in tmp_path."""
    import re
    from dfwopt.problem import shipped_problems
    text = shipped_problems()["apmd_light_bha"].read_text()
    text = text.replace('bit = "pdc"\n', 'bit = "pdc"\nmodel = "fem_bha"\n', 1)
    for k, v in apmd_keys.items():         # [apmd] is the file's last table
        line = f"{k} = {v!r}".replace("'", '"').replace("False", "false")
        text, n = re.subn(rf"^{k} = .*$", line, text, flags=re.M)
        text += "" if n else f"\n{line}\n"
    f = tmp_path / "apmd_fem.toml"
    f.write_text(text + tables)
    return f


@pytest.mark.parametrize("keys, key, words", [
    ({"module_depth": "5 m"}, "apmd.module_depth", "above the BHA's top at 3.638 m"),
    ({"module_depth": "0.3 m"}, "apmd.module_depth", "0.271 m below the bit"),
    ({"module_spacing": "0.4 m"}, "apmd.module_spacing", "7 fit"),
])
def test_modules_outside_the_fem_bha_are_exit_2_naming_the_key(tmp_path, capsys, keys, key,
                                                                 words):
    # the light BHA's FEM is the lumped-equivalent collar: 8.5 t, 415 kg m^2, 3 in bore ->
    # 0.620 m OD, 3.638 m long; the seed rotor's bearings sit 0.5706 m from its centre of mass
    from dfwopt.cli import main
    f = _fem_copy(tmp_path, **keys)
    assert main(["solve", str(f), "--out", str(tmp_path / "o"), "--quick"]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith(f"error: {f}: {key}: ") and words in err


def test_the_problem_files_module_places_reach_the_fem_mesh(tmp_path):
    from dfwopt.problem import load_problem
    from dfwopt.apmd.verification import rotor_modules
    from dfwopt.sim import coupled
    p = load_problem(_fem_copy(tmp_path, module_depth="0.7 m", module_spacing="0.25 m"))
    assert p.drilling.model == "fem_bha"
    gp, gd = apmd.gains_for(AMB, 132.0, 75.0, 0.3)
    cand = apmd.APMDCandidate("t", 9, gp, gd, 132.0, -1.0, "test", apmd.module_loop(AMB, gp, gd))
    mods = rotor_modules(p.apmd, p.amb or AMB, cand)
    assert [m.depth for m in mods] == pytest.approx([0.7 + 0.25 * q for q in range(9)])
    r = mods[0].rotor                       # the seed rotor's geometry at the module mass
    assert (r.mass, r.length, r.bearing_a_position) == pytest.approx((132.0, 1.34112, 0.57056))
    assert r.polar_inertia == pytest.approx(132.0 * (0.08763**2 + 0.06223**2) / 2)
    assert mods[3].axial.gp == gp and mods[3].radial.gp == AMB.radial.proportional_gain
    model = p.drilling.fem_model(station_depths=coupled.station_depths(mods))
    for m in mods:
        for h in m.stations():
            assert model.node_depths[model.node_at(h)] == pytest.approx(h, abs=1e-9)
    assert max(mods[-1].stations()) < model.spec.bha_length == pytest.approx(3.638, abs=1e-3)
    # the lumped model has no places: the same keys on it are not checked against a collar
    lumped = load_problem("apmd_light_bha")
    assert (lumped.apmd.module_depth, lumped.apmd.module_spacing) == (0.6, 0.3)


def test_fem_section_shows_both_verdicts_side_by_side():
    from dataclasses import replace
    from dfwopt.core.document import Doc
    from dfwopt.core.verdict import Check, Verdict
    from dfwopt.apmd.render import fem_comparison, render_section, summary_lines, worst_check
    res = _record((("steady", True), ("kick", True)))
    lumped = res.verdicts
    # on the FEM the tuned design's module touches down in the kick, the seed's still bounces
    fem = (Verdict("apmd", "trial_7", (Check("axial_velocity_amplitude @ x", 2e-5, 1e-3,
                                             "m_per_s", scenario="steady"),
                                       Check("touchdown", 1.0, 0.0, "", scenario="kick"))),
           lumped[1])
    sim = {n: {"axial_velocity_amplitude_m_per_s": 3e-5, "peak_relative_displacement_m": 4e-4,
               "peak_current_a": 2.0, "touchdown_count": 1} for n in ("steady", "kick")}
    res = replace(res, model="fem_bha", verdicts=fem, lumped_verdicts=lumped, best=None,
                  fem_metrics={"trial_7": {"simulated": sim}},
                  fem_info={"module_depth_m": 0.6, "module_spacing_m": 0.3,
                            "lumped_start_differs": ["steady", "kick"],
                            "module_length_m": 1.34112, "touchdown_at_m": 3.5e-4,
                            "wall_time_s": 12.0, "lumped_wall_time_s": 3.0})
    assert worst_check(fem[0]) == "touchdown [kick] = 1 (limit 0)"
    assert worst_check(lumped[0]) == "axial_velocity_amplitude [steady] = 1e-05 (limit 0.001)"
    head, rows = fem_comparison(res)
    assert head[4] == "fem_bha" and rows[0][:5] == ["trial_7", 7, "PASS", worst_check(lumped[0]),
                                                    "FAIL"]
    assert rows[0][6] == pytest.approx(1e-5 * 1e3) and rows[0][7] == pytest.approx(3e-2)
    assert rows[0][8] == pytest.approx(0.4) and rows[1][7] == "-"
    (label, text), = summary_lines(res)
    assert "fem_bha model" in text and "0 of 2 candidates pass there (1 on the lumped" in text
    doc = Doc("t")
    render_section(doc, res, ".")
    md = doc.to_markdown()
    assert "shorter than a module (1.34 m), so the modules overlap" in md
    assert "0 of 2 candidates pass on fem_bha, 1 on the lumped model" in md
    assert "in steady, kick the lumped runs kick each module by its own" in md
    d = res.to_dict()
    assert d["model"] == "fem_bha" and [c["verified"] for c in d["candidates"]] == [False, False]
    assert [c["lumped_verified"] for c in d["candidates"]] == [True, False]
    fv = d["fem_verification"]
    assert [c["name"] for c in fv["candidates"]] == ["trial_7", "seed_design"]
    assert fv["candidates"][0]["verification"]["passed"] is False and fv["module_depth_m"] == 0.6


@pytest.mark.slow
def test_fem_copy_of_the_light_bha_verifies_on_the_coupled_model(tmp_path):
    """`dfwopt solve` on a fem_bha copy verifies the APMD on the FEM with the modules' rotors
    in the collar (no longer exit 2). The light BHA's FEM collar moves axially as one body
    (first flexible axial mode far above the cut-off), so from the same start (the kicks here
    move the modules with the collar, ``sprung_velocity = velocity``, as the FEM's rotors start)
    the accepted design's axial velocity amplitudes on the FEM and on the lumped model agree:
    measured 4.3 % apart at a 31.25 us step (8 modules; see
    :data:`dfwopt.apmd.verification.FEM_STEP` for the step's effect); the modules' axial peaks
    within 1 %."""
    import json
    from dfwopt.cli import main
    same_start = "".join(f"\n[apmd.verification.scenarios.{n}]\nvelocity = \"{v} mm/s\"\n"
                         f"sprung_velocity = \"{v} mm/s\"\n" for n, v in (("steady", 1),
                                                                           ("kick", 5)))
    f = _fem_copy(tmp_path, same_start, n_trials=60)
    out = tmp_path / "o"
    assert main(["solve", str(f), "--out", str(out), "--quick"]) == 0
    a = json.loads((out / "result.json").read_text())["apmd"]
    fv = a["fem_verification"]
    assert fv["model"] == "fem_bha" and len(fv["candidates"]) == len(a["candidates"])
    for c, cf in zip(a["candidates"], fv["candidates"]):
        assert cf["name"] == c["name"] and cf["verified"] == c["verified"]
        assert cf["verification"]["note"].startswith("simulated on fem_bha")
        assert cf["module_depths_m"] == pytest.approx([0.6 + 0.3 * q
                                                       for q in range(c["n_modules"])])
        assert "lumped_verified" in c
    best = next(cf for cf in fv["candidates"] if cf["name"] == a["best"]["name"])
    for scen in ("steady", "kick"):
        lum = a["best"]["simulated"][scen]["axial_velocity_amplitude_m_per_s"]
        fem = best["simulated"][scen]["axial_velocity_amplitude_m_per_s"]
        assert fem == pytest.approx(lum, rel=0.08)
        rel = a["best"]["simulated"][scen]["peak_relative_displacement_m"]
        assert best["simulated"][scen]["peak_relative_displacement_m"] == pytest.approx(rel,
                                                                                    rel=0.01)
        assert best["simulated"][scen]["touchdown_count"] == 0
        assert best["simulated"][scen]["peak_relative_displacement_m"] < 0.35e-3
