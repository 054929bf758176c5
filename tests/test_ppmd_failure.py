"""A PPMD stage that explains itself: the failed stage's rows, what bound it and what to change
(dfwopt.ppmd.remedy), and how sure an accepted design is (dfwopt.ppmd.robustness): the
records' numbers, the summary's wording chosen by conditions on constructed results, and the
user's case (1.5 kWh, 70-130 MN/m) end to end."""
from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import dfwopt
from dfwopt import ppmd
from dfwopt.core.errors import ProblemError, VerificationError
from dfwopt.core.schema import build
from dfwopt.core.stage import StageOutcome
from dfwopt.core.units import rpm_to_rad_s
from dfwopt.core.verdict import Check, Verdict
from dfwopt.models.drilling import Drilling
from dfwopt.pipeline import Result
from dfwopt.ppmd import PPMD, PPMDCandidate, PPMDResult
from dfwopt.ppmd.remedy import STIFFNESS_STEP, _envelope, _failing_ends, binding_record
from dfwopt.ppmd.render import summary_lines
from dfwopt.ppmd.result import TuningSearch, unique_labels
from dfwopt.ppmd.robustness import rests_on, robustness_record, searched_tunings
from dfwopt.verification.drilling import describe_point

D = Drilling()
BHA = D.bha
W0, W1 = rpm_to_rad_s(104.0), rpm_to_rad_s(140.0)
VPOINTS = ((W0, 70e6), (W0, 130e6), (W1, 70e6), (W1, 130e6))


# ----------------------------------------------------------------------------- records
def _checks(bad_at: set, point_fails=("axial_velocity_amplitude", "off_bottom_fraction")):
    """Checks at every verification point under the start-up; failing at ``bad_at``."""
    out = []
    for w, k in VPOINTS:
        where = describe_point(w, k)
        bad = (w, k) in bad_at
        out += [Check(f"axial_velocity_amplitude @ {where}", 0.025 if bad else 1e-6, 1e-3,
                      "m_per_s", scenario="startup"),
                Check(f"off_bottom_fraction @ {where}", 0.4 if bad else 0.0, 0.0, "",
                      scenario="startup")]
    return tuple(out)


def _failed_record(n=3, what_to_change=()):
    designs = [PPMD(13050.0, 3.36e7 * (1 + 0.1 * i), 3.0e5) for i in range(n)]
    cands = unique_labels([PPMDCandidate(p, -2.0, VPOINTS[1], "trial") for p in designs])
    bad = [{VPOINTS[1], VPOINTS[3]}, {VPOINTS[1]}, {VPOINTS[1]}][:n]
    cands = [replace(c, verdict=Verdict("ppmd", c.name(), _checks(b)))
             for c, b in zip(cands, bad)]
    return PPMDResult(kind="robust", margin=0.2, bha=BHA, best=None, candidates=tuple(cands),
                      front=(), points=VPOINTS, verification_points=VPOINTS,
                      no_ppmd_worst_abscissa=4.65, universal=None, study={"name": "s"},
                      what_to_change=tuple(what_to_change))


def test_tuning_search_counts_and_the_nearest_rejected_in_relative_k_and_c():
    m = 13050.0
    designs = ((m, 4.0e7, 3.0e5), (m, 4.4e7, 3.0e5), (m, 4.0e7, 3.9e5), (m, 3.0e7, 3.0e5),
               (m, 4.1e7, 3.1e5))
    s = TuningSearch("simulation_search", designs,
                     ("passed", "screen", "linear", "verification", "unverified"), accepted=0)
    assert (s.n_searched, s.n_passed) == (5, 1)
    assert s.counts() == {"n_passed": 1, "n_screen": 1, "n_linear": 1, "n_verification": 1,
                          "n_unverified": 1}
    near = s.nearest_rejected()                   # 10 % in k beats 30 % in c and 25 % in k;
    assert near["rejected_by"] == "screen"        # the unverified one is not "rejected"
    assert near["stiffness_relative_distance_fraction"] == pytest.approx(0.1, rel=1e-12)
    assert near["damping_relative_distance_fraction"] == 0.0
    d = json.loads(json.dumps(s.to_dict()))
    assert d["n_searched"] == 5 and d["nearest_rejected"]["stiffness_n_per_m"] == 4.4e7
    assert TuningSearch("candidates", designs[:1], ("passed",), 0).nearest_rejected() is None


def test_searched_tunings_are_the_candidates_unless_the_simulation_search_found_it():
    res = _failed_record()
    ok = replace(res.candidates[2], verdict=Verdict("ppmd", res.candidates[2].name(),
                                                    _checks(set())))
    cands = [*res.candidates[:2], ok]
    s = searched_tunings(ok, cands, None)
    assert s.kind == "candidates" and s.status == ("verification", "verification", "passed")
    assert s.accepted == 2 and s.designs[2][1] == ok.ppmd.stiffness
    sim = TuningSearch("simulation_search", ((1.0, 1.0, 1.0),), ("passed",), 0)
    assert searched_tunings(ok, cands, sim).kind == "candidates"    # not its find
    found = replace(ok, source="simulation in the loop: 1 of 1 tunings passed")
    assert searched_tunings(found, cands, sim) is sim


def _row(z, margin_met, simulated_passed, abscissa=-0.5, bare=0.5):
    return {"structural_damping_ratio": z, "model": "fem_bha",
            "linear_worst_abscissa_per_s": abscissa, "linear_margin_met": margin_met,
            "no_ppmd_linear_worst_abscissa_per_s": bare, "n_tunings_checked": 2,
            "n_tunings_linear_passed": 2 if margin_met else 0, "nearest_linear_rejected": None,
            "simulated": margin_met, "simulated_passed": simulated_passed if margin_met else None,
            "simulated_reason": "passed" if simulated_passed else "x"}


def _robustness(rows, n_passed=3, n_searched=189, model="lumped"):
    vm = ({"model": "lumped", "axial_structural_damping_ratio": 0.0,
           "torsional_damping_n_m_s_per_rad": 500.0} if model == "lumped" else
          {"model": model, "structural_damping_ratio": 0.05, "reference_frequency_hz": None})
    rec = {"verdict_model": vm, "fem": rows, "ppmd_depth_m": 265.8, "wall_time_s": 10.0,
           "tunings": {"kind": "simulation_search", "n_searched": n_searched,
                       "n_passed": n_passed,
                       "nearest_rejected": {"rejected_by": "screen",
                                            "stiffness_relative_distance_fraction": 0.129,
                                            "damping_relative_distance_fraction": 0.067}}}
    rec["rests_on"] = rests_on(rec)
    return rec


@pytest.mark.parametrize("rows, n_passed, model, why", [
    ([_row(0.01, False, None), _row(0.05, True, False)], 3, "lumped", "lumped_model"),
    ([_row(0.01, False, None), _row(0.05, True, False)], 3, "fem_bha", "damping"),
    ([_row(0.01, False, None), _row(0.05, True, True)], 3, "lumped", "damping"),
    ([_row(0.01, True, True), _row(0.05, True, True)], 1, "lumped", "one_tuning"),
    ([_row(0.01, True, True), _row(0.05, True, True)], 3, "lumped", ""),
    ([], 3, "lumped", ""),
])
def test_what_a_pass_rests_on_is_chosen_by_the_record(rows, n_passed, model, why):
    assert _robustness(rows, n_passed, model=model)["rests_on"] == why


@pytest.mark.parametrize("why", ["lumped_model", "damping", "one_tuning", ""])
def test_summary_lines_of_an_accepted_design_say_what_it_rests_on(why):
    rows = {"lumped_model": [_row(0.01, False, None), _row(0.05, True, False)],
            "damping": [_row(0.01, False, None), _row(0.05, True, True, bare=-0.6)],
            "one_tuning": [_row(0.01, True, True), _row(0.05, True, True)],
            "": [_row(0.01, True, True), _row(0.05, True, True)]}[why]
    rob = _robustness(rows, n_passed=1 if why == "one_tuning" else 3)
    assert rob["rests_on"] == why
    res = _failed_record()
    best = replace(res.candidates[2], verdict=Verdict("ppmd", "x", _checks(set())))
    lines = dict(summary_lines(StageOutcome("ppmd", replace(res, best=best, robustness=rob))))
    text = lines["rests on"]
    assert text.startswith("the verdict is that of the lumped 2-DOF BHA (seed Table 5.1: no "
                           "axial structural damping, C_T 500 N m s/rad)")
    assert ("the pass rests on the lumped model: on fem_bha the design fails at every "
            "structural damping checked (1, 5 %)" in text) == (why == "lumped_model")
    assert ("the pass depends on the damping: on fem_bha it passes at 5 % and fails at 1 % "
            in text) == (why == "damping")
    assert ("passes at every structural damping checked (1, 5 %)" in text) == \
        (why in ("", "one_tuning"))
    assert ("the only searched tuning that passes" in text) == (why == "one_tuning")
    # the bare BHA as stable as with the PPMD (-0.6 <= -0.5) where it passes: said so
    assert ("the structural damping, not the PPMD, holds the bit-bounce there" in text) == \
        (why == "damping")
    n = 1 if why == "one_tuning" else 3
    assert lines["tunings"] == (
        f"{n} of 189 tunings of the simulation-in-the-loop search pass; the nearest rejected "
        "one (by the start-up screen) is 12.9 % from the accepted design in k and 6.7 % in c.")
    assert "what to change" not in lines


def test_a_fem_verdict_names_its_damping_and_no_recheck_says_so():
    rob = _robustness([], model="fem_bha")
    res = _failed_record()
    best = replace(res.candidates[2], verdict=Verdict("ppmd", "x", _checks(set())))
    text = dict(summary_lines(replace(res, best=best, robustness=rob)))["rests on"]
    assert text == ("the verdict is that of the fem_bha FEM with 5 % structural damping at the "
                    "first flexible axial mode; no FEM re-check was asked for ([ppmd] "
                    "robustness_damping = []).")


# ----------------------------------------------------------------------------- failure
def test_binding_record_counts_the_failing_points_and_the_end_that_fails():
    res = _failed_record()
    b = binding_record(ppmd.PPMDSpec(), res.candidates, VPOINTS, None)
    assert b["kind"] == "binding" and b["n_candidates"] == 3
    first, second = b["failures"]
    assert (first["speed_rpm"], first["formation_stiffness_n_per_m"]) == \
        (pytest.approx(104.0), 130e6)
    assert first["n_candidates_failing"] == 3 and second["n_candidates_failing"] == 1
    assert second["speed_rpm"] == pytest.approx(140.0) and first["scenario"] == "startup"
    assert first["metrics"] == ["axial_velocity_amplitude", "off_bottom_fraction"]
    spec = ppmd.PPMDSpec(formation_stiffness_range=(70e6, 130e6))
    assert _failing_ends(spec, b) == "high"
    low = {"failures": [{"formation_stiffness_n_per_m": 70e6}]}
    assert _failing_ends(spec, low) == "low"
    both = {"failures": [{"formation_stiffness_n_per_m": 70e6},
                         {"formation_stiffness_n_per_m": 130e6}]}
    assert _failing_ends(spec, both) == "both"


@pytest.mark.parametrize("ends, kept, expected", [
    ("high", 0.5, (70e6, 100e6)), ("high", 0.83, (70e6, 119e6)), ("low", 0.5, (100e6, 130e6)),
    ("both", 0.5, (85e6, 115e6)), ("both", 0.51, (85e6, 115e6)), ("high", 1.0, (70e6, 130e6))])
def test_narrowed_envelopes_are_whole_mn_per_m_inside_the_asked_one(ends, kept, expected):
    spec = ppmd.PPMDSpec(formation_stiffness_range=(70e6, 130e6))
    lo, hi = _envelope(spec, ends, kept)
    assert (lo, hi) == expected
    assert lo % STIFFNESS_STEP == 0 and hi % STIFFNESS_STEP == 0
    assert hi - lo <= kept * 60e6 + 1e-6


def _suggestions():
    design = {"mass_kg": 13050.0, "stiffness_n_per_m": 4.21e7, "damping_n_s_per_m": 3.44e5,
              "source": "s", "worst_abscissa_per_s": -0.31}
    return ({"kind": "binding", "n_candidates": 3, "failures": [
                {"speed_rpm": 104.0, "formation_stiffness_n_per_m": 130e6, "scenario": "startup",
                 "n_candidates_failing": 3, "metrics": ["axial_velocity_amplitude"]}],
             "simulation_search": {"n_searched": 189, "n_passed": 0, "n_linear": 184,
                                   "n_screen": 5}},
            {"kind": "formation_stiffness_range", "mass_budget_ratio": 0.15, "found": True,
             "narrowed_from": "high", "asked_formation_stiffness_range_n_per_m": [70e6, 130e6],
             "formation_stiffness_range_n_per_m": [70e6, 120e6], "design": design,
             "toml": 'formation_stiffness_range = ["70 MN/m", "120 MN/m"]'},
            {"kind": "mass_budget_ratio", "found": False, "asked_mass_budget_ratio": 0.15,
             "max_mass_ratio": 0.5, "formation_stiffness_range_n_per_m": [70e6, 130e6],
             "n_probes": 4})


def test_a_failed_stage_says_what_bound_it_and_what_to_change():
    res = _failed_record(what_to_change=_suggestions())
    lines = dict(summary_lines(StageOutcome("ppmd", res)))
    assert lines["what to change"] == (
        "what bound it: startup at 104 rpm, k_c 130 MN/m fails 3 of 3 candidates "
        "(axial_velocity_amplitude); the simulation-in-the-loop search tried 189 tunings: 184 "
        "miss the linear margin, 5 fail the start-up screen, 0 pass. "
        'In [ppmd], `formation_stiffness_range = ["70 MN/m", "120 MN/m"]` (the widest envelope '
        "mass ratio 0.15 holds, narrowed from the high end of 70-130 MN/m; a rerun with it "
        "passes (13,050 kg, k 4.21e+07 N/m, c 3.44e+05 N s/m)); no mass ratio up to 0.5 holds "
        "70-130 MN/m (4 probes).")
    assert "rests on" not in lines
    none = dict(summary_lines(_failed_record(what_to_change=(
        _suggestions()[0], {"kind": "not_searched", "why": "no suggestion search for the "
                            "min_mass kind"}))))
    assert none["what to change"].endswith(
        "0 pass. No suggestion searched: no suggestion search for the min_mass kind.")


def test_the_failed_section_and_error_keep_structured_rows(tmp_path):
    res = _failed_record(what_to_change=_suggestions())
    oc = StageOutcome("ppmd", res)
    err = VerificationError("ppmd", [f"{v.candidate}: {v.reason}" for v in oc.verdicts])
    r = Result(dfwopt.load_problem("flywheel_1kwh"), {"ppmd": oc}, "verification_failed", err,
               1.0, tmp_path)
    d = json.loads(json.dumps(r.to_dict()))
    cands = d["ppmd"]["candidates"]
    assert [len(c["violations"]) for c in cands] == [4, 2, 2]      # 2 checks x failing points
    assert cands[0]["violations"] == res.candidates[0].verdict.violations()
    reasons = d["error"]["reasons"]
    assert [x["candidate"] for x in reasons] == [c.name() for c in res.candidates]
    assert [x["n_failing_checks"] for x in reasons] == [4, 2, 2]
    assert all(x["n_checks"] == 8 and x["diverged"] is False for x in reasons)
    assert reasons[1]["first_failure"] == res.candidates[1].verdict.violations()[0]
    assert reasons[1]["first_failure"]["name"].startswith("axial_velocity_amplitude @ 104 rpm")
    assert d["error"]["what_to_change"] == d["ppmd"]["what_to_change"]
    assert d["ppmd"]["what_to_change"][1]["formation_stiffness_range_n_per_m"] == [70e6, 120e6]
    r.write()
    md = (tmp_path / "report.md").read_text()
    assert md.count("In [ppmd], `formation_stiffness_range") == 1          # the summary
    assert md.count("What to change: in [ppmd], `formation_stiffness_range") == 1   # section


# ----------------------------------------------------------------------------- the spec key
def test_robustness_damping_reads_percentages_and_must_increase():
    s = build(ppmd.PPMDSpec, {"robustness_damping": ["1 %", "3 %"]}, "p.toml", "ppmd")
    assert s.robustness_damping == pytest.approx((0.01, 0.03))
    assert ppmd.PPMDSpec().robustness_damping == (0.01, 0.02, 0.05)
    assert build(ppmd.PPMDSpec, {"robustness_damping": []}, "p", "ppmd").robustness_damping == ()
    for bad, key in (([0.02, 0.01], "ppmd.robustness_damping"),
                     ([0.0, 0.1], "ppmd.robustness_damping[0]"),
                     ([0.01, 1.5], "ppmd.robustness_damping[1]")):
        with pytest.raises(ProblemError) as e:
            build(ppmd.PPMDSpec, {"robustness_damping": bad}, "p.toml", "ppmd")
        assert e.value.key == key


def test_robustness_damping_is_not_part_of_the_searches_study_names():
    a = ppmd.study_name(ppmd.PPMDSpec(), D)
    assert a == ppmd.study_name(ppmd.PPMDSpec(robustness_damping=(0.03,)), D)


# ----------------------------------------------------------------------------- FEM re-check
def test_fem_recheck_of_the_shipped_design_is_linear_first_and_simulates_what_it_must():
    """The shipped 15 % PPMD (42.1 MN/m, 344 kN s/m) on the FEM BHA at 1 % and 5 %: the bare
    BHA is linearly less stable at 1 % than at 5 %; a damping whose linear abscissa misses the
    margin is not simulated; the record's verdicts agree with its own numbers."""
    spec = ppmd.PPMDSpec(robustness_damping=(0.01, 0.05), margin=0.2)
    best = PPMDCandidate(PPMD(13050.0, 42.136e6, 344.3e3), -0.31, VPOINTS[1],
                         "simulation in the loop")
    best = replace(best, verdict=Verdict("ppmd", best.name(), _checks(set())))
    pts = [(W0, 120e6), (W1, 80e6)]          # where the bare BHA bounces most, and 140 rpm
    rec = robustness_record(spec, D, best, [best], None, pts)
    assert rec["verdict_model"]["model"] == "lumped"
    assert rec["tunings"]["kind"] == "candidates" and rec["tunings"]["n_passed"] == 1
    lo, hi = rec["fem"]
    assert (lo["structural_damping_ratio"], hi["structural_damping_ratio"]) == (0.01, 0.05)
    assert lo["no_ppmd_linear_worst_abscissa_per_s"] > hi["no_ppmd_linear_worst_abscissa_per_s"]
    for r in rec["fem"]:
        assert r["model"] == "fem_bha" and r["n_tunings_checked"] == 1
        assert r["linear_margin_met"] == (r["linear_worst_abscissa_per_s"] <= -0.2)
        assert r["simulated"] == r["linear_margin_met"]
        assert (r["simulated_passed"] is None) == (not r["simulated"])
        # the FEM abscissa never goes below the drill pipe's torsional mode, -C_T / (2 J)
        assert r["linear_worst_abscissa_per_s"] >= -500.0 / (2 * 415.0) - 1e-6
    assert rec["rests_on"] == rests_on(rec)
    assert rec["ppmd_depth_m"] == pytest.approx(265.76, rel=1e-3)
    assert math.isfinite(rec["wall_time_s"]) and rec["wall_time_s"] > 0


# ----------------------------------------------------------------------------- the user's case
@pytest.fixture(scope="module")
def users_case(tmp_path_factory):
    """The user's case: flywheel_1kwh at 1.5 kWh with 70-130 MN/m, solved once."""
    out = tmp_path_factory.mktemp("users_case")
    p = dfwopt.load_problem("flywheel_1kwh").updated(
        {"sizing.flywheel.energy": "1.5 kWh",
         "ppmd.formation_stiffness_range": ["70 MN/m", "130 MN/m"]})
    r = dfwopt.solve(p, out_dir=out, seed=0, progress=False)
    r.write()
    return p, r, out


@pytest.mark.slow
def test_users_case_exits_1_with_a_ppmd_section_and_what_to_change(users_case):
    p, r, out = users_case
    assert r.exit_code == 1 and r.status == "verification_failed"
    d = json.loads((out / "result.json").read_text())
    sec = d["ppmd"]
    assert sec["best"] is None and len(sec["candidates"]) >= 5
    assert all(c["violations"] for c in sec["candidates"])
    assert sec["simulation_search"]["n_searched"] > 0            # it ran before giving up
    kinds = [e["kind"] for e in sec["what_to_change"]]
    assert kinds == ["binding", "formation_stiffness_range", "mass_budget_ratio"]
    env, mass = sec["what_to_change"][1:]
    assert env["found"] and env["confirmed"]
    lo, hi = env["formation_stiffness_range_n_per_m"]
    assert 70e6 <= lo < hi < 130e6 or 70e6 < lo < hi <= 130e6
    assert mass["found"] and mass["mass_budget_ratio"] > 0.15
    assert d["error"]["what_to_change"] == sec["what_to_change"]
    assert all(isinstance(x, dict) and x["first_failure"] for x in d["error"]["reasons"])
    md = (out / "report.md").read_text()
    assert "What to change: what bound it: startup at 104 rpm" in md
    assert "In [ppmd], `formation_stiffness_range" in md


@pytest.mark.slow
@pytest.mark.parametrize("which", ["formation_stiffness_range", "mass_budget_ratio"])
def test_a_rerun_with_a_suggested_value_passes(users_case, which, tmp_path):
    """Each suggestion, typed into the problem as its ``toml`` line says, passes the PPMD stage
    in a fresh directory (the same seed gives the same searches)."""
    import tomllib
    p, r, _ = users_case
    entry = next(e for e in r.ppmd.what_to_change if e["kind"] == which)
    value = tomllib.loads(entry["toml"])[which]
    # the pass is the search's and the verification's: the informing re-checks (FEM damping,
    # bifurcations) are left out of the rerun
    q = p.updated({f"ppmd.{which}": value, "ppmd.robustness_damping": [],
                   "ppmd.bifurcation": False})
    res = ppmd.run_ppmd_stage(q.ppmd, q.drilling, out_dir=tmp_path, progress=False)
    assert res.best is not None and res.best.verdict.passed
    assert res.best.ppmd.mass == pytest.approx(entry["design"]["mass_kg"], rel=1e-9)


# ---- ppmd.bifurcation: the sentence and the global verdict, from constructed records -------
def _bif(band, last=None, hopf=105.9, lo=104.0, hi=140.0, bare_band=None):
    from dfwopt.ppmd.bifurcation import _global
    d = {"formation_stiffness_n_per_m": 120e6, "hopf_speed_rpm": hopf,
         "criticality": "subcritical", "bistable_band_rpm": band,
         "sweep_last_bouncing_rpm": last, "envelope_speed_range_rpm": [lo, hi],
         "bare": {"bistable_band_rpm": bare_band}}
    d["globally_stable"] = _global(d, lo, hi)
    return d


def test_bifurcation_record_global_verdict_and_sentence():
    from dfwopt.ppmd.render import bifurcation_text
    inside = _bif([105.9, 155.0], bare_band=[132.5, 169.6])
    assert inside["globally_stable"] is False
    t = bifurcation_text(inside)
    assert "from 105.9 to 155.0 rpm" in t and "inside the envelope's 104-140 rpm" in t
    assert "without the PPMD the band is 132.5-169.6 rpm" in t
    below = _bif([90.0, 101.0])
    assert below["globally_stable"] is True
    assert "stable for every disturbance" in bifurcation_text(below)
    # no computed band: the sweep decides; nothing found above the onset: the onset decides
    assert _bif(None, last=150.0)["globally_stable"] is False
    assert _bif(None, last=None, hopf=90.0)["globally_stable"] is True
    assert _bif(None, last=None, hopf=110.0)["globally_stable"] is None
    assert "no bounce cycle was found" in bifurcation_text(_bif(None, hopf=110.0))
