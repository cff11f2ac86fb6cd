"""Vehicle dynamics: one module per vehicle class, behind one interface.

- :mod:`~sim_bridge.dynamics.multirotor` -- the multirotor of seed 004;
- :mod:`~sim_bridge.dynamics.frames` -- frames and attitude helpers (shared);
- :mod:`~sim_bridge.dynamics.contact` -- contact surfaces and touchdowns (shared).

The interface the simulation (sim_bridge/simulation.py) uses of a body:
``step(dt, controls, wind_ned)`` with the actuator channels held over the
step; the state ``t``, ``p``, ``v`` (NED), ``q`` (body to NED), ``omega``
(FRD body rate), ``accel_ned``, ``on_ground`` and ``touchdowns``;
``specific_force_body()`` for the accelerometer and ``euler()``; and
``reset(...)``. Sensors, environment, battery and world objects are common
to every class and read only that.
"""
