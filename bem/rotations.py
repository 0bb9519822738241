"""Rigid-body kinematics: the cross-product matrix, its axial vector, rotations, the transfer of a
generalised velocity between points and the velocity field of a rigid motion.

Matrices act on column vectors, ``x' = Q x``; angles in radians, positive
counter-clockwise about the axis (right-hand rule).  A generalised velocity is
``V = (U, Omega)`` of a reference point, a generalised force ``(F, L)`` with the
torque about the same point (bem/DESIGN.md section 1).  ``scipy.spatial.transform``
covers conversions between representations; what is here is the small
linear algebra it does not expose on batches of plain arrays.
"""
from __future__ import annotations

import numpy as np

LEVI_CIVITA = np.zeros((3, 3, 3))
"""The permutation symbol ``eps_ijk`` (3, 3, 3)."""
LEVI_CIVITA[0, 1, 2] = LEVI_CIVITA[1, 2, 0] = LEVI_CIVITA[2, 0, 1] = 1.0
LEVI_CIVITA[0, 2, 1] = LEVI_CIVITA[2, 1, 0] = LEVI_CIVITA[1, 0, 2] = -1.0


def skew(w: np.ndarray) -> np.ndarray:
    """``[w]x`` (..., 3, 3) of ``w`` (..., 3), with ``[w]x a = w x a``."""
    w = np.asarray(w, dtype=float)
    out = np.zeros(w.shape + (3,))
    out[..., 0, 1], out[..., 0, 2], out[..., 1, 2] = -w[..., 2], w[..., 1], -w[..., 0]
    out[..., 1, 0], out[..., 2, 0], out[..., 2, 1] = w[..., 2], -w[..., 1], w[..., 0]
    return out


def transfer(r: np.ndarray) -> np.ndarray:
    """Velocity transfer ``V_k = T V`` (6, 6) from a point to one displaced by ``r`` (3,).

    ``U_k = U + Omega x r``; ``T^T`` moves force/torque back:
    ``L = L_k + r x F_k``.
    """
    t = np.eye(6)
    t[:3, 3:] = -skew(r)
    return t


def rigid_velocities(points: np.ndarray, center: np.ndarray) -> np.ndarray:
    """(P, 3, 6) velocity at ``points`` (P, 3) per unit ``(U, Omega)`` about ``center`` (3,):
    ``U + Omega x (x - center)``."""
    out = np.zeros((points.shape[0], 3, 6))
    rel = points - center
    for a in range(3):
        out[:, a, a] = 1.0
        e = np.zeros(3)
        e[a] = 1.0
        out[:, :, 3 + a] = np.cross(e, rel)
    return out


def axial(m: np.ndarray) -> np.ndarray:
    """Axial vector (..., 3) of the antisymmetric part of ``m`` (..., 3, 3): ``axial(skew(w)) = w``.

    For ``m = dQ/dt Q^T`` it is the angular velocity of ``Q(t)``.
    """
    m = np.asarray(m, dtype=float)
    return 0.5 * np.stack([m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0],
                           m[..., 1, 0] - m[..., 0, 1]], axis=-1)


def about_axis(axis: int, angle: float) -> np.ndarray:
    """Rotation (3, 3) by ``angle`` about coordinate axis ``axis`` (0: x, 1: y, 2: z)."""
    c, s = np.cos(angle), np.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    q = np.eye(3)
    q[i, i] = q[j, j] = c
    q[i, j], q[j, i] = -s, s
    return q


def nearest_rotation(m: np.ndarray) -> np.ndarray:
    """The rotation closest to ``m`` (3, 3) in the Frobenius norm.

    The orthogonal polar factor with the determinant fixed to +1,
    ``U diag(1, 1, det(U V^T)) V^T`` of ``m = U S V^T`` (Higham, Functions
    of Matrices, 2008, sec 8.1): removes integration or interpolation drift.
    """
    u, _, vt = np.linalg.svd(m)
    return u @ np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))]) @ vt


def rotation_from_z(axis: np.ndarray) -> np.ndarray:
    """Proper rotation (3, 3) taking the unit z vector to ``axis / |axis|`` (Rodrigues)."""
    d = np.asarray(axis, dtype=float)
    norm = np.linalg.norm(d)
    if d.shape != (3,) or not np.isfinite(norm) or norm == 0:
        raise ValueError(f"axis must be a nonzero 3-vector, got {axis}")
    d = d / norm
    z = np.array([0.0, 0.0, 1.0])
    c = float(d @ z)
    if c < -1.0 + 1e-12:                       # half turn about x
        return np.diag([1.0, -1.0, -1.0])
    kx = skew(np.cross(z, d))
    return np.eye(3) + kx + kx @ kx / (1.0 + c)
