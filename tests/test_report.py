"""The report says only what the result says: on ``flywheel_2kwh`` and on
changed sizing problems, every constraint the report says binds is binding, every one it says
does not bind is not, and the numbers it quotes are the result's; importing dfwopt and drawing
its figures leave the matplotlib backend alone (item 8)."""
import math
import re
import subprocess
import sys

import pytest

import dfwopt
from dfwopt.core.units import rad_s_to_rpm
from dfwopt.core.document import fmt as _fmt
from dfwopt.core.seed import SEED_TABLE_5_6
from dfwopt.sizing.render import seed_rotor_energy
from dfwopt.core.units import FT, IN

# flywheel_2kwh as shipped; and two changed problems: a higher FOS (fatigue binds, the speed
# cap does not) and a mass objective (the inner gap and wall do not bind, the length cap does)
CASES = {
    "flywheel_2kwh": ("flywheel_2kwh", {}),
    "fos_2": ("flywheel_2kwh", {"sizing.flywheel.fos": 2.0}),
    "min_mass": ("flywheel_2kwh", {"sizing.flywheel.objective": "mass"}),
}


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    """name -> (problem, sizing result, report.md text)."""
    out = {}
    for name, (base, changes) in CASES.items():
        prob = dfwopt.load_problem(base)
        if changes:
            prob = prob.updated(changes)
        d = tmp_path_factory.mktemp(name)
        r = dfwopt.solve(prob, out_dir=d)
        assert r.exit_code == 0, r.error
        r.write(d)
        out[name] = (prob, r.stages["sizing"].result, (d / "report.md").read_text())
    return out


def _table(md: str, header_start: str) -> dict[str, list[str]]:
    """The rows of the Markdown table whose header starts with ``header_start``, by first cell."""
    lines = md.splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith(f"| {header_start}"))
    rows = {}
    for ln in lines[i + 2:]:
        if not ln.startswith("|"):
            break
        cells = [c.strip() for c in ln.strip("|").split(" | ")]
        rows[cells[0].replace(", all rotors", "")] = cells[1:]   # totals when split in modules
    return rows


@pytest.mark.parametrize("name", list(CASES))
def test_binding_constraints_named_are_exactly_the_binding_ones(name, reports):
    _, res, md = reports[name]
    binding = set(res.binding)
    said = set(re.search(r"Binding constraints: ([^.]*)\.", md).group(1).split(", "))
    assert said == (binding or {"none"})
    says_binds = set(re.findall(r"\((\w+) binds\)", md))
    says_free = set(re.findall(r"(\w+) does not bind", md))
    assert says_binds <= binding, f"said to bind but does not: {says_binds - binding}"
    assert not says_free & binding, f"said not to bind but does: {says_free & binding}"
    why = {q: cells[-1] for q, cells in _table(md, "quantity | seed (Table 5.6)").items()}
    # each row names exactly the binding ones among the constraints that set its quantity
    for row, limits in (("flywheel ID [in]", {"inner_gap"}), ("flywheel OD [in]", {"outer_gap"}),
                        ("flywheel length [ft]", {"energy", "length", "bending_frequency"}),
                        ("max spin speed [rpm]", {"speed", "hoop_stress", "fatigue"}),
                        ("outer container ID [in]", {"outer_wall"}),
                        ("inner container OD [in]", {"inner_wall"})):
        assert set(re.findall(r"\((\w+) binds\)", why[row])) == limits & binding, row
    if name == "flywheel_2kwh":    # every binding constraint is named where it acts
        assert says_binds == binding
    if name == "fos_2":            # the changed problem changes the verdicts
        assert "speed" not in binding and "(fatigue binds)" in why["max spin speed [rpm]"]
        assert "same section and speeds" not in why["flywheel mass [kg]"]
    if name == "min_mass":
        assert "inner_gap" not in binding and "inner_gap does not bind" in why["flywheel ID [in]"]


@pytest.mark.parametrize("name", list(CASES))
def test_numbers_quoted_are_the_results(name, reports):
    prob, res, md = reports[name]
    f, oc, ic = res.flywheel, res.outer_container, res.inner_container
    n = res.modules
    rows = _table(md, "quantity | seed (Table 5.6)")
    assert rows["rotors"][1] == _fmt(n)
    mine = {"flywheel ID [in]": 2 * f.inner_radius / IN, "flywheel OD [in]": 2 * f.outer_radius / IN,
            "flywheel length [ft]": n * f.length / FT,
            "max spin speed [rpm]": rad_s_to_rpm(f.max_speed),
            "flywheel mass [kg]": n * f.mass, "usable energy [kWh]": n * f.energy / 3.6e6,
            "outer container ID [in]": oc.inner_diameter / IN,
            "inner container OD [in]": ic.outer_diameter / IN}
    for q, v in mine.items():
        assert rows[q][1] == _fmt(v), q
    # the seed's energy is computed from its table (eq 2.3), not quoted: an independent formula
    s = SEED_TABLE_5_6
    ri, ro = s["flywheel_id_in"] * IN / 2, s["flywheel_od_in"] * IN / 2
    w1, w2 = (x * math.pi / 30 for x in (s["max_speed_rpm"], s["min_speed_rpm"]))
    e_seed = 0.5 * (0.5 * s["flywheel_mass_kg"] * (ro**2 + ri**2)) * (w1**2 - w2**2)
    assert seed_rotor_energy() == pytest.approx(e_seed, rel=1e-12)
    assert rows["usable energy [kWh]"][0] == _fmt(e_seed / 3.6e6)
    mass_why = rows["flywheel mass [kg]"][-1]
    if "same section and speeds" in mass_why:
        assert f"store {e_seed / 3.6e6:.3f} kWh" in mass_why
        assert f"this design {n * f.energy / 3.6e6:.3f} kWh" in mass_why
        assert f"(x {n * f.energy / e_seed:.3f})" in mass_why
        assert n * f.mass / s["flywheel_mass_kg"] == pytest.approx(n * f.energy / e_seed, rel=1e-6)
    else:
        assert f"J_p = {f.polar_inertia:.4g} kg m^2" in mass_why
    fl = prob.sizing.flywheel
    if "energy" in res.binding:
        assert f"stores exactly {fl.energy / 3.6e6:g} kWh" in rows["flywheel length [ft]"][-1]
    rows = _table(md, "stage | design")
    summary = (rows.get("flywheel") or rows["sizing"])[0]
    parts = res.layout.added_mass()
    assert summary == res.summary() == (
        (f"{n} modules, each " if n > 1 else "")
        + f"{2 * f.outer_radius / IN:.3f}/{2 * f.inner_radius / IN:.3f} in x "
        f"{f.length / FT:.2f} ft, {f.mass:.1f} kg"
        + (f" (tube; {f.mass + parts:.1f} kg with its parts)" if parts > 0 else "")
        + f", {f.energy / 3.6e6:.3f} kWh, "
        f"{rad_s_to_rpm(f.max_speed):,.0f}->{rad_s_to_rpm(f.min_speed):,.0f} rpm")


def test_importing_dfwopt_and_drawing_figures_leave_the_matplotlib_backend_alone(tmp_path):
    code = f"""
import importlib, sys, matplotlib
from dfwopt.studies import definitions, load
mods = ["dfwopt", "dfwopt.report", "dfwopt.core.recording", "dfwopt.sim.figures",
        "dfwopt.amb.figures", "dfwopt.pipeline"]
mods += [f"dfwopt.studies.{{load(n).module}}" for n in definitions()]
for m in mods:
    importlib.import_module(m)
from dfwopt.core.recording import save_figure, subplots
fig, ax = subplots(figsize=(2, 2))
ax.plot([0, 1], [0, 1])
save_figure(fig, {str(tmp_path / "f.png")!r})
assert "matplotlib.pyplot" not in sys.modules, "pyplot imported"
print(matplotlib.get_backend())
"""
    env = {**__import__("os").environ, "MPLBACKEND": "svg"}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().lower() == "svg"
    assert (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# ----------------------------------------------------------------------------- APMD
#: apmd_light_bha changed so that the seed's figures (132 kg, 4 modules, 528 kg, 183 -> 178 rpm,
#: "ten times") would be false if the report still printed them: a heavier BHA (a design is found
#: and verified) and a lighter one (none passes: the report must say so)
APMD_CASES = {
    "heavier": {"drilling.bha.mass": "9000 kg", "apmd.seed_modules": 3,
                "apmd.module_mass": "150 kg", "apmd.n_trials": 60},
    "lighter": {"drilling.bha.mass": "7000 kg", "apmd.seed_modules": 3,
                "apmd.module_mass": "150 kg", "apmd.n_trials": 60},
}


@pytest.fixture(scope="module", params=list(APMD_CASES))
def apmd_report(request, tmp_path_factory):
    prob = dfwopt.load_problem("apmd_light_bha").updated(APMD_CASES[request.param])
    d = tmp_path_factory.mktemp(f"apmd_{request.param}")
    r = dfwopt.solve(prob, out_dir=d, quick=True)
    r.write(d)
    md = (d / "report.md").read_text()
    section = md[md.index("## APMD"):md.index("## Verification of every candidate")]
    return r.to_dict()["apmd"], section


def _num(s: str) -> float:
    return float(s.replace(",", ""))


@pytest.mark.slow
def test_apmd_report_quotes_the_changed_problems_numbers_and_verdicts(apmd_report):
    a, md = apmd_report
    seed = next(c for c in a["candidates"] if c["name"] == "seed_design")
    bare = a["bare_bha"]
    # no figure of the seed's own case survives the change
    for stale in ("132 kg", "528 kg", "ten times", "183 to 178", "4 x 5.8"):
        assert stale not in md, stale
    # design point and the bare BHA's verdict
    m = re.search(r"BHA ([\d,]+) kg\. Bare BHA: spectral abscissa ([+-][\d.]+) 1/s \((\w+)", md)
    assert _num(m[1]) == pytest.approx(a["design_point"]["bha_mass_kg"], abs=0.5)
    assert float(m[2]) == pytest.approx(bare["abscissa_per_s"], abs=6e-4)
    assert m[3] == ("unstable" if bare["abscissa_per_s"] > 0 else "stable")
    # the seed's column names its own design
    m = re.search(r"seed design \((\d+) x ([\d.e+]+) N/m", md)
    assert int(m[1]) == seed["n_modules"] == 3
    assert float(m[2]) == pytest.approx(seed["stiffness_n_per_m"], rel=0.05)
    if seed["verified"]:
        assert "passes verification" in md
        return
    # why it fails: its natural frequency, the ratio, the unsprung mass and onsets quoted
    m = re.search(r"a (\d+) kg module's natural frequency is about (\d+) rad/s, ([\d.]+) times "
                  r"the bounce frequency \((\d+) rad/s\)", md)
    wn = math.sqrt(seed["stiffness_n_per_m"] / seed["module_mass_kg"])
    assert int(m[1]) == round(seed["module_mass_kg"])
    assert int(m[2]) == round(wn)
    assert float(m[3]) == pytest.approx(wn / bare["dominant_frequency_rad_per_s"], rel=0.01)
    assert int(m[4]) == round(bare["dominant_frequency_rad_per_s"])
    rigid = re.search(r"\((\d+) kg moves the onset (only )?from about (\d+) to (\d+) rpm, "
                      r"(still above|below) the design speed of (\d+) rpm\)", md)
    if wn / bare["dominant_frequency_rad_per_s"] >= 3:
        on0, on1 = bare["onset_speed_rpm"], bare["onset_speed_seed_modules_rigid_rpm"]
        assert int(rigid[1]) == round(seed["total_mass_kg"])
        assert (int(rigid[3]), int(rigid[4])) == (round(on0), round(on1))
        assert bool(rigid[2]) == (abs(on0 - on1) < 0.1 * on0)
        assert rigid[5] == ("still above" if on1 > a["design_point"]["speed_rpm"] else "below")
        assert int(rigid[6]) == round(a["design_point"]["speed_rpm"])
    else:
        assert rigid is None
    m = re.search(r"their linear abscissa is ([+-][\d.]+) 1/s \((\w+)", md)
    assert float(m[1]) == pytest.approx(seed["abscissa_per_s"], abs=6e-3)
    assert m[2] == ("unstable" if seed["abscissa_per_s"] > 0 else "stable")
    best = a["best"]
    if best is None:
        assert "No candidate of the search passed verification either" in md
    else:
        m = re.search(r"dfwopt's gains (lower|raise|keep) the equivalent stiffness to ([\d.e+]+) "
                      r"N/m per module", md)
        assert float(m[2]) == pytest.approx(best["stiffness_n_per_m"], rel=1e-2)
        assert m[1] == ("lower" if best["stiffness_n_per_m"] < seed["stiffness_n_per_m"]
                        else "raise")
    # the start-up sentence: the clearance and current are the checks' bounds, touch-down only
    # when the peak exceeds the clearance
    start = (best or {}).get("simulated", {}).get("startup")
    if start:
        checks = {c["name"].split(" @ ")[0]: c for c in best["verification"]["checks"]}
        clearance = checks["relative_displacement"]["bound"]
        m = re.search(r"peaks at ([\d.e+-]+) mm \(clearance ([\d.]+) mm\) with a demanded current "
                      r"of ([\d.e+-]+) A \(I_sat ([\d.]+) A\)", md)
        assert float(m[1]) == pytest.approx(start["peak_relative_displacement_m"] * 1e3, rel=1e-2)
        assert float(m[2]) == pytest.approx(clearance * 1e3, rel=1e-2)
        assert float(m[4]) == pytest.approx(checks["coil_current"]["bound"], rel=1e-2)
        assert ("touch down" in md) == (start["peak_relative_displacement_m"] > clearance)
        settled = (start["axial_velocity_amplitude_m_per_s"]
                   <= checks["axial_velocity_amplitude"]["bound"])
        assert ("the vibration dies out in the end" in md) == settled


# ----------------------------------------------------------------------------- PPMD section
def _ppmd_record(passing: bool):
    """A PPMD record of three robust candidates, two of the same mass and stiffness (to 3
    digits), failing the start-up on long, dimensionless and unit-carrying checks; the last
    passes when ``passing``."""
    from dataclasses import replace
    from dfwopt.core.verdict import Check, Verdict
    from dfwopt.models.drilling import Drilling
    from dfwopt.ppmd import PPMD, PPMDCandidate, PPMDResult
    from dfwopt.ppmd.result import unique_labels
    from dfwopt.verification.disturbances import DEFAULT_SCENARIOS
    bha = Drilling().bha
    w, k = 104 * math.pi / 30, 120e6
    designs = [PPMD(13050.0, 3.191e7, 3.0e5), PPMD(13050.0, 3.189e7, 2.71e5),
               PPMD(13050.0, 4.21e7, 3.44e5)]
    cands = unique_labels([PPMDCandidate(p, a, (w, k), "trial") for p, a in
                           zip(designs, (-3.76, -3.31, -0.32))])

    def checks(bad):
        at = "@ 104 rpm, k_c 120 MN/m"
        return (Check(f"axial_velocity_amplitude {at}", 0.02622 if bad else 1e-9, 1e-3,
                      "m_per_s", scenario="startup"),
                Check(f"stick_slip_severity {at}", 0.1031 if bad else 0.01, 0.1, "",
                      scenario="startup"),
                Check(f"off_bottom_fraction {at}", 0.41300001 if bad else 0.0, 0.0, "",
                      scenario="startup"))
    fails = [True, True, not passing]
    cands = [replace(c, verdict=Verdict("ppmd", c.name(), checks(f)))
             for c, f in zip(cands, fails)]
    best = cands[2] if passing else None
    return PPMDResult(kind="robust", margin=0.2, bha=bha, best=best, candidates=tuple(cands),
                      front=(), points=((w, 80e6), (w, k)), verification_points=((w, k),),
                      no_ppmd_worst_abscissa=3.86, universal=None, study={"name": "s"},
                      scenarios=tuple(DEFAULT_SCENARIOS.items()))


@pytest.mark.parametrize("passing", [True, False])
def test_ppmd_section_names_cells_and_units(passing, tmp_path):
    from dfwopt.core.stage import StageOutcome
    from dfwopt.pipeline import Result
    from dfwopt.core.errors import VerificationError
    from dfwopt.core.stage import StageResult
    res = _ppmd_record(passing)
    assert isinstance(res, StageResult)                  # the contract every stage keeps
    names = [c.name() for c in res.candidates]
    assert len(set(names)) == 3 and names[0] != names[1]
    outcome = StageOutcome("ppmd", res)
    err = None if passing else VerificationError("ppmd", [v.reason for v in res.verdicts])
    r = Result(dfwopt.load_problem("flywheel_1kwh"), {"ppmd": outcome},
               "ok" if passing else "verification_failed", err, 1.0, tmp_path, quick=True)
    assert (r.ppmd.design is not None) == passing
    r.write()
    md = (tmp_path / "report.md").read_text()
    section = md[md.index("## PPMD"):md.index("## Verification of every candidate")]
    for line in md.splitlines():           # a verdict cell never ends inside a number
        for cell in line.split(" | "):
            assert not re.search(r"= \d+\.$", cell.strip(" |")), cell
    assert "off_bottom_fraction @ 104 rpm, k_c 120 MN/m [startup] = 0.413 (FAILS" in md
    assert "; and 1 more failing check |" in section
    assert "= 0.413  (" not in md                        # no blank unit before the verdict
    assert "| 3 of 3 | FAIL: " in section                  # how many checks each failed
    assert f"{int(passing)} of 3 simulated candidates passed" in section
    assert ("No candidate passed: the stage has no design." in section) == (not passing)
    rows = [ln for ln in md.splitlines() if ln.startswith("| stick_slip_severity")]
    assert rows and all(ln.split(" | ")[4] == "1" for ln in rows)   # the unit column: "1"
    for n in names:
        assert f"### ppmd / {n}" in md
    d = r.to_dict()
    assert d["quick"] is True and (d["ppmd"]["best"] is None) == (not passing)
    if not passing:
        assert len(d["error"]["violations"]) == 9          # 3 candidates x 3 failing checks
        assert {x["candidate"] for x in d["error"]["violations"]} == set(names)


# ----------------------------------------------------------------------------- the reader's order
def _links_resolve(md: str, html: str) -> None:
    """Every in-document link of both renderings has its anchor."""
    md_links = set(re.findall(r"\]\(#([\w.-]+)\)", md))
    md_ids = set(re.findall(r'<a id="([\w.-]+)">', md))
    assert md_links and md_links <= md_ids, md_links - md_ids
    h_links = set(re.findall(r'href="#([\w.-]+)"', html))
    h_ids = set(re.findall(r' id="([\w.-]+)"', html))
    assert h_links == md_links and h_links <= h_ids, h_links - h_ids


@pytest.mark.parametrize("passing", [True, False])
def test_report_reads_summary_first_evidence_next_candidates_last(passing, tmp_path):
    from dfwopt.core.stage import StageOutcome
    from dfwopt.pipeline import Result
    from dfwopt.core.errors import VerificationError
    res = _ppmd_record(passing)
    err = None if passing else VerificationError("ppmd", [v.reason for v in res.verdicts])
    r = Result(dfwopt.load_problem("flywheel_1kwh"), {"ppmd": StageOutcome("ppmd", res)},
               "ok" if passing else "verification_failed", err, 1.0, tmp_path, quick=True)
    r.write()
    md, html = (tmp_path / "report.md").read_text(), (tmp_path / "report.html").read_text()
    order = [md.index(s) for s in ("Status: ", "## Summary", "### ppmd: ", "## PPMD",
                                   "## Appendix", "### Verification of every candidate")]
    assert order == sorted(order)
    assert ("### ppmd: PASS" in md) == passing and ("### ppmd: FAIL" in md) == (not passing)
    summary = md[md.index("## Summary"):md.index("## PPMD")]
    # how sure: the accepted design's tightest check (0.01 of 0.1: 90 % inside; the off-bottom
    # fraction held at its zero limit is not measured); a failed stage: the nearest miss
    assert ("How sure: its tightest of 3 checks is stick_slip_severity" in summary) == passing
    assert ("90 % inside its limit" in summary) == passing
    assert ("Nearest miss: " in summary) == (not passing)
    if not passing:     # the candidate of fewest failing checks, then the smallest miss
        assert "fails 3 of 3 checks" in summary and "26.2 times its limit" in summary
    assert ("### Checks of the accepted design" in md) == passing
    assert md.index("#### ppmd / ") > md.index("## Appendix")
    _links_resolve(md, html)
    assert "<a href=\"#stage-ppmd\">ppmd</a>" in html


def test_a_stages_summary_lines_replace_and_extend_the_generic_ones(monkeypatch):
    import types
    from dfwopt.core.stage import StageEntry, StageOutcome
    from dfwopt.report import SUMMARY_LABELS, stage_summary
    res = _ppmd_record(False)
    entry = StageEntry("ppmd", "toy_summary_pkg", lambda p: True)
    generic = stage_summary("ppmd", StageOutcome("ppmd", res), entry)  # no such package
    assert [lab for lab, _ in generic.lines] == ["design", "verdict", "nearest miss"]
    pkg, mod = types.ModuleType("toy_summary_pkg"), types.ModuleType("toy_summary_pkg.render")
    mod.summary_lines = lambda outcome: [("what to change", "lighter by 10 %"),
                                         ("nearest miss", "the hook's own"),
                                         ("how sure rests on", "the lumped model"), ("x", "")]
    monkeypatch.setitem(sys.modules, "toy_summary_pkg", pkg)
    monkeypatch.setitem(sys.modules, "toy_summary_pkg.render", mod)
    s = stage_summary("ppmd", StageOutcome("ppmd", res), entry)
    assert [lab for lab, _ in s.lines] == ["design", "verdict", "nearest miss", "what to change",
                                           "how sure rests on"]       # generic order, then the rest
    assert s.line("nearest miss") == "the hook's own" and s.line("x") is None
    assert s.line("design") == generic.line("design") and not s.passed
    assert SUMMARY_LABELS[-1] == "what to change"


def test_check_margins():
    from dfwopt.core.verdict import Check
    from dfwopt.report import check_margin
    assert check_margin(Check("a", 0.6, 1.0, "m")) == (pytest.approx(0.4), "40 % inside its limit")
    assert check_margin(Check("a", 1.5, 1.0, "", sense=">=")) == (pytest.approx(0.5),
                                                                 "50 % inside its limit")
    assert check_margin(Check("a", 0.9, 1.0, "", sense=">="))[1] == "10 % past its limit"
    assert check_margin(Check("a", 3.0, 1.0, ""))[1] == "3 times its limit"
    assert check_margin(Check("a", 0.0, 0.0, "")) == (0.0, "exactly at its limit")
    assert check_margin(Check("a", 0.2, 0.0, "s"))[1] == "0.2 s past its limit"
    assert check_margin(Check("a", float("inf"), 1.0, ""))[0] == -math.inf
