"""Prints the compiled kernels' load time: cold (an empty NUMBA_CACHE_DIR, a fresh process
that compiles them) and warm (a fresh process that loads them from that cache).

The cold load compiles on both cores: the process starts one worker process that compiles
about half the jobs (`ikviewer.ik.compiled.parallel`). Printed: the child's `compiled.load()`
wall time (the figure of issue 19's target), the whole process's wall time, and the CPU
time of the child and of every process it started (the worker), which is the work done
whatever the others' load. Wall time on the shared 2-core machine depends on the others'
load (printed first, before each round).

Usage: python benchmarks/bench_compile.py [--rounds N] [--profile] [--serial] [--timeline]
  --profile: in the cold round, also print numba's compile time per function (the slowest
  first), from numba's event recorder (of the child process only: with the worker, its
  jobs show as loads from the cache; use --serial to see every job).
  --serial: no worker (IKVIEWER_COMPILE_WORKERS=0), the one-process compile.
  --timeline: each job's wall span and CPU in the cold round, in both processes (without
  it, each process's totals: its jobs' CPU, its waits, the worker's start-up and idle end).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

_CHILD = r"""
import json, sys, time
began = time.perf_counter()
profile = sys.argv[1] == "1"
if profile:
    from numba.core import event
    recording = event.install_recorder("numba:compile")
    recorder = recording.__enter__()
    llvm_recording = event.install_recorder("numba:llvm_lock")
    llvm = llvm_recording.__enter__()
from ikviewer.ik import compiled
imported = time.perf_counter()
ok = compiled.load()
done = time.perf_counter()
report = {"ok": ok, "status": compiled.status(), "load": done - imported,
          "in_process": done - began, "cpu": time.process_time(),
          "import": imported - began}
shared = compiled.compile_report()
if shared is not None:
    report["spans"] = [span._asdict() for span in shared.spans]
if profile:
    recording.__exit__(None, None, None)
    llvm_recording.__exit__(None, None, None)
    held, since, depth = 0.0, 0.0, 0
    for ts, ev in llvm.buffer:  # (the lock is re-entrant: count the outermost holds)
        if ev.is_start:
            depth += 1
            if depth == 1:
                since = ts
        elif depth:
            depth -= 1
            if depth == 0:
                held += ts - since
    report["llvm_lock"] = held
    per = {}
    starts = {}
    for ts, ev in recorder.buffer:
        key = str(ev.data["dispatcher"].py_func.__qualname__) + str(ev.data.get("args", ""))
        if ev.is_start:
            starts[key] = ts
        elif key in starts:
            name = ev.data["dispatcher"].py_func.__qualname__
            per[name] = per.get(name, 0.0) + ts - starts.pop(key)
    report["per_function"] = per
print(json.dumps(report))
"""


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _round(cache_dir: str, profile: bool, serial: bool) -> dict:
    repo = Path(__file__).resolve().parents[1]
    env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir, "IKVIEWER_COMPILED": "1",
           "PYTHONPATH": str(repo) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    if serial:
        env["IKVIEWER_COMPILE_WORKERS"] = "0"
    began, cpu_before = time.perf_counter(), _children_cpu()
    out = subprocess.run([sys.executable, "-c", _CHILD, "1" if profile else "0"], env=env,
                         capture_output=True, text=True, check=False)
    if out.returncode != 0:
        sys.exit(f"the measuring child failed:\n{out.stderr}")
    report = json.loads(out.stdout.strip().splitlines()[-1])
    report["process"] = time.perf_counter() - began
    report["all_cpu"] = _children_cpu() - cpu_before  # (the child and the worker it reaped)
    return report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=1, help="cold/warm pairs (default 1)")
    parser.add_argument("--profile", action="store_true",
                        help="numba's compile time per function in the cold round")
    parser.add_argument("--serial", action="store_true",
                        help="compile in one process (no worker: IKVIEWER_COMPILE_WORKERS=0)")
    parser.add_argument("--timeline", action="store_true",
                        help="print each job's span in the cold round (both processes)")
    args = parser.parse_args()
    mode = "one process" if args.serial else "this process and one worker"
    print(f"cold compile on {mode}; 2-core machine")
    for r in range(args.rounds):
        load = os.getloadavg()
        with tempfile.TemporaryDirectory(prefix="ikviewer-numba-") as cache_dir:
            cold = _round(cache_dir, args.profile, args.serial)
            warm = _round(cache_dir, False, args.serial)
        if not cold["ok"]:
            print(f"the kernels did not load: {cold['status']}")
            sys.exit(1)
        print(f"round {r + 1} (load average {load[0]:.2f} {load[1]:.2f}): cold compile "
              f"{cold['load']:.1f} s (process {cold['process']:.1f} s; CPU {cold['all_cpu']:.1f}"
              f" s in all, {cold['cpu']:.1f} s in the process); warm load from cache "
              f"{warm['load']:.2f} s (process {warm['process']:.2f} s, CPU {warm['cpu']:.2f} s)")
        if args.profile:
            print(f"  time holding numba's LLVM lock (LLVM's share, wall): "
                  f"{cold['llvm_lock']:.1f} s of {cold['load']:.1f} s")
            per = sorted(cold["per_function"].items(), key=lambda kv: -kv[1])
            print("  numba compile time per function (inclusive of callees it compiles):")
            for name, seconds in per[:25]:
                print(f"    {seconds:7.2f} s  {name}")
        if cold.get("spans"):
            _print_spans(cold["spans"], cold["load"], args.timeline)


def _print_spans(spans: list[dict], load: float, timeline: bool) -> None:
    """Each process's share of the cold load: its jobs' CPU, its waits and idle time."""
    for who in ("here", "worker"):
        own = [s for s in spans if s["who"] == who]
        if not own:
            continue
        jobs = [s for s in own if s["what"] not in ("start", "wait")
                and not s["what"].endswith("(loaded)")]
        loads = [s for s in own if s["what"].endswith("(loaded)")]
        cpu = sum(s["cpu"] or 0.0 for s in jobs)
        waited = sum(s["ended"] - s["began"] for s in own if s["what"] == "wait")
        last = max(s["ended"] for s in own)
        line = f"  {who}: {len(jobs)} jobs compiled, {cpu:.1f} s CPU in them, "
        if loads:
            line += (f"{len(loads)} of the worker's loaded from the cache in "
                     f"{sum(s['cpu'] or 0.0 for s in loads):.2f} s CPU, ")
        line += f"ended at {last:.1f} s"
        if who == "here":
            line += f"; waited for the worker {waited:.1f} s"
        start = [s for s in own if s["what"] == "start"]
        if start:
            line += (f"; start-up (launch to first claim) {start[0]['ended']:.1f} s "
                     f"(CPU {start[0]['cpu']:.1f} s); idle at the end "
                     f"{max(0.0, load - last):.1f} s")
        print(line)
    if timeline:
        for s in spans:
            cpu = "" if s["cpu"] is None else f" CPU {s['cpu']:.2f} s"
            print(f"    {s['began']:6.2f}-{s['ended']:6.2f} s  {s['who']:6s} {s['what']}{cpu}")


if __name__ == "__main__":
    main()
