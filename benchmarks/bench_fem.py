"""Benchmark of the batched FEM simulator.

Prints simulated seconds per wall-clock second for a batch of 64 FEM-BHA runs of 20 s (PDC bit,
Table 5.1-consistent 87 t / 415 kg m^2 collar in 16 Timoshenko elements, lateral block on:
unbalance 5 mm, WOB tilt 3 deg, wellbore contact at every node, 60-200 rpm, metrics only) by
:func:`dfwopt.sim.fem.simulate`, and for ONE run of the same physics on the
UNREDUCED model (every DOF, the full M, C, K, G) integrated by ``scipy.integrate.solve_ivp``
(RK45, rtol 1e-6) with a Python right-hand side (delay from the bit-angle history of the
accepted right-hand-side calls, the same dfwopt.models.bits laws, contact/unbalance/tilt vectorised in
numpy) over ``--ivp-span`` seconds, scaled to a rate. Both rates and their ratio are printed.

Then, in the same run, the coupled model (:mod:`dfwopt.sim.coupled`, docs/theory/coupled.md):
the same FEM-BHA (its mesh unchanged: the stations are read through the elements' shape
functions) with TWO flywheel rotor modules (centres of mass 5 m and 9 m above the bit), each
flywheel_1kwh's sized rotor as the AMB stage levitates it (the flexible rotor with its parts,
reduced at the ``[amb.rotordynamics]`` cut-off: its bending modes above it reduced away; the
gain NLP's gains), 30,000 rpm spin, unbalance, amplifier saturation and the current limit, the
bearing forces on the collar: ``--coupled-runs`` runs of ``--t-end`` s of the AMB stage's
drilling case (roller cone, 100 MN/m, 150-210 rpm) by :func:`dfwopt.sim.coupled.simulate`
(compiled or loaded from the numba cache by a short run outside the timing), against
``solve_ivp`` (RK45) on the UNREDUCED coupled model (the unreduced FEM right-hand side above,
meshed with nodes at the stations, plus each module's continuous closed loop on the rotor's every
nodal DOF, ``physical_structure``) over ``--coupled-ivp-span`` s or ``--ivp-budget`` wall s,
whichever ends first (rated on the time reached). Prints both rates, their ratio and whether
the coupled batch reaches ``TARGET`` simulated s per wall s; where it does not, the same batch
without the modules (the FEM alone) and the rotors' cost per loop sub-step.

    python benchmarks/bench_fem.py [--runs 64] [--t-end 20] [--ivp-span 0.2]
                                   [--coupled-runs 16] [--coupled-ivp-span 0.02] [--ivp-budget 60]
"""
from __future__ import annotations

import argparse
import math
import time

import numpy as np
from scipy.integrate import RK45, solve_ivp

import dfwopt
from dfwopt.amb.gains import select_gains
from dfwopt.amb.model import prepare_rotor, rotor_from_sizing
from dfwopt.models import bits
from dfwopt.models.fem import assembly as fem
from dfwopt.models.rotor.loop import axis_params, closed_loop
from dfwopt.sizing.stage import size_and_verify
from dfwopt.sim import coupled, fem as fem_sim
from dfwopt.sim.levitation import initial_state
from dfwopt.models.bits import PDCBit, RollerConeBit
from dfwopt.core.units import rpm_to_rad_s

from _machine import machine

W0 = 100e3
IN, FT = 0.0254, 0.3048
#: centres of mass of the two rotor modules above the bit [m]
MODULE_DEPTHS = (5.0, 9.0)
#: the coupled batch's target [simulated s per wall s]
TARGET = 50.0


def _model():
    return fem.assemble(fem.seed_bha_spec(n_elements=16, bit_lateral="free"))


def _batch(sm, n_runs, t_end):
    speeds = rpm_to_rad_s(np.linspace(60.0, 200.0, n_runs))
    return fem_sim.simulate(sm, PDCBit(), speeds, static_load=W0, lateral=True, t_end=t_end,
                            record=False)


def _coupled_modules():
    """flywheel_1kwh's sized flywheel as the AMB stage levitates it: the flexible rotor of the
    sizing's design with its parts, reduced at the ``[amb.rotordynamics]`` cut-off, on the gain
    NLP's gains (the stage's accepted candidate; Table 5.7's gains leave this rotor's loop
    unstable), two modules at :data:`MODULE_DEPTHS`. Returns ``(spec, rotor, modules, gains)``."""
    p = dfwopt.load_problem("flywheel_1kwh")
    spec = p.amb
    rotor = prepare_rotor(spec, rotor_from_sizing(size_and_verify(p.sizing)))
    g = select_gains(spec, rotor)
    rp = axis_params(spec, "radial", g.radial_gp, g.radial_gd)
    ap = axis_params(spec, "axial", g.axial_gp, g.axial_gd)
    mods = [coupled.RotorModule(rotor, d, rp, ap, spec.spin_speed, eccentricity=spec.eccentricity,
                                v_sat=spec.voltage_limit, i_sat=spec.current_limit)
            for d in MODULE_DEPTHS]
    return spec, rotor, mods, g


def _coupled_batch(sm, mods, n_runs, t_end):
    """The AMB stage's drilling case (Table 5.7): the roller cone at 100 MN/m, 150-210 rpm
    around its 180 rpm, where the rotors levitate (a PDC bit at 60-200 rpm bit-bounces the
    FEM-BHA, saturates the axial amplifiers and drops every rotor within a second: a batch of
    mostly landed rotors would time the FEM alone)."""
    speeds = rpm_to_rad_s(np.linspace(150.0, 210.0, n_runs))
    return coupled.simulate(sm, RollerConeBit(formation_stiffness=100e6), speeds, modules=mods,
                            forces=True, static_load=W0, lateral=True, t_end=t_end,
                            record=False)


def _ivp_rate(model: fem.FEMModel, span: float, rpm: float = 150.0, modules=(),
              budget: float | None = None):
    """solve_ivp on the unreduced model: (simulated s per wall s, RHS calls, status, wall s,
    peak orbit radius at bearing A of every module [m] over the accepted steps, simulated s).

    ``budget`` [wall s]: step scipy's ``RK45`` (the solver ``solve_ivp(method="RK45")``
    steps, same tolerances) until ``span`` or until the budget is spent (status
    ``"budget"``), and rate the time reached.

    ``modules``: ``(RotorModule, ClosedLoop)`` pairs, the loop of
    :func:`dfwopt.models.rotor.loop.closed_loop` on the rotor's ``physical_structure()``: its
    stator input ``u`` the FEM's ``[x_A, y_A, x_B, y_B, u_z B]`` at the module's bearing nodes,
    the unbalance ``B_f Re(F e^{j Omega t})``, the amplifier's saturation ``B_d (sat(v_pa) -
    v_pa)`` and current limit, and the bearing force's reaction ``-(C_force x + D_force,u u)``
    on those FEM DOFs (docs/theory/coupled.md).
    """
    bit = PDCBit()
    lat = fem_sim.FEMLateral()
    bp = bit.kernel_parameters()
    n = model.n_dof
    M, K, C, G = model.M, model.K, model.C, model.G
    Minv = np.linalg.inv(M)
    dirs = model.dof_direction
    eT = (dirs == fem.TORSIONAL).astype(float)
    eA = (dirs == fem.AXIAL).astype(float)
    J = float(eT @ M @ eT)
    c_abs = np.where(dirs == fem.TORSIONAL, C @ eT, 0.0)
    w_d = rpm_to_rad_s(rpm)
    f0 = model.static_forces(W0) - w_d * c_abs
    ba, bt = model.bit_axial, model.bit_torsional
    ux = model.dof_map[:, 0]
    uy = model.dof_map[:, 1]
    uz = model.dof_map[:, 2]
    tz = model.dof_map[:, 5]
    free = ux >= 0
    rad = 0.5 * model.node_outer_diameters
    clear = bit.radius - rad
    clear[0] = lat.bit_clearance
    mu = np.where(np.arange(model.n_nodes) == 0, lat.bit_wall_friction, lat.wall_friction)
    sm = fem_sim.prepare(model, lateral=True)
    me = sm.node_mass * lat.eccentricity
    sina = math.sin(lat.wob_inclination)
    # steady start: the static deflection under W_0 and the steady bit loads (full model)
    ss = bit.steady_state(W0, w_d)
    wob0, tob0, rop = ss["wob_n"], ss["tob_n_m"], ss["rop_m_per_s"]
    F = f0.copy()
    F[ba] -= wob0 / math.cos(lat.wob_inclination)
    F[bt] -= tob0
    q0 = np.linalg.lstsq(K, F, rcond=None)[0]
    q0 -= q0[ba] * eA
    th0 = -q0[bt]
    v0 = rop * eA + 1e-3 * eA
    mods = []
    for m, loop in modules:
        a, b = m.stations()
        na, nb = model.node_at(a), model.node_at(b)
        dm = model.dof_map
        idx = np.array([dm[na, 0], dm[na, 1], dm[nb, 0], dm[nb, 1], dm[nb, 2]])
        mods.append((idx, loop.A, loop.B["u"], loop.B["f"][:, :2], loop.B["d"], loop.C["v_pa"],
                     loop.C["force"], loop.d("force", "u"), loop.current_index,
                     m.rotor.mass * m.eccentricity * m.spin ** 2, m.spin, m.v_sat, m.i_sat,
                     loop.n))
    Ht, Hx, Hp = [-1.0], [-rop * 1.0], [-w_d * 1.0]   # history before t = 0 (linear)
    Ht.insert(0, -100.0)
    Hx.insert(0, -rop * 100.0)
    Hp.insert(0, -w_d * 100.0)
    calls = [0]

    def rhs(t, y):
        calls[0] += 1
        q, v = y[:n], y[n:2 * n]
        phi = th0 + w_d * t + q[bt]
        w = w_d + v[bt]
        xb = q[ba]
        if t > Ht[-1]:
            Ht.append(t)
            Hx.append(xb)
            Hp.append(max(phi, Hp[-1]))
        target = phi - 2 * math.pi / bit.n_blades
        xd = float(np.interp(target, Hp, Hx))
        d = bit.n_blades * (xb - xd)
        wob, tob, _ = bits.pdc_forces(bp, 0, d, w)
        f = f0.copy()
        f[ba] -= wob * math.cos(lat.wob_inclination)
        f[bt] -= tob
        # lateral: unbalance, tilted WOB, wellbore contact with friction at every free node
        x = np.where(free, q[np.maximum(ux, 0)], 0.0)
        yy = np.where(free, q[np.maximum(uy, 0)], 0.0)
        vx = np.where(free, v[np.maximum(ux, 0)], 0.0)
        vy = np.where(free, v[np.maximum(uy, 0)], 0.0)
        ph = th0 + w_d * t + np.where(tz >= 0, q[np.maximum(tz, 0)], 0.0)
        wn = w_d + np.where(tz >= 0, v[np.maximum(tz, 0)], 0.0)
        fx = me * wn * wn * np.cos(ph)
        fy = me * wn * wn * np.sin(ph)
        fx[0] += wob * sina * math.cos(phi)
        fy[0] += wob * sina * math.sin(phi)
        r = np.sqrt(x * x + yy * yy)
        on = free & (r > clear)
        if on.any():
            rr = r[on]
            ex, ey = x[on] / rr, yy[on] / rr
            fn = lat.contact_stiffness * (rr - clear[on])
            vz = v[uz[on]]
            vs = -vx[on] * ey + vy[on] * ex + rad[on] * wn[on]
            den = np.sqrt(vs * vs + vz * vz + lat.friction_regularisation ** 2)
            ft = -mu[on] * fn * vs / den
            fz = -mu[on] * fn * vz / den
            fx[on] += -fn * ex - ft * ey
            fy[on] += -fn * ey + ft * ex
            np.add.at(f, tz[on][tz[on] >= 0], (rad[on] * ft)[tz[on] >= 0])
            np.add.at(f, uz[on], fz)
        f[ux[free]] += fx[free]
        f[uy[free]] += fy[free]
        # the rotor modules: their loops, and the bearing forces' reaction on the collar
        dxs, o = [], 2 * n
        for idx, A, Bu, Bf, Bd, Cv, Cf, Dfu, icur, fu, spin, vsat, isat, nl in mods:
            x = y[o:o + nl]
            u = q[idx]
            vpa = Cv @ x
            dx = (A @ x + Bu @ u + Bf @ (fu * np.array([math.cos(spin * t), math.sin(spin * t)]))
                  + Bd @ (np.clip(vpa, -vsat, vsat) - vpa))
            at = (np.abs(x[icur]) >= isat) & (np.sign(dx[icur]) == np.sign(x[icur]))
            dx[icur[at]] = 0.0  # current limit
            f[idx] -= Cf @ x + Dfu @ u
            dxs.append(dx)
            o += nl
        omega = w_d + float(eT @ M @ v) / J
        a = Minv @ (f - K @ q - (C + omega * G) @ v)
        return np.concatenate([v, a, *dxs])

    x0 = [initial_state(loop, m.rotor, m.spin, m.eccentricity, q0[d[0]], v0[d[0]])
          for (m, loop), d in zip(modules, mods)]
    y0 = np.concatenate([q0, v0, *x0])
    t0 = time.perf_counter()
    if budget is None:
        sol = solve_ivp(rhs, (0.0, span), y0, method="RK45", rtol=1e-6, atol=1e-9)
        wall = time.perf_counter() - t0
        t_done, status, ys = span, sol.status, sol.y
    else:
        solver = RK45(rhs, 0.0, y0, span, rtol=1e-6, atol=1e-9)
        ys = [y0]
        while solver.status == "running" and time.perf_counter() - t0 < budget:
            solver.step()
            ys.append(solver.y)
        wall = time.perf_counter() - t0
        t_done, ys = solver.t, np.array(ys).T
        status = {"finished": 0, "failed": -1}.get(solver.status, "budget")
    peaks, o = [], 2 * n
    for (m, loop), d in zip(modules, mods):
        yrel = loop.C["y_rel"] @ ys[o:o + loop.n] - ys[d[0]]
        peaks.append(float(np.hypot(yrel[0], yrel[1]).max()))
        o += loop.n
    return t_done / wall, calls[0], status, wall, peaks, t_done


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=64)
    ap.add_argument("--t-end", type=float, default=20.0)
    ap.add_argument("--ivp-span", type=float, default=0.2)
    ap.add_argument("--coupled-runs", type=int, default=16)
    ap.add_argument("--coupled-ivp-span", type=float, default=0.02)
    ap.add_argument("--ivp-budget", type=float, default=60.0,
                    help="wall s at most for the coupled RK45 baseline (rated on the time reached)")
    a = ap.parse_args(argv)
    model = _model()
    t0 = time.perf_counter()
    sm = fem_sim.prepare(model, lateral=True)
    t_prep = time.perf_counter() - t0
    _batch(sm, 2, 0.05)  # compile (or load the numba cache) outside the timing
    t0, c0 = time.perf_counter(), time.process_time()
    res = _batch(sm, a.runs, a.t_end)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    rate = a.runs * a.t_end / wall
    ivp_rate, calls, status, ivp_wall, _, _ = _ivp_rate(model, a.ivp_span)
    print(f"FEM-BHA: {model.n_dof} DOFs, reduced to {sm.rA} axial-torsional + {sm.rL} lateral "
          f"coordinates in {t_prep:.2f} s")
    print(f"batch: {a.runs} runs x {a.t_end:g} s (dt {res.dt * 1e3:.3g} ms, lateral + contact, "
          f"contact in {np.mean(res.contact_fraction[np.isfinite(res.contact_fraction)]):.0%} "
          f"of the steps) in {wall:.2f} s -> {rate:,.1f} simulated s per wall s "
          f"({int(res.diverged.sum())} diverged; CPU {cpu:.2f} s -> "
          f"{a.runs * a.t_end / cpu:,.1f} simulated s per CPU s)")
    print(f"solve_ivp (RK45, unreduced, Python RHS): {a.ivp_span:g} s simulated in "
          f"{ivp_wall:.2f} s ({calls} RHS calls, status {status}) -> {ivp_rate:,.3f} simulated "
          f"s per wall s")
    print(f"ratio batch / solve_ivp: {rate / ivp_rate:,.0f}   ({machine()})")
    _coupled_benchmark(a.coupled_runs, a.t_end, a.coupled_ivp_span, a.ivp_budget)


def _coupled_benchmark(n_runs, t_end, ivp_span, ivp_budget):
    """The coupled FEM-BHA + two rotor modules against solve_ivp on its unreduced model (module
    docstring); prints the figures."""
    spec, rotor, mods, g = _coupled_modules()
    # the reduced model reads the stations through the elements' shape functions (today's mesh,
    # today's step); the unreduced baseline has nodes at the stations (its bearing DOFs)
    # the bit pinned laterally in its gauge hole, as the [drilling] FEM-BHA of the AMB stage's
    # case (a free bit whirls the collar 60 mm in the hole: the rotors saturate and touch down)
    sm = fem_sim.prepare(fem.assemble(fem.seed_bha_spec(n_elements=16)), lateral=True)
    model = fem.assemble(fem.seed_bha_spec(n_elements=16,
                                           station_depths=coupled.station_depths(mods)))
    st = rotor.structure()
    n_bend = sum(nm.startswith("bending") for nm in st.names)
    om, _ = rotor.plane_modes()
    f_lat = om[2:] / (2 * math.pi)                  # the free-free bending modes [Hz]
    above = f_lat[f_lat >= rotor.cutoff_hz]
    phys = rotor.physical_structure()
    loops = [(m, closed_loop(phys, m.radial, m.axial, m.spin)) for m in mods]
    n_full = loops[0][1].n
    _coupled_batch(sm, mods, 2, 0.05)  # compile (or load the numba cache) outside the timing
    t0, c0 = time.perf_counter(), time.process_time()
    r = _coupled_batch(sm, mods, n_runs, t_end)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    rate = n_runs * t_end / wall
    n_loop = r.meta["loop_states"]
    print(f"coupled: FEM-BHA of {sm.model.n_dof} DOFs ({len(mods)} rotor modules, centres of "
          f"mass {', '.join(f'{m.depth:g}' for m in mods)} m above the bit, their stations read "
          f"through the elements' shape functions), reduced to {sm.rA} + {sm.rL} coordinates; each module flywheel_1kwh's sized rotor "
          f"({rotor.mass:.1f} kg, {rotor.n_nodes} nodes) reduced at the cut-off "
          f"{rotor.cutoff_hz:,.0f} Hz = {spec.rotordynamics.cutoff_factor:g} x "
          f"{spec.spin_frequency_hz:,.0f} Hz spin: {n_bend} bending modes kept (up to "
          f"{f_lat[n_bend - 1]:,.0f} Hz"
          + (f", next {above[0]:,.0f} Hz reduced away" if above.size else "")
          + f"), {len(st.axial_q)} axial, {n_loop} loop states per module "
          f"(unreduced: {phys.nq} DOFs, {n_full} loop states)")
    nd = int(r.fem.diverged.sum())
    ttd = r.touchdown_time_s[np.isfinite(r.touchdown_time_s)]
    ntd = ttd.size
    when = (f" (first at {ttd.min():.3g} s, median {np.median(ttd):.3g} s: on the catcher "
            f"bearings they leave the loop)" if ntd else "")
    print(f"coupled batch: {n_runs} runs x {t_end:g} s (roller cone, 100 MN/m, 150-210 rpm, "
          f"lateral + contact, "
          f"{spec.spin_speed * 30 / math.pi:,.0f} rpm spin, unbalance, forces "
          f"on; FEM dt {r.meta['dt_s'] * 1e3:.3g} ms, {r.substeps} loop sub-steps of "
          f"{r.rotor_step * 1e6:.3g} us, each {r.meta['refine']} fine steps near the "
          f"amplifier's limits; amplifiers saturated {r.saturation_time_s.sum():.3g} rotor-s) in {wall:.2f} s -> {rate:,.1f} simulated s per wall s "
          f"(CPU {cpu:.2f} s -> {n_runs * t_end / cpu:,.1f} simulated s per CPU s; {nd} "
          f"diverged, {ntd} of {r.touchdown_time_s.size} rotors touched down{when}, peak orbit "
          f"{np.nanmax(r.peak_orbit_m) * 1e6:,.3g} um)")
    print(f"target >= {TARGET:g} simulated s per wall s: {'met' if rate >= TARGET else 'NOT met'}"
          f"   ({machine()})", flush=True)
    if rate < TARGET:
        t0 = time.perf_counter()
        r0 = _coupled_batch(sm, [], n_runs, t_end)
        wall0 = time.perf_counter() - t0
        # the loop sub-steps taken: a rotor that touched down takes none after it
        n_sub = int(np.round(np.where(np.isfinite(r.touchdown_time_s), r.touchdown_time_s,
                                      t_end) / r.rotor_step).sum())
        per = (wall - wall0) / n_sub
        print(f"where the time goes: the same batch without the modules (FEM alone, FEM dt "
              f"{r0.meta['dt_s'] * 1e3:.3g} ms) {wall0:.2f} s ({n_runs * t_end / wall0:,.1f} "
              f"simulated s per wall s); the {len(mods)} modules add {wall - wall0:.2f} s = "
              f"{per * 1e9:,.0f} wall ns per loop sub-step of one module ({n_sub:,} sub-steps of "
              f"{n_loop} states taken)", flush=True)
    ivp_rate, calls, status, ivp_wall, ivp_peaks, ivp_t = _ivp_rate(model, ivp_span,
                                                                     modules=loops,
                                                                     budget=ivp_budget)
    print(f"solve_ivp (scipy RK45, rtol 1e-6, unreduced coupled model, Python RHS, "
          f"{2 * model.n_dof} + {len(loops)} x {n_full} states): {ivp_t:.3g} of {ivp_span:g} s "
          f"simulated in {ivp_wall:.2f} s ({calls} RHS calls, status {status}; peak orbit A "
          f"{', '.join(f'{1e6 * p_:.3g}' for p_ in ivp_peaks)} um) -> {ivp_rate:.3g} "
          f"simulated s per wall s")
    print(f"ratio coupled / solve_ivp: {rate / ivp_rate:,.0f}   ({machine()})")


if __name__ == "__main__":
    main()
