"""Feed-forward PID linear-acceleration controller: the seed-004 baseline (section 4.1).

    u_FF-PID = K_FF A_cmd + K_P e + K_I/(s + F_f) e + K_D s/(tau s + 1) e,   e = A_cmd - a

(the seed's section-4.1 equation: forgetting-factor anti-windup, first-order
approximated differentiator, small K_D because the derivative of the
acceleration error is noisy). Unlike the FL controller, u maps to the thrust
vector directly, without the integrator, with gravity as the hover trim:

    X = -u_lon,   Y = u_lat,   Z = g - u_down

so with the model of Eq. 2-4 and no drag a = u; hover is u_thr = g/C_thr
(the FCC's C_thr). Any error in C_thr or the drag is fought only by the
leaky integral, whose DC gain is finite (K_I/F_f): a held command keeps a
steady-state error -- the result of the seed's Fig. 8. Wind term, limits and
the thrust-vector -> roll/pitch/throttle conversion are those of the FL
controller (:class:`fcc.multirotor.control.fl_accel.ThrustVectorMap`, FL_TILT_MAX,
FL_THR_MIN/MAX, FL_WIND_COMP), so the two are interchangeable; so is the
totality contract (inputs checked by ``ThrustVectorMap._check_inputs`` before
any PID moves, NonFiniteInput with the state unchanged, outputs within the
tilt and throttle limits; see fcc.multirotor.control.fl_accel).
"""
from __future__ import annotations

from fcc.multirotor.control.fl_accel import ThrustVectorMap
from fcc.control.pid import FFPI
from fcc.model import G
from vocab.params import Param

PARAMS = (
    Param("FFP_H_KFF", 1.0, 0.0, 5.0, "FF-PID horizontal feed-forward K_FF (-), section 4.1"),
    Param("FFP_H_KP", 0.5, 0.0, 10.0, "FF-PID horizontal K_P (-), section 4.1"),
    Param("FFP_H_KI", 1.0, 0.0, 20.0, "FF-PID horizontal K_I (1/s), section 4.1"),
    Param("FFP_H_FF", 1.0, 0.0, 10.0, "FF-PID horizontal forgetting factor F_f (1/s)"),
    Param("FFP_H_KD", 0.01, 0.0, 1.0, "FF-PID horizontal K_D (s), small"),
    Param("FFP_V_KFF", 1.0, 0.0, 5.0, "FF-PID vertical feed-forward K_FF (-)"),
    Param("FFP_V_KP", 0.5, 0.0, 10.0, "FF-PID vertical K_P (-)"),
    Param("FFP_V_KI", 1.0, 0.0, 20.0, "FF-PID vertical K_I (1/s)"),
    Param("FFP_V_FF", 1.0, 0.0, 10.0, "FF-PID vertical forgetting factor F_f (1/s)"),
    Param("FFP_V_KD", 0.01, 0.0, 1.0, "FF-PID vertical K_D (s), small"),
    Param("FFP_D_TAU", 0.05, 0.001, 1.0, "FF-PID differentiator time constant tau (s)"),
)


class FFPIDAccelController(ThrustVectorMap):
    """Same interface as :class:`fcc.multirotor.control.fl_accel.FLAccelController`:
    ``update(acmd_lon, acmd_lat, acmd_down, a_lon, a_lat, a_down, roll, pitch,
    r, dt, wind_lon=0, wind_lat=0) -> (roll_cmd, pitch_cmd, u_thr)``
    (``r`` unused: no integrator, nothing to rotate)."""

    def __init__(self, p):
        self._pid = (FFPI(0.0, 0.0), FFPI(0.0, 0.0), FFPI(0.0, 0.0))
        self.configure(p)
        self.reset()

    def configure(self, p) -> None:
        super().configure(p)
        wc = 1.0 / p["FFP_D_TAU"]
        for pid, axis in zip(self._pid, "HHV"):
            pid.kff = p[f"FFP_{axis}_KFF"]
            pid.set_gains(p[f"FFP_{axis}_KP"], p[f"FFP_{axis}_KI"], p[f"FFP_{axis}_FF"],
                          p[f"FFP_{axis}_KD"], wc)

    def level(self) -> None:
        """Clear the horizontal PIDs (see FLAccelController.level)."""
        self._pid[0].reset()
        self._pid[1].reset()

    def reset(self, u_thr: float = 0.0) -> None:
        """Clear the integrals and filters (``u_thr`` accepted for interface
        compatibility: the output is not integrated, hover trim is g). ``z``
        is the vertical thrust last commanded, as the FL controller's state
        is: what flying level without GPS keeps (cascade.AccelModule)."""
        for pid in self._pid:
            pid.reset()
        self.z = G

    def update(self, acmd_lon, acmd_lat, acmd_down, a_lon, a_lat, a_down,
               roll, pitch, r, dt, wind_lon=0.0, wind_lat=0.0):
        self._check_inputs(acmd_lon, acmd_lat, acmd_down, a_lon, a_lat, a_down, roll, pitch, r, wind_lon, wind_lat)
        lon, lat, down = self._pid
        x, y, z = self.limit(-lon.update(acmd_lon, a_lon, dt) + self._kw_lon * wind_lon,
                             lat.update(acmd_lat, a_lat, dt) + self._kw_lat * wind_lat,
                             G - down.update(acmd_down, a_down, dt))
        self.z = z
        return self.attitude(x, y, z, roll, pitch)
