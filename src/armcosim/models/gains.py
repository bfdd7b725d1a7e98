"""Gain design of Fotouhi 1999 section 3.2-3.3: eqs. (14)-(16), (19)-(30).

Error state ``x = [e1, ė1, e2, ė2]`` with ``ẋ = A x + B M̂⁻¹ W Φ`` (15) and filtered error
``e_f = C x`` (16).
"""
from __future__ import annotations

import numpy as np


def default_psi(kp: float, kv: float) -> float:
    """ψ_j = k_vj / (1 + k_pj), eq. (29) (1/s), so that r11 = r22 in eq. (28)."""
    return kv / (1.0 + kp)


def error_system(kp: tuple, kv: tuple, psi: tuple) -> tuple:
    """Matrices (A, B, C) of eqs. (15)-(16) for two joints."""
    A = np.zeros((4, 4))
    B = np.zeros((4, 2))
    C = np.zeros((2, 4))
    for j in range(2):
        A[2 * j, 2 * j + 1] = 1.0
        A[2 * j + 1, 2 * j] = -kp[j]
        A[2 * j + 1, 2 * j + 1] = -kv[j]
        B[2 * j + 1, j] = 1.0
        C[j, 2 * j] = psi[j]
        C[j, 2 * j + 1] = 1.0
    return A, B, C


def omega_matrix(kp: tuple, kv: tuple, psi: tuple) -> np.ndarray:
    """Ω of eq. (23) with eq. (25) (Ω11 = kp1 + ψ1 kv1, Ω13 = 0), i.e. eq. (30) for any ψ."""
    W = np.zeros((4, 4))
    for j in range(2):
        i = 2 * j
        W[i, i] = kp[j] + psi[j] * kv[j]
        W[i, i + 1] = W[i + 1, i] = psi[j]
        W[i + 1, i + 1] = 1.0
    return W


def r_matrix(kp: tuple, kv: tuple, psi: tuple) -> np.ndarray:
    """Diagonal R of eq. (26): diag(2 kp1 ψ1, 2 (kv1 − ψ1), 2 kp2 ψ2, 2 (kv2 − ψ2))."""
    return np.diag([2.0 * kp[0] * psi[0], 2.0 * (kv[0] - psi[0]),
                    2.0 * kp[1] * psi[1], 2.0 * (kv[1] - psi[1])])


def tracking_norm(e: tuple, de: tuple, kp: tuple, kv: tuple, psi: tuple) -> float:
    """e_x = xᵀ Ω x of eq. (17), with Ω of (30) (rad²/s² when kp is in 1/s²).

    The sum over the two joints written out (the controller FMU evaluates it at every
    communication step): ``0.0 + joint 1 + joint 2``, the operations of a loop that starts at
    0.0, in its order; works on arrays as it is."""
    e1, e2, de1, de2 = e[0], e[1], de[0], de[1]
    return (0.0 + ((kp[0] + psi[0] * kv[0]) * e1 * e1 + 2.0 * psi[0] * e1 * de1 + de1 * de1)
            + ((kp[1] + psi[1] * kv[1]) * e2 * e2 + 2.0 * psi[1] * e2 * de2 + de2 * de2))
