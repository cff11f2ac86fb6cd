"""``python -m sitl.one_process SIM_ARGS -- FCC_ARGS``: simulator and FCC in one process.

The two programs of a SITL instance, ``python -m sim_bridge SIM_ARGS`` and
``python -m fcc FCC_ARGS``, composed in one process and one thread, the way
PX4's SIH runs its simulator inside the autopilot. The PX4 simulator API
link between them stays byte for byte what TCP would carry -- the FCC's
HEARTBEAT and HIL_ACTUATOR_CONTROLS frames, the simulator's HIL_SENSOR,
HIL_GPS and BATTERY_STATUS frames, framed, parsed and checked the same way --
only handed over by a function call (:class:`DirectLink`) instead of two
socket hand-overs and context switches per 4 ms tick. Lockstep is then
exact by construction, and a flight gives the same ground truth, bit for
bit, as the two-process mode (tests/test_sitl_hover.py checks it).

Everything else is as the two programs have it: the FCC's ground-station
UDP ports, the simulator's fault-control and vision ports, pacing
(``--speed``), the truth log, the report and the flight log. Both programs'
lines go to this process's output (the simulator's start with
``sim_bridge:``). Two processes over TCP remain the mode for any other
autopilot (PX4) or simulator: ``sitl run --processes 2``.
"""
from __future__ import annotations

import signal
import sys

from fcc import __main__ as fcc_main
from sim_bridge import __main__ as sim_main


class DirectLink:
    """The FCC's simulator socket as direct calls into the simulator's server.

    What the FCC sends is kept; its next ``recv`` hands it to the server,
    which answers the commands, steps the simulation on the actuator controls
    and returns the next instant's messages (b"" -- a closed link -- at the
    end of the run, or when the FCC sent no controls, where a TCP simulator
    would wait forever)."""

    def __init__(self, server):
        self.server = server
        self._sent = []
        self._started = False

    def sendall(self, data: bytes) -> None:
        self._sent.append(data)

    def recv(self, _size: int) -> bytes:
        data = b"".join(self._sent)
        self._sent.clear()
        controls = self.server.actuators(data)
        if not self._started:
            self._started = True
            return self.server.begin()
        return self.server.advance(controls) if controls is not None else b""

    def close(self) -> None:
        pass


def _split(argv: list) -> tuple[list, list]:
    if "--" not in argv:
        raise SystemExit("usage: python -m sitl.one_process SIM_ARGS -- FCC_ARGS")
    i = argv.index("--")
    return argv[:i], argv[i + 1:]


def main(argv=None) -> int:
    sim_argv, fcc_argv = _split(sys.argv[1:] if argv is None else list(argv))
    sim_args = sim_main.build_parser().parse_args(sim_argv)
    fcc_args = fcc_main.build_parser().parse_args(fcc_argv)
    signal.signal(signal.SIGTERM, fcc_main.terminate)
    try:
        server = sim_main.build_server(sim_args)
        fcc = fcc_main.build(fcc_args)
    except (KeyError, ValueError, OSError) as exc:
        print(f"sitl.one_process: {exc}", file=sys.stderr)
        return 2
    server.open_control()
    server.pause = fcc.serve_ground_stations      # the pacing wait answers ground stations
    if server.control:
        print(f"sim_bridge: fault control on udp:{server.host}:{server.control_port}", flush=True)
    print(f"sim_bridge: {server.sim.vehicle.name} in process with the FCC", flush=True)
    try:
        return fcc_main.fly(fcc, fcc_args, DirectLink(server))
    finally:
        server.finish()
        print(f"sim_bridge: stopped after {server.steps} steps ({server.sim.time_usec / 1e6:.1f} s sim)", flush=True)


if __name__ == "__main__":
    sys.exit(main())
