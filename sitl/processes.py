"""Start and stop a SITL instance: simulator and FCC, in one OS process or two.

``processes`` 1 (the default): one child, ``python -m sitl.one_process``,
runs both programs with the PX4 simulator API link between them as direct
calls -- the same bytes, no sockets, about twice the speed in lockstep. Its
output (both programs' lines) goes to fcc.log. ``processes`` 2: the
simulator (``python -m sim_bridge``, sim_bridge.log) and the FCC (``python
-m fcc``, fcc.log) as separate processes over TCP, as PX4 pairs with a
simulator. Both modes always run in lockstep. With ``pin`` both are tied to one CPU core: in
lockstep only one of them runs at any moment, and a hand-over between
processes on the same core costs a context switch (about 9 us measured on
the 2-core CI machines) where a cross-core wake-up costs about 80 us --
the largest single item of the per-tick budget. The ground-station side
keeps the other core. The core is the last one, or SITL_CPU's (``_pin_cpu``).
"""
from __future__ import annotations

import ctypes
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field

PR_SET_PDEATHSIG = 1


@dataclass
class SitlConfig:
    vehicle: str = "quad_x"      # the simulator's vehicle (name or .toml path)
    airframe: str | None = None  # the FCC's airframe (fcc/airframes); None: the vehicle's name
    instance: int = 0
    speed: float = 0.0          # 0 = free-running ('max')
    seed: int = 0
    env: dict = field(default_factory=dict)
    sensors: dict = field(default_factory=dict)
    run_dir: str = "runs/latest"
    gcs_on_sim_clock: bool = False
    gcs_sync_hz: float = 10.0
    pin: bool = True
    processes: int = 1          # 1: sim and FCC in one process (direct link); 2: two processes over TCP
    profile: bool = False      # run both under cProfile, .prof files in run_dir
    fcc_args: list = field(default_factory=list)
    sim_args: list = field(default_factory=list)      # extra python -m sim_bridge flags (battery, faults)
    sysid: int = 1              # the FCC's MAV_SYS_ID
    gcs_shared_port: int = 0    # the fleet's ground-station port the FCC also sends to (14550; 0: none)
    zenoh: object = None        # a vocab.fleet.ZenohOptions: the FCC joins the fleet's Zenoh bus
    cpu: int | None = None      # the core to pin to (None: _pin_cpu's choice)


def _die_with_parent() -> None:
    """Linux: the child gets SIGTERM when the launcher dies, however it dies."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):
        pass


def _pin_cpu() -> int | None:
    """The core both processes of an instance run on: the environment's SITL_CPU
    (a CPU number, as taskset counts them) where set -- so that instances running
    at once, e.g. the test suite's parallel workers, each get their own core --
    otherwise the last CPU we may use, and none on a single-CPU machine."""
    cpus = sorted(os.sched_getaffinity(0))
    chosen = os.environ.get("SITL_CPU", "").strip()
    if chosen:
        if not chosen.isdigit() or int(chosen) not in cpus:
            raise ValueError(f"SITL_CPU={chosen}: not one of the CPUs this process may use {cpus}")
        return int(chosen)
    return cpus[-1] if len(cpus) >= 2 else None


class SitlProcesses:
    """The sim_bridge and fcc children of one SITL instance."""

    def __init__(self, cfg: SitlConfig):
        self.cfg = cfg
        os.makedirs(cfg.run_dir, exist_ok=True)
        self.truth_path = os.path.join(cfg.run_dir, "truth.npz")
        self.fcc_report = os.path.join(cfg.run_dir, "fcc_report.json")
        self.fcc_log = os.path.join(cfg.run_dir, "fcc_log.npz")
        self.tlog = os.path.join(cfg.run_dir, "gcs.tlog")
        self.sim = None
        self.fcc = None
        self._logs = []

    def start(self) -> None:
        cfg = self.cfg
        cpu = (_pin_cpu() if cfg.cpu is None else cfg.cpu) if cfg.pin else None
        sim_args = ["--vehicle", cfg.vehicle, "--instance", str(cfg.instance),
                   "--speed", "max" if cfg.speed <= 0 else str(cfg.speed), "--seed", str(cfg.seed),
                   "--env", json.dumps(cfg.env), "--sensors", json.dumps(cfg.sensors),
                   "--truth-log", self.truth_path, *cfg.sim_args]
        fcc_args = ["--vehicle", cfg.airframe or cfg.vehicle, "--instance", str(cfg.instance),
                   "--state-dir", os.path.join(cfg.run_dir, "state"), "--report", self.fcc_report,
                   "--log", self.fcc_log, "--tlog", self.tlog,
                   "--log-info", f"sim_seed={cfg.seed}", "--log-info", f"sim_vehicle={cfg.vehicle}",
                   *(["--param", f"MAV_SYS_ID={cfg.sysid}"] if cfg.sysid != 1 else []),
                   "--gcs-shared-port", str(cfg.gcs_shared_port),
                   *(cfg.zenoh.as_args() if cfg.zenoh is not None else []), *cfg.fcc_args]
        if cfg.gcs_on_sim_clock:
            fcc_args += ["--gcs-sync-hz", str(cfg.gcs_sync_hz)]
        if cfg.processes == 1:
            self.sim = self.fcc = self._spawn([*self._python("sitl.one_process"), *sim_args, "--", *fcc_args],
                                              "fcc.log", cpu)
            self._wait_for_line(self.fcc, "in process", "fcc.log")
            return
        if cfg.processes != 2:
            raise ValueError(f"processes must be 1 or 2, not {cfg.processes}")
        self.sim = self._spawn([*self._python("sim_bridge"), *sim_args], "sim_bridge.log", cpu)
        self._wait_for_line(self.sim, "listening", "sim_bridge.log")
        self.fcc = self._spawn([*self._python("fcc"), *fcc_args], "fcc.log", cpu)

    def _python(self, module: str) -> list:
        if self.cfg.profile:
            return [sys.executable, "-m", "cProfile", "-o", os.path.join(self.cfg.run_dir, f"{module}.prof"),
                    "-m", module]
        return [sys.executable, "-m", module]

    def _spawn(self, cmd, log_name: str, cpu) -> subprocess.Popen:
        log = open(os.path.join(self.cfg.run_dir, log_name), "w")
        self._logs.append(log)
        def preexec():
            _die_with_parent()
            if cpu is not None:
                os.sched_setaffinity(0, {cpu})
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, preexec_fn=preexec, env=env)

    def _wait_for_line(self, proc, text: str, log_name: str, timeout_s: float = 60.0) -> None:
        # 60 s: the simulator's start took 12 s on a busy 2-core machine; an early exit ends the wait at once
        path = os.path.join(self.cfg.run_dir, log_name)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with open(path) as f:
                if text in f.read():
                    return
            if proc.poll() is not None:
                raise RuntimeError(f"{log_name}: process exited early:\n{open(path).read()}")
            time.sleep(0.02)
        raise RuntimeError(f"{log_name}: no '{text}' within {timeout_s} s")

    def __enter__(self) -> "SitlProcesses":
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def alive(self) -> bool:
        return all(p is not None and p.poll() is None for p in (self.sim, self.fcc))

    def wait(self) -> None:
        """Block until the FCC ends (e.g. Ctrl-C), then stop both."""
        try:
            self.fcc.wait()
        finally:
            self.stop()

    def stop(self, timeout_s: float = 10.0) -> None:
        """Stop the FCC (it closes the HIL link, so the simulator writes its
        truth log and exits by itself), then make sure both are gone."""
        _end(self.fcc, signal.SIGTERM, timeout_s)
        if self.sim is not None:
            try:
                self.sim.wait(timeout_s)
            except subprocess.TimeoutExpired:
                _end(self.sim, signal.SIGINT, timeout_s)
        for log in self._logs:
            log.close()
        self._logs = []

    def log_tail(self, name: str, lines: int = 20) -> str:
        path = os.path.join(self.cfg.run_dir, name)
        if not os.path.exists(path):
            return ""
        with open(path) as f:
            return "".join(f.readlines()[-lines:])


def _end(proc, sig, timeout_s: float) -> None:
    if proc is None or proc.poll() is not None:
        return
    proc.send_signal(sig)
    try:
        proc.wait(timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
