"""The report's figures: no two texts overlap once drawn (titles, axis and tick labels, legends,
annotations), and the orbit figures show the clearance circle at the result's radius, labelled
traces, axes in mm and equal aspect (docs/guide/report.md).

Each helper is drawn from constructed inputs (fast); the slow test draws every figure of a
shipped quick run. Figures are caught as they are saved (``Figure.savefig``), so the test
checks the very figure that was written."""
import math
from pathlib import Path
from types import SimpleNamespace as NS

import matplotlib.figure
import numpy as np
import pytest

from dfwopt.core.recording import clearance_circle, subplots, text_overlaps


@pytest.fixture
def drawn(monkeypatch):
    """Every figure saved while the test runs: ``[(path, figure)]``."""
    from dfwopt.core import recording
    out, pending = [], []
    orig, write = matplotlib.figure.Figure.savefig, recording.atomic_write

    def savefig(self, fname, *a, **k):         # save_figure renders into a buffer first ...
        orig(self, fname, *a, **k)
        pending.append(self)

    def atomic_write(path, data):              # ... then writes it: pair the path with it
        if pending and isinstance(data, bytes) and data[:4] == b"\x89PNG":
            out.append((Path(path).name, pending.pop()))
        return write(path, data)
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig)
    monkeypatch.setattr(recording, "atomic_write", atomic_write)
    return out


def _no_overlaps(figs):
    bad = {p: text_overlaps(f) for p, f in figs}
    assert not any(bad.values()), {p: o[:3] for p, o in bad.items() if o}


def _circle_radius(ax, label_start: str) -> float:
    """The radius [axis units] of the line labelled ``label_start...`` of ``ax``."""
    line = next(ln for ln in ax.get_lines() if ln.get_label().startswith(label_start))
    x, y = line.get_data()
    r = np.hypot(x, y)
    assert np.ptp(r) < 1e-9 * r.max()                    # a circle about the origin
    return float(r.mean())


def _orbit_axes_ok(ax):
    assert ax.get_aspect() == 1.0
    assert ax.get_xlabel().endswith("[mm]") and ax.get_ylabel().endswith("[mm]")
    leg = ax.get_legend()
    assert leg is not None and all(t.get_text().strip() for t in leg.get_texts())


# ----------------------------------------------------------------------------- the detector
def test_text_overlaps_finds_a_real_overlap_and_passes_a_clean_figure():
    fig, ax = subplots(figsize=(4, 3), layout="constrained")
    ax.set_title("a title")
    ax.set_xlabel("x [mm]")
    ax.text(0.5, 0.5, "one text", transform=ax.transAxes)
    assert text_overlaps(fig) == []
    ax.text(0.52, 0.5, "another text", transform=ax.transAxes)    # on top of the first
    pairs = text_overlaps(fig)
    assert len(pairs) == 1 and "one text" in pairs[0][0] and "another text" in pairs[0][1]
    fig2, ax2 = subplots(figsize=(1.2, 1.2))                      # crowded ticks
    ax2.set_xticks(np.arange(10), [f"{100000 * i}" for i in range(10)])
    assert any("tick label" in a and "tick label" in b for a, b in text_overlaps(fig2))


def test_clearance_circle_has_the_radius_in_mm_and_says_so():
    fig, ax = subplots()
    clearance_circle(ax, 0.35e-3)
    assert _circle_radius(ax, "clearance") == pytest.approx(0.35)
    assert ax.get_lines()[0].get_label() == "clearance 0.35 mm"


# ----------------------------------------------------------------------------- AMB
def _levitation_run(seed: int, amp: float):
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 0.3, 301)
    w = 2 * math.pi * 50
    ph = rng.uniform(0, 2 * math.pi, 5)
    sig = {}
    for k, scale in (("y_rel", amp), ("y_abs", 5e-3), ("u", 5e-3), ("v_c", 0.2), ("i", 0.3),
                     ("v_pa", 5.0), ("force", 500.0)):
        sig[k] = np.stack([scale * (np.cos(w * t + ph[j]) if j % 2 == 0 else
                                    np.sin(w * t + ph[j])) for j in range(5)], axis=1)
    return NS(t=t, signals=sig)


def test_amb_levitation_figures_show_the_clearance_and_name_the_traces(drawn, tmp_path):
    from dfwopt.amb.figures import levitation_figures, orbit_figure
    runs = {"nominal": _levitation_run(0, 2e-5), "sensor_noise": _levitation_run(1, 3e-5),
            "cross_coupled": _levitation_run(2, 1.5e-5)}
    c = 0.35e-3
    paths = levitation_figures(runs["nominal"], tmp_path, clearance=c, scenario="nominal")
    orbit_figure(runs, tmp_path / "all.png", clearance=c)
    assert len(drawn) == len(paths) + 1 == 9
    _no_overlaps(drawn)
    rel = dict(drawn)["amb_relative_orbits.png"]
    for ax in rel.axes:
        _orbit_axes_ok(ax)
        assert _circle_radius(ax, "catcher clearance") == pytest.approx(c * 1e3)
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert any("nominal" in s for s in labels)
        assert any(f"at {b}" in s for s in labels for b in "AB")
    for name in ("amb_bha_orbits.png", "amb_absolute_orbits.png"):   # not from the catcher
        assert not any(ln.get_label().startswith("catcher")
                       for ax in dict(drawn)[name].axes for ln in ax.get_lines())
    both = dict(drawn)["all.png"]
    top = [ax for ax in both.axes if "to the clearance" in ax.get_title()]
    assert len(top) == 2
    for ax in top:
        _orbit_axes_ok(ax)
        assert _circle_radius(ax, "catcher clearance") == pytest.approx(c * 1e3)
        assert {t.get_text().split(" at ")[0] for t in ax.get_legend().get_texts()} >= set(runs)


def test_amb_analysis_figures_keep_their_texts_apart(drawn, tmp_path):
    from dfwopt.amb.figures import (campbell_figure, dynamic_stiffness_figure,
                                    gain_region_figure, mode_shape_figure)
    gp, gd = np.linspace(0.5, 3, 30), np.linspace(1e-4, 1e-3, 25)
    G, D = np.meshgrid(gp, gd)
    gain_region_figure(gp, gd, 50 * (G - 1) * D / 1e-3, tmp_path / "g.png", title="region",
                       mark=[(1.2, 4e-4, "Table 5.7")])
    z = np.linspace(0, 0.76, 25)
    shapes = [(f"bending {k} forward at 30,000 rpm", z, np.sin(k * math.pi * z / 0.76) + 0j)
              for k in (1, 2, 3)]
    st = {"sensor_b": 0.085, "actuator_b": 0.16, "actuator_a": 0.58, "sensor_a": 0.66}
    mode_shape_figure(shapes, tmp_path / "m.png", stations=st,
                      title="Mode shapes at the critical speeds and the bending modes at the "
                            "maximum speed")
    f = np.logspace(0, 3.7, 200)
    curves = [NS(name=n, frequency_hz=f, stiffness_n_per_m=k0 * (1 - (f / 1800) ** 2),
                 static_stiffness_n_per_m=k0, damping_n_s_per_m=c0 / (1 + (f / 300) ** 2),
                 static_damping_n_s_per_m=c0, notch_hz=500.0 if n == "radial" else None)
              for n, k0, c0 in (("radial", 1.8e7, 2e4), ("axial", 2.7e7, 2.8e4))]
    dynamic_stiffness_figure(curves, tmp_path / "d.png")
    rpm = np.linspace(0, 39000, 40)
    tracks = [NS(name=f"m{k}", whirl=wh, mixed=False, label=f"mode {k} {wh}",
                 frequency_hz=100 * k + (1 if wh == "forward" else -1) * rpm / 600,
                 damping_ratio=np.full(rpm.size, 0.01 * k)) for k in (1, 2, 3)
              for wh in ("forward", "backward")]
    campbell_figure(NS(speeds_rpm=rpm, tracks=tracks), tmp_path / "c.png",
                    min_speed=1047.0, max_speed=3142.0,
                    critical=[NS(speed_rpm=7118.0, frequency_hz=119.0, passed=True)])
    assert len(drawn) == 4
    _no_overlaps(drawn)
    ms = dict(drawn)["m.png"]
    top = [t.get_text() for ax in ms.axes for a in ax.child_axes
           for t in a.get_xticklabels() if t.get_text()]
    assert {"sensor b", "actuator b", "actuator a", "sensor a"} <= set(top)


# ----------------------------------------------------------------------------- catcher
def _drop(seed: int, c: float, kind: str):
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 0.2, 400)
    th = 2 * math.pi * 40 * t
    rr = c * (1 - np.exp(-t / 0.02)) * (1 + 0.05 * rng.standard_normal(t.size))
    orb = np.stack([rr * np.cos(th), rr * np.sin(th)], axis=1)
    return NS(orbit_a=orb, orbit_b=0.9 * orb, whirl_a=NS(kind=kind, direction="forward"),
              whirl_b=NS(kind="resting", direction=""), t=t, spin=3000 - 100 * t,
              race_speed=np.stack([1000 * t, 900 * t, 10 * t], axis=1),
              force=np.stack([2e3 + 0 * t, 1.5e3 + 0 * t, 5e2 + 0 * t], axis=1))


def test_catcher_orbits_show_the_clearance_and_name_bearing_and_drop(drawn, tmp_path):
    from dfwopt.catcher.figures import plot_drop_histories, plot_drop_orbits
    c = 0.331e-3
    runs = [("max_speed/drilling/mu_0.01", _drop(0, c, "rolling")),
            ("max_speed/quiet/mu_0.1", _drop(1, c, "resting"))]
    plot_drop_orbits(tmp_path / "o.png", runs, c, title="trial_2_k1.42e+07_c2.44e+04_0.331mm")
    plot_drop_histories(tmp_path / "h.png", runs, 5.6e4)
    _no_overlaps(drawn)
    fig = dict(drawn)["o.png"]
    assert len(fig.axes) == 4
    for ax in fig.axes:
        _orbit_axes_ok(ax)
        assert _circle_radius(ax, "clearance") == pytest.approx(c * 1e3)
        rotor = [t.get_text() for t in ax.get_legend().get_texts() if "rotor" in t.get_text()]
        assert len(rotor) == 1 and any(d in rotor[0] for d, _ in runs)
        assert "catcher A" in rotor[0] or "catcher B" in rotor[0]


# ----------------------------------------------------------------------------- drillstring
def _sim(n_runs: int = 2):
    t = np.linspace(0.0, 5.0, 500)
    k = np.arange(n_runs)[:, None]
    return NS(t=t, speed_rad_s=np.array([10.9, 12.0])[:n_runs],
              axial_position=1e-3 * t * (1 + k), axial_velocity=1e-3 * np.sin(9 * t) * (1 + k),
              bit_speed=11 + np.sin(3 * t) + 0 * k, wob=1e5 + 1e4 * np.sin(9 * t) + 0 * k,
              tob=8e3 + 0 * t + 0 * k,
              lateral_y=5e-3 * np.cos(7 * t) * (1 + 0.2 * k),
              lateral_z=5e-3 * np.sin(7 * t) * (1 + 0.2 * k))


def test_drillstring_histories_and_orbits(drawn, tmp_path):
    from dfwopt.sim.figures import plot_orbits, plot_time_histories
    r = _sim()
    plot_time_histories(r, labels=["no PPMD", "with the PPMD"], path=tmp_path / "h.png",
                        title="Start-up at 104 rpm, k_c 120 MN/m")
    plot_orbits(r, labels=["bare", "with the PPMD"], clearance_m=7e-3, path=tmp_path / "o.png",
                title="lateral orbits")
    _no_overlaps(drawn)
    ax = dict(drawn)["o.png"].axes[0]
    _orbit_axes_ok(ax)
    assert _circle_radius(ax, "clearance") == pytest.approx(7.0)
    with pytest.raises(ValueError, match="labels"):
        plot_orbits(r, labels=["one"], path=tmp_path / "x.png")


def test_lateral_orbits_and_axial(drawn, tmp_path):
    from dfwopt.lateral.figures import plot_axial, plot_orbits
    t = np.linspace(0, 20, 800)
    res = NS(t=t, lateral_x=np.stack([[3e-3 * np.cos(5 * t), 2e-3 * np.cos(5 * t)]]),
             lateral_y=np.stack([[3e-3 * np.sin(5 * t), 2e-3 * np.sin(5 * t)]]),
             bit_position=np.stack([1e-3 * t]), bit_velocity=np.stack([1e-3 * np.sin(t)]))
    runs = NS(result=res)
    cases = [("seed values", runs, 0), ("chosen", runs, 0)]
    plot_orbits(tmp_path / "o.png", cases, lambda label, r: [("centre of mass", 1), ("bit", 0)],
                lambda r, n: 35.7e-3, title="steady window: the last 6 s of 20 s", t_from=14.0)
    plot_axial(tmp_path / "a.png", [("seed values", res, 0), ("chosen", res, 0)],
               zoom=(10.0, 12.0), title="axial")
    _no_overlaps(drawn)
    for ax in dict(drawn)["o.png"].axes:
        assert ax.get_aspect() == 1.0 and ax.get_xlabel() == "u_x [mm]"
        assert _circle_radius(ax, "clearance") == pytest.approx(35.7)
        assert any(ax.get_title() in t.get_text() for t in ax.get_legend().get_texts())


# ----------------------------------------------------------------------------- every figure
@pytest.mark.slow
def test_every_figure_of_a_quick_run_keeps_its_texts_apart(drawn, tmp_path):
    """flywheel_1kwh --quick: every figure it draws (sizing, AMB, rotordynamics, PPMD, catcher)
    and the report it writes."""
    import dfwopt
    r = dfwopt.solve(dfwopt.load_problem("flywheel_1kwh"), out_dir=tmp_path, quick=True)
    r.write()
    names = {Path(p).name for p, _ in drawn}
    assert {"amb_relative_orbits.png", "amb_orbits_all_scenarios.png",
            "catcher_orbits.png"} <= names
    _no_overlaps(drawn)
    fig = dict(drawn)["catcher_orbits.png"]
    c = r.catcher.design.clearance_m
    for ax in fig.axes:
        assert _circle_radius(ax, "clearance") == pytest.approx(c * 1e3)
    rel = dict(drawn)["amb_relative_orbits.png"]
    for ax in rel.axes:
        assert _circle_radius(ax, "catcher clearance") == pytest.approx(
            r.amb.verification["catcher_clearance_m"] * 1e3)
    import re
    md = (tmp_path / "report.md").read_text()
    html = (tmp_path / "report.html").read_text()
    links = set(re.findall(r"\]\(#([\w.-]+)\)", md))
    assert {"stage-amb", "stage-catcher", "appendix-catcher", "checks-ppmd"} <= links
    assert links <= set(re.findall(r'<a id="([\w.-]+)">', md))
    assert links <= set(re.findall(r' id="([\w.-]+)"', html))
    assert md.index("## Summary") < md.index("## AMB") < md.index("## Appendix")


_REPORT_FIGURE_MODULES = ("dfwopt/amb/figures.py", "dfwopt/sim/figures.py",
                          "dfwopt/catcher/figures.py", "dfwopt/lateral/figures.py",
                          "dfwopt/apmd/figures.py", "dfwopt/sizing/render.py")


@pytest.mark.parametrize("path", _REPORT_FIGURE_MODULES)
def test_report_figures_ask_for_the_constrained_layout_and_never_tight_layout(path):
    """Every figure a report helper draws asks for the constrained layout itself (a global
    switch clashed with the gain-region colorbar), and none calls tight_layout over it."""
    import ast
    src = (Path(__file__).resolve().parents[1] / path).read_text()
    tree = ast.parse(src)
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call)
             and isinstance(n.func, ast.Name) and n.func.id == "subplots"]
    assert calls
    bad = [n.lineno for n in calls
           if not any(k.arg == "layout" and isinstance(k.value, ast.Constant)
                      and k.value.value == "constrained" for k in n.keywords)]
    assert not bad, f"{path}: subplots without layout='constrained' at lines {bad}"
    assert "tight_layout" not in src


def test_sizing_figures_keep_their_texts_apart(drawn, tmp_path):
    import dfwopt
    from dfwopt.sizing.render import sizing_figures
    from dfwopt.sizing import size
    res = size(dfwopt.load_problem("flywheel_1kwh").sizing)
    figs = sizing_figures(res, tmp_path)
    assert "stress" in figs and len(drawn) == len(figs)
    _no_overlaps(drawn)
