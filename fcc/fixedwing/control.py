"""The fixed-wing controller module: the navigator's FlightPathSetpoint -> surfaces, throttle, brakes.

In the air (phases FLY and FLARE) the back-stepping cascade of seed 001
(fcc/fixedwing/backstepping.py) flies (V_d, gamma_d, chi_d) on the estimated state and the air
data's wind, with these limits (ours, as ArduPlane and PX4 have them): the speed command within
[FW_AIRSPD_MIN, FW_AIRSPD_MAX] (the flare may go below the minimum), and stall protection: below
FW_AIRSPD_STALL the climb command is cut to level flight, so the thrust's excess goes into speed;
below FW_MIN_ALT above home (outside take-off and landing) the climb command is at least level.
The bank and angle-of-attack limits are the cascade's own (BS_MU_MAX, BS_ALPHA_MAX).

On the runway (phases IDLE, ROLL, ROLLOUT) the cascade's model does not hold (the wheels carry
the weight), so simple ground laws fly -- ours, documented as choices:

- steering: the rudder (and with it the nose wheel) turns the heading onto the centreline,
  rudder = FWR_K_YAW (psi_d - psi) - FWR_K_R r, with psi_d = line course - atan(e / FWR_XT_L) for
  a cross-track error e (m, right positive);
- wings level: aileron = FWR_K_ROLL (0 - phi) - FWR_K_P p;
- pitch: held at zero (the nose wheel on the ground) and, in the take-off roll above FW_ROT_SPD,
  rotated to FW_TKO_PITCH: elevator = FWR_K_PITCH (theta_d - theta) - FWR_K_Q q;
- throttle: full for the take-off roll, idle otherwise (and idle in the flare, where the
  cascade keeps flying the path on the surfaces and the speed decays); brakes: on at IDLE
  (parked), the navigator's in the roll-out.

Commands are PX4's: -1..1 with +1 a positive roll/pitch/yaw torque; the cascade's deflections
(rad) are converted with the airframe's surface limits and signs (fcc/fixedwing/airframe.py).

What the cascade needs from the FCC, found flying it on the estimated state (2026-12-17; the seed
derives it on the true state):

- a prefilter on its commands (FWC_CMD_TAU): it differentiates them (N s/(s + N)), so each step a
  navigator makes at a segment change went through as an impulse;
- a low-passed velocity (FWC_V_TAU): the position estimator's velocity steps at each 10 Hz GPS
  fix, and through the derivative chain every step was a 0.2-0.9 aileron spike;
- stiffer inner loops than the seed's k = 1, stiffer in pitch than in roll and yaw (the a37
  airframe's BS_K1/K2/K3/K3_LAT, with their reasons), and an attitude filter that leans on its
  gyros in sustained turns (the airframe's EKF_ATT_KP/KI);
- no wind estimate by default (FWC_USE_WIND): with the first air-data wind estimate the A-37 was
  lost in its first turn although the estimate was within 1.2 m/s of the calm truth; with zero
  wind and the true state the same FCC flew the box of missions/a37_circuit.waypoints.
In the BALLISTIC phase of a parabolic flight (fcc/fixedwing/parabola.py) seed 003's feedback
linearisation flies instead: this module passes on its BallisticCommand (fcc/fixedwing/parabolic.py).

With those, on its estimated state, the A-37 flies missions/a37_circuit.waypoints from the take-off
roll to the roll-out, and its failsafes (tests/test_fixedwing_sitl.py), GPS loss included: the
estimator then dead-reckons on air data (fcc/estimation/estimator.py) and the navigator circles.
"""
from __future__ import annotations

import math

from fcc.fixedwing import backstepping
from fcc.fixedwing.backstepping import AircraftState, BacksteppingController
from fcc.fixedwing.phases import BALLISTIC, FLARE, FLY, IDLE, ROLL, ROLLOUT
from fcc.topics import (ActuatorControls, AirData, AttitudeSetpoint, BallisticCommand, FlightPathSetpoint,
                        VehicleAttitude, VehicleLocalPosition, VehicleStatus)
from vocab.params import Param

PARAMS = (
    Param("FW_AIRSPD_MIN", 55.0, 3.0, 200.0, "Minimum airspeed command in flight (m/s)"),
    Param("FW_AIRSPD_TRIM", 90.0, 3.0, 250.0, "Cruise airspeed (m/s)"),
    Param("FW_AIRSPD_MAX", 150.0, 3.0, 300.0, "Maximum airspeed command (m/s)"),
    Param("FW_AIRSPD_STALL", 48.0, 2.0, 150.0, "Stall protection: below this airspeed climbing is cut (m/s)"),
    Param("FW_MIN_ALT", 50.0, 0.0, 1000.0, "Minimum height above home outside take-off and landing (m)"),
    Param("FWC_CMD_TAU", 1.0, 0.0, 10.0, "Time constant (s) of the first-order prefilter on the speed, climb and "
          "course commands (the cascade differentiates them: a step would be an impulse)"),
    Param("FWC_USE_WIND", 0, 0, 1, "Give the cascade the air data's wind estimate: 1 yes, 0 no (calm air, as "
          "seed 001 assumes; see fcc/fixedwing/control.py)", integer=True),
    Param("FWC_V_TAU", 0.2, 0.0, 2.0, "Low-pass time constant (s) of the estimated velocity given to the cascade"),
    Param("FWR_K_YAW", 2.0, 0.0, 20.0, "Ground steering: rudder per rad of heading error"),
    Param("FWR_K_R", 1.0, 0.0, 20.0, "Ground steering: rudder per rad/s of yaw rate"),
    Param("FWR_XT_L", 30.0, 1.0, 500.0, "Ground steering: cross-track look-ahead (m)"),
    Param("FWR_K_ROLL", 2.0, 0.0, 20.0, "Ground wings-level: aileron per rad of roll"),
    Param("FWR_K_P", 0.5, 0.0, 20.0, "Ground wings-level: aileron per rad/s of roll rate"),
    Param("FWR_K_PITCH", 3.0, 0.0, 20.0, "Ground pitch: elevator per rad of pitch error"),
    Param("FWR_K_Q", 1.0, 0.0, 20.0, "Ground pitch: elevator per rad/s of pitch rate"),
)
CASCADE = tuple(q.name for q in backstepping.PARAMS)


def _clamp(x: float) -> float:
    return max(-1.0, min(1.0, x))


class FixedWingControlModule:
    def __init__(self, bus, params, aircraft):
        self.bus = bus
        self.aircraft = aircraft
        self.configure(params)
        self.thrust = 0.0              # the FCC's model of the engine's thrust (N), its lagged command
        self._v = None                 # the low-passed velocity (see the module docstring)
        self._cmd = None               # the prefiltered (speed, gamma, chi unwrapped) command
        self._last_us = None

    def configure(self, p) -> None:
        self.p = {name: p[name] for name in CASCADE + tuple(q.name for q in PARAMS)}
        self.p.update(FW_ROT_SPD=p["FW_ROT_SPD"], FW_TKO_PITCH=math.radians(p["FW_TKO_PITCH"]))
        self.cascade = None            # rebuilt with the new gains at the next flying step

    def update(self, now_us: int) -> None:
        inputs = controller_inputs(self.bus)
        if inputs is None:
            return
        sp, att, pos, air, status = inputs
        dt, self._last_us = step_dt(self._last_us, now_us), now_us
        phase = sp.phase if status.armed else IDLE
        if phase == BALLISTIC:
            out = self._ballistic(att)
        elif phase in (FLY, FLARE):
            out = self._fly(dt, sp, att, pos, air, status)
        else:
            self.cascade, self._v, self._cmd = None, None, None
            out = self._ground(phase, sp, att, pos, air)
        roll, pitch, yaw, throttle, brake, setpoint = out
        model = self.aircraft.model
        self.thrust = model.max_thrust * throttle + (self.thrust - model.max_thrust * throttle) * math.exp(
            -dt / model.thrust_tau)
        self.bus.publish(ActuatorControls(t_us=now_us, roll=roll, pitch=pitch, yaw=yaw, thrust=throttle, brake=brake))
        mu_d, pitch_d = setpoint
        self.bus.publish(AttitudeSetpoint(t_us=now_us, roll=mu_d, pitch=pitch_d, yaw=sp.chi, yaw_rate=0.0,
                                          thrust=throttle, active=phase != IDLE))

    def _fly(self, dt, sp, att, pos, air, status):
        p = self.p
        if self.cascade is None:
            self.cascade = BacksteppingController(self.aircraft.model, {n: p[n] for n in CASCADE})
            self.cascade.thrust = self.thrust
        speed, gamma = sp.speed, sp.gamma
        if sp.phase == FLY:
            speed = max(p["FW_AIRSPD_MIN"], min(p["FW_AIRSPD_MAX"], speed))
            if air.tas < p["FW_AIRSPD_STALL"]:
                gamma = min(gamma, 0.0)
            if status.home_valid and status.home_z - pos.z < p["FW_MIN_ALT"] and not near_runway(sp):
                gamma = max(gamma, 0.0)
        speed, gamma, chi = self._prefilter(speed, gamma, sp.chi, dt)
        wind = (air.wind_n, air.wind_e, air.wind_d) if p["FWC_USE_WIND"] else (0.0, 0.0, 0.0)
        state = AircraftState(self._smooth((pos.vx, pos.vy, pos.vz), dt), (att.qw, att.qx, att.qy, att.qz),
                              (att.p, att.q, att.r), pos.ref_alt - pos.z, wind)
        out = self.cascade.update(dt, state, speed, gamma, chi)
        da, de, dr = (s.command(d) for s, d in zip(self.aircraft.surfaces, out.surfaces))
        d = out.desired
        throttle = out.thrust / self.aircraft.model.max_thrust
        if sp.phase == FLARE:          # the engine idles in the flare, as PX4 and ArduPlane do
            throttle = 0.0
            self.cascade.thrust = self.thrust
        return da, de, dr, throttle, 0.0, (d["mu_d"], d["alpha_d"] + gamma)

    def _ballistic(self, att):
        """Seed 003's law's latest commands (fcc/fixedwing/parabolic.py's ParabolicModule, its own task); the
        cascade restarts after the phase."""
        self.cascade, self._v, self._cmd = None, None, None
        cmd = self.bus.get(BallisticCommand)
        if cmd is None:
            return 0.0, 0.0, 0.0, self.thrust / self.aircraft.model.max_thrust, 0.0, (0.0, att.pitch)
        return cmd.aileron, cmd.elevator, cmd.rudder, cmd.throttle, 0.0, (0.0, att.pitch)

    def _prefilter(self, speed, gamma, chi, dt):
        """The navigator's commands through a first-order low-pass (the course unwrapped first)."""
        if self._cmd is None:
            self._cmd = (speed, gamma, chi)
        tau = self.p["FWC_CMD_TAU"]
        k = 1.0 - math.exp(-dt / tau) if tau > 0.0 else 1.0
        v0, g0, c0 = self._cmd
        self._cmd = (v0 + k * (speed - v0), g0 + k * (gamma - g0), c0 + k * math.remainder(chi - c0, math.tau))
        return self._cmd

    def _smooth(self, v, dt):
        tau = self.p["FWC_V_TAU"]
        if self._v is None or tau <= 0.0:
            self._v = v
        else:
            k = 1.0 - math.exp(-dt / tau)
            self._v = tuple(a + k * (b - a) for a, b in zip(self._v, v))
        return self._v

    def _ground(self, phase, sp, att, pos, air):
        p = self.p
        rudder = 0.0
        if not math.isnan(sp.line_chi):
            ln, le = math.cos(sp.line_chi), math.sin(sp.line_chi)
            xtrack = (pos.y - sp.line_e) * ln - (pos.x - sp.line_n) * le
            psi_d = sp.line_chi - math.atan(xtrack / p["FWR_XT_L"])
            rudder = _clamp(p["FWR_K_YAW"] * math.remainder(psi_d - att.yaw, math.tau) - p["FWR_K_R"] * att.r)
        aileron = _clamp(-p["FWR_K_ROLL"] * att.roll - p["FWR_K_P"] * att.p)
        rotate = phase == ROLL and air.tas >= p["FW_ROT_SPD"]
        theta_d = p["FW_TKO_PITCH"] if rotate else 0.0
        elevator = _clamp(p["FWR_K_PITCH"] * (theta_d - att.pitch) - p["FWR_K_Q"] * att.q)
        throttle = 1.0 if phase == ROLL else 0.0
        brake = 1.0 if phase == IDLE else (sp.brake if phase == ROLLOUT else 0.0)
        return aileron, elevator, rudder, throttle, brake, (0.0, theta_d)


def controller_inputs(bus):
    """(setpoint, attitude, position, air data, status) from the bus, or None while one is missing."""
    inputs = (bus.get(FlightPathSetpoint), bus.get(VehicleAttitude), bus.get(VehicleLocalPosition), bus.get(AirData),
              bus.get(VehicleStatus))
    return None if any(x is None for x in inputs) else inputs


def step_dt(last_us, now_us: int) -> float:
    """The time since the last step (s), 4 ms for the first, bounded."""
    return 0.004 if last_us is None else min(0.05, max(1e-4, (now_us - last_us) * 1e-6))


def near_runway(sp) -> bool:
    """A setpoint of a take-off or landing (its centreline is set): the minimum altitude does not apply."""
    return not math.isnan(sp.line_chi)
