"""Frames and attitude helpers every vehicle class shares, on both sides of the link.

NED world (z down), FRD body; a quaternion ``q = (w, x, y, z)`` rotates body
vectors into NED; Euler angles are ZYX (yaw, pitch, roll).
"""
from __future__ import annotations

import math

import numpy as np

G = 9.80665


def ned_to_body(q, x: float, y: float, z: float):
    """R(q)^T [x, y, z]: a NED vector expressed in body axes."""
    qw, qx, qy, qz = q
    return ((1 - 2 * (qy * qy + qz * qz)) * x + 2 * (qx * qy + qw * qz) * y + 2 * (qx * qz - qw * qy) * z,
            2 * (qx * qy - qw * qz) * x + (1 - 2 * (qx * qx + qz * qz)) * y + 2 * (qy * qz + qw * qx) * z,
            2 * (qx * qz + qw * qy) * x + 2 * (qy * qz - qw * qx) * y + (1 - 2 * (qx * qx + qy * qy)) * z)


def body_to_ned(q, x: float, y: float, z: float):
    """R(q) [x, y, z]: a body vector expressed in NED."""
    qw, qx, qy, qz = q
    return ((1 - 2 * (qy * qy + qz * qz)) * x + 2 * (qx * qy - qw * qz) * y + 2 * (qx * qz + qw * qy) * z,
            2 * (qx * qy + qw * qz) * x + (1 - 2 * (qx * qx + qz * qz)) * y + 2 * (qy * qz - qw * qx) * z,
            2 * (qx * qz - qw * qy) * x + 2 * (qy * qz + qw * qx) * y + (1 - 2 * (qx * qx + qy * qy)) * z)


def quat_to_euler(q):
    """(roll, pitch, yaw) in rad, ZYX (yaw-pitch-roll) convention."""
    qw, qx, qy, qz = q
    sp = 2 * (qw * qy - qz * qx)
    return (math.atan2(2 * (qw * qx + qy * qz), 1 - 2 * (qx * qx + qy * qy)),
            math.asin(1.0 if sp > 1.0 else (-1.0 if sp < -1.0 else sp)),
            math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz)))


def quats_to_euler(q) -> np.ndarray:
    """:func:`quat_to_euler` of an array of (w, x, y, z) rows: N x 3 (roll, pitch, yaw)."""
    w, x, y, z = (np.asarray(q)[..., i] for i in range(4))
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


def quat_from_euler(roll: float, pitch: float, yaw: float):
    """Quaternion (w, x, y, z) of ZYX Euler angles (rad)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def yawed(q, angle: float):
    """q turned by ``angle`` (rad) about NED down: q_z(angle) * q."""
    qw, qx, qy, qz = q
    c, s = math.cos(0.5 * angle), math.sin(0.5 * angle)
    return (c * qw - s * qz, c * qx - s * qy, c * qy + s * qx, c * qz + s * qw)
