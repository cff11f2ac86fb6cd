"""Landing gear on a flat runway: wheels as spring-dampers with friction (our model; no seed has one).

Each wheel is a point of the body (FRD metres, the tyre's contact point with the strut
extended). With the runway the plane NED down = 0 (the ground at the vehicle's ``alt0``):

- normal force: a wheel point below the runway (depth d > 0, sinking at d' m/s) pushes up with
  N = max(0, k d + c d') -- the strut and tyre as one linear spring and damper;
- along the wheel (its rolling direction: the body x axis, turned by the steering angle for a
  steered wheel, projected on the runway): F = -(mu_roll + mu_brake b) N s(v_along), b the
  brake command 0..1 on braked wheels;
- across it: F = -mu_side N s(v_across), the tyre's cornering force;
- s(v) = v / max(|v|, SLIP): Coulomb friction made smooth below SLIP m/s, so that the equations
  stay integrable at a standstill (a parked aircraft creeps at most at a few mm/s on a slope).

Nose-wheel steering follows the rudder command (steering angle = command x steer_max), as on
light jets whose nose wheel is linked to the pedals. The forces act at the wheel points and so
give the moments that rotate the aircraft at take-off and pitch it down on landing.

A wing without wheels lands on its belly (``[belly]``, :func:`parse_belly`): the same contact
model with skid points of the underside in place of wheels, a soft spring and damper for the
foam or glass-fibre skin and the grass, and one sliding friction coefficient for both
directions -- no rolling, steering or brakes.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from sim_bridge.table import Table

SLIP = 0.2                       # m/s, below which friction is viscous (see the module docstring)


@dataclass(frozen=True)
class Wheel:
    x: float
    y: float
    z: float
    steered: bool = False
    braked: bool = False


@dataclass(frozen=True)
class GearDef:
    wheels: tuple[Wheel, ...]
    stiffness: float            # N/m per wheel
    damping: float              # N s/m per wheel
    mu_roll: float
    mu_brake: float
    mu_side: float
    steer_max: float            # rad
    brake_channel: int | None   # None: no brakes (a belly's skids)


def parse_gear(gear: Table, channels: int) -> GearDef:
    """A GearDef from a vehicle file's ``[gear]`` table (wheels as [[x, y, z], ...], the first steered)."""
    wheels = gear.get("wheels")
    if not isinstance(wheels, list) or len(wheels) < 3:
        gear.fail("wheels", "expected at least three [x, y, z] wheel points (FRD m), the nose wheel first")
    for i, w in enumerate(wheels):
        if not (isinstance(w, list) and len(w) == 3 and all(isinstance(c, (int, float)) for c in w)):
            gear.fail("wheels", f"wheel {i + 1}: expected [x, y, z] numbers, got {w!r}")
        if w[2] <= 0.0:
            gear.fail("wheels", f"wheel {i + 1}: z must be below the CG (> 0 m, FRD), got {w[2]!r}")
    g = GearDef(wheels=tuple(Wheel(float(x), float(y), float(z), steered=i == 0, braked=i > 0)
                             for i, (x, y, z) in enumerate(wheels)),
                stiffness=gear.number("stiffness_n_m"), damping=gear.number("damping_n_s_m"),
                mu_roll=gear.number("mu_roll"), mu_brake=gear.number("mu_brake"), mu_side=gear.number("mu_side"),
                steer_max=math.radians(gear.number("steer_max_deg", maximum=90.0)),
                brake_channel=gear.integer("brake_channel", minimum=0, maximum=channels - 1))
    gear.done()
    return g


def parse_belly(belly: Table) -> GearDef:
    """A GearDef of skids from a vehicle file's ``[belly]`` table: ``points`` ([[x, y, z], ...] FRD m),
    ``stiffness_n_m`` and ``damping_n_s_m`` per point, ``mu`` the sliding friction on grass."""
    points = belly.get("points")
    if not isinstance(points, list) or len(points) < 3 or not all(
            isinstance(w, list) and len(w) == 3 and all(isinstance(c, (int, float)) for c in w) for w in points):
        belly.fail("points", f"expected at least three [x, y, z] points of the underside (FRD m), got {points!r}")
    mu = belly.number("mu")
    g = GearDef(wheels=tuple(Wheel(*map(float, w)) for w in points), stiffness=belly.number("stiffness_n_m"),
                damping=belly.number("damping_n_s_m"), mu_roll=mu, mu_brake=0.0, mu_side=mu, steer_max=0.0,
                brake_channel=None)
    belly.done()
    return g


def rest_height(gear: GearDef, mass: float, g: float) -> float:
    """How far above the runway the CG sits at rest, wheels level (m): the struts' mean static compression."""
    return max(w.z for w in gear.wheels) - mass * g / (len(gear.wheels) * gear.stiffness)


def gear_forces(gear: GearDef, p_down: float, v_ned, q, omega, steer: float, brake: float):
    """(fx, fy, fz, l, m, n) body-axis force (N) and moment (N m) of the wheels on the runway, and
    whether any wheel touches. ``steer`` rad, ``brake`` 0..1."""
    qw, qx, qy, qz = q
    r00, r01, r02 = 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)
    r10, r11, r12 = 2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)
    r20, r21, r22 = 2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)
    p, qr, r = omega
    total = [0.0] * 6
    touching = False
    for w in gear.wheels:
        depth = p_down + r20 * w.x + r21 * w.y + r22 * w.z
        if depth <= 0.0:
            continue
        ox, oy, oz = qr * w.z - r * w.y, r * w.x - p * w.z, p * w.y - qr * w.x     # omega x r, body
        vn = v_ned[0] + r00 * ox + r01 * oy + r02 * oz
        ve = v_ned[1] + r10 * ox + r11 * oy + r12 * oz
        vd = v_ned[2] + r20 * ox + r21 * oy + r22 * oz
        normal = gear.stiffness * depth + gear.damping * vd
        if normal <= 0.0:
            continue
        touching = True
        angle = steer if w.steered else 0.0
        bx, by = math.cos(angle), math.sin(angle)                 # rolling direction, body
        dn, de = r00 * bx + r01 * by, r10 * bx + r11 * by
        norm = math.hypot(dn, de) or 1.0
        dn, de = dn / norm, de / norm
        along, across = vn * dn + ve * de, -vn * de + ve * dn
        mu = gear.mu_roll + (gear.mu_brake * brake if w.braked else 0.0)
        f_along = -mu * normal * along / max(abs(along), SLIP)
        f_across = -gear.mu_side * normal * across / max(abs(across), SLIP)
        fn, fe, fd = f_along * dn - f_across * de, f_along * de + f_across * dn, -normal
        fx = r00 * fn + r10 * fe + r20 * fd                       # R^T f
        fy = r01 * fn + r11 * fe + r21 * fd
        fz = r02 * fn + r12 * fe + r22 * fd
        total[0] += fx
        total[1] += fy
        total[2] += fz
        total[3] += w.y * fz - w.z * fy
        total[4] += w.z * fx - w.x * fz
        total[5] += w.x * fy - w.y * fx
    return total, touching
