"""Sizing NLP: Table 5.6 reproduction, the 2 kWh case, infeasibility, independent re-check."""
import math

import numpy as np
import pytest

from dfwopt import flywheel as fw
from dfwopt import vessel
from dfwopt.errors import InfeasibleError
from dfwopt.problem import load_problem
from dfwopt.sizing import size, verify_sizing

IN, FT = 0.0254, 0.3048


@pytest.fixture(scope="module")
def seed_result():
    p = load_problem("flywheel_1kwh")
    return p, size(p.sizing)


def test_table_5_6_containers_exact(seed_result):
    _, r = seed_result
    assert r.outer_container.outer_diameter / IN == pytest.approx(9.0, abs=1e-9)
    assert r.outer_container.inner_diameter / IN == pytest.approx(7.2, abs=1e-6)
    assert r.inner_container.outer_diameter / IN == pytest.approx(3.75, abs=1e-6)
    assert r.inner_container.inner_diameter / IN == pytest.approx(3.0, abs=1e-9)


def test_table_5_6_rotor_within_stated_tolerances(seed_result):
    _, r = seed_result
    f = r.flywheel
    assert 2 * f.outer_radius / IN == pytest.approx(6.9, abs=0.05)
    assert 2 * f.inner_radius / IN == pytest.approx(4.9, abs=0.05)
    assert f.max_speed * 30 / math.pi == pytest.approx(30000, rel=1e-6)
    assert f.min_speed * 30 / math.pi == pytest.approx(10000, rel=1e-6)
    assert f.mass == pytest.approx(132, rel=0.10)
    assert f.length / FT == pytest.approx(4.4, rel=0.15)
    # the exact 1 kWh rotor of that section: m = 2 J_p / (r_o^2 + r_i^2) ~ 142 kg
    assert f.mass == pytest.approx(142.1, abs=0.5)
    assert f.energy == pytest.approx(3.6e6, rel=1e-6)


def test_binding_constraints_are_walls_gaps_energy_and_speed(seed_result):
    _, r = seed_result
    assert set(r.binding) == {"outer_wall", "inner_wall", "outer_gap", "inner_gap", "energy",
                              "speed"}
    slack = {c.name: c for c in r.constraints}
    assert not slack["fatigue"].binding and not slack["length"].binding


def test_design_satisfies_every_constraint_recomputed_independently(seed_result):
    p, r = seed_result
    env, req = p.sizing.envelope, p.sizing.flywheel
    f, mat = r.flywheel, r.flywheel.material
    rel = 1e-7
    _, id_out, t_out = vessel.outer_container(env.bha_outer_diameter, env.max_pressure,
                                              env.vessel_allowable_stress)
    assert r.outer_container.inner_diameter <= id_out * (1 + rel)
    t_in = vessel.wall_thickness(env.max_pressure, env.mud_bore_diameter,
                                 env.vessel_allowable_stress)
    assert r.inner_container.thickness >= t_in * (1 - rel)
    assert f.outer_radius <= (r.outer_container.inner_diameter / 2 - env.outer_gap) * (1 + rel)
    assert f.inner_radius >= (r.inner_container.outer_diameter / 2 + env.inner_gap) * (1 - rel)
    # hoop stress by sampling eq 2.2 over the wall, not by the closed-form peak
    rr = np.linspace(f.inner_radius, f.outer_radius, 2001)
    s = fw.hoop_stress(rr, f.inner_radius, f.outer_radius, mat.density, mat.poisson_ratio,
                       f.max_speed)
    assert s.max() <= mat.yield_strength / req.fos
    s_min = s.max() / 9.0
    index = math.hypot((s.max() - s_min) / 2 / mat.endurance_strength,
                       (s.max() + s_min) / 2 / mat.yield_strength)
    assert index <= 1 / req.fos
    jp = 0.5 * mat.density * math.pi * (f.outer_radius**4 - f.inner_radius**4) * f.length
    assert 0.5 * jp * (f.max_speed**2 - f.min_speed**2) >= req.energy * (1 - rel)
    assert f.length <= env.max_length and f.max_speed <= req.max_speed * (1 + rel)


def test_discharge_verification_passes(seed_result):
    p, r = seed_result
    verdict, d = verify_sizing(r, p.sizing)
    assert verdict.passed, verdict.reason
    assert d.delivered_energy == pytest.approx(3.6e6, rel=0.005)
    assert d.duration == pytest.approx(3.6e6 / 500.0, rel=0.005)


def test_2kwh_problem_solves_with_twice_the_length():
    p = load_problem("flywheel_2kwh")
    r = size(p.sizing)
    one = size(load_problem("flywheel_1kwh").sizing)
    assert r.flywheel.energy == pytest.approx(7.2e6, rel=1e-6)
    assert r.flywheel.length == pytest.approx(2 * one.flywheel.length, rel=1e-5)
    assert verify_sizing(r, p.sizing)[0].passed


def test_infeasible_variant_names_energy_and_length():
    p = load_problem("flywheel_1kwh").updated({"sizing.flywheel.energy": "3 kWh",
                                                "sizing.envelope.max_length": "6 ft"})
    with pytest.raises(InfeasibleError) as ei:
        size(p.sizing)
    v = {x.name: x for x in ei.value.violations}
    assert {"energy", "length"} <= set(v)
    # relaxing length alone: 3 kWh needs 3x the 1 kWh length (1.5137 m) -> 4.541 m - 1.829 m
    assert v["length"].amount == pytest.approx(3 * 1.51368 - 6 * 0.3048, rel=1e-3)
    # relaxing energy alone: 6 ft of that section stores 6 ft / 4.966 ft x 1 kWh
    assert v["energy"].amount == pytest.approx(3 * 3.6e6 - 3.6e6 * 1.8288 / 1.51368, rel=1e-3)


def test_mass_objective_trades_diameter_for_length():
    p = load_problem("flywheel_1kwh").updated({"sizing.flywheel.objective": "mass"})
    r = size(p.sizing)
    base = size(load_problem("flywheel_1kwh").sizing)
    assert r.flywheel.mass < base.flywheel.mass
    assert r.flywheel.length > base.flywheel.length
    assert r.flywheel.energy == pytest.approx(3.6e6, rel=1e-6)


def test_titanium_rotor_is_lighter_and_longer():
    p = load_problem("flywheel_1kwh").updated({"sizing.flywheel.material": "ti6al4v"})
    r = size(p.sizing)
    assert r.flywheel.material.density == 4430.0
    # same section, same J_p -> same mass; length scales as 1/rho
    assert r.flywheel.mass == pytest.approx(142.1, abs=0.5)
    assert r.flywheel.length == pytest.approx(1.51368 * 7850 / 4430, rel=1e-4)


def test_inline_material_is_accepted():
    p = load_problem("flywheel_1kwh").updated({"sizing.flywheel.material": {
        "name": "seed_steel", "density": "8230 kg/m^3", "poisson_ratio": 0.3,
        "yield_strength": "1000 MPa", "endurance_strength": "450 MPa"}})
    r = size(p.sizing)
    assert r.flywheel.material.name == "seed_steel"
    assert r.flywheel.length / FT == pytest.approx(4.966 * 7850 / 8230, rel=1e-3)


def test_losses_make_the_pipeline_resize_until_verified(tmp_path):
    from dfwopt.pipeline import solve
    p = load_problem("flywheel_1kwh").updated({"sizing.flywheel.loss_power": "25 W"})
    res = solve(p, out_dir=tmp_path)
    vs = res.stages["sizing"].verdicts
    assert not vs[0].passed and "delivered_energy" in vs[0].reason
    assert vs[-1].passed
    assert res.stages["sizing"].result.flywheel.energy > 3.6e6 * 1.04
