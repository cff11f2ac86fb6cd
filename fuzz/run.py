"""``python -m fuzz.run TARGET [--seconds N | --runs N] [--seed S]``: fuzz one input path.

atheris (libFuzzer for Python, coverage-guided over the FCC's and the
shared vocabulary's code, instrumented at import) runs fuzz/targets.py's
target from its seed corpus (fuzz/corpus/TARGET: frames from recorded
ground-station sessions, fuzz/seed_corpus.py), growing a working corpus in
runs/fuzz/TARGET. A crash -- an exception, or a broken invariant of
fuzz/vehicle.py's oracle -- is written to runs/fuzz/crash-* with its
traceback; tests/test_fuzz.py replays every input kept in
tests/fuzz_regressions. libFuzzer's final line gives the executions and
the coverage (cov: edges, ft: features).
"""
from __future__ import annotations

import argparse
import os
import sys

import atheris

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("target")
    ap.add_argument("--seconds", type=int, default=60)
    ap.add_argument("--runs", type=int, default=-1, help="stop after N inputs (a fixed pass for CI)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--work", default=os.path.join(ROOT, "runs", "fuzz"))
    args = ap.parse_args(argv)
    with atheris.instrument_imports(include=["fcc", "vocab", "fuzz", "pymavlink"]):
        from fuzz.targets import TARGETS
    if args.target not in TARGETS:
        print(f"fuzz: unknown target {args.target!r}; one of {', '.join(TARGETS)}", file=sys.stderr)
        return 2
    work = os.path.join(args.work, args.target)
    os.makedirs(work, exist_ok=True)
    seeds = os.path.join(ROOT, "fuzz", "corpus", args.target)
    corpora = [work] + ([seeds] if os.path.isdir(seeds) else [])
    libfuzzer = [sys.argv[0], *corpora, f"-seed={args.seed}", f"-max_total_time={args.seconds}",
                 f"-runs={args.runs}", "-print_final_stats=1", "-max_len=2048", "-len_control=0",
                 f"-artifact_prefix={os.path.join(args.work, '')}"]
    atheris.Setup(libfuzzer, TARGETS[args.target])
    atheris.Fuzz()
    return 0


if __name__ == "__main__":
    sys.exit(main())
