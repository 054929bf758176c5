"""The CLI contract of docs/guide/cli.md: exit codes, --json on stdout alone, no tracebacks."""
import json

import pytest


def test_solve_seed_problem_json_and_files(run_cli, tmp_path):
    r = run_cli("solve", "flywheel_1kwh", "--json", "--out", tmp_path / "o")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)                      # stdout is the JSON and nothing else
    f = d["sizing"]["flywheel"]
    assert f["outer_diameter_m"] == pytest.approx(6.9 * 0.0254, abs=0.05 * 0.0254)
    for k in ("outer_diameter_m", "inner_diameter_m", "length_m", "mass_kg", "max_speed_rpm",
              "min_speed_rpm", "energy_j", "polar_inertia_kg_m2", "transverse_inertia_kg_m2",
              "peak_hoop_stress_pa", "fatigue_fos"):
        assert isinstance(f[k], float), k
    assert d["sizing"]["outer_container"]["inner_diameter_m"] == pytest.approx(7.2 * 0.0254)
    assert d["sizing"]["inner_container"]["outer_diameter_m"] == pytest.approx(3.75 * 0.0254)
    assert d["verification"]["all_passed"] is True
    assert d["verification"]["candidates"][0]["passed"] is True
    on_disk = json.loads((tmp_path / "o" / "result.json").read_text())
    assert on_disk["sizing"]["flywheel"] == d["sizing"]["flywheel"]
    assert (tmp_path / "o" / "report.md").read_text().count("Table 5.6") >= 1
    assert (tmp_path / "o" / "report.html").read_text().count("data:image/png;base64,") >= 2
    assert (tmp_path / "o" / "stress_distribution.png").stat().st_size > 1000
    assert not list((tmp_path / "o").glob(".*.tmp"))


def test_default_out_dir(run_cli, tmp_path):
    r = run_cli("solve", "flywheel_1kwh", "--quick", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "dfwopt-out" / "flywheel_1kwh" / "result.json").exists()


@pytest.mark.parametrize("text, key", [
    ("[sizing]\n", "sizing.envelope"),
    ('[sizing.envelope]\nbha_outer_diameter = "9 kg"\n', "sizing.envelope.bha_outer_diameter"),
    ("[sizing\n", "<toml>"),
])
def test_bad_input_exits_2_with_one_line_and_no_traceback(run_cli, tmp_path, text, key):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    r = run_cli("solve", f)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    assert r.stderr.strip().splitlines()[-1].startswith(f"error: {f}: {key}: ")


def test_infeasible_exits_3_naming_constraints(run_cli, tmp_path):
    src = (__import__("dfwopt.problem", fromlist=["x"]).shipped_problems()["flywheel_1kwh"]
           .read_text().replace('energy = "1 kWh"', 'energy = "3 kWh"')
           .replace('max_length = "12 ft"', 'max_length = "6 ft"'))
    f = tmp_path / "big.toml"
    f.write_text(src)
    r = run_cli("solve", f, "--json")
    assert r.returncode == 3
    assert "Traceback" not in r.stderr
    assert "energy violated by" in r.stderr and "length violated by" in r.stderr
    d = json.loads(r.stdout)
    assert d["status"] == "infeasible"
    assert {v["constraint"] for v in d["error"]["violations"]} >= {"energy", "length"}


def test_list_and_show(run_cli):
    r = run_cli("list")
    assert r.returncode == 0 and "flywheel_1kwh" in r.stdout and "flywheel_2kwh" in r.stdout
    r = run_cli("show", "flywheel_1kwh")
    assert r.returncode == 0 and 'energy = "1 kWh"' in r.stdout
    r = run_cli("show", "nope")
    assert r.returncode == 2 and r.stderr.startswith("error: nope: <name>: ")


# ----------------------------------------------------------------------------- fuzzing the CLI
import re  # noqa: E402

from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402

_SIZING_KEYS = {
    "bha_outer_diameter": "in", "mud_bore_diameter": "in", "max_pressure": "kpsi",
    "vessel_allowable_stress": "ksi", "outer_gap": "in", "inner_gap": "in", "max_length": "ft",
    "energy": "kWh", "max_speed": "rpm", "speed_ratio": "", "fos": "", "min_wall": "in",
    "load_power": "W",
}


@pytest.mark.filterwarnings("ignore::dfwopt.core.schema.PlausibilityWarning")
@settings(max_examples=int(__import__("os").environ.get("DFWOPT_FUZZ_EXAMPLES", 15)), deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(st.dictionaries(st.sampled_from(sorted(_SIZING_KEYS)),
                       st.floats(min_value=-5.0, max_value=1e5, allow_nan=False), min_size=1,
                       max_size=4))
def test_any_numeric_problem_exits_with_a_contract_code_and_no_traceback(tmp_path, capsys,
                                                                         values):
    """Valid TOML with arbitrary numbers: exit 0/1/2/3 and a one-line error, never a crash."""
    from dfwopt.cli import main
    from dfwopt.problem import shipped_problems
    text = shipped_problems()["flywheel_1kwh"].read_text()
    text = text[:text.index("[drilling")]          # the sizing stage only: fast examples
    for key, v in values.items():
        unit = _SIZING_KEYS[key]
        text = re.sub(rf"(?m)^{key} = .*$", f'{key} = "{v} {unit}"' if unit else f"{key} = {v}",
                      text, count=1)
    f = tmp_path / "fuzz.toml"
    f.write_text(text)
    rc = main(["solve", str(f), "--out", str(tmp_path / "o"), "--json"])
    err = capsys.readouterr().err
    assert rc in (0, 1, 2, 3)
    assert "Traceback" not in err
    if rc:
        assert err.strip().splitlines()[-1].startswith("error: ")


def test_study_command_writes_its_files_and_rejects_unknown_names(run_cli, tmp_path):
    r = run_cli("study", "sizing", "--quick", "--out", tmp_path / "s")
    assert r.returncode == 0, r.stderr
    for f in ("sizing.csv", "sizing.png", "report.md", "summary.json"):
        assert (tmp_path / "s" / f).stat().st_size > 0
    import json
    assert json.loads((tmp_path / "s" / "summary.json").read_text())["seed_mass_kg"] == \
        pytest.approx(142.09, abs=0.05)
    r = run_cli("study", "stability_chrt")
    assert r.returncode == 2 and "did you mean 'stability_chart'" in r.stderr
    assert "Traceback" not in r.stderr


def test_result_files_are_written_whole_with_ordinary_permissions(tmp_path):
    import os
    from dfwopt.core.recording import atomic_write
    p = atomic_write(tmp_path / "r.json", "{}")
    mask = os.umask(0)
    os.umask(mask)
    assert os.stat(p).st_mode & 0o777 == 0o666 & ~mask
    assert [f.name for f in tmp_path.iterdir()] == ["r.json"]      # no temporary left behind


def test_verification_failure_exits_1_with_every_candidate_recorded(run_cli, tmp_path):
    from dfwopt.problem import shipped_problems
    text = shipped_problems()["flywheel_1kwh"].read_text()
    text = text[:text.index("[drilling")].replace('load_power = "500 W"',
                                                   'load_power = "500 W"\nloss_power = "300 W"')
    f = tmp_path / "lossy.toml"
    f.write_text(text)
    r = run_cli("solve", f, "--json")
    assert r.returncode == 1, r.stderr
    assert "Traceback" not in r.stderr
    assert r.stderr.strip().splitlines()[-1].startswith("error: sizing: no candidate passed")
    d = json.loads(r.stdout)
    assert d["status"] == "verification_failed" and d["exit_code"] == 1
    assert len(d["error"]["reasons"]) == 3          # three re-sized candidates, all short
    assert all("delivered_energy" in x["reason"] for x in d["error"]["reasons"])
    assert all(x["first_failure"]["name"] == "delivered_energy" for x in d["error"]["reasons"])
    assert [c["passed"] for c in d["verification"]["candidates"]] == [False] * 3


# ----------------------------------------------------------------------------- progress, runs
def _sizing_only(tmp_path):
    from dfwopt.problem import shipped_problems
    text = shipped_problems()["flywheel_1kwh"].read_text()
    f = tmp_path / "sizing_only.toml"
    f.write_text(text[:text.index("[drilling")])
    return f


class _Terminal(__import__("io").StringIO):
    def isatty(self):
        return True


@pytest.mark.parametrize("stream, shown", [(_Terminal, True),
                                           (__import__("io").StringIO, False)])
def test_library_solve_shows_progress_when_stderr_is_a_terminal(tmp_path, monkeypatch,
                                                                stream, shown):
    from dfwopt import load_problem, solve
    err = stream()
    monkeypatch.setattr("sys.stderr", err)
    r = solve(load_problem(_sizing_only(tmp_path)), out_dir=tmp_path / "o")
    assert r.exit_code == 0
    assert ("sizing: started" in err.getvalue()) is shown
    if not shown:
        assert err.getvalue() == ""


def test_solve_with_a_storage_prints_its_run_and_keeps_json_stdout_clean(tmp_path, capsys):
    import re
    from dfwopt import search
    from dfwopt.cli import main
    url = search.sqlite_url(tmp_path / "runs.db")
    assert main(["solve", str(_sizing_only(tmp_path)), "--json", "--out", str(tmp_path / "o"),
                 "--storage", url]) == 0
    out, err = capsys.readouterr()
    assert json.loads(out)["status"] == "ok"                   # stdout: the JSON alone
    run_id = re.search(r"^dfwopt: run ([0-9a-f]{8}) in sqlite:///", err, re.M).group(1)
    assert f"dfwopt worker --run {run_id} --storage {url}" in err
    assert main(["studies", "--storage", url]) == 0
    listing = capsys.readouterr().out
    assert listing.splitlines()[0] == f"studies in {url}:"
    (line,) = [ln for ln in listing.splitlines() if ln.strip().startswith(run_id)]
    assert line.split()[1:3] == ["finished", "sizing_only"]


def test_worker_and_studies_arguments_are_checked(tmp_path, capsys):
    from dfwopt import search
    from dfwopt.cli import main
    url = search.sqlite_url(tmp_path / "w.db")
    assert main(["worker", "--storage", url]) == 2                       # neither
    assert main(["worker", "ppmd-robust-0", "--run", "0a1b2c3d", "--storage", url]) == 2  # both
    assert main(["worker", "--run", "0a1b2c3d", "--storage", url]) == 2  # no such run
    err = capsys.readouterr().err
    assert "no such run" in err and "Traceback" not in err
    assert main(["studies", "--storage", url]) == 0
    assert capsys.readouterr().out == f"{url}: no studies\n"


def test_an_implausible_bare_number_is_one_warning_line_on_stderr(run_cli, tmp_path):
    """`bha_outer_diameter = 9` is read as 9 m: `warning: FILE: key: ... "9 in"?`, before the
    error of a later key stops the run (exit 2)."""
    from dfwopt.problem import shipped_problems
    text = shipped_problems()["flywheel_1kwh"].read_text()
    text = text.replace('bha_outer_diameter = "9 in"', "bha_outer_diameter = 9")
    text = text.replace("n_blades = 8", "n_blades = 8.5")
    f = tmp_path / "slip.toml"
    f.write_text(text)
    r = run_cli("solve", f, "--json")
    assert r.returncode == 2 and r.stdout == "" and "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert lines[0] == (f'warning: {f}: sizing.envelope.bha_outer_diameter: 9 is read as 9 m (a '
                        'bare number is SI), far outside the usual 0.02-1 m; "9 in"?')
    assert lines[-1].startswith(f"error: {f}: drilling.pdc.n_blades: ")
