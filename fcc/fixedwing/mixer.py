"""Fixed-wing outputs: ActuatorControls onto the airframe's channels (fcc/fixedwing/airframe.py).

Aileron, elevator and rudder take the roll, pitch and yaw commands (-1..1, PX4's sense), the
throttle channel the thrust (0..1), the brake channel the wheel brakes (0..1). Disarmed: engine
at idle, surfaces centred, brakes on -- a parked aircraft does not roll away.

An elevon wing (PX4's and ArduPlane's elevon mixing): the roll and pitch commands set the
virtual aileron and elevator deflections (trailing edge down) delta_a = s_a a_max roll and
delta_e = s_e e_max pitch, and each elevon takes its share, delta_L = delta_e + delta_a and
delta_R = delta_e - delta_a (fcc/fixedwing/airframe.py), as its channel's command
delta / (sign max), clamped to -1..1 -- so a full pitch and roll command together saturate one
elevon, as on the real wing. The yaw command has nowhere to go.

Thrust vectoring (seed 000's fighter, an airframe with nozzles): the pitch command goes to both
nozzles' pitch channels and the yaw command to both yaw channels (the paper's longitudinal input
is the common nozzle pitch angle); the elevons take the roll command alone. Each engine's
throttle channel takes the thrust command.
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
        if self.aircraft.brake_channel is not None:
            out[self.aircraft.brake_channel] = 1.0
        return out

    def update(self, now_us: int) -> None:
        status, ctl = self.bus.get(VehicleStatus), self.bus.get(ActuatorControls)
        if status is None or not status.armed or ctl is None:
            self.outputs = self._parked()
        else:
            a = self.aircraft
            out = [0.0] * a.n_outputs
            if a.nozzles:
                self._vectoring(out, ctl)
            elif a.elevons:
                self._elevons(out, ctl, ctl.pitch)
            else:
                ail, ele, rud = (s.channel for s in a.surfaces)
                out[ail], out[ele], out[rud] = ctl.roll, ctl.pitch, ctl.yaw
            for channel in a.throttles:
                out[channel] = ctl.thrust
            if a.brake_channel is not None:
                out[a.brake_channel] = ctl.brake
            self.outputs = out
        self.bus.publish(ActuatorOutputs(t_us=now_us, motors=self.outputs))

    def _vectoring(self, out: list, ctl) -> None:
        pitch, yaw = self.aircraft.nozzles
        for s in pitch:
            out[s.channel] = ctl.pitch
        for s in yaw:
            out[s.channel] = ctl.yaw
        self._elevons(out, ctl, 0.0)

    def _elevons(self, out: list, ctl, pitch: float) -> None:
        ail, ele, _ = self.aircraft.surfaces
        da, de = ail.sign * ail.max_rad * ctl.roll, ele.sign * ele.max_rad * pitch
        for elevon, deflection in zip(self.aircraft.elevons, (de + da, de - da)):
            out[elevon.channel] = max(-1.0, min(1.0, deflection / (elevon.sign * elevon.max_rad)))
