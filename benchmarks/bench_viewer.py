"""Benchmark of the interactive viewer under Xvfb: frame rate, IK time, start-up, convergence.

Run from anywhere: ``python benchmarks/bench_viewer.py [--drags N] [--size WxH]``. Needs Xvfb
and xdotool (apt-get install xvfb xdotool). It starts a private Xvfb, runs
``ikviewer view --no-vsync --trace`` on the built-in skeleton with the default IK settings,
drives the real mouse with xdotool and reads the figures from the trace:

* the compiled IK kernels: by default (``--cache warm``) a child Python first finds them in
  numba's cache (or compiles them there) so the viewer loads warm kernels, and the idle window
  starts once the viewer has switched them on; ``--cache cold`` gives the viewer an empty
  cache (it compiles them in the background, on both cores, during the run: what a first
  start costs); ``--cache as-is`` leaves the cache alone. A run whose frame rate is measured
  while the kernels compile or load says so: every figure is also split by the trace's
  ``kernels`` phase;
* start-up: from starting the process to the first trace line appearing on disk (and the
  viewer's CPU time by then, which the other processes of a busy machine do not inflate);
* frame rate: median of the trace's ``fps`` while idle and while a drag keeps the IK busy,
  and the viewer's CPU time per frame in those windows (all its threads: the Python thread
  and llvmpipe's; the frame's cost, which the others' load inflates less than the rate);
* IK time: ``ik_ms`` of the frames in which the IK ran (median, 95th percentile, max), on the
  compiled kernels or on numpy;
* convergence: trace time from the last dragging frame (the mouse-up) to the first frame
  within epsilon, after drags of the ball towards the body and around the hand. A drag that
  does not reach is left out of the timing when its ball lies beyond the chain at full
  stretch (farther from the start bone's origin than the chain is long: no pose reaches it);
  otherwise it counts as a failure.

This is a script, not a test: nothing asserts on time. Issue-4 targets are printed alongside.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))
import xvfb  # noqa: E402  (tests/xvfb.py: the Xvfb starter the window tests use too)

EPSILON = 1e-3  # the default GoalParams.epsilon
DEFAULT_ITERATIONS_PER_FRAME = 10  # ikviewer.viewer.state.DEFAULT_ITERATIONS_PER_FRAME
TARGET_FPS = 60.0
TARGET_IK_MS = 3.0
TARGET_STARTUP_S = 2.0
TARGET_CONVERGE_S = 0.5
# Pauses of a benchmark drag: a short settle before the press, quick moves, release at once.
DRAG_TIMING = {"before_s": 0.2, "pressed_s": 0.0, "step_s": 0.02, "hold_s": 0.0}
# Drags (pixels from the ball's start), toward the body and around the hand.
DRAGS = [(45, 60), (60, 20), (30, 90), (80, 50), (20, 40), (70, 100), (50, -20), (90, 70)]


def process_cpu_s(pid: int) -> float:
    """CPU seconds (user + system, every thread) process `pid` has used so far (Linux
    /proc; nan elsewhere): start-up's cost without the other processes' share of the
    cores."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return float("nan")
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def start_xvfb(size: tuple[int, int]) -> tuple[subprocess.Popen, str]:
    """A private Xvfb on a free display (80 px taller than the window, for its decorations)."""
    server = xvfb.start_xvfb(size[0], size[1] + 80)
    if server is None:
        sys.exit("Xvfb did not start")
    return server.process, server.display


def warm_kernel_cache(env: dict[str, str]) -> str:
    """Find the compiled kernels in numba's cache, compiling them into it when they are not
    there, in a child Python with the viewer's environment; what happened, for the report."""
    began = time.perf_counter()
    done = subprocess.run(  # (the command that warms the cache, and says what it found)
        [sys.executable, "-m", "ikviewer.ik.compiled"],
        env={**env, "IKVIEWER_COMPILED": "1"}, cwd=REPO, capture_output=True, text=True,
        timeout=900, check=False)
    status = done.stdout.strip().splitlines()[-1] if done.stdout.strip() else done.stderr[-200:]
    return f"{status}; {time.perf_counter() - began:.1f} s in a child before the viewer"


def split_by_kernels(records: list[dict], value: str, digits: int = 1) -> str:
    """The median of `value` per `kernels` phase ("on": the IK ran compiled), for the report."""
    phases: dict[str, list[float]] = {}
    for r in records:
        phases.setdefault(r.get("kernels", "?"), []).append(r[value])
    return ", ".join(f"{phase} {statistics.median(v):.{digits}f} ({len(v)} frames)"
                     for phase, v in phases.items())


def intervals_by_kernels(records: list[dict]) -> str:
    """Frame intervals (trace time to the previous frame, ms) per `kernels` phase over the
    whole run, the first frames too (a warm load now runs in them): median, max, count and
    the phase's span, for the report; the stutter a load under way costs."""
    phases: dict[str, list[float]] = {}
    spans: dict[str, list[float]] = {}
    for before, r in zip(records, records[1:], strict=False):
        phase = r.get("kernels", "?")
        phases.setdefault(phase, []).append(1000.0 * (r["time"] - before["time"]))
        spans.setdefault(phase, []).append(r["time"])
    return ", ".join(
        f"{phase} {statistics.median(v):.1f} median / {max(v):.0f} max ({len(v)} frames, "
        f"{spans[phase][0]:.2f}-{spans[phase][-1]:.2f} s)" for phase, v in phases.items())


def read_trace(path: Path) -> list[dict]:
    if not path.exists():
        return []
    lines = path.read_text().split("\n")[:-1]
    return [json.loads(line) for line in lines if line]


def wait_until(predicate, timeout_s: float, poll_s: float = 0.002):  # noqa: ANN001, ANN201
    deadline = time.perf_counter() + timeout_s
    while time.perf_counter() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(poll_s)
    return None


def out_of_reach_by(target: list[float]) -> float:
    """How far `target` lies beyond the viewer's default chain (built-in skeleton and its
    motion's first frame, rclavicle -> rhand) at full stretch: its distance from the chain's
    fixed pivot (the start bone's origin, which the chain's DOFs do not move) minus the
    chain's length; > 0 proves no pose reaches it."""
    sys.path.insert(0, str(REPO))
    from ikviewer.formats.amc import read_amc  # noqa: PLC0415
    from ikviewer.formats.asf import read_asf  # noqa: PLC0415
    from ikviewer.ik import build_chain  # noqa: PLC0415
    from ikviewer.kinematics.fk import forward_kinematics  # noqa: PLC0415
    from ikviewer.resources import default_motion_path, default_skeleton_path  # noqa: PLC0415

    skeleton = read_asf(default_skeleton_path())
    pose = read_amc(default_motion_path(), skeleton).frames[0]
    chain = build_chain(skeleton, "rclavicle", "rhand")
    pivot = forward_kinematics(skeleton, pose).start_world[chain.start]
    return math.dist(target, pivot.tolist()) - chain.reach


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    if not ordered:
        return float("nan")
    return ordered[min(len(ordered) - 1, int(round(q * (len(ordered) - 1))))]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--drags", type=int, default=6, help="reachable drags to time")
    parser.add_argument("--size", default="1280x720", help="window size WxH")
    parser.add_argument("--cache", choices=("warm", "cold", "as-is"), default="warm",
                        help="the compiled kernels: found in (or compiled into) numba's cache "
                        "before the viewer starts (warm), an empty cache (cold: the viewer "
                        "compiles them during the run) or the cache as it is")
    args = parser.parse_args()
    width, height = (int(v) for v in args.size.split("x"))
    for tool in ("Xvfb", "xdotool"):
        if shutil.which(tool) is None:
            sys.exit(f"{tool} is not installed")
    server, display = start_xvfb((width, height))
    env = {k: v for k, v in os.environ.items() if k != "WAYLAND_DISPLAY"}
    env["DISPLAY"] = display
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")

    def xdotool(*words: object) -> None:
        subprocess.run(["xdotool", *map(str, words)], env=env, check=True, timeout=10)

    with tempfile.TemporaryDirectory() as tmp:
        kernels_note = "the cache as it was"
        if args.cache == "warm":
            kernels_note = warm_kernel_cache(env)
        elif args.cache == "cold":
            env["NUMBA_CACHE_DIR"] = str(Path(tmp) / "numba-cache")
            kernels_note = "an empty cache: the viewer compiles them during the run"
        trace = Path(tmp) / "trace.jsonl"
        command = [sys.executable, "-m", "ikviewer", "view", "--size", f"{width}x{height}",
                   "--no-vsync", "--trace", str(trace), "--frames", "1000000"]
        began = time.perf_counter()
        viewer = subprocess.Popen(command, env=env, cwd=REPO, stderr=subprocess.PIPE)
        try:
            if not wait_until(lambda: trace.exists() and trace.stat().st_size > 0, 30.0):
                sys.exit(f"no trace: {viewer.stderr.read().decode() if viewer.stderr else ''}")
            startup_s = time.perf_counter() - began
            startup_cpu_s = process_cpu_s(viewer.pid)

            # The idle window: 3 s once the IK has converged on the start-up target and,
            # with a warm cache, the viewer has switched the kernels on (or failed to).
            kernels_at = None
            if args.cache == "warm":
                settled = wait_until(lambda: next(
                    (r for r in read_trace(trace) if r.get("kernels") in ("on", "off")), None),
                    60.0, poll_s=0.05)
                kernels_at = settled["time"] if settled else None
            idle_from = max(1.0, read_trace(trace)[-1]["time"])
            cpu_before = process_cpu_s(viewer.pid)
            frame_before = read_trace(trace)[-1]["frame"]
            time.sleep(3.0)
            cpu_idle_ms = 1000.0 * (process_cpu_s(viewer.pid) - cpu_before) / max(
                1, read_trace(trace)[-1]["frame"] - frame_before)
            idle = [r for r in read_trace(trace) if r["time"] > idle_from]

            # A long drag in circles keeps the IK working every frame.
            records = read_trace(trace)
            x0, y0 = records[-1]["target_screen"]
            xdotool("mousemove", round(x0), round(y0))
            time.sleep(0.2)
            xdotool("mousedown", 1)
            busy_from = read_trace(trace)[-1]["frame"]
            cpu_before = process_cpu_s(viewer.pid)
            for i in range(120):
                angle = i / 120 * 6.283
                xdotool("mousemove", round(x0 + 40 + 40 * math.cos(angle)),
                        round(y0 + 40 * math.sin(angle)))
                time.sleep(0.02)
            busy_to = read_trace(trace)[-1]["frame"]
            cpu_busy_ms = 1000.0 * (process_cpu_s(viewer.pid) - cpu_before) / max(
                1, busy_to - busy_from)
            xdotool("mousemove", round(x0), round(y0))
            time.sleep(0.5)
            xdotool("mouseup", 1)
            time.sleep(1.0)
            busy = [r for r in read_trace(trace) if busy_from < r["frame"] <= busy_to]

            converge_s: list[float] = []
            converge_frames: list[int] = []
            failures = out_of_reach = 0
            for dx, dy in DRAGS[: args.drags]:
                records = read_trace(trace)
                x0, y0 = records[-1]["target_screen"]
                xvfb.drag(xdotool, (x0, y0), (x0 + dx, y0 + dy), 10, **DRAG_TIMING)
                time.sleep(1.0)
                records = read_trace(trace)
                release = max(r["frame"] for r in records if r["dragging"])
                after = [r for r in records if r["frame"] > release]
                done = next((r for r in after if r["distance"] <= EPSILON), None)
                if done is None:
                    last = after[-1] if after else records[-1]
                    beyond = out_of_reach_by(last["target"])
                    if beyond > 0.0:
                        out_of_reach += 1
                        print(f"drag ({dx}, {dy}) px: out of reach ({beyond:.3g} beyond the "
                              f"chain at full stretch; the viewer stops {last['state']} at "
                              f"distance {last['distance']:.3g}): not timed")
                    else:
                        failures += 1
                        print(f"drag ({dx}, {dy}) px: not within epsilon 1 s after release, "
                              f"{last['state']} at distance {last['distance']:.3g} (ball at "
                              f"{', '.join(f'{v:.3f}' for v in last['target'])}, "
                              f"{-beyond:.3g} inside the chain's full stretch)")
                else:
                    converge_s.append(done["time"] - records[release]["time"])
                    converge_frames.append(done["frame"] - release)
                # Back to where it started, so every drag starts from a similar pose.
                xvfb.drag(xdotool, (x0 + dx, y0 + dy), (x0, y0), 10,
                          **{**DRAG_TIMING, "before_s": 0.1})
                time.sleep(0.8)
            # Far out of reach: the IK runs full frames of iterations until it gives up.
            records = read_trace(trace)
            x0, y0 = records[-1]["target_screen"]
            xvfb.drag(xdotool, (x0, y0), (width - 340, height - 30), 20, **DRAG_TIMING)
            time.sleep(1.0)
            records = read_trace(trace)
        finally:
            viewer.terminate()
            viewer.wait(timeout=10)
            server.terminate()
            server.wait(timeout=10)

    ik_frames = [r["ik_ms"] for r in records if r["ik_iterations"] > 0]
    iterations = [r["ik_iterations"] for r in records if r["ik_iterations"] > 0]
    idle_fps = statistics.median(r["fps"] for r in idle) if idle else float("nan")
    busy_fps = statistics.median(r["fps"] for r in busy) if busy else float("nan")
    all_fps = statistics.median(r["fps"] for r in records if r["time"] > 1.0)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"ikviewer view benchmark, {width}x{height}, --no-vsync, default IK settings, "
          f"{len(records)} frames, {os.cpu_count()} CPUs, load average {load:.2f} at the end")
    print(f"{'compiled kernels':34s} {kernels_note}")
    on = next((r for r in records if r.get("kernels") == "on"), None)
    print(f"{'  switched on in the viewer':34s} " + (
        f"{on['time']:8.2f} s after its first frame (frame {on['frame']})" if on else
        "never: the IK ran on numpy throughout") + (
        "" if kernels_at is not None or args.cache != "warm" else
        " (the idle window did not wait for them: not on within 60 s)"))
    print(f"{'start-up to first frame':34s} {startup_s:8.2f} s    (target < {TARGET_STARTUP_S} s)")
    print(f"{'  its CPU time by then':34s} {startup_cpu_s:8.2f} s    (the viewer's threads: "
          "what a quiet machine's start-up takes at most)")
    print(f"{'median fps, whole run':34s} {all_fps:8.1f}      (target >= {TARGET_FPS:.0f})")
    print(f"{'median fps, idle':34s} {idle_fps:8.1f}      (the viewer's CPU time "
          f"{cpu_idle_ms:.1f} ms per frame)")
    print(f"{'median fps, dragging (IK busy)':34s} {busy_fps:8.1f}      (CPU "
          f"{cpu_busy_ms:.1f} ms per frame)")
    later = [r for r in records if r["time"] > 1.0]
    if later:
        print(f"{'  by kernels phase (fps median)':34s} {split_by_kernels(later, 'fps')}")
    print(f"{'  frame interval ms by phase':34s} {intervals_by_kernels(records)}")
    if ik_frames:
        print(f"{'IK ms per frame (frames with IK)':34s} {statistics.median(ik_frames):8.2f} ms "
              f"median, {percentile(ik_frames, 0.95):.2f} p95, {max(ik_frames):.2f} max "
              f"(target < {TARGET_IK_MS} ms); {statistics.median(iterations):.0f} iterations "
              f"median over {len(ik_frames)} frames")
    with_ik = [r for r in records if r["ik_iterations"] > 0]
    if with_ik:
        print(f"{'  by kernels phase (IK ms median)':34s} "
              f"{split_by_kernels(with_ik, 'ik_ms', 2)}")
    full = [r["ik_ms"] for r in records if r["ik_iterations"] >= DEFAULT_ITERATIONS_PER_FRAME]
    if full:
        print(f"{'IK ms per frame, full frames':34s} {statistics.median(full):8.2f} ms "
              f"median, {max(full):.2f} max over {len(full)} frames of "
              f"{DEFAULT_ITERATIONS_PER_FRAME} iterations (target < {TARGET_IK_MS} ms)")
    unreachable = [r for r in records if r["state"] == "unreachable"]
    if unreachable:
        print(f"{'far drag':34s} unreachable after release, distance "
              f"{unreachable[-1]['distance']:.4g} (settled: "
              f"{len({r['distance'] for r in unreachable[-20:]}) == 1})")
    if converge_s:
        print(f"{'mouse-up to within epsilon':34s} {statistics.median(converge_s):8.3f} s    "
              f"median, {max(converge_s):.3f} max over {len(converge_s)} drags, "
              f"{statistics.median(converge_frames):.0f} frames median "
              f"(target < {TARGET_CONVERGE_S} s)")
    if out_of_reach:
        print(f"drags out of reach (checked offline, not timed): {out_of_reach}")
    if failures:
        print(f"drags that did not reach epsilon within 1 s: {failures}")


if __name__ == "__main__":
    main()
