"""LiPo battery pack and the electrical load of the rotors.

``Battery(bdef, vehicle, air_density)`` holds the pack's state; the
simulation calls :meth:`Battery.update` with the rotor thrusts every few
steps and :meth:`Battery.sample` for one BATTERY_STATUS worth.

Load (momentum theory of a hovering rotor, e.g. Leishman, *Principles of
Helicopter Aerodynamics*, ch. 2): a rotor of disk area A producing thrust T
needs the ideal induced power T v_i with v_i = sqrt(T / (2 rho A)), so::

    P_ideal,i = T_i^1.5 / sqrt(2 rho A),         A = pi D^2 / 4
    P_elec    = sum_i P_ideal,i / (FM eta) + P_avionics

FM is the figure of merit (ideal over actual shaft power), eta the drive
efficiency (shaft over electrical power, motor times ESC). Chosen
simplification: the power depends on thrust only -- no extra climb power, no
translational lift in forward flight, no motor no-load current -- so flying
costs what hovering at the same thrust costs.

Pack: n cells in series, each with the open-circuit voltage OCV(SoC) of
:data:`OCV_TABLE` and internal resistance r, so E = n OCV(SoC), R = n r.
The ESCs draw constant power from the pack, V I = P with V = E - I R::

    I = (E - sqrt(E^2 - 4 R P)) / (2 R)       (the smaller root: the stable operating point)
    V = E - I R                               (sag under load)
    dSoC/dt = -I / (3600 C_Ah)

If P exceeds E^2 / (4 R), the most the pack can deliver, it collapses to
I = E / (2 R), V = E / 2. Each update integrates with the current of the
update instant over the interval dt (explicit Euler). SoC stops at 0: the
pack is then empty and holds the 0 % voltage (no deeper discharge is
modelled), and the motors keep their thrust -- the voltage does not limit
thrust in this model.

Reported: ``consumed_ah`` (coulomb count of the load current), ``energy_j``
(V I integrated), ``soc`` (the true state of charge, as a smart battery
reports it). A ``battery_drain`` fault lowers SoC without any current: a
coulomb counter does not see it, the voltage does.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from sim_bridge.sensors import isa_pressure_pa, isa_temperature_c
from sim_bridge.vehicle import BatteryDef, VehicleDef

R_AIR = 287.053      # J/(kg K), specific gas constant of dry air (ISA)

# Resting (open-circuit) voltage of one LiPo cell at SoC 0, 5, ..., 100 %: the widely
# published RC LiPo chart (e.g. blog.ampow.com/lipo-voltage-chart): 4.20 V full,
# 3.84 V at 50 %, 3.27 V empty. Linear between entries.
OCV_TABLE = (3.27, 3.61, 3.69, 3.71, 3.73, 3.75, 3.77, 3.79, 3.80, 3.82, 3.84,
             3.85, 3.87, 3.91, 3.95, 3.98, 4.02, 4.08, 4.11, 4.15, 4.20)
_OCV_STEPS = len(OCV_TABLE) - 1


def cell_ocv(soc: float) -> float:
    """Open-circuit voltage of one cell (V) at state of charge soc (clipped to 0..1)."""
    x = (0.0 if soc < 0.0 else 1.0 if soc > 1.0 else soc) * _OCV_STEPS
    i = int(x) if x < _OCV_STEPS else _OCV_STEPS - 1
    return OCV_TABLE[i] + (x - i) * (OCV_TABLE[i + 1] - OCV_TABLE[i])


def isa_density(alt_m: float) -> float:
    """ISA air density rho = p / (R T), kg/m^3 (1.225 at sea level, 1.169 at 488 m)."""
    return isa_pressure_pa(alt_m) / (R_AIR * (isa_temperature_c(alt_m) + 273.15))


def pack_current(emf: float, r_pack: float, power_w: float) -> float:
    """Current (A) that delivers power_w into the load from a source emf behind r_pack (see module docstring)."""
    if r_pack == 0.0:
        return power_w / emf
    disc = emf * emf - 4.0 * r_pack * power_w
    return (emf - math.sqrt(disc)) / (2.0 * r_pack) if disc > 0.0 else emf / (2.0 * r_pack)


@dataclass(slots=True)
class BatterySample:
    """One BATTERY_STATUS worth, SI (the server converts to MAVLink units)."""

    time_usec: int
    voltage_v: float
    current_a: float
    soc: float
    consumed_ah: float
    energy_j: float
    cells: int
    time_remaining_s: float


class Battery:
    """A LiPo pack feeding the rotors and the avionics; see the module docstring."""

    def __init__(self, bdef: BatteryDef, vehicle: VehicleDef, air_density: float):
        self.cells = bdef.cells
        self.capacity_ah = bdef.capacity_ah
        self.r_pack = bdef.cells * bdef.r_cell_ohm
        self.avionics_w = bdef.avionics_w
        self.k = vehicle.rotor_power_coefficient(air_density)     # P_elec of one rotor = k T^1.5
        self.soc = bdef.initial_soc
        self.consumed_ah = 0.0
        self.energy_j = 0.0
        self._settle(self.avionics_w)

    def load_w(self, thrusts) -> float:
        """Electrical power (W) the rotors (thrusts in N) and the avionics draw."""
        p = 0.0
        for t in thrusts:
            p += t * math.sqrt(t)
        return self.avionics_w + self.k * p

    def update(self, thrusts, dt: float) -> None:
        """The load of these rotor thrusts (N) for dt seconds."""
        self._settle(self.load_w(thrusts))
        i = self.current
        self.soc = max(0.0, self.soc - i * dt / (3600.0 * self.capacity_ah))
        self.consumed_ah += i * dt / 3600.0
        self.energy_j += self.voltage * i * dt

    def drain(self, soc_drop: float) -> None:
        """Lose charge at once (a failing cell): SoC falls by soc_drop, no current flows."""
        self.soc = max(0.0, self.soc - soc_drop)
        self._settle(self.power_w)

    def _settle(self, power_w: float) -> None:
        """Current and terminal voltage for this load at the present SoC."""
        emf = self.cells * cell_ocv(self.soc)
        self.power_w = power_w
        self.current = pack_current(emf, self.r_pack, power_w)
        self.voltage = emf - self.current * self.r_pack

    def sample(self, time_usec: int) -> BatterySample:
        remaining = 3600.0 * self.capacity_ah * self.soc / self.current if self.current > 0 else math.inf
        return BatterySample(time_usec, self.voltage, self.current, self.soc, self.consumed_ah, self.energy_j,
                             self.cells, remaining)
