"""Study reports: every shipped study runs in quick mode and writes CSV + PNG + report.md with a
JSON-able summary; every study is in parts (compute / figures / render) with short functions,
constrained-layout figures and progress on stderr; real-number checks of the
chebyshev_vs_simulation, universal_ppmd and stability_chart studies (closed forms, the
linearised state-dependent delay, the seed's Tables 6.1-6.4 pattern, the seed's stability
statements judged by the linear model)."""
import csv
import json
import math

import numpy as np
import pytest

from dfwopt.models.lumped.linear import onset_speed_rpm
from dfwopt.models.lumped.params import BHA, PPMD
from dfwopt.models.bits import PDCBit, RollerConeBit
from dfwopt.core.units import rpm_to_rad_s
from dfwopt.sim.lumped import simulate
from dfwopt.studies import definitions, load, run_study
from dfwopt.analysis.onset import (linear_onset_rpm, pdc_abscissa, roller_cone_abscissa,
                                   roller_cone_forced_velocity, simulated_onset_rpm)
from dfwopt.core.seed import TABLE_6_1, TABLE_6_3, TABLE_6_4

BHA0 = BHA()
PDC = PDCBit()
RC = RollerConeBit()
UNIVERSAL = PPMD.from_ratios(BHA0.mass, 0.15, 30.0, 0.3)

# Quick runs measured at about 2-8 s each on the shared 2-core box (load ~4); the rest (10-50 s)
# are slow. A study not listed here (added later) is treated as slow until measured.
FAST_STUDIES = {"sizing", "stability_chart", "amb_gain_region", "eigenvalue_plot",
                "chebyshev_vs_simulation", "universal_ppmd"}


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="session")
def quick_run(tmp_path_factory):
    """Run a study once per session in quick mode: name -> (out_dir, summary)."""
    cache = {}

    def get(name):
        if name not in cache:
            out = tmp_path_factory.mktemp(name)
            cache[name] = (out, run_study(load(name), out, quick=True))
        return cache[name]
    return get


# ---------------------------------------------------------------- every shipped study
@pytest.mark.parametrize("name", [
    pytest.param(n, marks=() if n in FAST_STUDIES else pytest.mark.slow)
    for n in sorted(definitions())])
def test_every_study_writes_csv_png_report_and_json_summary(name, quick_run):
    out, summary = quick_run(name)
    files = {p.suffix for p in out.iterdir() if p.stat().st_size > 0}
    assert {".csv", ".png"} <= files, f"{name} wrote {sorted(p.name for p in out.iterdir())}"
    report = (out / "report.md").read_text()
    assert report.startswith("# ") and len(report) > 200
    assert isinstance(summary, dict) and summary
    assert json.loads(json.dumps(summary)).keys() == summary.keys()


# ---------------------------------------------------------------- chebyshev_vs_simulation
def test_linear_onset_without_ppmd_is_the_closed_form_and_passes_the_chebyshev_check():
    k = np.linspace(20e6, 200e6, 7)
    lin = linear_onset_rpm(k)
    closed = 60.0 / (8 * math.pi) * np.sqrt(2.0 * k / BHA0.mass)
    np.testing.assert_allclose(lin.onset_rpm, closed, rtol=1e-10)
    # the Chebyshev abscissa changes sign at the onset (1e-3 on either side)
    assert np.all(lin.abscissa_below_per_s > 0) and np.all(lin.abscissa_above_per_s < 0)


def test_linear_onset_with_ppmd_and_with_the_state_dependent_delay():
    k = np.array([40e6, 80e6, 160e6])
    bare = linear_onset_rpm(k).onset_rpm
    with_ppmd = linear_onset_rpm(k, mass_ratio=0.15)
    # the universal PPMD lowers the onset (80 MN/m: 102.4 -> 93.9 rpm)
    assert np.all(with_ppmd.onset_rpm < bare)
    assert with_ppmd.onset_rpm[1] == pytest.approx(93.88, abs=0.05)
    assert np.all(with_ppmd.abscissa_below_per_s > 0) and np.all(with_ppmd.abscissa_above_per_s < 0)
    # the linearised state-dependent delay lowers it further, by a share falling like 1/k_c
    sd = linear_onset_rpm(k, state_delay=True)
    share = (bare - sd.onset_rpm) / bare
    assert np.all(share > 0) and np.all(share < 0.02)
    np.testing.assert_allclose(share * k, share[0] * k[0], rtol=0.15)
    assert np.all(sd.abscissa_below_per_s > 0) and np.all(sd.abscissa_above_per_s < 0)


def test_simulated_onset_within_10_percent_of_closed_form_and_on_the_state_delay_model():
    k = np.array([80e6, 120e6, 160e6])
    closed = onset_speed_rpm(k, BHA0.mass, 8)
    sim = simulated_onset_rpm(BHA0, PDC, k, 0.8 * closed, 1.2 * closed, tol_rpm=0.5)
    assert sim.bracket_ok.all()
    np.testing.assert_allclose(sim.onset_rpm, closed, rtol=0.10)
    # below the constant-delay onset (the seed: "the lumped model under-predicts"), and on the
    # onset of the model with the linearised state-dependent delay to the bracket width
    assert np.all(sim.onset_rpm < closed)
    sd = linear_onset_rpm(k, state_delay=True).onset_rpm
    assert np.all(np.abs(sim.onset_rpm - sd) <= 0.5 * (sim.hi_rpm - sim.lo_rpm) + 0.05)
    # one batched simulate call per round (plus the end-point check), all stiffnesses at once
    assert sim.runs == 3 * (2 + 7 * sim.rounds)


def test_simulated_onset_flags_a_bracket_that_is_not_unstable_below_stable_above():
    k = np.array([80e6])
    on = onset_speed_rpm(k, BHA0.mass, 8)
    sim = simulated_onset_rpm(BHA0, PDC, k, 1.1 * on, 1.3 * on, t_end=10.0)
    assert not sim.bracket_ok[0] and np.isnan(sim.onset_rpm[0]) and sim.rounds == 0


def test_onset_functions_and_studies_reject_bad_input(tmp_path):
    from dfwopt.studies import chebyshev_vs_simulation, universal_ppmd
    with pytest.raises(ValueError, match="k_c"):
        linear_onset_rpm([-1.0])
    with pytest.raises(ValueError, match="mass_ratio"):
        linear_onset_rpm([80e6], mass_ratio=-0.1)
    with pytest.raises(ValueError, match="lo_rpm"):
        simulated_onset_rpm(BHA0, PDC, [80e6], 120.0, 100.0)
    for study in (chebyshev_vs_simulation, universal_ppmd):
        with pytest.raises(ValueError, match="params.no_such_key: unknown key"):
            study.run(tmp_path, {"no_such_key": 1})
    with pytest.raises(ValueError, match="bracket"):
        chebyshev_vs_simulation.run(tmp_path, {"bracket": [1.1, 1.4]})
    with pytest.raises(ValueError, match="window_s"):
        universal_ppmd.run(tmp_path, {"t_end_s": 10.0, "window_s": 40.0})
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("name", ["chebyshev_vs_simulation", "universal_ppmd"])
def test_summaries_are_strict_json(name, quick_run):
    json.dumps(quick_run(name)[1], allow_nan=False)


def test_chebyshev_vs_simulation_csv_columns_and_numbers(quick_run):
    out, summary = quick_run("chebyshev_vs_simulation")
    rows = _rows(out / "onset.csv")
    assert list(rows[0])[:5] == ["formation_stiffness_n_per_m", "ppmd_mass_ratio",
                                 "onset_linear_rpm", "onset_simulation_rpm", "deviation_pct"]
    k = np.array([float(r["formation_stiffness_n_per_m"]) for r in rows])
    ratio = np.array([float(r["ppmd_mass_ratio"]) for r in rows])
    lin = np.array([float(r["onset_linear_rpm"]) for r in rows])
    sim = np.array([float(r["onset_simulation_rpm"]) for r in rows])
    dev = np.array([float(r["deviation_pct"]) for r in rows])
    assert len(set(k)) >= 5 and set(ratio) == {0.0, 0.15}
    bare = ratio == 0
    np.testing.assert_allclose(lin[bare], onset_speed_rpm(k[bare], BHA0.mass, 8), atol=1e-3)
    np.testing.assert_allclose(dev, 100 * (sim - lin) / lin, atol=2e-3)
    mid = (k >= 80e6) & (k <= 160e6)
    assert np.all(np.abs(dev[mid]) < 10.0) and np.all(dev < 0.2)
    assert summary["chebyshev_check_passed"] and summary["brackets_valid"]


# ---------------------------------------------------------------- universal_ppmd
def test_seed_tables_are_transcribed():
    assert TABLE_6_1[80e6][100] == 0.5 and TABLE_6_1[160e6][120] == 88
    assert TABLE_6_3[120e6][60] == 62 and TABLE_6_3[160e6][140] == 70
    assert TABLE_6_4[80e6][60] == {0.15: 76.92, 0.2: 81.54, 0.25: 84.62}
    assert TABLE_6_4[160e6][140] == {0.15: 92.86, 0.2: 94.29, 0.25: 95.71}
    for t in (TABLE_6_1, TABLE_6_3, TABLE_6_4):
        assert set(t) == {80e6, 120e6, 160e6}
        assert all(set(v) == set(range(60, 141, 10)) for v in t.values())


def test_pdc_abscissa_changes_sign_at_the_closed_form_onset():
    k = np.array([80e6, 120e6, 160e6])
    on = onset_speed_rpm(k, BHA0.mass, 8)
    below = pdc_abscissa(BHA0.mass, k, 0.99 * on, 0.0, 0.0)
    above = pdc_abscissa(BHA0.mass, k, 1.01 * on, 0.0, 0.0)
    assert np.all(below > 0) and np.all(above < 0)
    # unsprung mass m (1 + r) moves the onset to rpm* / sqrt(1 + r)
    a = pdc_abscissa(BHA0.mass, k, 1.01 * on / math.sqrt(1.5), 0.0, 0.5)
    assert np.all(a < 0)


def test_roller_cone_forced_response_closed_form():
    k = np.array([80e6, 160e6])
    rpm = np.array([60.0, 140.0])
    w = rpm_to_rad_s(rpm)
    bare = roller_cone_forced_velocity(BHA0.mass, RC, k, rpm, 0.0, 0.0)
    np.testing.assert_allclose(bare, w * k * 1e-3 / np.abs(k - BHA0.mass * w**2), rtol=1e-12)
    tiny = roller_cone_forced_velocity(BHA0.mass, RC, k, rpm, 1e-9, 0.0)
    np.testing.assert_allclose(tiny, bare, rtol=1e-6)
    # no axial damping without a PPMD: marginal; the PPMD makes the undelayed system decay
    assert np.all(roller_cone_abscissa(BHA0.mass, k, 0.0, 0.0) == pytest.approx(0.0, abs=1e-9))
    assert np.all(roller_cone_abscissa(BHA0.mass, k, 0.15, 0.0) < -1.0)


def test_universal_ppmd_reduces_pdc_bounce_at_60_to_130_rpm():
    """Tables 6.1/6.2 pattern with the study's window (40 s of 60 s): wherever the bare BHA
    bounces (> 1 mm/s) at 60-130 rpm, the 0.15 PPMD lowers the amplitude; at 60-80 rpm by
    10-45 % (seed: 20-34 %)."""
    speeds = np.arange(60.0, 131.0, 10.0)
    kk, ss = np.meshgrid([80e6, 120e6, 160e6], speeds, indexing="ij")
    n = kk.size
    r = simulate(BHA0, PDC, rpm_to_rad_s(np.tile(ss.ravel(), 2)),
                 formation_stiffness=np.tile(kk.ravel(), 2),
                 ppmd=[None] * n + [UNIVERSAL] * n, t_end=60.0, window_s=40.0, record=False)
    a = r.metrics.axial_velocity_amplitude_mm_per_s
    bare, damped = a[:n].reshape(kk.shape), a[n:].reshape(kk.shape)
    bounce = bare > 1.0
    assert bounce.sum() >= 17
    assert np.all(damped[bounce] < bare[bounce])
    red = 100 * (1 - damped[:, :3] / bare[:, :3])
    assert np.all((red > 10) & (red < 45))
    # and the bounce follows the linear abscissa point by point
    ab = pdc_abscissa(BHA0.mass, kk.ravel(), ss.ravel(), 0.0, 0.0).reshape(kk.shape)
    assert np.array_equal(ab > 0, bounce)


def test_roller_cone_ppmd_leaves_the_forced_response_and_a_start_from_rest_explains_table_6_3():
    k = np.array([80e6, 120e6, 160e6])
    rpm = np.full(3, 80.0)
    forced = 1e3 * roller_cone_forced_velocity(BHA0.mass, RC, k, rpm, 0.15, 0.0)
    r = simulate(BHA0, RC, rpm_to_rad_s(np.tile(rpm, 2)), formation_stiffness=np.tile(k, 2),
                 ppmd=[UNIVERSAL] * 3 + [None] * 3, initial=["steady"] * 3 + ["startup"] * 3,
                 t_end=20.0, record=False)
    a = r.metrics.axial_velocity_amplitude_mm_per_s
    np.testing.assert_allclose(a[:3], forced, rtol=0.05)
    # bare, from rest with W_0 applied: free vibration W_0/sqrt(k_c m) on top of the forced part
    free = 1e3 * BHA0.static_load / np.sqrt(k * BHA0.mass)
    bare_forced = 1e3 * roller_cone_forced_velocity(BHA0.mass, RC, k, rpm, 0.0, 0.0)
    np.testing.assert_allclose(a[3:], free + bare_forced, rtol=0.10)
    # the seed's Table 6.3 at 80 rpm (68, 66, 58 mm/s) has that size and falls with k_c
    seed = np.array([TABLE_6_3[kc][80] for kc in k])
    assert np.all(np.diff(a[3:]) < 0) and np.all(np.diff(seed) < 0)
    assert np.all((a[3:] > 0.5 * seed) & (a[3:] < seed))


def test_universal_ppmd_study_tables(quick_run):
    out, summary = quick_run("universal_ppmd")
    rows = _rows(out / "tables.csv")
    assert {r["bit"] for r in rows} == {"pdc", "roller_cone"}
    rc = [r for r in rows if r["bit"] == "roller_cone" and r["ppmd_mass_ratio"] != "0"]
    # every roller-cone point: the PPMD reduces the amplitude, to the linear forced response
    assert all(float(r["reduction_pct"]) > 30 for r in rc)
    assert all(float(r["amplitude_mm_per_s"]) == pytest.approx(
        float(r["linear_forced_amplitude_mm_per_s"]), rel=0.05) for r in rc)
    seeded = [r for r in rows if r["bit"] == "roller_cone" and r["seed_reduction_pct"]]
    assert len(seeded) == 3 * 9 * 3
    sweeps = _rows(out / "sweeps.csv")
    assert {r["sweep"] for r in sweeps} >= {"mass_sweep_sprung", "mass_sweep_unsprung",
                                            "stiffness_sweep_bare", "stiffness_sweep_sprung",
                                            "stiffness_sweep_unsprung"}
    assert summary["pdc_table_points"] == 27


# ---------------------------------------------------------------- parameters
def _module(name):
    import importlib
    return importlib.import_module(f"dfwopt.studies.{load(name).module}")


@pytest.mark.parametrize("name", sorted(definitions()))
def test_every_study_rejects_an_unknown_parameter_with_a_did_you_mean(name, tmp_path):
    from dfwopt.core.errors import ProblemError
    mod = _module(name)
    key = sorted(mod.DEFAULTS)[0]
    with pytest.raises(ProblemError, match=rf"params\.{key}x: unknown key \(did you mean "
                                           rf"'{key}'\?\)") as exc:
        mod.run(tmp_path, {key + "x": 1}, quick=True)
    assert exc.value.exit_code == 2
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("name", sorted(definitions()))
def test_shipped_study_files_use_only_known_parameters(name):
    from dfwopt.studies import check_study
    d = load(name)
    mod = check_study(d)
    assert set(d.params) <= set(mod.DEFAULTS) and set(d.quick) <= set(mod.DEFAULTS)
    assert set(getattr(mod, "QUICK", {})) <= set(mod.DEFAULTS)


def test_unknown_key_in_a_study_file_exits_2_and_writes_nothing(run_cli, tmp_path):
    f = tmp_path / "mine.toml"
    f.write_text('[study]\nmodule = "eigenvalue_plot"\n[params]\nspeed_rmp = 90.0\n')
    out = tmp_path / "out"
    r = run_cli("study", f, "--out", out)
    assert r.returncode == 2, r.stderr
    assert "params.speed_rmp: unknown key (did you mean 'speed_rpm'?)" in r.stderr
    assert "Traceback" not in r.stderr and not out.exists()
    f.write_text('[study]\nmodule = "eigenvalue_plot"\n[quik]\nn_roots = 4\n')
    r = run_cli("study", f, "--out", out)
    assert r.returncode == 2 and "quik: unknown key (did you mean 'quick'?)" in r.stderr


def test_quick_never_overwrites_a_value_the_user_set():
    from dfwopt.studies import StudyDef, study_params
    defaults, quick = {"a": 1, "b": [1, 2, 3], "c": 0.5}, {"a": 10, "b": [1, 3]}
    assert study_params({}, defaults, quick) == defaults
    assert study_params({}, defaults, quick, quick=True) == {"a": 10, "b": [1, 3], "c": 0.5}
    assert study_params({"b": [7]}, defaults, quick, quick=True) == {"a": 10, "b": [7], "c": 0.5}
    # a study file's [quick] is laid over its [params]; without it --quick keeps [params]
    d = StudyDef("s", None, "m", "t", params={"a": 2, "b": [5]}, quick={"a": 3})
    assert d.run_params() == {"a": 2, "b": [5]} and d.run_params(True) == {"a": 3, "b": [5]}
    assert StudyDef("s", None, "m", "t", params={"a": 2}).run_params(True) == {"a": 2}


@pytest.mark.parametrize("name", sorted(definitions()))
def test_every_quick_rule_is_data_a_user_value_overrides(name):
    """A module's QUICK values, and the file's [quick], never beat a value given in params."""
    from dfwopt.studies import study_params
    mod = _module(name)
    q = getattr(mod, "QUICK", {})
    sentinel = {k: ("user", k) for k in q}
    assert study_params(sentinel, mod.DEFAULTS, q, quick=True) == {**mod.DEFAULTS, **sentinel}


@pytest.mark.parametrize("name, params, expect", [
    ("eigenvalue_plot", {"mass_ratio_step": 0.02}, "searched in steps of 0.02"),
    ("stability_chart", {"speed_rpm": [40.0, 200.0, 11], "check_points": 20}, "x 11 speeds"),
    ("amb_gain_region", {"radial_gp": [0.2, 3.0, 5], "radial_gd": [0.0002, 0.008, 4]},
     "G_p 0.2..3 (5), G_d 0.0002..0.008 s (4)"),
])
def test_quick_runs_with_the_users_values(name, params, expect, tmp_path):
    _module(name).run(tmp_path, params, quick=True)
    assert expect in (tmp_path / "report.md").read_text()


@pytest.mark.parametrize("name", sorted(definitions()))
def test_studies_write_their_files_only_through_the_atomic_writers(name):
    """No study module writes a file itself (open, write_text, savefig): report.md, CSVs and
    figures go through dfwopt.core.recording (atomic_write, save_figure)."""
    import ast
    import inspect
    tree = ast.parse(inspect.getsource(_module(name)))
    bad = [f"line {n.lineno}: {ast.unparse(n.func)}" for n in ast.walk(tree)
           if isinstance(n, ast.Call) and (
               (isinstance(n.func, ast.Name) and n.func.id == "open")
               or (isinstance(n.func, ast.Attribute)
                   and n.func.attr in ("write_text", "write_bytes", "savefig")))]
    assert not bad, bad


# ---------------------------------------------------------------- every study: parts, figures, progress
OWN_STUDIES = sorted(n for n in definitions() if not n.startswith("fem_"))


def _source_tree(name):
    import ast
    import inspect
    return ast.parse(inspect.getsource(_module(name)))


@pytest.mark.parametrize("name", OWN_STUDIES)
def test_every_study_is_in_parts_with_short_functions(name):
    """compute (numbers), figures, render (text from the data) and run; no function of the
    module longer than 100 lines."""
    import ast
    import inspect
    mod = _module(name)
    for part in ("compute", "figures", "render", "run"):
        assert callable(getattr(mod, part, None)), f"{name} has no {part}()"
    assert list(inspect.signature(mod.render).parameters)[:2] == ["d", "doc"]
    long = [(n.name, n.end_lineno - n.lineno + 1) for n in ast.walk(_source_tree(name))
            if isinstance(n, ast.FunctionDef) and n.end_lineno - n.lineno + 1 > 100]
    assert not long, long


@pytest.mark.parametrize("name", OWN_STUDIES)
def test_study_figures_use_the_constrained_layout(name):
    """Every figure a study draws itself (subplots/figure) asks for the constrained layout."""
    import ast
    calls = [n for n in ast.walk(_source_tree(name)) if isinstance(n, ast.Call)
             and isinstance(n.func, ast.Name) and n.func.id in ("subplots", "figure")]
    bad = [n.lineno for n in calls
           if not any(k.arg == "layout" and isinstance(k.value, ast.Constant)
                      and k.value.value == "constrained" for k in n.keywords)]
    assert not bad, f"{name}: figures without layout='constrained' at lines {bad}"


def test_progress_goes_to_stderr_and_stdout_stays_clean(tmp_path, capsys):
    from dfwopt.studies import stability_chart
    stability_chart.run(tmp_path, {"speed_rpm": [40.0, 200.0, 11],
                                   "formation_stiffness_n_per_m": [20e6, 200e6, 6],
                                   "check_points": 10})
    out, err = capsys.readouterr()
    assert out == "" and "stability chart" in err and "mass ratio" in err


def test_verdict_first_failure_names_the_first_failing_check():
    from dfwopt.core.verdict import Check, Verdict
    ok = Check("axial_velocity_amplitude @ 105 rpm", 5e-4, 1e-3, "m_per_s", scenario="steady")
    bad = Check("axial_velocity_amplitude @ 105 rpm", 0.0292, 1e-3, "m_per_s",
                scenario="startup")
    assert Verdict("ppmd", "a", (ok,)).first_failure == ""
    assert Verdict("ppmd", "a", (ok, bad, bad)).first_failure == \
        "axial_velocity_amplitude [startup] = 0.0292 (limit 0.001)"
    assert Verdict("ppmd", "a", (ok,), diverged=True, note="nan").first_failure == \
        "simulation diverged: nan"


def test_stability_chart_judges_each_seed_statement_by_the_linear_model(quick_run):
    """Each of the seed's four statements is set beside the chart's verdict, and the verdict is
    the sign of the axial delay model's abscissa at that point (computed here independently);
    the explanation names the onset speed where the model disagrees."""
    from dfwopt.core.seed import STABILITY_CLAIMS
    from dfwopt.models.lumped import linear
    out, _ = quick_run("stability_chart")
    report = (out / "report.md").read_text()
    agree = 0
    for c in STABILITY_CLAIMS:
        ppmd = None if c.ppmd_mass_ratio == 0 else PPMD.from_ratios(BHA0.mass, c.ppmd_mass_ratio,
                                                                    30.0, 0.3)
        a = float(np.atleast_1d(linear.abscissa(
            BHA0, PDC, rpm_to_rad_s(np.array([c.speed_rpm])),
            k_c=np.array([c.formation_stiffness_n_per_m]), ppmd=ppmd))[0])
        agree += (a < 0) == c.stable
        assert f"{c.source} ({c.claim}): the seed's axial delay model" in report
        assert f"(abscissa {a:+.3f} 1/s)" in report
    assert f"The model agrees with {agree} of {len(STABILITY_CLAIMS)} statements." in report
    # Fig 5.1: without added mass the bare BHA is stable only above the closed-form onset
    on = float(onset_speed_rpm(134.4e6, BHA0.mass, 8))
    assert f"The model is stable above {on:.2f} rpm" in report


def test_stability_chart_explanation_follows_the_numbers():
    """The same claim reads 'as the seed says' when the model agrees and names the onset and
    the least stabilising ratio when it does not."""
    from dfwopt.core.seed import StabilityClaim
    from dfwopt.studies.stability_chart import ClaimCheck, _explain
    d = type("D", (), {"damping_ratio": 0.3, "natural_frequency_rad_per_s": 30.0})()
    claim = StabilityClaim(67.2e6, 0.15, 80.0, True, "a 15 % PPMD stabilises it", "Fig 5.10")
    yes = _explain(d, ClaimCheck(claim, True, 75.0, -0.2, -0.3, math.nan))
    no = _explain(d, ClaimCheck(claim, False, 83.0, 0.45, 0.38, 0.19))
    assert yes.endswith("as the seed says.") and "stable above" not in yes
    assert "is unstable at 80 rpm (abscissa +0.450 1/s)" in no
    assert "stable above 83.00 rpm" in no and "3.00 rpm above the seed's 80 rpm" in no
    assert "a mass ratio of at least 0.19 stabilises 80 rpm" in no


def test_eigenvalue_plot_speaks_of_the_seed_only_at_its_point(tmp_path):
    from dfwopt.studies import eigenvalue_plot
    s = eigenvalue_plot.run(tmp_path, {"speed_rpm": 120.0, "mass_ratio_step": 0.1})
    report = (tmp_path / "report.md").read_text()
    assert "The seed's claim" not in report and "Fig 5.9" not in report
    assert f"abscissa is {s['abscissa_ppmd_per_s']:+.4f} 1/s" in report


# ---------------------------------------------------------------- fem_onset, fem_ppmd_response
@pytest.mark.slow
def test_fem_onset_quick_csv_and_chebyshev_matches_simulation(quick_run):
    """fem_onset --quick: onset.csv has the issue's columns, every model x method x (k_c, W_0);
    on both FEM models the Chebyshev (linear) onset is within 3 % of the simulated one.

    One FEM-drillstring point may stay unresolved in quick mode (nan): at 200 MN/m and 100 kN
    its rightmost root is within 0.01 1/s of the axis over the whole bracket (a lightly damped
    drill-pipe mode), which a 15 s run cannot classify; the report says how many resolved."""
    out, summary = quick_run("fem_onset")
    json.dumps(summary, allow_nan=False)
    rows = _rows(out / "onset.csv")
    assert list(rows[0]) == ["formation_stiffness_n_per_m", "static_load_n", "model", "method",
                             "onset_speed_rpm"]
    n_k = len(summary["formation_stiffness_n_per_m"]) * len(summary["static_loads_n"])
    for m in ("lumped", "fem_bha", "fem_drillstring"):
        for meth in ("simulation", "chebyshev"):
            v = [float(r["onset_speed_rpm"]) for r in rows
                 if r["model"] == m and r["method"] == meth]
            fin = [x for x in v if np.isfinite(x)]
            assert len(v) == n_k and all(40 < x < 400 for x in fin), (m, meth, v)
            unresolved = 1 if (m, meth) == ("fem_drillstring", "simulation") else 0
            assert len(fin) >= n_k - unresolved, (m, meth, v)
        sim = np.array(summary["onset_simulation_rpm"][m], float)
        lin = np.array(summary["onset_chebyshev_rpm"][m], float)
        ok = np.isfinite(sim)
        assert np.all(np.abs(sim[ok] - lin[ok]) / lin[ok] < 0.03), (m, sim, lin)
    assert summary["chebyshev_checks_passed"] == summary["chebyshev_checks"] > 0
    assert "Seed: the percentage deviation" in (out / "report.md").read_text()


def test_fem_ppmd_response_quick(quick_run):
    """fem_ppmd_response --quick: histories of the five channels for both bits, the three models
    with and without the PPMD, in the documented columns.

    PDC: under the one FEM damping policy (the drillstring carries the lumped C_T as torsional
    mud) both FEM models are linearly stable at 105 rpm, 100 MN/m with and without the PPMD,
    which lowers their onsets, and their simulations stay quiet; the lumped model bounces.
    Roller cone (from rest): the undamped lumped collar keeps the free vibration W_0/sqrt(k_c m)
    beside the linear forced response, and the PPMD damps it down to that forced response (so
    the reduction is significant); the damped FEM models are left with a forced response that
    the PPMD, tuned above the once-per-revolution forcing, does not reduce. reductions.csv,
    the summary and the report carry the reductions of metrics.csv's amplitudes."""
    out, summary = quick_run("fem_ppmd_response")
    json.dumps(summary, allow_nan=False)
    models = ("lumped", "fem_bha", "fem_drillstring")
    rows = _rows(out / "histories.csv")
    assert list(rows[0]) == ["bit", "t_s", "model", "ppmd", "penetration_m",
                             "axial_velocity_m_per_s", "rotary_velocity_rad_per_s", "wob_n",
                             "tob_n_m"]
    assert {(r["bit"], r["model"], r["ppmd"]) for r in rows} == {
        (b, m, p) for b in ("pdc", "roller_cone") for m in models for p in ("yes", "no")}
    assert {p.name for p in out.glob("*.png")} == {"response.png", "response_roller_cone.png"}
    met = _rows(out / "metrics.csv")
    assert list(met[0]) == ["bit", "model", "ppmd", "axial_velocity_amplitude_mm_per_s",
                            "stick_slip_severity", "off_bottom_fraction", "peak_wob_n",
                            "peak_tob_n_m", "diverged", "rotary_velocity_amplitude_rad_per_s",
                            "wob_amplitude_n", "tob_amplitude_n_m",
                            "axial_velocity_amplitude_previous_window_mm_per_s"]
    assert len(met) == 12 and not any(r["diverged"] == "True" for r in met)
    # PDC (as before the roller cone was added)
    pdc = summary["pdc"]
    amp, onset = pdc["axial_velocity_amplitude_mm_per_s"], pdc["linear_onset_rpm"]
    for m in ("fem_bha", "fem_drillstring"):
        assert onset[f"{m}_ppmd"] < onset[f"{m}_none"] < 105.0
        assert amp[f"{m}_none"] < 1.0 and amp[f"{m}_ppmd"] < 1.0          # kick: 1 mm/s
    assert amp["lumped_none"] > 5.0
    # the reductions are those of metrics.csv's amplitudes, everywhere they are printed
    by = {(r["bit"], r["model"], r["ppmd"]): r for r in met}
    col = {"axial_velocity": ("axial_velocity_amplitude_mm_per_s", 1.0),
           "rotary_velocity": ("rotary_velocity_amplitude_rad_per_s", 1.0),
           "wob": ("wob_amplitude_n", 1e-3), "tob": ("tob_amplitude_n_m", 1e-3)}
    red = _rows(out / "reductions.csv")
    assert len(red) == 2 * 3 * 4
    report = (out / "report.md").read_text()
    for r in red:
        c, scale = col[r["channel"]]
        a = float(by[(r["bit"], r["model"], "no")][c])
        b = float(by[(r["bit"], r["model"], "yes")][c])
        assert float(r["without"]) == pytest.approx(a * scale, rel=1e-4, abs=1e-9)
        assert float(r["with"]) == pytest.approx(b * scale, rel=1e-4, abs=1e-9)
        pct = 100.0 * (1.0 - b / a)
        assert float(r["reduction_pct"]) == pytest.approx(pct, abs=0.02)
        s = summary[r["bit"]]["reduction_pct"][r["model"]][r["channel"]]
        assert s == pytest.approx(pct, abs=0.02)
        assert (r["significant"] == "True") == (s >= 50.0)
        if r["bit"] == "roller_cone":
            assert f"| {r['model']} | " in report and f"| {s:.1f} |" in report
    # roller cone: the lumped free vibration and its removal; the FEM models' forced response
    rc = summary["roller_cone"]
    assert rc["initial"] == "startup"
    f0, f1 = rc["lumped_forced_mm_per_s"]["none"], rc["lumped_forced_mm_per_s"]["ppmd"]
    assert f0 == pytest.approx(
        1e3 * RC.surface_amplitude * rpm_to_rad_s(105.0) * 100e6
        / abs(100e6 - BHA0.mass * rpm_to_rad_s(105.0) ** 2), rel=1e-9)   # undamped closed form
    a_rc = rc["axial_velocity_amplitude_mm_per_s"]
    free = 1e3 * 100e3 / math.sqrt(100e6 * BHA0.mass)                  # W_0 / sqrt(k_c m)
    assert a_rc["lumped_none"] > f0 + 0.5 * free
    assert a_rc["lumped_ppmd"] == pytest.approx(f1, rel=0.05)
    assert rc["other_start_lumped_amplitude_mm_per_s"]["none"] < a_rc["lumped_none"]
    r_rc = rc["reduction_pct"]
    assert r_rc["lumped"]["axial_velocity"] > 50.0 and rc["significant"]["lumped"]["wob"]
    for m in ("fem_bha", "fem_drillstring"):
        assert abs(r_rc[m]["axial_velocity"]) < 20.0 and not rc["claim_holds"][m]
    assert ("After the PPMD is added, the all three models indicate a significant reduction"
            in report)
    assert "at least 50 % of a channel's amplitude" in report
