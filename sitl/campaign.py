"""Monte Carlo campaigns: one scenario flown over a grid or a random sample of its inputs, times N seeds.

``sitl campaign FILE.toml`` (missions/campaigns/)::

    scenario = "square_wind"      any ``sitl fly --scenario`` name or path
    seeds = 4                     each case flown with the scenario's seed + 0..3
    samples = 50                  a random sample of 50 cases; omit for the full grid
    sample_seed = 1               the sampler's own seed (the cases are the same on every run)
    rank = "max_cross_track_m"    the worst cases: failures first, then the largest of this figure
    worst = 5

    [sweep]                       dotted keys into the scenario's TOML (list items by index), or
                                  vehicle.KEY: a field of the vehicle file (a copy of it is flown)
    "env.wind_speed" = {uniform = [0.0, 10.0]}
    "env.gust.amplitude.1" = {uniform = [0.0, 5.0]}
    "params.MPC_XY_VEL_MAX" = {values = [3.0, 5.0]}

A key of ``values`` is a grid axis (every value, in the grid and in the
sample); a key of ``uniform`` is drawn from its interval (a sample only; a
grid takes its two ends and the middle).

Every case gets an ``id``; ``OUT/results.jsonl`` takes one line a finished
case, written as it ends, so an interrupted campaign picks up where it
stopped (the ids already there are not flown again). A run that crashes (an
exception, or no ground truth: the simulator or the FCC died) is flown once
more, then recorded with ``status = "error"``, its message and its log, and
the campaign goes on. At the end ``OUT/results.csv`` holds every figure of
every case with its pass/fail against the scenario's ``[expect]``, and
``distributions.png``, ``pass_rate.png`` (the pass rate, and the ``rank``
figure of every run, against each swept input) and ``worst.json`` (each worst
case's seed, values and the command that reruns it alone:
``sitl campaign FILE --case ID``, which keeps that run's logs). A run's
folder (logs, truth, tlog: about 5 MB) is kept only when it failed, unless
``--keep-runs all``.

Where runs go: locally, a process pool of one run per core (``--workers``);
with ``--dask tcp://HOST:8786``, the tasks of a Dask distributed cluster
(every worker needs this package installed). Each run takes a free SITL
instance from ``SLOT_BASE`` up, held by a lock file for as long as it flies,
so runs on one machine never share a port whoever started them, and pins
itself to core ``slot % cores``.
"""
from __future__ import annotations

import csv
import dataclasses
import fcntl
import itertools
import json
import math
import os
import random
import shutil
import tempfile
import time
import tomllib
from contextlib import contextmanager
from pathlib import Path

from sim_bridge.scenario import load_scenario, parse_scenario, scenario_path

SLOT_BASE = 900                   # campaign runs use instances 900..999 (vocab/ports.py's scheme ends at 999)
SLOTS = 100
FIGURES = ("sim_time_s", "wall_time_s", "max_cross_track_m", "rms_cross_track_m", "land_error_m",
           "touchdown_distance_m", "touchdown_speed_mps", "max_tilt_deg")


@dataclasses.dataclass
class Campaign:
    path: Path
    scenario: Path
    seeds: int
    sweep: dict
    samples: int | None
    sample_seed: int
    rank: str
    worst: int

    def cases(self) -> list[dict]:
        """Every case: {'id', 'seed', 'values': {key: value}}; the same list on every call."""
        points = self._sample() if self.samples else self._grid()
        base_seed = load_scenario(self.scenario).seed
        return [{"id": f"{i:04d}-s{k}", "seed": base_seed + k, "values": values}
                for i, values in enumerate(points) for k in range(self.seeds)]

    def _grid(self) -> list[dict]:
        axes = {key: spec["values"] if "values" in spec else
                [spec["uniform"][0], sum(spec["uniform"]) / 2, spec["uniform"][1]] for key, spec in self.sweep.items()}
        return [dict(zip(axes, combo)) for combo in itertools.product(*axes.values())]

    def _sample(self) -> list[dict]:
        rng = random.Random(self.sample_seed)
        return [{key: rng.choice(spec["values"]) if "values" in spec else round(rng.uniform(*spec["uniform"]), 4)
                 for key, spec in self.sweep.items()} for _ in range(self.samples)]


def load(path) -> Campaign:
    """A campaign file, checked (ValueError names the file and the key)."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"{path}: no such campaign file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from None
    unknown = set(data) - {"scenario", "seeds", "samples", "sample_seed", "rank", "worst", "sweep", "description"}
    if unknown:
        raise ValueError(f"{path}: unknown keys {sorted(unknown)}")
    if "scenario" not in data:
        raise ValueError(f"{path}: 'scenario' is required")
    sweep = data.get("sweep", {})
    for key, spec in sweep.items():
        ok = isinstance(spec, dict) and (
            (set(spec) == {"values"} and isinstance(spec["values"], list) and spec["values"]) or
            (set(spec) == {"uniform"} and isinstance(spec["uniform"], list) and len(spec["uniform"]) == 2))
        if not ok:
            raise ValueError(f"{path}: sweep.{key}: expected {{values = [...]}} or {{uniform = [lo, hi]}}")
    campaign = Campaign(path=path, scenario=scenario_path(data["scenario"]), seeds=int(data.get("seeds", 1)),
                        sweep=sweep, samples=data.get("samples"), sample_seed=int(data.get("sample_seed", 0)),
                        rank=data.get("rank", "max_cross_track_m"), worst=int(data.get("worst", 5)))
    for case in campaign.cases()[:1]:
        scenario_for(campaign, case, tempfile.gettempdir())          # every key applies, every value checks
    return campaign


def _set(data, dotted: str, value) -> None:
    """data[a][b][2] = value for 'a.b.2' (tables created on the way, list items by index)."""
    *head, last = dotted.split(".")
    node = data
    for part in head:
        node = node[int(part)] if isinstance(node, list) else node.setdefault(part, {})
    if isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value


def scenario_for(campaign: Campaign, case: dict, work_dir: str):
    """The case's Scenario: the campaign's, with the case's seed and values (ValueError if one does not fit)."""
    data = tomllib.loads(campaign.scenario.read_text())
    data["seed"] = case["seed"]
    vehicle_fields = {k[len("vehicle."):]: v for k, v in case["values"].items() if k.startswith("vehicle.")}
    try:
        for key, value in case["values"].items():
            if not key.startswith("vehicle."):
                _set(data, key, value)
        if vehicle_fields:
            data["airframe"] = data.get("airframe") or data.get("vehicle", "quad_x")
            data["vehicle"] = _vehicle_copy(data.get("vehicle", "quad_x"), vehicle_fields, work_dir, case["id"])
    except (KeyError, IndexError, ValueError, TypeError) as exc:
        raise ValueError(f"{campaign.path}: case {case['id']}: {exc!r} does not fit the scenario") from None
    return parse_scenario(data, campaign.scenario)


def _vehicle_copy(vehicle: str, fields: dict, work_dir: str, case_id: str) -> str:
    """A vehicle file of the case's fields over the scenario's vehicle (its ``base``)."""
    import tomli_w
    from sim_bridge.vehicle import vehicle_path
    data = {"base": str(vehicle_path(vehicle).resolve())}
    for key, value in fields.items():
        _set(data, key, value)
    path = os.path.join(work_dir, f"vehicle-{case_id}.toml")
    with open(path, "wb") as f:
        tomli_w.dump(data, f)
    return path


@contextmanager
def instance_slot(base: int = SLOT_BASE, count: int = SLOTS):
    """A SITL instance no other run on this machine holds (a lock file per instance)."""
    folder = os.path.join(tempfile.gettempdir(), "pysitl-instances")
    os.makedirs(folder, exist_ok=True)
    while True:
        for instance in range(base, base + count):
            f = open(os.path.join(folder, f"{instance}.lock"), "w")
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                f.close()
                continue
            try:
                yield instance
            finally:
                f.close()
            return
        time.sleep(0.2)          # every slot busy: another campaign fills the machine


def run_case(campaign_path: str, case: dict, out_dir: str, keep_runs: str = "failed") -> dict:
    """Fly one case (retried once if it crashes); its row for the results table. Runs in a worker.
    ``keep_runs``: whose run folder (logs, truth, tlog: about 5 MB a run) stays: 'all', 'failed' or 'none'."""
    from sitl.scenario_run import run_scenario
    campaign = load(campaign_path)
    run_dir = os.path.join(out_dir, "runs", case["id"])
    error = None
    for attempt in (1, 2):
        started = time.monotonic()
        try:
            scenario = scenario_for(campaign, case, out_dir)
            with instance_slot() as instance:
                cpus = sorted(os.sched_getaffinity(0))
                os.environ["SITL_CPU"] = str(cpus[instance % len(cpus)])
                summary = run_scenario(scenario, instance=instance, run_dir=run_dir)
            if "sim_time_s" in summary:
                result = row(case, summary, attempt, run_dir)
                if keep_runs == "none" or (keep_runs == "failed" and result["passed"]):
                    shutil.rmtree(run_dir, ignore_errors=True)
                    result["run_dir"] = ""
                return result
            error = summary.get("error", "no ground truth")
        except Exception as exc:  # noqa: BLE001 -- a crashed run is recorded, the campaign goes on
            error = f"{type(exc).__name__}: {exc}"
        wall = time.monotonic() - started
    log = os.path.join(run_dir, "fcc.log")
    return {"id": case["id"], "seed": case["seed"], **case["values"], "status": "error", "passed": False,
            "attempts": 2, "error": str(error)[:2000], "log": log if os.path.exists(log) else "", "wall_s": wall}


def row(case: dict, summary: dict, attempt: int, run_dir: str) -> dict:
    out = {"id": case["id"], "seed": case["seed"], **case["values"], "status": "ok", "passed": summary["passed"],
           "attempts": attempt, "run_dir": run_dir}
    for key in FIGURES:
        if isinstance(summary.get(key), (int, float)):
            out[key] = summary[key]
    for key, value in summary.get("figures", {}).items():
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            out[key] = value
    for key, verdict in summary.get("expect", {}).items():
        out[f"ok:{key}"] = verdict["ok"]
    return out


def done_rows(out_dir: str) -> dict:
    """The rows already in results.jsonl, by id (a torn last line, from a kill mid-write, is dropped)."""
    rows = {}
    path = os.path.join(out_dir, "results.jsonl")
    if os.path.exists(path):
        with open(path) as f:
            for line in f:
                try:
                    r = json.loads(line)
                except json.JSONDecodeError:
                    continue
                rows[r["id"]] = r
    return rows


def run(campaign: Campaign, out_dir: str, workers: int | None = None, dask: str | None = None,
        progress: bool = True, keep_runs: str = "failed") -> list[dict]:
    """Fly every case not yet in OUT/results.jsonl; every row, in case order."""
    os.makedirs(out_dir, exist_ok=True)
    cases = campaign.cases()
    rows = done_rows(out_dir)
    todo = [c for c in cases if c["id"] not in rows]
    path = os.path.join(out_dir, "results.jsonl")
    _rewrite(path, rows.values())                     # without a torn last line, if a kill left one
    with open(path, "a") as log, _progress(len(cases), len(rows), progress) as bar:
        for r in _execute(str(campaign.path), todo, out_dir, workers, dask, keep_runs):
            log.write(json.dumps(r, allow_nan=False, default=str) + "\n")
            log.flush()
            rows[r["id"]] = r
            bar.update(1)
            bar.set_postfix(failed=sum(not x["passed"] for x in rows.values()))
    return [rows[c["id"]] for c in cases]


def _rewrite(path: str, rows) -> None:
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.writelines(json.dumps(r, allow_nan=False, default=str) + "\n" for r in rows)
    os.replace(tmp, path)


@contextmanager
def _progress(total: int, done: int, show: bool):
    from tqdm import tqdm
    with tqdm(total=total, initial=done, unit="run", disable=not show, smoothing=0.1) as bar:
        yield bar


def _execute(campaign_path: str, todo: list, out_dir: str, workers: int | None, dask: str | None, keep: str):
    """Each case's row as it finishes, on a local process pool or a Dask cluster."""
    if not todo:
        return
    if dask:
        from dask.distributed import Client, as_completed
        with Client(dask) as client:
            futures = [client.submit(run_case, campaign_path, c, out_dir, keep, key=f"campaign-{c['id']}",
                                     pure=False) for c in todo]
            for future in as_completed(futures):
                yield future.result()
        return
    from concurrent.futures import ProcessPoolExecutor, as_completed
    workers = workers or len(os.sched_getaffinity(0))
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for future in as_completed([pool.submit(run_case, campaign_path, c, out_dir, keep) for c in todo]):
            yield future.result()


# -- the report --

def worst_cases(campaign: Campaign, rows: list[dict]) -> list[dict]:
    """Failures first (errors, then failed expectations), then the largest ``rank`` figure."""
    def badness(r):
        return (r["status"] == "error", not r["passed"], r.get(campaign.rank, -math.inf))
    return sorted(rows, key=badness, reverse=True)[:campaign.worst]


def write_report(campaign: Campaign, rows: list[dict], out_dir: str) -> str:
    """results.csv, worst.json and the plots; returns the text summary."""
    columns = list(dict.fromkeys(k for r in rows for k in r))
    with open(os.path.join(out_dir, "results.csv"), "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)
    worst = [dict(w, rerun=f"sitl campaign {campaign.path} --case {w['id']}") for w in worst_cases(campaign, rows)]
    with open(os.path.join(out_dir, "worst.json"), "w") as f:
        json.dump(worst, f, indent=1, default=str)
    _plots(campaign, rows, out_dir)
    return summary_text(campaign, rows, worst)


def throughput(rows: list[dict], wall_s: float) -> float:
    """Sim-seconds flown per wall-second."""
    return sum(r.get("sim_time_s", 0.0) for r in rows) / wall_s if wall_s > 0 else 0.0


def summary_text(campaign: Campaign, rows: list[dict], worst: list[dict]) -> str:
    n = len(rows)
    passed = sum(r["passed"] for r in rows)
    errors = sum(r["status"] == "error" for r in rows)
    lines = [f"campaign {campaign.path.name}: scenario {campaign.scenario.stem}, {n} runs, {passed} passed "
             f"({100 * passed / n:.1f} %), {n - passed - errors} failed, {errors} errors"]
    for key in FIGURES + tuple(sorted({k for r in rows for k in r if k.startswith("micro") or k.startswith("e_")})):
        values = sorted(r[key] for r in rows if isinstance(r.get(key), (int, float)))
        if values:
            p = lambda q: values[min(len(values) - 1, int(q * len(values)))]  # noqa: E731
            lines.append(f"  {key:<22} min {values[0]:9.3f}  median {p(0.5):9.3f}  p95 {p(0.95):9.3f}  "
                         f"max {values[-1]:9.3f}")
    lines.append(f"worst {len(worst)} (failures first, then {campaign.rank}):")
    for w in worst:
        values = ", ".join(f"{k}={w[k]}" for k in campaign.sweep)
        verdict = "ERROR" if w["status"] == "error" else "PASS" if w["passed"] else "FAIL"
        lines.append(f"  {w['id']} seed {w['seed']}: {verdict} {campaign.rank}={w.get(campaign.rank, '-')}  "
                     f"({values})  rerun: {w['rerun']}")
    return "\n".join(lines)


def _plots(campaign: Campaign, rows: list[dict], out_dir: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    figures = [k for k in FIGURES if k != "wall_time_s" and any(isinstance(r.get(k), (int, float)) for r in rows)]
    fig, axes = plt.subplots(1, max(1, len(figures)), figsize=(3.2 * max(1, len(figures)), 3), squeeze=False)
    for ax, key in zip(axes[0], figures):
        ax.hist([r[key] for r in rows if isinstance(r.get(key), (int, float))], bins=20, color="tab:blue")
        ax.set_title(key, fontsize=8)
    fig.suptitle(f"{campaign.scenario.stem}: {len(rows)} runs")
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "distributions.png"), dpi=90)
    plt.close(fig)
    keys = list(campaign.sweep)
    fig, axes = plt.subplots(2, max(1, len(keys)), figsize=(3.6 * max(1, len(keys)), 5.5), squeeze=False)
    for top, bottom, key in zip(axes[0], axes[1], keys):
        centres, rates = pass_rate(rows, key)
        top.plot(centres, rates, "o-")
        top.set_ylim(-0.05, 1.05)
        top.set_ylabel("pass rate")
        ok = [r for r in rows if key in r and isinstance(r.get(campaign.rank), (int, float))]
        bottom.scatter([r[key] for r in ok], [r[campaign.rank] for r in ok], s=6,
                       c=["tab:blue" if r["passed"] else "tab:red" for r in ok])
        bottom.set_xlabel(key, fontsize=8)
        bottom.set_ylabel(campaign.rank, fontsize=8)
    fig.suptitle(f"{campaign.scenario.stem}: pass rate and {campaign.rank} against each swept input (red: failed)",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "pass_rate.png"), dpi=90)
    plt.close(fig)


def pass_rate(rows: list[dict], key: str, bins: int = 8) -> tuple[list, list]:
    """The pass fraction against ``key``: per value for few values, else per bin of equal width."""
    values = sorted({r[key] for r in rows if key in r})
    if len(values) <= bins:
        groups = [(v, [r for r in rows if r.get(key) == v]) for v in values]
    else:
        lo, hi = values[0], values[-1]
        width = (hi - lo) / bins
        groups = [(lo + (i + 0.5) * width, [r for r in rows if key in r and
                                            min(int((r[key] - lo) / width), bins - 1) == i]) for i in range(bins)]
    groups = [(c, g) for c, g in groups if g]
    return [c for c, _ in groups], [sum(r["passed"] for r in g) / len(g) for _, g in groups]


def rerun(campaign: Campaign, case_id: str, out_dir: str) -> tuple[dict, dict | None]:
    """Fly one case alone, in a folder of its own; (its new row, its row from the campaign's results or None)."""
    case = next((c for c in campaign.cases() if c["id"] == case_id), None)
    if case is None:
        raise ValueError(f"{campaign.path}: no case {case_id!r}")
    again = run_case(str(campaign.path), case, os.path.join(out_dir, "rerun"), keep_runs="all")
    return again, done_rows(out_dir).get(case_id)


def same_figures(a: dict, b: dict) -> list[str]:
    """The keys two rows of one case disagree on, but where it ran and how long it took."""
    return sorted(k for k in (set(a) | set(b)) - {"run_dir", "wall_time_s", "wall_s", "attempts"}
                  if a.get(k) != b.get(k))
