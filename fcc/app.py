"""The flight control computer: modules, the task table, and the main loop.

This file is the FCC's wiring diagram. Modules talk only through the bus;
the task table below is the whole timing of the firmware (AP_Scheduler
style), and the IMU samples arriving from the simulator pace it.

Python's garbage collector is one row of the table too: automatic collection
is off in flight and the ``gc`` task collects once a second. Left automatic,
a collection starts inside whichever task allocates at the wrong moment and
is counted as that task's overrun (benchmarks/task_costs.py: 20-30 us in
one run of the 2 us sysid task in a thousand). Everything built at boot is
frozen out of the collector's reach (gc.freeze), so a collection only
visits what was made since.
"""
from __future__ import annotations

import gc
import importlib.metadata
import json
import os

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from fcc import commander, health, logger, model, scheduler  # noqa: E402
from fcc.airframes import load_airframe  # noqa: E402
from fcc.commander import Commander  # noqa: E402
from fcc.estimation import estimator  # noqa: E402
from fcc.fixedwing import vehicle as fixedwing  # noqa: E402
from fcc.links import fleet as fleet_link  # noqa: E402
from fcc.links.gcs import default_endpoints  # noqa: E402
from fcc.links.hil import SimLink  # noqa: E402
from fcc.links import signing as signing_link  # noqa: E402
from fcc.links.signing import Signing  # noqa: E402
from fcc.mission import protocol as mission_protocol  # noqa: E402
from fcc.mission.protocol import MissionService  # noqa: E402
from fcc.mission.store import MissionStore  # noqa: E402
from fcc.multirotor import vehicle as multirotor  # noqa: E402
from fcc.params import ParamStore  # noqa: E402
from fcc.scheduler import Scheduler, Task  # noqa: E402
from fcc.services import offboard  # noqa: E402
from fcc.services.commands import CommandService  # noqa: E402
from fcc.services.intervals import IntervalService  # noqa: E402
from fcc.services.link import LinkService  # noqa: E402
from fcc.services.log_transfer import LogTransferService  # noqa: E402
from fcc.services.offboard import OffboardService  # noqa: E402
from fcc.services.params import CAPABILITY_BITS as PARAM_CAPABILITIES  # noqa: E402
from fcc.services.params import ParamService  # noqa: E402
from fcc.services import router as router_service  # noqa: E402
from fcc.services.router import Router  # noqa: E402
from fcc.services.signing import SigningService  # noqa: E402
from fcc.services.telemetry import Telemetry  # noqa: E402
from fcc.task_faults import Reaction, TaskFaultMonitor, inject  # noqa: E402
from fcc.topics import Bus  # noqa: E402
from vocab.params import collect  # noqa: E402
from vocab.tlog import TlogWriter  # noqa: E402

LOOP_HZ = 250.0
CAPABILITIES = (mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED)

CLASSES = {"multirotor": multirotor, "fixedwing": fixedwing}     # the airframe's class -> its modules
SHARED_PARAMS = (model.PARAMS, scheduler.PARAMS, commander.PARAMS, health.PARAMS, logger.PARAMS, offboard.PARAMS,
                 mission_protocol.PARAMS, router_service.PARAMS, fleet_link.PARAMS, signing_link.PARAMS,
                 *estimator.PARAM_GROUPS)
PARAM_GROUPS = SHARED_PARAMS + multirotor.PARAM_GROUPS       # the default airframe's (quad_x) table


def param_groups(vehicle_class: str = "multirotor") -> tuple:
    """The parameter table of an FCC flying a vehicle of that class."""
    return SHARED_PARAMS + CLASSES[vehicle_class].PARAM_GROUPS


def all_param_groups() -> tuple:
    """Every parameter of every class, each once (the published metadata, vocab/fcc_parameters.json)."""
    groups = list(SHARED_PARAMS)
    for cls in CLASSES.values():
        groups += [g for g in cls.PARAM_GROUPS if g not in groups]
    return tuple(groups)


def _collect_garbage(now_us: int) -> None:
    gc.collect()


def _version() -> str:
    try:
        return importlib.metadata.version("pysitl")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


class FlightControlComputer:
    def __init__(self, airframe: str = "quad_x", instance: int = 0, state_dir: str = "state/0",
                 gcs_sync_hz: float = 0.0, overrides: dict | None = None, task_faults: dict | None = None,
                 task_slow: dict | None = None, log_info: dict | None = None, tlog: str | None = None,
                 gcs_shared_port: int = 0, zenoh=None, signing_key: bytes | None = None,
                 bind: str = "127.0.0.1"):
        """``task_faults`` {task: sim s} / ``task_slow`` {task: us}: test hooks,
        fcc.task_faults.inject; ``log_info``: more keys for the ULog's info block (the launcher's
        simulator seed); ``tlog``: record the ground-station links there (vocab/tlog.py);
        ``gcs_shared_port``: the fleet's ground-station port (fcc/links/gcs.py); ``zenoh``: a
        vocab.fleet.ZenohOptions to join the fleet's Zenoh bus with (fcc/links/fleet.py);
        ``signing_key``: sign the ground-station links with this key (stored; fcc/links/signing.py);
        ``bind``: the address the ground-station links listen on."""
        self.airframe = load_airframe(airframe)
        self.vehicle_class = CLASSES[self.airframe.vehicle_class]
        self.state_dir = state_dir
        self.overrides = dict(overrides or {})
        self.log_info = {"sys_name": "pysitl", "ver_sw": _version(), "ver_hw": "SITL", "sys_airframe": airframe,
                         "sys_vehicle_class": self.airframe.vehicle_class, "sys_mav_type": self.airframe.mav_type,
                         **(log_info or {})}
        self.injected = (dict(task_faults or {}), dict(task_slow or {}))
        self.link = SimLink(None, instance, mav_type=self.airframe.mav_type)
        mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.signing = Signing(os.path.join(state_dir, "signing.key"))
        if signing_key is not None:
            self.signing.set_key(signing_key)
        mav.signing = self.signing.state
        self.endpoints = default_endpoints(instance, mav, self.clock, gcs_on_sim_clock=gcs_sync_hz > 0,
                                           gcs_shared_port=gcs_shared_port, signing=self.signing, bind=bind)
        self.zenoh = zenoh
        self.fleet = None
        if gcs_sync_hz > 0:
            self.endpoints[1].sync_period_us = int(1e6 / gcs_sync_hz)
        self.tlog = TlogWriter(tlog) if tlog else None
        for ep in self.endpoints:
            ep.tlog = self.tlog
        self._reboot_pending = False
        self.logger = None
        self._boot()

    def clock(self) -> int:
        """The FCC clock: the simulator's time (lockstep)."""
        return self.link.now_us

    def _boot(self) -> None:
        """Everything a reboot rebuilds: parameters (re-read from disk), bus,
        modules, services, scheduler. The links -- the simulator socket and
        the ground-station sockets -- stay, as a board's radios would; the
        flight log being written is closed (a reboot starts a new one)."""
        if self.logger is not None:
            self.logger.close()
        self.params = ParamStore(collect(param_groups(self.airframe.vehicle_class)), self.airframe.params,
                                 path=os.path.join(self.state_dir, "params.json"))
        for name, value in self.overrides.items():
            self.params.set(name, value, persist=False)
        self._join_fleet(int(self.params["MAV_SYS_ID"]))
        self.bus = Bus()
        self.link.bus = self.bus
        self._build_modules()
        self._build_gcs()
        tasks = self._task_table()
        inject(tasks, *self.injected)
        self.faults = TaskFaultMonitor(self.bus, tasks)
        self.scheduler = Scheduler(tasks, LOOP_HZ, on_fault=self.faults.record,
                                   jitter_us=int(self.params["SCHED_JITTER_US"]))
        self._stopped = [0.0] * len(self.mixer.outputs)
        self.params.on_change(self._reconfigure)

    def request_reboot(self) -> None:
        """PREFLIGHT_REBOOT_SHUTDOWN: reboot after this tick (its ACK goes out first)."""
        self._reboot_pending = True

    def _build_modules(self) -> None:
        """The shared modules, and the airframe's class's (each an attribute by its name: self.mixer ...)."""
        p, bus, cls = self.params, self.bus, self.vehicle_class
        self.estimator = estimator.EstimatorModule(bus, p)
        self.health = health.HealthMonitor(bus, p, self.gcs_silence)
        self.commander = Commander(bus, p, **cls.commander_options(p))
        self.class_modules = cls.build(bus, p, self.airframe)
        for name, module in self.class_modules.items():
            setattr(self, name, module)
        self.logger = logger.TopicLogger(bus, log_dir=self.log_dir, info=self.log_info)
        self.logger.configure(p)
        self.modules = (self.estimator, self.health, self.commander, *self.class_modules.values(), self.logger,
                        self.signing)

    def _join_fleet(self, sysid: int) -> None:
        """MAV_SYS_ID names the vehicle on every link: MAVLink's source system and, with Zenoh,
        its keys (a changed MAV_SYS_ID takes effect at the reboot, as on PX4)."""
        self.endpoints[0].mav.srcSystem = sysid
        if self.zenoh is not None and (self.fleet is None or self.fleet.sysid != sysid):
            if self.fleet is not None:
                self.fleet.close()
            self.fleet = fleet_link.FleetLink(self.zenoh, sysid)

    def _build_gcs(self) -> None:
        self.router = Router(self.endpoints, self.bus, sysid=int(self.params["MAV_SYS_ID"]))
        self.signing.emit = self.bus.emit
        self.signing.configure(self.params)
        SigningService(self.signing, self.bus).register(self.router)
        if self.fleet is not None:
            self.fleet.bind(self.bus, self.router)
        self.telemetry = Telemetry(self.bus, self.airframe.mav_type, self.clock, load=lambda: self.scheduler.load,
                                   comm_errors=self.comm_errors)
        streams = self.telemetry.streams()
        self.router.add_streams(streams)
        self.commands = CommandService(self.commander, self.bus, reboot=self.request_reboot)
        self.commands.register(self.router)
        self.offboard = OffboardService(self.bus, self.params)
        self.offboard.register(self.router)
        version = lambda: self.telemetry.autopilot_version(self.capabilities())  # noqa: E731
        IntervalService(streams, {mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION: version}).register(self.commands)
        LinkService(self.clock).register(self.router)
        self.param_service = ParamService(self.params, self.router)
        self.param_service.register()
        LogTransferService(self.log_dir, self.router, writing=lambda: self.logger.ulog_path).register()
        self.mission = MissionService(self.bus, self.router, self.commands,
                                      MissionStore(os.path.join(self.state_dir, "mission.json")), self.params,
                                      self.clock)

    def _task_table(self) -> list[Task]:
        """The firmware's timing, in one table: (task, rate_hz, budget_us, priority,
        what the vehicle does if the task raises -- fcc/task_faults.py); the vehicle
        class's rows (control and navigation) come from its own table. Budgets:
        twice each task's p99.9 CPU time per run over the nominal flights
        (benchmarks/task_costs.py, 2-core CI VM, 2026-12-17, the larger of
        three runs). The gcs task's exceeds the 4 ms period: its bursts of
        sends are what DESIGN.md's wall-clock GCS link is to take out of the loop."""
        log_hz = self.params["LOG_RATE_HZ"]
        r = Reaction
        return [
            Task("estimator", self.estimator.update, 250, 610, 0, r.STOP),
            Task("health", self.health.update, 10, 480, 5, r.LAND),
            Task("commander", self.commander.update, 50, 300, 10, r.DESCEND),
            *self.vehicle_class.tasks(self.class_modules),      # priorities 1-89: fcc/<class>/vehicle.py
            Task("gcs", self.router.update, 50, 5530, 90, r.LAND),
            Task("streams", self.router.send_streams, 250, 300, 91, r.LAND),
            *([Task("fleet", self.fleet.update, self.params["FLEET_RATE_HZ"], 2000, 93, r.WARN)] if self.fleet else []),
            *([Task("logger", self.logger.update, log_hz, 1370, 95, r.WARN)] if log_hz > 0 else []),
            Task("gc", _collect_garbage, 1, 1220, 99, r.WARN),
        ]

    def _reconfigure(self, params, name) -> None:
        for module in self.modules:
            module.configure(params)

    def capabilities(self) -> int:
        """AUTOPILOT_VERSION capabilities: what MAVSDK and QGC check before use."""
        return CAPABILITIES | PARAM_CAPABILITIES

    def gcs_silence(self):
        """Time since a ground station's last HEARTBEAT on the freshest link,
        each measured in its own endpoint's clock; None before any."""
        silences = [s for s in (ep.gcs_silence_us() for ep in self.endpoints) if s is not None]
        return min(silences) if silences else None

    def comm_errors(self) -> int:
        """Malformed frames on every link, and frames refused by signing (SYS_STATUS.errors_comm)."""
        return self.link.bad_frames + sum(ep.stats.bad_frames + ep.stats.signing_refused for ep in self.endpoints)

    def _tick(self, now_us: int):
        self.scheduler.tick(now_us)
        self.router.hold_barriers(now_us)
        if self.faults.reaction >= Reaction.STOP:       # at once, before the commander's next run disarms
            outputs, armed = self._stopped, False
        else:
            outputs, armed = self.mixer.outputs, self.commander.armed
        if self._reboot_pending:
            self._reboot_pending = False
            self._boot()
        return outputs, armed

    def run(self, sim_link=None) -> None:
        """Connect to the simulator (or use ``sim_link``, see SimLink.attach)
        and fly until it goes away."""
        if sim_link is None:
            self.link.idle = lambda sock: self.serve_ground_stations(None, wake=sock)
            self.link.connect()
        else:
            self.link.attach(sim_link)
        gc.collect()
        gc.freeze()
        gc.disable()          # the gc task collects (module docstring)
        try:
            self.link.run(self._tick)
        finally:
            gc.enable()

    def serve_ground_stations(self, timeout_s: float | None, wake=None) -> None:
        """While waiting for the simulator: answer real ground stations at once (Router.serve)."""
        self.router.serve(timeout_s, wake)

    def report(self) -> dict:
        return {
            "sim_time_s": self.link.now_us / 1e6,
            "ticks": self.link.ticks,
            "scheduler": self.scheduler.report(),
            "load": self.scheduler.load,
            "long_loops": self.scheduler.long_loops,
            "hil_bad_frames": self.link.bad_frames,
            "hil_bad_samples": self.link.bad_samples,
            "estimator_rejected": {"attitude": self.estimator.att.rejected, "position": self.estimator.pos.rejected,
                                   "observer": self.estimator.obs.rejected},
            "task_faults": {"reaction": self.faults.reaction.name, "errors": self.faults.errors,
                            "first": self.faults.first},
            "links": {ep.name: {k: getattr(ep.stats, k) for k in ep.stats.__slots__} for ep in self.endpoints},
        }

    @property
    def log_dir(self) -> str:
        """Where the flight logs (ULog) are written and served from."""
        return os.path.join(self.state_dir, "log")

    def shutdown(self, report_path: str | None = None, log_path: str | None = None) -> None:
        self.logger.close()
        self.link.close()
        for ep in self.endpoints:
            ep.close()
        if self.fleet is not None:
            self.fleet.close()
        if self.tlog is not None:
            self.tlog.close()
        if log_path:
            self.logger.write(log_path, self.params)
        if report_path:
            tmp = report_path + ".tmp"
            with open(tmp, "w") as f:
                json.dump(self.report(), f, indent=1)
            os.replace(tmp, report_path)
