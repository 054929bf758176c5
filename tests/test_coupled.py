"""The flywheel rotors inside the FEM BHA (dfwopt.sim.coupled): one way it is the FEM alone and
the levitation on the collar's motion, a rigid collar is the lumped view, stations are nodes."""
from __future__ import annotations

import numpy as np
import pytest

from dfwopt.amb.spec import AMBSpec
from dfwopt.core.units import rpm_to_rad_s
from dfwopt.models.bits import RollerConeBit
from dfwopt.models.fem import assembly as fem
from dfwopt.models.rotor.loop import axis_params
from dfwopt.models.rotor.rigid import FlywheelRotor
from dfwopt.sim import coupled
from dfwopt.sim import fem as fem_sim
from dfwopt.sim.levitation import BHAMotion, simulate as levitate

SPEC = AMBSpec()
ROTOR = FlywheelRotor.seed()
W = rpm_to_rad_s(180.0)
T_END = 0.3


def _module(depth, **kw):
    return coupled.RotorModule(ROTOR, depth, axis_params(SPEC, "radial"),
                               axis_params(SPEC, "axial"), SPEC.spin_speed,
                               eccentricity=SPEC.eccentricity, v_sat=SPEC.voltage_limit,
                               i_sat=SPEC.current_limit, **kw)


MODULES = (_module(5.0), _module(9.0))


@pytest.fixture(scope="module")
def sm():
    # nodes at the stations and at the rotors' centres of mass (to record the motion there)
    spec = fem.seed_bha_spec(n_elements=8, bit_lateral="free",
                             station_depths=coupled.station_depths(MODULES)
                             + tuple(m.depth for m in MODULES))
    return fem_sim.prepare(fem.assemble(spec), lateral=True)


def _kw(sm, **extra):
    nodes = [sm.model.node_at(h) for m in MODULES for h in (*m.stations(), m.depth)]
    return dict(dict(lateral=True, t_end=T_END, record=True, record_nodes=nodes), **extra)


@pytest.fixture(scope="module")
def one_way(sm):
    dt = fem_sim.simulate(sm, RollerConeBit(), [W], **_kw(sm, t_end=0.01)).dt
    kw = _kw(sm, record_dt=dt)
    alone = fem_sim.simulate(sm, RollerConeBit(), [W], **kw)
    c = coupled.simulate(sm, RollerConeBit(), [W], modules=MODULES, forces=False, **kw)
    return alone, c


def test_stations_are_nodes_of_the_mesh_and_never_snap(sm):
    z = sm.model.node_depths
    for m in MODULES:
        a, b = m.stations()
        assert a - b == pytest.approx(ROTOR.bearing_a_position - ROTOR.bearing_b_position)
        for h in (a, b):
            assert np.min(np.abs(z - h)) < 1e-9
    with pytest.raises(ValueError, match=r"station_depths\[0\]"):
        fem.assemble(fem.seed_bha_spec(n_elements=4, station_depths=(1e4,)))


def test_station_rows_are_the_nodes_rows_there_and_the_shape_functions_between(sm):
    """At a node the row is that node's; between nodes it reproduces a rigid tilt of the collar
    exactly (u_x = z theta, theta_y = theta) and a linear axial field."""
    model = sm.model
    n = model.node_at(9.0)
    rx, ry, rz = coupled.station_rows(sm, float(model.node_depths[n]))
    assert np.allclose(rx, sm.xrow[n]) and np.allclose(ry, sm.yrow[n])
    assert np.allclose(rz, sm.zrow[n])
    # an unloaded collar free at both ends tilted rigidly: u_x = z theta, u_y = -z theta at
    # every node (unloaded: a tilt under axial load is not free of the geometric stiffness)
    free = fem_sim.prepare(fem.assemble(fem.seed_bha_spec(
        n_elements=8, bit_lateral="free", top_lateral="free",
        axial_load=fem.AxialLoad(geometric_stiffness=False))), lateral=True)
    theta, zf = 1e-4, free.model.node_depths
    rows = np.vstack([free.xrow, free.yrow])
    lat = np.linalg.lstsq(rows, np.concatenate([theta * zf, -theta * zf]), rcond=None)[0]
    for h in (3.3, 7.0, 200.0):
        rx, ry, _ = coupled.station_rows(free, h)
        assert rx @ lat == pytest.approx(theta * h, rel=1e-9)
        assert ry @ lat == pytest.approx(-theta * h, rel=1e-9)
    with pytest.raises(ValueError, match="outside the string"):
        coupled.station_rows(sm, -1.0)


def test_without_the_bearing_forces_the_bha_is_the_fem_alone(one_way):
    alone, c = one_way
    assert c.fem.status[0] == 0 and alone.status[0] == 0
    for name in ("bit_position", "bit_speed", "wob", "axial_position", "lateral_x",
                 "lateral_y", "contact_force"):
        a, b = getattr(alone, name), getattr(c.fem, name)
        scale = max(float(np.max(np.abs(a))), 1e-12)
        assert np.max(np.abs(a - b)) <= 1e-9 * scale, name
    assert c.fem.metrics.axial_velocity_amplitude_mm_per_s[0] == pytest.approx(
        alone.metrics.axial_velocity_amplitude_mm_per_s[0], rel=1e-9)


def test_without_the_bearing_forces_each_rotor_is_the_levitation_on_its_stations(sm, one_way):
    """The rotor of module q against dfwopt.sim.levitation.simulate driven by the collar's
    recorded motion at its two stations (linear between the FEM's steps, as the coupled step
    holds it), at the same sub-step: the same loop, the same step, to round-off."""
    alone, c = one_way
    nodes = list(alone.record_nodes)
    for q, m in enumerate(MODULES):
        na, nb = (nodes.index(sm.model.node_at(h)) for h in m.stations())
        lat = lambda i: np.stack([alone.lateral_x[0, i], alone.lateral_y[0, i]], axis=1)  # noqa
        mo = BHAMotion(t=alone.t, axial=np.zeros(alone.t.size), lateral_a=lat(na),
                       lateral_b=lat(nb), interpolation="linear")
        ref = levitate(ROTOR, m.radial, m.axial, m.spin, mo, eccentricity=m.eccentricity,
                       v_sat=m.v_sat, i_sat=m.i_sat, duration=float(alone.t[-1]),
                       h=c.rotor_step, record_every=c.substeps, initial_velocity=np.zeros(5))
        y = ref.signals["y_rel"][:, :4]
        got = c.y_rel[0, q, :y.shape[0], :4]
        assert np.max(np.abs(got - y)) <= 1e-6 * np.max(np.abs(y))
        assert c.peak_orbit_m[0, q] == pytest.approx(ref.peak_orbit_m, rel=1e-6)
        assert c.peak_current_a[0, q, :4] == pytest.approx(ref.peak_current_a[:4], rel=1e-6)


def test_a_rigid_collar_is_the_lumped_motion_levitation_within_2_percent(sm):
    """Both bearings on the translation of the module's centre node, forces on: the relative
    orbits of today's levitation (cubic-spline motion, 2e-5 s steps) driven by the same node's
    motion, within 2 %."""
    m = MODULES[0]
    node = sm.model.node_at(m.depth)
    kw = dict(lateral=True, t_end=T_END, record=True, record_nodes=[node])
    dt = fem_sim.simulate(sm, RollerConeBit(), [W], **dict(kw, t_end=0.01)).dt
    c = coupled.simulate(sm, RollerConeBit(), [W], modules=(m,), collar="rigid",
                         record_dt=dt, **kw)
    f = c.fem
    # no tilt, no bending: A and B alike (the rotor is symmetric about its centre of mass)
    assert c.peak_orbit_m[0, 0, 0] == pytest.approx(c.peak_orbit_m[0, 0, 1], rel=1e-6)
    lat = np.stack([f.lateral_x[0, 0], f.lateral_y[0, 0]], axis=1)
    mo = BHAMotion(t=f.t, axial=np.zeros(f.t.size), lateral_a=lat, lateral_b=lat.copy())
    ref = levitate(ROTOR, m.radial, m.axial, m.spin, mo, eccentricity=m.eccentricity,
                   v_sat=m.v_sat, i_sat=m.i_sat, duration=float(f.t[-1]), h=SPEC.time_step,
                   initial_velocity=np.zeros(5))
    assert c.peak_orbit_m[0, 0] == pytest.approx(ref.peak_orbit_m, rel=0.02)
    assert ref.peak_orbit_m[0] > 1e-5  # a real orbit, not round-off


def test_the_bearing_forces_act_on_the_collar_and_the_tilt_shows_at_the_stations(sm):
    kw = dict(lateral=True, t_end=T_END, record=False)
    two = coupled.simulate(sm, RollerConeBit(), [W], modules=MODULES, forces=True, **kw)
    one = coupled.simulate(sm, RollerConeBit(), [W], modules=MODULES, forces=False, **kw)
    rig = coupled.simulate(sm, RollerConeBit(), [W], modules=MODULES, collar="rigid", **kw)
    assert two.fem.max_lateral_m[0] != one.fem.max_lateral_m[0]
    # the collar bends between A and B: the two stations' orbits differ on the FEM collar
    assert abs(two.peak_orbit_m[0, 0, 0] - two.peak_orbit_m[0, 0, 1]) > \
        1e-3 * two.peak_orbit_m[0, 0].max()
    assert rig.peak_orbit_m[0, 0, 0] == pytest.approx(rig.peak_orbit_m[0, 0, 1], rel=1e-6)
    with pytest.raises(ValueError, match="collar"):
        coupled.simulate(sm, RollerConeBit(), [W], modules=MODULES, collar="soft", **kw)
