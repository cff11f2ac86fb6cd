"""The multirotor class (seed 004): its control chain and flight behaviours.

- ``control/`` -- position PD and guidance tracking (``position``), the FL
  and FF-PID acceleration controllers (``fl_accel``, ``ffpid_accel``),
  roll/pitch/yaw attitude control (``attitude``), the mixer with
  angular-rate feedback (``mixer``), their wiring into scheduler tasks
  (``cascade``) and the fallback descent (``fallback``);
- ``guidance`` -- the reference trajectory along mission legs;
- ``behaviours`` -- what the navigator flies for each mode and NAV item
  (take-off, go-to, land, RTL).

What every class shares stays in ``fcc``: scheduler, topics, estimators,
commander, mission, links and services.
"""
