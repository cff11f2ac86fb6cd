"""Vehicle dynamics: one module per vehicle class, behind one interface.

- :mod:`~sim_bridge.dynamics.multirotor` -- the multirotor of seed 004;
- :mod:`~vocab.frames` -- frames and attitude helpers (shared);
- :mod:`~sim_bridge.dynamics.contact` -- contact surfaces and touchdowns (shared).

The interface the simulation (sim_bridge/simulation.py) uses of a body:
``step(dt, controls, wind_ned)`` with the actuator channels held over the
step; the state ``t``, ``p``, ``v`` (NED), ``q`` (body to NED), ``omega``
(FRD body rate), ``accel_ned``, ``on_ground`` and ``touchdowns``;
``specific_force_body()`` for the accelerometer and ``euler()``; and
``reset(...)``; ``set_thrust_factors`` and ``rotor_thrusts`` for motor
faults and the battery. Sensors, environment, battery and world objects are
common to every class and read only that. :func:`make_body` picks the class
from the vehicle definition.
"""
from __future__ import annotations


def make_body(vdef, terrain=None, alt0: float = 0.0):
    """The body of a vehicle definition: a FixedWing for a FixedWingDef (flying over the ground at
    ``alt0`` m AMSL; no world terrain yet), else a Multirotor over ``terrain``."""
    from sim_bridge.dynamics.fixedwing import FixedWing, FixedWingDef
    from sim_bridge.dynamics.multirotor import Multirotor
    if isinstance(vdef, FixedWingDef):
        if terrain is not None:
            raise ValueError(f"vehicle {vdef.name!r}: a fixed-wing aircraft does not fly over world objects yet")
        return FixedWing(vdef, alt0)
    return Multirotor(vdef, terrain)
