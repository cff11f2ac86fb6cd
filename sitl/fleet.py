"""A fleet on one machine: ``sitl run --count N`` and ``sitl fly --count N``.

Vehicle k (1..N) is SITL instance ``base + k - 1`` (its ports: vocab/ports.py)
with MAV_SYS_ID k, the way PX4's multi-vehicle SITL numbers them. Every
vehicle sends its ground-station link to the fleet's shared port as well
(14550 by default, where one QGroundControl, MAVProxy or MAVSDK connection
sees all of them), and with Zenoh each publishes under ``fleet/<k>/...``
(vocab/fleet.py). Each vehicle has a simulator of its own, so they share
PX4's home without meeting (a map shows them there until they take off);
vehicle k's simulator seed is ``seed + k - 1``. Each instance's two
processes are pinned to a core, round robin from the last core.
"""
from __future__ import annotations

import dataclasses
import os
from concurrent.futures import ThreadPoolExecutor

from sitl.processes import SitlConfig, SitlProcesses

def configs(cfg: SitlConfig, count: int) -> list[SitlConfig]:
    """The fleet's ``count`` configurations, from the first vehicle's ``cfg``."""
    if count < 1:
        raise ValueError(f"a fleet has at least one vehicle, not {count}")
    cpus = sorted(os.sched_getaffinity(0))
    out = []
    for k in range(1, count + 1):
        out.append(dataclasses.replace(
            cfg, instance=cfg.instance + k - 1, sysid=k, seed=cfg.seed + k - 1,
            run_dir=os.path.join(cfg.run_dir, f"vehicle{k}") if count > 1 else cfg.run_dir,
            cpu=cpus[-1 - (k - 1) % len(cpus)] if len(cpus) > 1 else None,
            zenoh=cfg.zenoh and cfg.zenoh.for_vehicle(k), sim_args=list(cfg.sim_args), env=dict(cfg.env), sensors=dict(cfg.sensors), fcc_args=list(cfg.fcc_args)))
    return out


class Fleet:
    """The SitlProcesses of every vehicle, started and stopped together."""

    def __init__(self, cfgs: list[SitlConfig]):
        self.vehicles = [SitlProcesses(c) for c in cfgs]

    def __enter__(self) -> "Fleet":
        try:
            for v in self.vehicles:
                v.start()
        except BaseException:
            self.stop()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def wait(self) -> None:
        """Block until the first FCC ends (e.g. Ctrl-C), then stop all."""
        try:
            self.vehicles[0].fcc.wait()
        finally:
            self.stop()

    def stop(self) -> None:
        for v in self.vehicles:
            v.stop()


def fly_all(flights: list) -> list:
    """Run each ``(function, args...)`` flight at once (each waits on its own vehicle's sockets); their results."""
    with ThreadPoolExecutor(max_workers=len(flights)) as pool:
        return [f.result() for f in [pool.submit(fn, *args) for fn, *args in flights]]
