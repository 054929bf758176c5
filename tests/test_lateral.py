"""The lateral stage (seed sec 5.3; docs/theory/lateral.md): linear model, FEM simulation of the seed's case,
the designed PPMDs' verification, bad input."""
from __future__ import annotations

import csv
import json
import math
from dataclasses import replace

import numpy as np
import pytest

import dfwopt
from dfwopt.core.errors import ProblemError
from dfwopt.lateral.model import (LinearModel, lateral_damping_ratios,
                                  operating_speeds, seed_design, worst_orbit_ratio)

RPM = math.pi / 30.0


@pytest.fixture(scope="module")
def prob():
    return dfwopt.load_problem("lateral_granite")


# ----------------------------------------------------------------------- problem and spec
def test_problem_states_the_seed_case(prob):
    lat, dr = prob.lateral, prob.drilling
    assert dr.pdc.contact_stress == pytest.approx(170e6)
    assert lat.speed == pytest.approx(165 * RPM)
    assert math.degrees(lat.wob_tilt) == pytest.approx(3.0)
    assert lat.unbalance == pytest.approx(435.0)
    assert [s.depth for s in lat.bha.stabilisers] == [0.0, 100.0, 200.0]
    assert {s.damping for s in lat.bha.stabilisers} == {600.0}
    assert [p.depth for p in lat.ppmds] == [100.0, 0.0]
    assert lat.cg_depth == pytest.approx(100.0)
    # the chosen collar keeps Table 5.1's polar inertia and, with the top mass, its 87 t
    from dfwopt.models.fem.assembly import assemble
    m = assemble(lat.bha)
    assert m.polar_inertia == pytest.approx(415.0, rel=0.01)
    assert m.total_mass == pytest.approx(87_000.0, rel=1e-3)
    # the bit drills: W_0 exceeds the friction WOB a l sigma in granite
    assert dr.bha.static_load > dr.pdc.radius * dr.pdc.wearflat_length * dr.pdc.contact_stress


@pytest.mark.parametrize("key, value, named", [
    ("lateral.ppmds", [{"depth": "250 m", "mass": "100 kg", "lateral_stiffness": 1e5}],
     "lateral.ppmds[0].depth"),
    ("lateral.ppmds", [{"depth": "-1 m", "mass": "100 kg"}], "lateral.ppmds[0].depth"),
    ("lateral.ppmds", [{"depth": "10 m", "mass": "100 kg", "lateral_stiffness": -5.0}],
     "lateral.ppmds[0].lateral_stiffness"),
    ("lateral.ppmds", [{"depth": "10 m", "mass": "100 kg", "lateral_damping": -1.0}],
     "lateral.ppmds[0].lateral_damping"),
    ("lateral.bha.stabilisers", [{"depth": "300 m", "stiffness": 3e6}],
     "lateral.bha.stabilisers[0].depth"),
    ("lateral.bha.stabilisers", [{"depth": "10 m", "stiffness": -3e6}],
     "lateral.bha.stabilisers[0].stiffness"),
    ("lateral.bha.stabilisers", [{"depth": "10 m", "stiffness": 3e6, "damping": -600}],
     "lateral.bha.stabilisers[0].damping"),
    ("lateral.wob_tilt", "90 deg", "lateral.wob_tilt"),
    ("lateral.wob_tilt", "-1 deg", "lateral.wob_tilt"),
    ("lateral.stabiliser_damping", [-1.0, 600.0], "lateral.stabiliser_damping[0]"),
])
def test_bad_input_names_the_key(prob, key, value, named):
    with pytest.raises(ProblemError) as e:
        prob.updated({key: value})
    assert e.value.key == named


def test_bad_input_exits_2_on_the_cli(run_cli, tmp_path):
    from pathlib import Path
    src = Path(dfwopt.problem.shipped_problems()["lateral_granite"]).read_text()
    f = tmp_path / "bad.toml"
    f.write_text(src.replace('wob_tilt = "3 deg"', 'wob_tilt = "95 deg"'))
    r = run_cli("solve", f, "--json", "--out", tmp_path / "out")
    assert r.returncode == 2
    assert "lateral.wob_tilt" in r.stderr and "Traceback" not in r.stderr


# ----------------------------------------------------------------------- linear model
def test_reduced_linear_model_matches_the_full_frequency_response(prob):
    lat = prob.lateral
    W0, D = prob.drilling.bha.static_load, lat.hole_diameter(prob.drilling.pdc.radius)
    speeds = operating_speeds(lat, 7)
    lin = LinearModel(lat, W0, D)
    for d in (seed_design(lat, False), seed_design(lat, True, 30_000.0)):
        a, wa, na = lin.worst(d, speeds)
        b, wb, nb = worst_orbit_ratio(lat, d, W0, D, speeds)
        assert a == pytest.approx(b, rel=0.01)
        assert wa == wb and na == nb


def test_linear_orbits_of_the_seed_values(prob):
    """Worst 1X orbit over 120-180 rpm (31 speeds) as a share of the clearance: the seed's
    values touch the wall nowhere in the linear model but come close (0.90 at 142 rpm with the
    PPMDs, 0.85 at 152 rpm without), and 30,000 N s/m lowers it (0.62)."""
    lat = prob.lateral
    lin = LinearModel(lat, prob.drilling.bha.static_load, 0.30)
    sp = operating_speeds(lat, 31)
    j600, w600, _ = lin.worst(seed_design(lat, True), sp)
    j30k, _, _ = lin.worst(seed_design(lat, True, 30_000.0), sp)
    bare, _, _ = lin.worst(seed_design(lat, False), sp)
    assert 0.85 < j600 < 0.95
    assert w600 == pytest.approx(142 * RPM, abs=2.5 * RPM)
    assert 0.80 < bare < 0.90
    assert 0.55 < j30k < 0.70
    # at the seed's 165 rpm the forced orbit is well inside the clearance
    assert lin.worst(seed_design(lat, True), [lat.speed])[0] < 0.55


def test_lateral_modes_are_damped_and_gyroscopics_split_them(prob):
    from dfwopt.models.fem.assembly import assemble
    from dfwopt.lateral.model import design_fem
    m = assemble(design_fem(prob.lateral, seed_design(prob.lateral, False)))
    f0, z0 = lateral_damping_ratios(m, 0.0)
    f1, _ = lateral_damping_ratios(m, 165 * RPM)
    assert np.all(z0 > 0)
    # at rest the two planes' modes pair up; spinning, gyroscopics split the pairs
    assert np.min(np.abs(np.diff(f0[:20]))) < 1e-6 * f0[19]
    assert np.max(np.abs(f1[:20] - f0[:20])) > 1e-6 * f0[19]


# ----------------------------------------------------------------------- buckling
def test_buckling_of_the_problem_bha(prob):
    """At W_0 = 150 kN in 1,200 kg/m^3 mud the 9 x 3 in collar (buoyed 2,381 N/m: neutral point
    63 m above the bit) on stabilisers 100 m apart buckles between the bottom two (the mode's
    peak 35 m above the bit) at 122 kN without PPMDs: buckled at W_0 (margin 0.81). The seed's
    6,525 kg near-bit PPMD rests on the bit, so the collar above carries 54 kN less: 177 kN
    (margin 1.18). The linear model's update equals the re-assembled model."""
    from dfwopt.lateral.model import LateralDesign, design_buckling
    from dfwopt.lateral.search import linear_model
    lat, dr = prob.lateral, prob.drilling
    lin = linear_model(lat, dr)
    assert lin.model.static_load == 150e3 and lin.model.has_geometric_stiffness
    bare, seed = LateralDesign(600.0, ()), seed_design(lat)
    b0, b1 = lin.buckling(bare), lin.buckling(seed)
    assert b0.critical_wob_n == pytest.approx(122.2e3, rel=2e-3)
    assert b0.buckled and b0.margin_ratio == pytest.approx(0.815, abs=0.002)
    assert b0.neutral_point_m == pytest.approx(63.02, abs=0.01)
    assert b0.mode_peak_depth_m == pytest.approx(35.0, abs=5.0)
    assert b1.critical_wob_n == pytest.approx(176.7e3, rel=2e-3) and not b1.buckled
    w = 6525 * 9.81 * (1 - 1200 / 7850)
    assert b1.neutral_point_m == pytest.approx(b0.neutral_point_m - w / 2381.0, rel=2e-3)
    for d, b in ((bare, b0), (seed, b1)):
        ref = design_buckling(lat, d, dr.bha.static_load, dr.mud_density)
        assert b.critical_wob_n == pytest.approx(ref.critical_wob_n, rel=1e-10)
        assert b.neutral_point_m == pytest.approx(ref.neutral_point_m, rel=1e-12)
    # a heavier near-bit PPMD raises it, the one at the CG (above the buckled span) barely
    heavy = replace(seed, ppmds=(seed.ppmds[0], replace(seed.ppmds[1], mass=8000.0)))
    assert lin.buckling(heavy).critical_wob_n > b1.critical_wob_n
    cg_only = replace(seed, ppmds=(seed.ppmds[0],))
    assert lin.buckling(cg_only).critical_wob_n == pytest.approx(b0.critical_wob_n, rel=0.02)
    # the search's constraint: margin 1 required by default
    from dfwopt.lateral.search import BUCKLING_CONSTRAINT, linear_objective
    ev = linear_objective(lat, dr, operating_speeds(lat, 3))
    params = [{"stabiliser_damping": 600.0, **{f"{k}_{i}": v for i, p in enumerate(lat.ppmds)
               for k, v in (("mass", m), ("k", p.lateral_stiffness),
                            ("c", p.lateral_damping))}} for m in (500.0, 6525.0)]
    (_, light), (_, heavy_c) = ev(params)
    assert light[BUCKLING_CONSTRAINT] > 0 > heavy_c[BUCKLING_CONSTRAINT]
    assert heavy_c[BUCKLING_CONSTRAINT] == pytest.approx(1 - b1.margin_ratio, rel=1e-9)
    # the sampled masses start where the margin can be met: the near-bit PPMD needs 3.3 t
    # with the other at its heaviest (8 t), the one at the CG none beyond the bound
    from dfwopt.lateral.search import mass_floors
    from dfwopt.lateral.model import scaled_ppmd
    floors = mass_floors(lat, lin)
    assert floors[0] == lat.ppmd_mass[0] and 3.2e3 < floors[1] < 3.4e3

    def margin(m):
        p0, p1 = lat.ppmds
        return lin.buckling(LateralDesign(1.0, (
            scaled_ppmd(p0, 8000.0, p0.lateral_stiffness, p0.lateral_damping),
            scaled_ppmd(p1, m, p1.lateral_stiffness, p1.lateral_damping)))).margin_ratio
    assert margin(floors[1]) < 1.0 <= margin(1.001 * floors[1])


def test_the_bha_load_comes_from_the_drilling_section(prob):
    with pytest.raises(ProblemError) as e:
        prob.updated({"lateral.bha.axial_load": {"static_load": "120 kN"}})
    assert e.value.key == "lateral.bha.axial_load.static_load"
    assert "[drilling.bha] static_load" in e.value.reason
    off = prob.updated({"lateral.bha.axial_load": {"geometric_stiffness": False}})
    from dfwopt.lateral.search import linear_model
    lin = linear_model(off.lateral, off.drilling)
    assert not lin.model.has_geometric_stiffness
    # the critical WOB is the string's either way
    assert lin.buckling(seed_design(off.lateral)).critical_wob_n == pytest.approx(
        linear_model(prob.lateral, prob.drilling).buckling(
            seed_design(prob.lateral)).critical_wob_n, rel=1e-10)


# ----------------------------------------------------------------------- nonlinear FEM
def test_zero_tilt_zero_unbalance_centred_start_no_lateral_motion(prob):
    from dfwopt.lateral.verification import simulate_design
    lat = replace(prob.lateral, unbalance=0.0, wob_tilt=0.0)
    runs = simulate_design(lat, prob.drilling, seed_design(lat), [165 * RPM], initial="steady",
                           t_end=1.0, window=0.5)
    r = runs.result
    assert not r.diverged[0]
    assert np.abs(r.lateral_x).max() == 0.0 and np.abs(r.lateral_y).max() == 0.0
    assert r.contact_fraction[0] == 0.0
    assert runs.runs[0].locations["cg"].whirl == "none"


@pytest.mark.slow
def test_seed_case_contact_at_600_and_the_effect_of_30000(prob):
    """The seed's case at 165 rpm from a centred string at speed: at 600 N s/m the collar rolls on
    the wall (contact all the time, backward whirl at the CG); at 30,000 N s/m the CG leaves
    the wall and whirls forward, but some node still touches (the seed says none does)."""
    from dfwopt.lateral.verification import simulate_design
    lat = prob.lateral
    out = {}
    for c in (600.0, 30_000.0):
        out[c] = simulate_design(lat, prob.drilling, seed_design(lat, True, c), [lat.speed],
                                 initial="steady").runs[0]
    lo, hi = out[600.0], out[30_000.0]
    assert lo.contact_fraction == pytest.approx(1.0)
    assert lo.locations["cg"].contact_fraction > 0.9
    assert lo.locations["cg"].whirl in ("backward", "rolling")
    assert hi.locations["cg"].contact_fraction == 0.0
    assert hi.locations["cg"].whirl == "forward"
    assert hi.contact_fraction > 0.5
    # from a start-up (top drive ramped) the same BHA stays off the wall at 600 N s/m
    su = simulate_design(lat, prob.drilling, seed_design(lat, True, 600.0), [lat.speed],
                         initial="startup").runs[0]
    assert su.contact_fraction == 0.0
    assert su.locations["cg"].whirl == "forward"


# ----------------------------------------------------------------------- the record and its text
def _verdict(name, *failing):
    """A lateral verdict at 120 rpm whose ``failing`` metric names fail (the rest pass)."""
    from dfwopt.core.verdict import Check, Verdict
    every = {"contact_fraction": (0.0, 0.0, "<="), "whirl_forward_allowed": (1.0, 1.0, ">="),
             "whirl_mixed_allowed": (1.0, 1.0, ">="), "whirl_backward_allowed": (1.0, 1.0, ">="),
             "axial_velocity_amplitude": (1e-4, 1e-3, "<=")}
    bad = {"contact_fraction": 0.04383, "whirl_mixed_allowed": 0.0,
           "whirl_backward_allowed": 0.0, "axial_velocity_amplitude": 2e-2}
    checks = []
    for metric, (v, lim, sense) in every.items():
        if metric.startswith("whirl_") and metric not in failing and metric != \
                "whirl_forward_allowed":
            continue
        checks.append(Check(f"{metric} @ 120 rpm, bit", bad[metric] if metric in failing
                            else v, lim, "1", sense=sense, scenario="startup"))
    return Verdict("lateral", name, tuple(checks))


def _record(initial="startup"):
    """A lateral result with three candidates (one passing, two rejected for different
    reasons) and failing seed values; no simulation kept."""
    from dfwopt.lateral.model import LateralDesign
    from dfwopt.lateral.result import LateralResult
    from dfwopt.lateral.search import LateralCandidate
    from dfwopt.models.fem.assembly import Attachment
    from dfwopt.models.fem.buckling import BucklingMargin
    d = LateralDesign(2.0e5, (Attachment(depth=100.0, mass=900.0, lateral_stiffness=6e4,
                                         lateral_damping=3e5),))
    bm = lambda w: BucklingMargin(w, 150e3, w / 150e3, 63.0, 50.0, 35.0, True)  # noqa: E731
    mk = lambda src, ratio, v: LateralCandidate(d, ratio, 120 * RPM, 3, src, verdict=v,  # noqa
                                                buckling=bm(160e3))
    cands = (mk("lightest", 0.59, _verdict("lightest_900kg")),
             mk("least damped", 0.58, _verdict("least_damped_900kg", "whirl_mixed_allowed")),
             mk("smallest orbit", 0.47, _verdict("smallest_orbit_900kg", "contact_fraction",
                                                 "axial_velocity_amplitude")))
    seed = mk("seed values", 0.90, _verdict("seed", "contact_fraction"))
    return LateralResult(chosen=cands[0], lightest=cands[0], least_damped=cands[0], seed=seed,
                         candidates=cands, front=(), objective_speeds=(120 * RPM, 180 * RPM),
                         verification_speeds=(120 * RPM,), orbit_target=0.6, initial=initial,
                         cg_depth=100.0, speed=165 * RPM, bare_buckling=bm(120e3))


def test_failure_modes_are_read_from_the_failing_checks():
    from dfwopt.lateral.render import failure_modes
    assert failure_modes(_verdict("a")) == []
    assert failure_modes(_verdict("b", "whirl_mixed_allowed")) == ["showed mixed whirl (not "
                                                                   "allowed)"]
    assert failure_modes(_verdict("c", "contact_fraction", "axial_velocity_amplitude")) == [
        "touched the wellbore wall", "vibrated axially above the limit"]
    from dfwopt.core.verdict import Check, Verdict
    v = _verdict("d")
    v = Verdict("lateral", "d", (Check("buckling_margin", 0.8, 1.0, "1", sense=">=",
                                       scenario="static"),) + v.checks)
    assert failure_modes(v) == ["buckles under the static WOB"]


@pytest.mark.parametrize("initial", ["startup", "steady"])
def test_section_says_what_each_rejected_candidate_did(initial):
    from dfwopt.core.document import Doc
    from dfwopt.lateral.render import render_section
    from dfwopt.core.stage import StageResult
    res = _record(initial)
    assert isinstance(res, StageResult)                  # the contract every stage keeps
    assert res.design.total_ppmd_mass_kg == 900.0 and res.design.name == res.chosen.name()
    assert "stabiliser damping 200,000 N s/m" in res.summary()
    doc = Doc("t")
    render_section(doc, res, ".")
    md = doc.to_markdown()
    text = md[md.index("Verification:"):]
    assert "1 of 3 candidates passed. 2 met the linear target but not the simulation" in text
    least, small = (c.name() for c in res.candidates[1:])
    assert f"{least} showed mixed whirl (not allowed)" in text
    assert f"{small} touched the wellbore wall, vibrated axially above the limit" in text
    assert "whirled backward" not in md and "span modes" not in md
    assert ("transient the linear 1X forced orbit does not include" in text) == \
        (initial == "startup")
    assert "The seed's values fail: they touched the wellbore wall" in text
    for line in md.splitlines():                              # no verdict cut inside a number
        assert not line.rstrip(" |").endswith("= 0.")
    # the buckling margin at the stated W_0, sentences chosen by it
    b = res.to_dict()["buckling"]
    assert b["critical_wob_n"] == 160e3 and b["margin_ratio"] == pytest.approx(160 / 150)
    assert b["design"] == "chosen" and b["without_ppmds_critical_wob_n"] == 120e3
    assert ("the chosen design's BHA buckles at 160 kN, 1.07 times W_0, so it stands at W_0, "
            "compressed up to the neutral point 63 m above the bit") in md
    assert "Without its PPMDs the BHA would buckle at 120 kN (0.80 times W_0; buckled" in md
    from dfwopt.models.fem.buckling import BucklingMargin
    low = replace(res, chosen=replace(res.chosen, buckling=BucklingMargin(
        90e3, 150e3, 0.6, 63.0, 30.0, 35.0, True)))
    doc = Doc("t")
    render_section(doc, low, ".")
    md = doc.to_markdown()
    assert "buckles at 90 kN, 0.60 times W_0, so at W_0 it is buckled" in md
    assert "stands at W_0" not in md


@pytest.mark.slow
def test_designed_lateral_ppmd_passes_its_verification(prob, tmp_path):
    from dfwopt.lateral.stage import run_lateral_stage
    res = run_lateral_stage(prob.lateral, prob.drilling, out_dir=tmp_path, quick=True,
                            progress=False)
    assert res.chosen is not None and res.chosen.verdict.passed
    assert res.chosen.orbit_ratio <= prob.lateral.orbit_target
    # every candidate was simulated, and the seed's values were judged by the same path
    assert all(c.verdict is not None and c.runs is not None for c in res.candidates)
    assert res.seed.verdict is not None
    d = json.loads(json.dumps(res.to_dict(), default=float))
    assert d["verification"]["passed"] is True
    assert d["stabiliser_damping_n_s_per_m"] > 0
    for p in d["ppmds"]:
        assert {"mass_kg", "lateral_stiffness_n_per_m", "lateral_damping_n_s_per_m"} <= set(p)
    # the runs of the chosen design: no contact, forward or no whirl at the CG and the bit
    for r in res.chosen.runs.runs:
        assert r.contact_fraction == 0.0
        assert {r.locations["cg"].whirl, r.locations["bit"].whirl} <= {"forward", "none"}


@pytest.mark.slow
def test_study_writes_metrics_csv(tmp_path):
    from dfwopt.studies import load, run_study
    run_study(load("lateral_ppmd"), tmp_path, quick=True)
    with open(tmp_path / "metrics.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["case", "location", "stabiliser_damping_n_s_per_m", "ppmd",
                             "contact_fraction", "whirl", "orbit_max_m", "impacts_per_s",
                             "peak_contact_force_n"]
    assert {r["location"] for r in rows} == {"cg", "bit"}
    assert {r["whirl"] for r in rows} <= {"forward", "backward", "rolling", "none", "mixed"}
    assert len(rows) == 16
    assert (tmp_path / "fig_5_43_5_44_orbits_startup.png").stat().st_size > 0


def test_summary_says_what_the_verdict_rests_on_and_how_many_pass():
    from types import SimpleNamespace as NS
    from dfwopt.lateral.render import summary_lines
    res = NS(verdicts=(NS(passed=True), NS(passed=False), NS(passed=True)),
             chosen=NS(design=NS(stabiliser_damping=83299.0)))
    (label, text), = summary_lines(res)
    assert label == "rests on" and "lateral FEM BHA" in text
    assert "stabiliser damping 83,299 N s/m: 2 of 3 verified candidates pass" in text
    assert summary_lines(NS(verdicts=(), chosen=None)) == []
