"""Fixed-wing outputs: ActuatorControls onto the airframe's channels (fcc/fixedwing/airframe.py).

Aileron, elevator and rudder take the roll, pitch and yaw commands (-1..1, PX4's sense), the
throttle channel the thrust (0..1), the brake channel the wheel brakes (0..1). Disarmed: engine
at idle, surfaces centred, brakes on -- a parked aircraft does not roll away.
"""
from __future__ import annotations

from fcc.topics import ActuatorControls, ActuatorOutputs, VehicleStatus


class FixedWingMixer:
    def __init__(self, bus, aircraft):
        self.bus = bus
        self.aircraft = aircraft
        self.outputs = self._parked()

    def configure(self, p) -> None:
        pass

    def _parked(self) -> list[float]:
        out = [0.0] * self.aircraft.n_outputs
        out[self.aircraft.brake_channel] = 1.0
        return out

    def update(self, now_us: int) -> None:
        status, ctl = self.bus.get(VehicleStatus), self.bus.get(ActuatorControls)
        if status is None or not status.armed or ctl is None:
            self.outputs = self._parked()
        else:
            a = self.aircraft
            out = [0.0] * a.n_outputs
            ail, ele, rud = (s.channel for s in a.surfaces)
            out[ail], out[ele], out[rud] = ctl.roll, ctl.pitch, ctl.yaw
            out[a.throttle_channel], out[a.brake_channel] = ctl.thrust, ctl.brake
            self.outputs = out
        self.bus.publish(ActuatorOutputs(t_us=now_us, motors=self.outputs))
