"""Buckling of the finite-element string under its static axial load (docs/theory/fem.md).

The lateral stiffness of the loaded string is ``K_0 + K_B + W K_W`` (:class:`~dfwopt.models.fem.
assembly.AxialLoad`): ``K_0`` the elastic elements with the always-engaged stabilisers, the
proof masses' springs and the pinned ends; ``K_B`` the geometric stiffness of the tension the
buoyed weight puts into the string (fixed: the string's weight does not change with the WOB);
``K_W`` the geometric stiffness per newton of WOB (the compression W adds along the whole
string, negative semi-definite; :func:`dfwopt.models.timoshenko.geometric_stiffness`). The
critical WOB is the smallest W at which it is singular, the generalised eigenproblem

    (K_0 + K_B) phi = W_cr (-K_W) phi,

Lubinski's (1950) first-order buckling of a string standing on its bit in its supports, before
it reaches the wellbore wall (the wall and the stabilisers with a clearance are contacts, not
part of K). Only the lateral block enters (the axial and torsional blocks carry no geometric
stiffness). Rigid lateral translations, which neither side loads, are projected out; a string
with nothing to hold it laterally (both ends free, no stabiliser) tips over under any
compression, W_cr = 0. The margin is W_cr over the model's W_0.

The result is a property of the string and its W_0, the same whether the model's K contains
the geometric stiffness (:attr:`~dfwopt.models.fem.assembly.FEMModel.has_geometric_stiffness`)
or not.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from dfwopt.models.fem.assembly import LATERAL, FEMModel

__all__ = ["BucklingMargin", "buckling_margin", "critical_wob", "lateral_pencil"]


@dataclass(frozen=True)
class BucklingMargin:
    """The string's buckling under its static axial load (module docstring).

    Attributes
    ----------
    critical_wob_n : float
        W_cr [N]: the WOB at which the string buckles (inf: never, e.g. no part of it can be
        compressed; 0: it has no lateral support).
    static_load_n : float
        W_0 [N] the model is loaded with.
    margin_ratio : float
        W_cr / W_0 (inf for W_0 = 0); below 1 the string is buckled at W_0.
    neutral_point_m : float
        Height above the bit [m] of the neutral point at W_0 (inf: compressed to the top).
    critical_neutral_point_m : float
        The neutral point at W_cr [m].
    mode_peak_depth_m : float
        Height above the bit [m] of the buckling mode's largest lateral deflection (nan when
        W_cr is not finite and positive).
    geometric_stiffness : bool
        Whether the model's K contains the geometric stiffness at W_0.
    """

    critical_wob_n: float
    static_load_n: float
    margin_ratio: float
    neutral_point_m: float
    critical_neutral_point_m: float
    mode_peak_depth_m: float
    geometric_stiffness: bool

    @property
    def buckled(self) -> bool:
        """True when W_0 reaches the critical WOB (margin <= 1)."""
        return self.margin_ratio <= 1.0

    def to_dict(self) -> dict:
        """The ``<stage>.buckling`` entry of result.json (SI; non-finite values as None)."""
        fin = lambda x: float(x) if math.isfinite(x) else None       # noqa: E731 (JSON)
        return {"critical_wob_n": fin(self.critical_wob_n),
                "static_load_n": fin(self.static_load_n),
                "margin_ratio": fin(self.margin_ratio),
                "buckled": self.buckled,
                "neutral_point_m": fin(self.neutral_point_m),
                "critical_neutral_point_m": fin(self.critical_neutral_point_m),
                "mode_peak_depth_m": fin(self.mode_peak_depth_m),
                "geometric_stiffness_in_model": self.geometric_stiffness}


def _translations(model: FEMModel, idx: np.ndarray) -> np.ndarray:
    """Rigid lateral translations in x and y over the lateral DOFs ``idx`` (columns): every
    node's and proof mass's u_x (u_y) = 1, the rotations 0."""
    out = np.zeros((len(idx), 2))
    pos = {int(d): k for k, d in enumerate(idx)}
    for j in (0, 1):
        for d in model.lateral_dofs[:, j]:
            if d >= 0:
                out[pos[int(d)], j] = 1.0
        for own in model.attachment_dofs:
            nm = ("u_x", "u_y")[j]
            if nm in own:
                out[pos[own[nm]], j] = 1.0
    return out


def lateral_pencil(model: FEMModel):
    """The buckling pencil of ``model``'s lateral block: ``(idx, A, B, T)`` with ``idx`` the
    lateral DOFs, ``A = K_0 + K_B`` and ``B = -K_W`` there (module docstring; symmetric,
    positive semi-definite) and ``T`` the rigid translations (columns)."""
    idx = np.flatnonzero(model.dof_direction == LATERAL)
    sub = np.ix_(idx, idx)
    A = (model.K - model.geometric_stiffness + model.geometric_weight)[sub]
    B = -model.geometric_per_wob[sub]
    return idx, 0.5 * (A + A.T), 0.5 * (B + B.T), _translations(model, idx)


def critical_wob(A: np.ndarray, B: np.ndarray, translations: np.ndarray | None = None):
    """The smallest W > 0 at which ``A - W B`` is singular, and its mode.

    Parameters
    ----------
    A, B : (n, n) ndarray
        Symmetric positive semi-definite: the stiffness without the WOB's geometric part and
        the geometric stiffness per newton of WOB with its sign reversed [N/m, 1/m].
    translations : (n, k) ndarray, optional
        Rigid motions to project out where neither A nor B loads them (an unsupported
        string's lateral translation).

    Returns
    -------
    (float, ndarray or None)
        W_cr [N] (inf: no WOB buckles it; 0: A is singular where B is not, a string with
        nothing to hold it) and the mode (n,) (None unless W_cr is finite and positive).
    """
    n = A.shape[0]
    Q = np.eye(n)
    if translations is not None and translations.size:
        scale = max(np.abs(A).max(), 1e-300)
        free = [t for t in translations.T if t.any()
                and np.abs(A @ t).max() <= 1e-9 * scale * np.abs(t).max()]
        if free:
            Q = sla.null_space(np.stack(free, axis=1).T)
    Ar, Br = Q.T @ A @ Q, Q.T @ B @ Q
    last = Ar.shape[0] - 1
    try:                                             # the largest mu = 1 / W of B phi = mu A phi
        mu, V = sla.eigh(Br, Ar, subset_by_index=[last, last])
    except np.linalg.LinAlgError:
        return 0.0, None                             # nothing holds it laterally
    if not mu[0] > 0:
        return math.inf, None
    return 1.0 / float(mu[0]), Q @ V[:, 0]


def buckling_margin(model: FEMModel, point_weights=(), pencil=None,
                    per_weight=None) -> BucklingMargin:
    """The critical WOB of ``model`` and its margin at the model's W_0 (module docstring).

    Parameters
    ----------
    model : FEMModel
        An assembled string (:func:`dfwopt.models.fem.assembly.assemble`); its
        ``spec.axial_load`` states W_0 and the mud.
    point_weights : sequence of (int, float)
        ``(node, buoyed weight [N])`` added to the model's (a design's proof masses, without
        re-assembly: :meth:`~dfwopt.models.fem.assembly.FEMModel.geometric_per_weight_at`).
    pencil, per_weight : optional
        :func:`lateral_pencil` of ``model`` and, per node of ``point_weights``, the lateral block
        of ``geometric_per_weight_at(node)``, when the caller evaluates many designs.

    Returns
    -------
    BucklingMargin
    """
    idx, A, B, T = lateral_pencil(model) if pencil is None else pencil
    sub = np.ix_(idx, idx)
    for node, w in point_weights:
        dA = per_weight[int(node)] if per_weight is not None and int(node) in per_weight \
            else model.geometric_per_weight_at(int(node))[sub]
        A = A + float(w) * dA
    W_cr, phi = critical_wob(A, B, T)
    W0 = model.static_load
    peak = math.nan
    if phi is not None:
        u = np.zeros(model.n_nodes)
        pos = {int(d): k for k, d in enumerate(idx)}
        for n in range(model.n_nodes):
            for j in (0, 1):
                d = model.lateral_dofs[n, j]
                if d >= 0:
                    u[n] = max(u[n], abs(phi[pos[int(d)]]))
        peak = float(model.node_depths[int(np.argmax(u))])
    return BucklingMargin(
        critical_wob_n=W_cr, static_load_n=W0,
        margin_ratio=(W_cr / W0 if W0 > 0 else math.inf),
        neutral_point_m=model.neutral_point(None, point_weights),
        critical_neutral_point_m=model.neutral_point(W_cr, point_weights),
        mode_peak_depth_m=peak, geometric_stiffness=model.has_geometric_stiffness)
