"""Problem files: units, validation, clear errors (exit 2), and a fuzzing test."""
import copy
import tomllib

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from dfwopt.core.errors import ProblemError
from dfwopt.problem import load_problem, parse_problem, shipped_problems

BASE = tomllib.loads(shipped_problems()["flywheel_1kwh"].read_text())


def _with(change_path, value, base=BASE):
    d = copy.deepcopy(base)
    node = d
    keys = change_path.split(".")
    for k in keys[:-1]:
        node = node[k]
    if value is _DELETE:
        del node[keys[-1]]
    else:
        node[keys[-1]] = value
    return d


_DELETE = object()


def test_shipped_problems_load_and_convert_units():
    p = load_problem("flywheel_1kwh")
    assert p.sizing.envelope.bha_outer_diameter == pytest.approx(0.2286)
    assert p.sizing.flywheel.energy == pytest.approx(3.6e6)
    assert p.drilling.bha.mass == 87000.0
    assert p.drilling.pdc.k_c == pytest.approx(134.4e6)
    assert set(shipped_problems()) >= {"flywheel_1kwh", "flywheel_2kwh"}


@pytest.mark.parametrize("path, value, key, fragment", [
    ("sizing.envelope.bha_outer_diameter", "9 kg", "sizing.envelope.bha_outer_diameter",
     "expected m"),
    ("sizing.envelope.max_pressure", "-30 kpsi", "sizing.envelope.max_pressure", "must be > 0"),
    ("sizing.flywheel.energy", "nan kWh", "sizing.flywheel.energy", "finite"),
    ("sizing.flywheel.energy", _DELETE, "sizing.flywheel.energy", "missing required key"),
    ("sizing.flywheel.materail", "aisi_4340", "sizing.flywheel.materail",
     "did you mean 'material'"),
    ("sizing.flywheel.material", "unobtainium", "sizing.flywheel.material", "unknown material"),
    ("sizing.flywheel.objective", "cost", "sizing.flywheel.objective", "'length' or 'mass'"),
    ("drilling.pdc.n_blades", 2.5, "drilling.pdc.n_blades", "integer"),
    ("sizing.envelope.mud_bore_diameter", "10 in", "sizing.envelope.mud_bore_diameter",
     "smaller than"),
])
def test_bad_values_name_file_key_and_reason(path, value, key, fragment):
    with pytest.raises(ProblemError) as ei:
        parse_problem(_with(path, value), "flywheel_1kwh.toml")
    e = ei.value
    assert e.file == "flywheel_1kwh.toml" and e.key == key
    assert fragment in e.reason
    assert str(e).startswith(f"flywheel_1kwh.toml: {key}: ")


def test_unknown_section_and_missing_sizing():
    with pytest.raises(ProblemError, match="did you mean 'sizing'"):
        parse_problem({**BASE, "sizng": {}}, "f.toml")
    with pytest.raises(ProblemError, match="sizing: missing required section"):
        parse_problem({"problem": {}}, "f.toml")


def test_invalid_toml_and_missing_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[sizing\nx = 1")
    with pytest.raises(ProblemError, match="not valid TOML"):
        load_problem(bad)
    with pytest.raises(ProblemError, match="no such file"):
        load_problem(tmp_path / "none.toml")
    with pytest.raises(ProblemError, match="did you mean 'flywheel_1kwh'"):
        load_problem("flywheel_1kw")


def test_updated_revalidates():
    p = load_problem("flywheel_1kwh")
    q = p.updated({"sizing.flywheel.energy": "2 kWh"})
    assert q.sizing.flywheel.energy == 7.2e6
    assert (q.path, q.name) == (p.path, p.name)        # still the file's problem
    with pytest.raises(ProblemError, match="expected J"):
        p.updated({"sizing.flywheel.energy": "2 kg"})


@pytest.mark.parametrize("changes, key, fragment", [
    ({"sizing.flywheel.energy": "2 kg"}, "sizing.flywheel.energy", "expected J"),
    ({"sizing.flywheel.enrgy": "2 kWh"}, "sizing.flywheel.enrgy", "did you mean 'energy'"),
    ({"sizng.flywheel.energy": "2 kWh"}, "sizng", "did you mean 'sizing'"),
    ({"sizing.flywheel.energy.value": 1}, "sizing.flywheel.energy", "is not a table"),
    ({"sizing..energy": 1}, "sizing..energy", "dotted key path"),
    ({"sizing.envelope.mud_bore_diameter": "10 in"}, "sizing.envelope.mud_bore_diameter",
     "smaller than"),
])
def test_updated_errors_name_the_callers_key_path_not_the_shipped_file(changes, key, fragment):
    p = load_problem("flywheel_1kwh")
    with pytest.raises(ProblemError) as e:
        p.updated(changes)
    assert (e.value.file, e.value.key) == ("updated()", key)
    assert fragment in e.value.reason
    assert str(e.value).startswith(f"updated(): {key}: ")
    assert "site-packages" not in str(e.value) and p.path not in str(e.value)
    with pytest.raises(ProblemError, match="expected a dict"):
        p.updated([("sizing.flywheel.energy", 1)])


# ----------------------------------------------------------------------------- fuzzing
def _paths(d, prefix=()):
    for k, v in d.items():
        yield prefix + (k,)
        if isinstance(v, dict):
            yield from _paths(v, prefix + (k,))


PATHS = list(_paths(BASE))
VALUES = st.one_of(
    st.none(), st.booleans(), st.integers(-10**6, 10**6),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
    st.sampled_from(["9 in", "-3 in", "1 kWh", "0 rpm", "inf m", "3 kg", "1e400 Pa", "%",
                     "30000 rpm", "pdc", "", "1/0 m"]),
    st.lists(st.integers(), max_size=3), st.dictionaries(st.text(max_size=5), st.integers(),
                                                         max_size=2),
)


@pytest.mark.filterwarnings("ignore::dfwopt.core.schema.PlausibilityWarning")
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(PATHS), st.one_of(VALUES, st.just(_DELETE))),
                min_size=1, max_size=4),
       st.lists(st.tuples(st.sampled_from(PATHS), st.text(min_size=1, max_size=8)),
                max_size=2))
def test_mutated_problem_files_never_raise_anything_but_problem_error(mutations, extra_keys):
    d = copy.deepcopy(BASE)
    for path, value in mutations:
        node = d
        ok = True
        for k in path[:-1]:
            if not isinstance(node, dict) or k not in node:
                ok = False
                break
            node = node[k]
        if not ok or not isinstance(node, dict):
            continue
        if value is _DELETE:
            node.pop(path[-1], None)
        else:
            node[path[-1]] = value
    for path, key in extra_keys:
        node = d
        for k in path:
            node = node.get(k) if isinstance(node, dict) else None
        if isinstance(node, dict):
            node[key] = 1
    try:
        parse_problem(d, "fuzz.toml")
    except ProblemError as e:
        assert e.file == "fuzz.toml" and e.key and e.reason


def test_apmd_on_a_fem_drilling_model_checks_the_modules_fit_the_collar(tmp_path):
    """[apmd] on a FEM [drilling] model loads when its modules fit between the bit and the
    BHA's top; a module above the top is exit 2 naming apmd.module_depth."""
    data = tomllib.loads(shipped_problems()["apmd_light_bha"].read_text())
    data.setdefault("drilling", {})["model"] = "fem_bha"
    assert parse_problem(data, file="apmd_fem.toml").drilling.model == "fem_bha"
    data["apmd"]["module_depth"] = "5 m"
    with pytest.raises(ProblemError) as e:
        parse_problem(data, file="apmd_fem.toml")
    assert e.value.key == "apmd.module_depth" and "above the BHA's top" in e.value.reason
    assert e.value.exit_code == 2


# ----------------------------------------------------------------------------- plausibility
def _plausibility_warnings(fn):
    import warnings
    from dfwopt.core.schema import PlausibilityWarning
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = fn()
    return out, [w.message for w in caught if w.category is PlausibilityWarning]


def test_shipped_problems_hold_no_implausible_bare_number():
    for name in shipped_problems():
        assert _plausibility_warnings(lambda: load_problem(name))[1] == [], name


@pytest.mark.parametrize("path, value, meant", [
    ("sizing.envelope.bha_outer_diameter", 9, '"9 in"?'),
    ("sizing.envelope.max_pressure", 30000, '"30000 psi"?'),
    ("sizing.envelope.outer_gap", 0.15, '"0.15 in"?'),
    ("sizing.flywheel.max_speed", 30000, '"30000 rpm"?'),
    ("sizing.flywheel.energy", 1, '"1 kWh"?'),
    ("ppmd.speed_range", [104, 140], '"104 rpm"?'),
    ("drilling.pdc.formation_stiffness", 134.4, '"134.4 MN/m"?'),
])
def test_a_bare_number_far_outside_its_usual_range_is_a_warning_naming_the_likely_unit(
        path, value, meant):
    p, ws = _plausibility_warnings(lambda: parse_problem(_with(path, value), "mine.toml"))
    assert ws, path
    key = path + ("[0]" if isinstance(value, list) else "")
    assert (ws[0].file, ws[0].key) == ("mine.toml", key)
    assert str(ws[0]).startswith(f"mine.toml: {key}: ") and str(ws[0]).endswith(meant)


def test_updated_warns_about_its_own_changes_only():
    base, _ = _plausibility_warnings(
        lambda: parse_problem(_with("sizing.envelope.bha_outer_diameter", 9), "mine.toml"))
    p, ws = _plausibility_warnings(lambda: base.updated({"sizing.flywheel.max_speed": 30000}))
    assert [(w.file, w.key) for w in ws] == [("updated()", "sizing.flywheel.max_speed")]
    assert p.sizing.envelope.bha_outer_diameter == 9.0         # a warning, never a change
