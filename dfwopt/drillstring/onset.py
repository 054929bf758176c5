"""Onset speed of bit-bounce by batched bisection on a simulator (lumped or FEM).

The onset is the speed above which the tested speeds are stable: each round places
``per_round`` speeds inside every open bracket (lo unstable, hi stable), all brackets of a round
in one simulator call, and keeps the sub-interval just above the highest unstable speed. The
stability rule belongs to the caller (``stable``), so the lumped study and the FEM simulator
share the bracketing and differ only in what they simulate.
"""
from __future__ import annotations

import numpy as np

__all__ = ["bisect_onset"]


def bisect_onset(stable, lo_rpm, hi_rpm, per_round: int, tol_rpm: float):
    """Batched bisection of C onset brackets.

    Parameters
    ----------
    stable : callable
        ``stable(rows, speeds_rpm) -> (len(rows), S) bool``: True where the run of bracket
        ``rows[i]`` at ``speeds_rpm[i, j]`` [rev/min] is stable. Called once for the end points
        (all rows) and once per round (the brackets still open).
    lo_rpm, hi_rpm : (C,) array_like
        Initial brackets [rev/min], 0 < lo < hi.
    per_round : int
        Speeds per bracket and round (>= 1).
    tol_rpm : float
        Bracket width at which a bracket closes [rev/min] (> 0).

    Returns
    -------
    onset, lo, hi : (C,) ndarray
        Mid-point of the final bracket (nan where the initial bracket was not (unstable,
        stable)) and the final bracket [rev/min].
    ok : (C,) bool ndarray
        The initial bracket was (unstable, stable).
    rounds : int
        Bisection rounds after the end-point check.
    """
    lo = np.array(lo_rpm, dtype=float, ndmin=1)
    hi = np.array(hi_rpm, dtype=float, ndmin=1)
    if lo.shape != hi.shape or not np.all((0 < lo) & (lo < hi)):
        raise ValueError("lo_rpm, hi_rpm: need 0 < lo < hi for every stiffness")
    if per_round < 1:
        raise ValueError(f"per_round: must be >= 1, got {per_round}")
    if not tol_rpm > 0:
        raise ValueError(f"tol_rpm: must be > 0, got {tol_rpm}")
    ends = stable(np.arange(lo.size), np.stack([lo, hi], axis=1))
    ok = ~ends[:, 0] & ends[:, 1]
    frac = np.arange(1, per_round + 1) / (per_round + 1)
    rounds = 0
    while np.any(ok & (hi - lo > tol_rpm)):
        idx = np.flatnonzero(ok & (hi - lo > tol_rpm))
        grid = lo[idx, None] + (hi - lo)[idx, None] * frac[None, :]
        unst = ~stable(idx, grid)
        rounds += 1
        # highest unstable grid speed j (-1: none): new bracket (grid[j], grid[j+1])
        j = np.where(unst.any(axis=1), per_round - 1 - np.argmax(unst[:, ::-1], axis=1), -1)
        ext = np.concatenate([lo[idx, None], grid, hi[idx, None]], axis=1)
        lo[idx] = np.take_along_axis(ext, (j + 1)[:, None], 1)[:, 0]
        hi[idx] = np.take_along_axis(ext, (j + 2)[:, None], 1)[:, 0]
    return np.where(ok, 0.5 * (lo + hi), np.nan), lo, hi, ok, rounds
