"""Newton steps per second of the periodic-orbit shooting: batched Jacobian vs one flow call per
column.

On the subcritical delayed oscillator of tests/test_bifurcation.py
(y'' + 0.2 y' + y = -k y(t - 1) + 0.5 y'^3 - y'^5, history sampled at n points per delay by the
test helper tests/_delay_flow.py, state size N = 2 (n + 2)), an orbit of the unstable small
branch (amplitude eps from the Hopf point) is perturbed by 1 % and Newton is run with a
tolerance it cannot meet, so that every step does the same work: one forward-difference
Jacobian of N + 2 runs and one linear solve.

(a) production: the N + 2 runs as ONE batched flow call per step (``batched=True``);
(b) baseline: the same N + 2 runs as N + 2 flow calls of one run each (``batched=False``),
    the same code otherwise, so the two give the same iterates.

A Newton step here is one evaluation of the Newton matrix (the last one of a run is not followed
by a solve). Both are measured in this run; the ratio is (a) / (b).

Then the same on the lumped drilling model (:mod:`dfwopt.analysis.bit_bounce`: the Table 5.1
BHA's bounce cycle at 140 rpm and 134.4 MN/m), and one branch of ``--orbits`` orbits from its
Hopf point timed (the target: 40 orbits through the grazing in under 60 s on 2 cores).

Run: python benchmarks/bench_bifurcation.py [--steps 6] [--baseline-steps 2] [--n 40]
     [--orbits 40] [--no-drilling]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from _delay_flow import DelayFlow, oscillator       # noqa: E402  (the test equations)
from _machine import machine                        # noqa: E402

from dfwopt.analysis import bifurcation as bf      # noqa: E402

ZETA, TAU, C3, C5 = 0.1, 1.0, 0.5, 1.0


def newton_rate(flow, orb, steps: int, batched: bool) -> tuple[float, int]:
    """Newton steps per second from a 1 % perturbation of ``orb`` (``steps`` >= 2
    evaluations)."""
    phase = bf.orthogonal(orb.u, orb.flow_direction)
    t0 = time.perf_counter()
    r = bf.periodic_orbit(flow, 1.01 * orb.u, orb.T, orb.p, phase=phase, tol=1e-300,
                          max_iter=steps - 1, n_samples=0, batched=batched)
    dt = time.perf_counter() - t0
    return steps / dt, r.iterations + 1


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=6)
    ap.add_argument("--baseline-steps", type=int, default=2)
    ap.add_argument("--n", type=int, default=40, help="history samples per delay")
    ap.add_argument("--eps", type=float, default=0.2, help="orbit amplitude from the Hopf point")
    ap.add_argument("--orbits", type=int, default=40, help="orbits of the drilling branch")
    ap.add_argument("--no-drilling", action="store_true", help="the oscillator only")
    args = ap.parse_args()
    if min(args.steps, args.baseline_steps) < 2:
        ap.error("--steps and --baseline-steps: at least 2")
    print(machine())
    f = oscillator(ZETA, C3, C5)
    flow = DelayFlow(f, 2, TAU, args.n)
    nf = bf.hopf_normal_form(f, np.zeros(2), 0.24, TAU, 1.06)
    q = bf.eigenfunction_state(nf.q, nf.omega, flow.lags, flow.index)
    start = bf.hopf_start(flow, nf.p0, nf.omega, q, eps=args.eps).orbit
    if not start.converged:
        raise SystemExit(f"the starting orbit did not converge: {start.reason}")
    N = start.u.size
    print(f"oscillator orbit: k = {start.p:.6f}, T = {start.T:.5f} s, amplitude "
          f"{start.amplitude:.4f}, N = {N} state components, {N + 2} runs per Newton step, "
          f"{int(np.ceil(start.T / flow.h))} integration steps per run")
    newton_rate(flow, start, 2, True)                       # warm-up
    rate_a, na = newton_rate(flow, start, args.steps, True)
    rate_b, nb = newton_rate(flow, start, args.baseline_steps, False)
    print(f"(a) batched Jacobian, one flow call of {N + 2} runs per step: "
          f"{rate_a:.2f} Newton steps/s ({na} steps)")
    print(f"(b) per-column Jacobian, {N + 2} flow calls of 1 run per step: "
          f"{rate_b:.3f} Newton steps/s ({nb} steps)")
    print(f"ratio (a)/(b): {rate_a / rate_b:.1f}x")
    if not args.no_drilling:
        drilling(args)


def drilling(args):
    """The same two Jacobians on the lumped drilling model (the Table 5.1 BHA at 134.4 MN/m,
    its bounce cycle at 140 rpm), and one branch from the Hopf point timed."""
    import math
    from dfwopt.analysis import bit_bounce as bb
    from dfwopt.models.bits import PDCBit
    from dfwopt.models.lumped.params import BHA
    kc = 134.4e6
    br = bb.continue_in(BHA(), PDCBit(), speed_rpm=140.0, formation_stiffness_n_per_m=kc,
                        p_range=(139.0, 141.0), max_points=1)
    flow, orb = br.flow, br.branch.orbits[0]
    print(f"drilling bounce cycle at 140 rpm: T = {orb.T:.5f} s, amplitude "
          f"{1e3 * br.amplitude_m_per_s()[0]:.2f} mm/s, N = {flow.N} state components, "
          f"{flow.N + 2} runs of {flow.steps} RK4 steps per Newton step")
    rate_a, na = newton_rate(flow, orb, args.steps, True)
    rate_b, nb = newton_rate(flow, orb, args.baseline_steps, False)
    print(f"(a) batched: {rate_a:.2f} Newton steps/s ({na} steps); (b) per column: "
          f"{rate_b:.3f} Newton steps/s ({nb} steps); ratio (a)/(b): {rate_a / rate_b:.1f}x")
    h = bb.hopf_points(BHA(), PDCBit(), kc, onset_only=True)[0]
    fl = bb.BitBounceFlow(BHA(), PDCBit().with_stiffness(kc), speed_rpm=h.speed_rpm,
                          formation_stiffness_n_per_m=kc, period_s=2 * math.pi / h.omega)
    b = bb.bounce_branch(fl, h, (100.0, 220.0), max_points=args.orbits)
    print(f"branch from the Hopf point at {h.speed_rpm:.2f} rpm: {len(b.branch.orbits)} orbits "
          f"to {b.branch.p.max():.1f} rpm (grazing included) in {b.wall_s:.1f} s "
          f"({len(b.branch.orbits) / b.wall_s:.2f} orbits/s)")


if __name__ == "__main__":
    main()
