"""
Unit quaternions for attitude: Hamilton convention, scalar first (MATH.md §1).

A quaternion ``q = (w, x, y, z)`` maps body (FRD) vectors to the world (NED) frame,
``v_n = q ⊗ v_b ⊗ q*``. The canonical sign is ``w >= 0``.

Scalar functions take and return plain tuples of floats (they sit on the per-message hot
path, where numpy's per-call overhead dominates); the ``*_batch`` functions work on
numpy arrays of shape ``(..., 4)``.
"""

import math
from typing import Sequence, Tuple

import numpy as np

Quaternion = Tuple[float, float, float, float]

IDENTITY: Quaternion = (1.0, 0.0, 0.0, 0.0)


def multiply(p: Sequence[float], q: Sequence[float]) -> Quaternion:
    """Return the Hamilton product ``p ⊗ q``."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return (pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw)


def conjugate(q: Sequence[float]) -> Quaternion:
    """Return the conjugate ``q*`` (the inverse of a unit quaternion)."""
    w, x, y, z = q
    return (w, -x, -y, -z)


def norm(q: Sequence[float]) -> float:
    """Return the Euclidean norm of ``q``."""
    w, x, y, z = q
    return math.sqrt(w * w + x * x + y * y + z * z)


def normalize(q: Sequence[float]) -> Quaternion:
    """Return ``q / |q|``; raise ``ValueError`` for a zero or non-finite ``q``."""
    n = norm(q)
    if not (n > 0.0 and math.isfinite(n)):
        raise ValueError(f'cannot normalise quaternion {tuple(q)!r} (norm {n!r})')
    w, x, y, z = q
    return (w / n, x / n, y / n, z / n)


def canonical(q: Sequence[float]) -> Quaternion:
    """Return ``q`` or ``-q``, whichever has ``w >= 0`` (same rotation)."""
    w, x, y, z = q
    if w < 0.0:
        return (-w, -x, -y, -z)
    return (float(w), float(x), float(y), float(z))


def rotate(q: Sequence[float], v: Sequence[float]) -> Tuple[float, float, float]:
    """Rotate the body vector ``v`` into the world frame: ``q ⊗ v ⊗ q*``."""
    w, x, y, z = q
    vx, vy, vz = v
    # v + 2 w (e × v) + 2 e × (e × v), with e the vector part: the expanded product.
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (vx + w * tx + (y * tz - z * ty),
            vy + w * ty + (z * tx - x * tz),
            vz + w * tz + (x * ty - y * tx))


def half_angle(c: float, s: float) -> Tuple[float, float]:
    """
    Return ``(cos(a/2), sin(a/2))`` from ``(cos a, sin a)``, ``a`` in (-pi, pi].

    MATH.md §5.3: the branch is chosen so that the divisor is never smaller than
    sqrt(1/2), which keeps the result accurate near a = 0 and a = pi alike.
    """
    if c >= 0.0:
        hc = math.sqrt(0.5 * (1.0 + c))
        return hc, s / (2.0 * hc)
    hs = math.sqrt(0.5 * (1.0 - c))
    if s < 0.0:
        hs = -hs
    return s / (2.0 * hs), hs


def from_cos_sin(c_psi: float, s_psi: float,
                 c_theta: float, s_theta: float) -> Quaternion:
    """
    Zero-roll attitude ``q_z(psi) ⊗ q_y(theta)`` from full-angle cosines and sines.

    Trig-free (MATH.md §5.3–5.4): half angles by :func:`half_angle`, then
    ``[cψ cθ, -sψ sθ, cψ sθ, sψ cθ]``, normalised once. ``w >= 0`` by construction:
    :func:`half_angle` returns a cosine ``>= 0`` (a/2 in (-pi/2, pi/2]), so their product
    is too. The inputs need not be exactly unit pairs; rounding is removed by the norm.
    """
    hcp, hsp = half_angle(c_psi, s_psi)
    hct, hst = half_angle(c_theta, s_theta)
    w = hcp * hct
    x = -hsp * hst
    y = hcp * hst
    z = hsp * hct
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return (w / n, x / n, y / n, z / n)


def from_yaw_pitch(psi: float, theta: float) -> Quaternion:
    """
    Zero-roll attitude from yaw ``psi`` and pitch ``theta`` (rad), ``w >= 0``.

    Uses trig: this is the Euler-to-quaternion conversion of the reference law.
    """
    cp, sp = math.cos(0.5 * psi), math.sin(0.5 * psi)
    ct, st = math.cos(0.5 * theta), math.sin(0.5 * theta)
    w, x, y, z = cp * ct, -sp * st, cp * st, sp * ct
    if w < 0.0:                       # canonical(), inlined (once per physics step)
        return (-w, -x, -y, -z)
    return (w, x, y, z)


def yaw(q: Sequence[float]) -> float:
    """Return the zyx yaw angle psi (rad, in (-pi, pi]) of ``q``."""
    w, x, y, z = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def pitch(q: Sequence[float]) -> float:
    """Return the zyx pitch angle theta (rad, nose up positive, in [-pi/2, pi/2])."""
    w, x, y, z = q
    return math.asin(max(-1.0, min(1.0, 2.0 * (w * y - x * z))))


def roll(q: Sequence[float]) -> float:
    """Return the zyx roll angle phi (rad); zero for every attitude this package makes."""
    w, x, y, z = q
    return math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))


def to_yaw_pitch(q: Sequence[float]) -> Tuple[float, float]:
    """Return ``(psi, theta)`` (rad) of ``q``; for tests and display only."""
    return yaw(q), pitch(q)


def pitch_cos_sin(q: Sequence[float]) -> Tuple[float, float]:
    """
    Return ``(cos theta, sin theta)`` of a zero-roll ``q`` without trig (MATH.md §4).

    ``sin theta = 2 (w y - x z)`` and ``cos theta = sqrt(1 - sin² theta) >= 0``.
    """
    w, x, y, z = q
    s = 2.0 * (w * y - x * z)
    if s > 1.0:
        s = 1.0
    elif s < -1.0:
        s = -1.0
    return math.sqrt(1.0 - s * s), s


def yaw_cos_sin(q: Sequence[float]) -> Tuple[float, float]:
    """Return ``(cos psi, sin psi)`` of ``q`` without trig (``(1, 0)`` if undefined)."""
    w, x, y, z = q
    c = 1.0 - 2.0 * (y * y + z * z)
    s = 2.0 * (w * z + x * y)
    n = math.hypot(c, s)
    if n == 0.0:
        return 1.0, 0.0
    return c / n, s / n


# ---------------------------------------------------------------------------------------
# numpy batch forms, arrays of shape (..., 4)


def multiply_batch(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product over broadcast arrays of shape ``(..., 4)``."""
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    pw, px, py, pz = np.moveaxis(p, -1, 0)
    qw, qx, qy, qz = np.moveaxis(q, -1, 0)
    return np.stack((pw * qw - px * qx - py * qy - pz * qz,
                     pw * qx + px * qw + py * qz - pz * qy,
                     pw * qy - px * qz + py * qw + pz * qx,
                     pw * qz + px * qy - py * qx + pz * qw), axis=-1)


def canonical_batch(q: np.ndarray) -> np.ndarray:
    """Flip the sign of every row with ``w < 0``."""
    q = np.array(q, dtype=float)
    q[q[..., 0] < 0.0] *= -1.0
    return q


def half_angle_batch(c: np.ndarray, s: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Vectorised :func:`half_angle`."""
    c = np.asarray(c, dtype=float)
    s = np.asarray(s, dtype=float)
    pos = c >= 0.0
    # Each branch's sqrt argument is >= 1/2 on its own side; clip the other side's.
    root = np.sqrt(0.5 * (1.0 + np.where(pos, c, -c)))
    sign_s = np.where(s < 0.0, -1.0, 1.0)
    hc = np.where(pos, root, s / (2.0 * root * sign_s))
    hs = np.where(pos, s / (2.0 * root), sign_s * root)
    return hc, hs


def from_cos_sin_batch(c_psi: np.ndarray, s_psi: np.ndarray,
                       c_theta: np.ndarray, s_theta: np.ndarray) -> np.ndarray:
    """Vectorised :func:`from_cos_sin` (``w >= 0`` by construction); shape ``(..., 4)``."""
    hcp, hsp = half_angle_batch(c_psi, s_psi)
    hct, hst = half_angle_batch(c_theta, s_theta)
    q = np.stack((hcp * hct, -hsp * hst, hcp * hst, hsp * hct), axis=-1)
    n = np.sqrt(np.einsum('...i,...i->...', q, q))
    return q / n[..., None]


def from_yaw_pitch_batch(psi: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Vectorised :func:`from_yaw_pitch` (uses trig)."""
    psi = np.asarray(psi, dtype=float)
    theta = np.asarray(theta, dtype=float)
    cp, sp = np.cos(0.5 * psi), np.sin(0.5 * psi)
    ct, st = np.cos(0.5 * theta), np.sin(0.5 * theta)
    return canonical_batch(np.stack((cp * ct, -sp * st, cp * st, sp * ct), axis=-1))


def to_yaw_pitch_batch(q: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Vectorised :func:`to_yaw_pitch`."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = np.moveaxis(q, -1, 0)
    psi = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    theta = np.arcsin(np.clip(2.0 * (w * y - x * z), -1.0, 1.0))
    return psi, theta
