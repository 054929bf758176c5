"""Lyapunov certificate of a decay rate: the LMI ``A^T P + P A + 2 alpha P < 0``, ``P > 0``.

Solved with cvxpy + Clarabel in well-conditioned coordinates: ``A`` diagonally balanced
(``A_1 = D_1^-1 A D_1``), its real Schur form ``A_1 = Z U Z^T`` (Z orthogonal), balanced
again, ``A_b = D_2^-1 U D_2`` (:func:`scipy.linalg.matrix_balance`, powers of two). The
loop's eigenvalues span 7 .. 3e4 1/s and its entries 1 .. 1e13, so the LMI in the original
coordinates is beyond the solver; the LMI is invariant under the congruence
``P = T^-T P_b T^-1``, ``T = D_1 Z D_2``. The transformation's rounding error ``E``
(``D_2^-1 Z^T A_1 Z D_2 = A_b + E``) is computed and the re-check below absorbs it
(``+ 2 |P_b| |E|``). Normalised as ``P_b >= I``,
``A_b^T P_b + P_b A_b + 2 alpha P_b <= -I``, minimising ``lambda_max(P_b)``. Then every
trajectory satisfies ``V' <= -(2 alpha + 1 / lambda_max) V`` for ``V = x^T P_b x``, so the
certified decay rate is ``alpha + 1 / (2 lambda_max(P_b))``. The returned ``P_b`` and the
LMI are re-checked by symmetric eigenvalues (numpy) with a strict margin: the solver's
word alone is not accepted.

The subsystems are certified separately (axial; radial with gyroscopics), which keeps each
LMI small (Clarabel is practical to about 50 states here).
"""
from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg

__all__ = ["Certificate", "certify_decay_rate", "certify_decay_rate_split"]


@dataclass(frozen=True)
class Certificate:
    """Outcome of :func:`certify_decay_rate`.

    ``margin_per_s`` is the certified decay rate in excess of ``alpha`` (> 0 when passed);
    ``lmi_max_eig`` (including the transformation error term) and ``p_min_eig`` are the numpy
    re-check of the returned ``P_b``; ``schur_residual`` is ``|E| / |A_b|``.
    """

    passed: bool
    alpha_per_s: float
    certified_decay_rate_per_s: float
    margin_per_s: float
    lmi_max_eig: float
    p_min_eig: float
    p_max_eig: float
    n_states: int
    solver_status: str
    solve_time_s: float
    schur_residual: float = 0.0

    def to_dict(self) -> dict:
        return {"method": "lyapunov_lmi_cvxpy_clarabel", "passed": self.passed,
                "alpha_per_s": self.alpha_per_s,
                "certified_decay_rate_per_s": self.certified_decay_rate_per_s,
                "margin_per_s": self.margin_per_s, "lmi_max_eig": self.lmi_max_eig,
                "p_min_eig": self.p_min_eig, "p_max_eig": self.p_max_eig,
                "n_states": self.n_states, "solver_status": self.solver_status,
                "solve_time_s": self.solve_time_s, "schur_residual": self.schur_residual}


def certify_decay_rate(A: np.ndarray, alpha: float, *, check_tol: float = 0.5) -> Certificate:
    """Certify ``Re(eig(A)) <= -alpha`` by a Lyapunov LMI (see the module docstring).

    Parameters
    ----------
    A : ndarray, shape (n, n)
        State matrix [1/s].
    alpha : float
        Decay rate to certify [1/s], >= 0.
    check_tol : float
        Strictness of the re-check: ``lambda_max(LMI) <= -check_tol`` and
        ``lambda_min(P_b) >= check_tol`` (the normalisation asks for -1 and 1).
    """
    A = np.asarray(A, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or not np.all(np.isfinite(A)):
        raise ValueError("A must be a finite square matrix")
    if not alpha >= 0:
        raise ValueError(f"alpha must be >= 0, got {alpha!r}")
    n = A.shape[0]
    # 1. balance A (powers of two: exact), 2. real Schur form, 3. balance U (grading the
    # strictly upper part down). Balancing first matters: the raw loop has entries up to 1e13
    # and repeated (x/y) eigenvalues, whose Schur form would be wrong by O(1e2) 1/s.
    A1, _ = scipy.linalg.matrix_balance(A, permute=False)
    U, Z = scipy.linalg.schur(A1, output="real")
    _, (d2, _) = scipy.linalg.matrix_balance(U, permute=False, separate=True)
    Ab = U * d2[None, :] / d2[:, None]
    # the matrix actually certified is Ab; the loop's in these coordinates is Ab + E
    E = (Z.T @ A1 @ Z) * d2[None, :] / d2[:, None] - Ab
    e_norm = float(np.linalg.norm(E, 2))
    schur_residual = e_norm / max(float(np.linalg.norm(Ab, 2)), 1e-300)
    Pb, status, dt = _lmi(Ab, alpha)
    if Pb is None:
        nan = float("nan")
        return Certificate(False, float(alpha), nan, nan, nan, nan, nan, n, status, dt,
                           schur_residual)
    ok, margin, lmi_max, pmin, pmax = _recheck(Ab, Pb, alpha, e_norm, check_tol)
    return Certificate(bool(ok), float(alpha), float(alpha + margin), float(margin), lmi_max,
                       pmin, pmax, n, status, dt, schur_residual)


def _recheck(Ab: np.ndarray, P: np.ndarray, alpha: float, e_norm: float, check_tol: float):
    """Re-check a solved LMI in double precision: ``(ok, margin, lmi_robust, p_min, p_max)``.

    Robust to the transformation error E: (Ab+E)^T P + P (Ab+E) + 2 a P <= lmi_max + 2|P||E|;
    the certified rate follows from LMI <= lmi_robust I <= (lmi_robust / p_max) P."""
    L = Ab.T @ P + P @ Ab + 2.0 * alpha * P
    lmi_max = float(np.linalg.eigvalsh(0.5 * (L + L.T)).max())
    pe = np.linalg.eigvalsh(P)
    pmin, pmax = float(pe.min()), float(pe.max())
    lmi_robust = lmi_max + 2.0 * pmax * e_norm
    ok = lmi_robust <= -check_tol and pmin >= check_tol
    margin = -lmi_robust / (2.0 * pmax) if pmax > 0 else float("nan")
    return ok, margin, lmi_robust, pmin, pmax


def _lmi(Ab: np.ndarray, alpha: float):
    """Solve the normalised LMI of the module docstring for ``Ab``: ``(P_b or None, status,
    seconds)``."""
    import cvxpy as cp
    n = Ab.shape[0]
    P = cp.Variable((n, n), symmetric=True)
    t = cp.Variable()
    Ia = np.eye(n)
    lmi = Ab.T @ P + P @ Ab + 2.0 * alpha * P
    prob = cp.Problem(cp.Minimize(t), [P >> Ia, 0.5 * (lmi + lmi.T) << -Ia, P << t * Ia])
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            prob.solve(solver=cp.CLARABEL)
        status = str(prob.status)
    except cp.error.SolverError as exc:
        status = f"solver_error: {exc}"
    dt = time.perf_counter() - t0
    if P.value is None:
        return None, status, dt
    return 0.5 * (P.value + P.value.T), status, dt


def certify_decay_rate_split(A: np.ndarray, select, alphas, *, check_tol: float = 0.5):
    """Certify a loop whose modes need different decay rates, by decoupled subsystems.

    ``select(lambda) -> bool`` picks the eigenvalues of group 1 (e.g. the bending modes), the
    rest are group 2; ``alphas = (alpha_1, alpha_2)``. The balanced matrix's real Schur form
    is ordered (group 1 first) and block-diagonalised by the Sylvester equation
    ``U_11 X - X U_22 = -U_12`` (``T = [[I, X], [0, I]]``); each block, balanced again, gets its
    own small LMI (Clarabel: two SDPs of the blocks' sizes instead of one of the whole). The
    block-diagonal ``P = diag(P_1, P_2)`` is then re-checked on the *whole* transformed matrix,
    its transformation residual ``E`` included as in :func:`certify_decay_rate`, so the result
    certifies the whole loop at ``min(alpha_1, alpha_2)`` (and each group at its own rate up
    to the coupling ``E``).

    Returns
    -------
    Certificate
        ``n_states`` is the whole size; ``solver_status`` joins the blocks' statuses with their
        sizes.
    """
    A = np.asarray(A, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or not np.all(np.isfinite(A)):
        raise ValueError("A must be a finite square matrix")
    a1, a2 = (float(a) for a in alphas)
    if not (a1 >= 0 and a2 >= 0):
        raise ValueError(f"alphas must be >= 0, got {alphas!r}")
    n = A.shape[0]
    A1, _ = scipy.linalg.matrix_balance(A, permute=False)
    U, Z, k = scipy.linalg.schur(A1, output="real", sort=lambda re, im: bool(
        select(complex(re, im))))
    if k in (0, n):   # one group only: the plain certificate
        return certify_decay_rate(A, a1 if k == n else a2, check_tol=check_tol)
    X = scipy.linalg.solve_sylvester(U[:k, :k], -U[k:, k:], -U[:k, k:])
    T = np.eye(n)
    T[:k, k:] = X
    Ti = np.eye(n)
    Ti[:k, k:] = -X
    B = Ti @ U @ T
    blocks, scales = [], []
    for sl in (slice(0, k), slice(k, n)):
        _, (d, _) = scipy.linalg.matrix_balance(B[sl, sl], permute=False, separate=True)
        scales.append(d)
        blocks.append(B[sl, sl] * d[None, :] / d[:, None])
    d = np.concatenate(scales)
    Ab = np.zeros((n, n))
    Ab[:k, :k], Ab[k:, k:] = blocks
    # the loop in these coordinates, exactly as computed: Ab + E
    full = (Ti @ (Z.T @ A1 @ Z) @ T) * d[None, :] / d[:, None]
    E = full - Ab
    e_norm = float(np.linalg.norm(E, 2))
    Ps, statuses, dt = [], [], 0.0
    for blk, a in zip(blocks, (a1, a2)):
        Pb, st, t = _lmi(blk, a)
        dt += t
        statuses.append(f"{st} ({blk.shape[0]} states)")
        if Pb is None:
            nan = float("nan")
            return Certificate(False, min(a1, a2), nan, nan, nan, nan, nan, n,
                               "; ".join(statuses), dt, e_norm / max(
                                   float(np.linalg.norm(Ab, 2)), 1e-300))
        Ps.append(Pb)
    P = np.zeros((n, n))
    P[:k, :k], P[k:, k:] = Ps
    alpha = min(a1, a2)
    ok, margin, lmi_robust, pmin, pmax = _recheck(Ab, P, alpha, e_norm, check_tol)
    return Certificate(bool(ok), alpha, float(alpha + margin), float(margin), lmi_robust, pmin,
                       pmax, n, "; ".join(statuses), dt,
                       e_norm / max(float(np.linalg.norm(Ab, 2)), 1e-300))
