"""The outcome of one Fractal Hand grasp (:func:`handopt.families.fractal.grasp.solve_grasp`)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["GraspResult"]


@dataclass(frozen=True)
class GraspResult:
    """Outcome of ``solve_grasp`` (arrays are its own copies; SI units).

    Attributes
    ----------
    q0, q : (3,) test pose and settled pose (x, y, θ_o).
    Theta : (2^{n+1} − 1,) settled hand joints (θ₁, θ₂, a).
    converged : both stages converged.
    settled : converged, displacement < SETTLE_BOUND·L and preload ≥ PRELOAD_SHARE·F_a.
    status : one of ``STATUSES``: "settled"; "drained" (converged in place, but the
        preload fell below the bound); "ejected" (the object moved SETTLE_BOUND·L away);
        "missed" (the straight closing hand never touches the object); "max_iter" or
        "stalled" (a stage stopped short of convergence, see
        :class:`~handopt.families.fractal.solver.StageResult`).
    preload : total normal contact force after release, N.
    displacement : |Δ(x, y)|, m.  rotation : Δθ_o, rad.
    n_contacts : contacts made (a tip in a concave corner makes one per wall).
    tips : (m,) the tip of each contact (m = 2^n, plus one per further wall touched).
    delta, force : (m,) overlaps (m) and forces (N).
    points, normals : (m, 2) contact points (m) and outward object normals.
    K_q, K1, K2 : (3, 3) object stiffness (Schur complement) and the q-blocks of the
        eq. 17 parts, θ row/column scaled by 1/L (all entries N/m).
    eigenvalues : (3,) of K_q, ascending, N/m.  lambda_min : the stability measure
        (translational block for circles, see ``object_stiffness``).  stable : bool.
    """

    q0: np.ndarray
    q: np.ndarray
    Theta: np.ndarray
    converged: bool
    settled: bool
    status: str
    preload: float
    displacement: float
    rotation: float
    n_contacts: int
    tips: np.ndarray
    delta: np.ndarray
    force: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    K_q: np.ndarray
    K1: np.ndarray
    K2: np.ndarray
    eigenvalues: np.ndarray
    lambda_min: float
    stable: bool
    iterations: int
