"""Soak test of the viewer under Xvfb: minutes of scripted use, then memory, NaN, frame times.

Run: ``python benchmarks/soak_viewer.py [--minutes 10] [--seed 1]``. Needs Xvfb and xdotool.
It opens ``ikviewer view`` on a walk (``../shared/mocap/07-walk.asf`` + ``07_05-walk.amc``
when present, else the built-in skeleton) with five goals from a GOALS.json (both hands
reaching, both feet pinned, the head oriented), then, at random and without pause for
``--minutes``: drags every kind of handle (the goals' balls), turns the rotation gizmo (a
ring's grab point, from the trace), types world angles into the Goals section's rotation
field (Ctrl+click, a number, Enter), mirrors the pose (right-click a pinned foot, "Mirror
pose"), clicks bones (end bone picks), right-clicks bones (the context menu, closed with
Esc), turns the wheel, plays and pauses (Space), steps and jumps frames (Left/Right,
Shift+Left/Right), undoes and redoes (Ctrl+Z, Ctrl+Shift+Z, Ctrl+Y), pauses the IK (P),
resets (R), frames (F) and saves (Ctrl+S or the File section's "Save clip"; the files are
copies in a temporary folder, so the saves go there; a save onto an earlier one asks
"Replace file?", answered Replace or Esc at random). Each drag, turn, typed angle and mirror
at a frame of the walk makes a key. Everything clicked is aimed at the screen positions the
``--trace`` reports (goals, gizmo grab points, widgets). It samples the viewer's resident
memory (/proc/PID/status VmRSS) every 5 seconds and reads the trace afterwards.

Prints: resident memory after the first minute (warm-up) and its growth to the end (target
< 50 MB), non-finite numbers in the trace (target none), frame times from the trace's
``time`` (99th percentile, target < 33 ms) and whether the viewer logged an internal error
(target none). A script, not a test: nothing asserts.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))
sys.path.insert(0, str(REPO))
import xvfb  # noqa: E402

MOCAP = REPO.parent / "shared" / "mocap"
SIZE = (1280, 720)
WARM_UP_S = 60.0


def rss_mb(pid: int) -> float:
    """The process's resident memory in MB (nan when gone)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


def last_record(trace: Path) -> dict | None:
    try:
        with open(trace, "rb") as handle:
            handle.seek(max(0, os.path.getsize(trace) - 20000))
            lines = handle.read().decode(errors="replace").split("\n")[:-1]
        return json.loads(lines[-1]) if lines else None
    except (OSError, ValueError, IndexError):
        return None


def files(folder: Path) -> list[str]:
    """The walk, copied into `folder` (saves then go beside the copies, never into the shared
    folder), or [] for the built-in skeleton."""
    import shutil

    asf, amc = MOCAP / "07-walk.asf", MOCAP / "07_05-walk.amc"
    if asf.is_file() and amc.is_file():
        return [shutil.copy(asf, folder), "--motion", shutil.copy(amc, folder)]
    return []


def goals_file(folder: Path, opened: list[str]) -> Path:
    """Five goals on the opened skeleton's first frame: hands reach, feet pinned, the head
    oriented (the rotation gizmo sits on it)."""
    from ikviewer.viewer.document import Document

    document = Document.open(opened[0], motion=opened[2]) if opened else Document.open()
    fk, skeleton = document.fk(), document.skeleton
    tip = {n: fk.end_world[skeleton.index(n)].tolist() for n in ("rhand", "lhand")}
    head = fk.rotation_bone_to_world[skeleton.index("head")].tolist()
    path = folder / "goals.json"
    path.write_text(json.dumps({"goals": [
        {"bone": "rhand", "position": tip["rhand"]}, {"bone": "lhand", "position": tip["lhand"]},
        {"bone": "lfoot", "pin": "pose"}, {"bone": "rfoot", "pin": "pose"},
        {"bone": "head", "orientation": head}],
        "posture": {"weight": 0.1}}))
    return path


def widget_at(record: dict, name: str, fraction_x: float = 0.5) -> tuple[int, int] | None:
    """A point inside the widget `name` as the trace record reports it (None: not drawn)."""
    rect = next((w["rect"] for w in record.get("widgets", []) if w["name"] == name), None)
    if rect is None:
        return None
    return (round(rect[0] + fraction_x * (rect[2] - rect[0])), round((rect[1] + rect[3]) / 2))


def wait_widget_at(trace: Path, name: str, timeout_s: float = 2.0,
                   frames: int = 3) -> tuple[int, int] | None:
    """A point inside the widget `name` once the trace shows it at the same place in
    `frames` frames in a row (a popup's first frames may draw it elsewhere before it is
    moved to fit), or None after `timeout_s`."""
    deadline = time.monotonic() + timeout_s
    seen: dict[int, tuple[int, int] | None] = {}
    while time.monotonic() < deadline:
        record = last_record(trace) or {}
        if "frame" in record:
            seen[record["frame"]] = widget_at(record, name)
            last = [seen[f] for f in sorted(seen)[-frames:]]
            if len(last) == frames and last[0] is not None and all(p == last[0] for p in last):
                return last[0]
        time.sleep(0.03)
    return None


def wait_window(trace: Path, prefix: str, timeout_s: float) -> bool:
    """Wait until the trace shows a window whose name starts with `prefix`."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        record = last_record(trace) or {}
        if any(w["name"].startswith(prefix) for w in record.get("windows", [])):
            return True
        time.sleep(0.03)
    return False


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    rng = random.Random(args.seed)
    server = xvfb.start_xvfb(SIZE[0], SIZE[1] + 80)
    if server is None:
        sys.exit("Xvfb did not start")
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["DISPLAY"] = server.display
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    folder = Path(tempfile.mkdtemp(prefix="ikviewer-soak-"))
    # the viewer's recovery files (the edit is never saved at the end) stay in the folder,
    # not in the user's cache, where every soak left one for files that are gone
    env["XDG_CACHE_HOME"] = str(folder / "cache")
    trace = folder / "trace.jsonl"
    opened = files(folder)
    command = [sys.executable, "-m", "ikviewer", "view", *opened, "--size",
               f"{SIZE[0]}x{SIZE[1]}", "--no-vsync", "--trace", str(trace), "--goals",
               str(goals_file(folder, opened))]
    log = open(folder / "stderr.txt", "wb")  # noqa: SIM115 - closed in finally
    viewer = subprocess.Popen(command, env=env, cwd=folder, stderr=log,
                              stdout=subprocess.DEVNULL)

    def xdo(*words: object) -> None:
        subprocess.run(["xdotool", *map(str, words)], env=env, check=False, timeout=10,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    counts: dict[str, int] = {}
    samples: list[tuple[float, float]] = []
    began = time.monotonic()
    next_sample = 0.0
    try:
        while last_record(trace) is None and time.monotonic() - began < 30:
            time.sleep(0.1)
        began = time.monotonic()
        while time.monotonic() - began < args.minutes * 60.0 and viewer.poll() is None:
            now = time.monotonic() - began
            if now >= next_sample:
                samples.append((now, rss_mb(viewer.pid)))
                next_sample = now + 5.0
            record = last_record(trace) or {}
            action = rng.choice(["drag"] * 5 + ["gizmo"] * 2 + ["type", "mirror", "click", "menu",
                                                "wheel", "space", "step", "jump", "undo",
                                                "redo", "pause", "reset", "frame", "save",
                                                "save_button"])
            counts[action] = counts.get(action, 0) + 1
            scene_x = (320, SIZE[0] - 300)
            if action == "drag":
                goals = [g for g in record.get("goals", []) if g["kind"] == "position"
                         and g["screen"] is not None]
                if goals:
                    x, y = rng.choice(goals)["screen"]
                    xvfb.drag(xdo, (x, y), (x + rng.uniform(-80, 80), y + rng.uniform(-80, 80)),
                              steps=8, before_s=0.05, pressed_s=0.02, step_s=0.02, hold_s=0.05)
            elif action == "gizmo":  # press on a ring's grab point, turn, let go
                gizmo = record.get("gizmo") or {}
                points = [p for p in (gizmo.get("grab") or {}).values() if p is not None]
                if points:
                    x, y = rng.choice(points)
                    xvfb.drag(xdo, (x, y), (x + rng.uniform(-50, 50), y + rng.uniform(-50, 50)),
                              steps=8, before_s=0.05, pressed_s=0.02, step_s=0.02, hold_s=0.05)
                else:
                    counts["gizmo (none shown)"] = counts.get("gizmo (none shown)", 0) + 1
            elif action == "type":  # a world angle typed into the gizmo goal's rotation field
                gizmo = record.get("gizmo") or {}
                at = widget_at(record, f"goal {gizmo.get('goal')} rotation",
                               rng.choice([1 / 6, 1 / 2, 5 / 6]))
                if at is not None:
                    xvfb.ctrl_click_and_type(xdo, at, f"{rng.uniform(-60, 60):.1f}",
                                             hover_s=0.0, settle_s=0.15)
                else:
                    why = "no gizmo" if not gizmo else "field not shown"
                    counts[f"type ({why})"] = counts.get(f"type ({why})", 0) + 1
            elif action == "mirror":  # right-click a pinned foot, then "Mirror pose"
                if record.get("playing"):  # stop the feet first, as a user would
                    xdo("key", "space")
                    time.sleep(0.3)
                    record = last_record(trace) or {}
                pins = [g for g in record.get("goals", []) if g["kind"] == "pin"
                        and g["screen"] is not None]
                if pins:
                    x, y = rng.choice(pins)["screen"]
                    xdo("mousemove", round(x), round(y))
                    at = None
                    for _ in range(2):  # a second try when a click only closed another popup
                        xdo("click", 3)
                        at = wait_widget_at(trace, "menu: Mirror pose", 1.5)
                        if at is not None:
                            break
                    if at is not None:
                        xdo("mousemove", *at)
                        time.sleep(0.1)
                        xdo("click", 1)
                    else:
                        xdo("key", "Escape")
                        counts["mirror (no menu)"] = counts.get("mirror (no menu)", 0) + 1
            elif action == "save_button":  # the File section's Save clip; Replace or Esc
                at = widget_at(record, "Save clip")
                if at is not None:
                    xdo("mousemove", *at)
                    xdo("click", 1)
                    replace = wait_widget_at(trace, "replace: Replace", 1.0)
                    if replace is not None and rng.random() < 0.5:
                        xdo("mousemove", *replace)
                        time.sleep(0.1)
                        xdo("click", 1)
                    else:
                        xdo("key", "Escape")
            elif action in ("click", "menu"):
                xdo("mousemove", rng.randint(*scene_x), rng.randint(80, SIZE[1] - 120))
                xdo("click", 1 if action == "click" else 3)
                if action == "menu":  # Esc once it shows (before, Esc would leave it open)
                    wait_window(trace, "##Popup", 1.0)
                    xdo("key", "Escape")
            elif action == "wheel":
                xdo("mousemove", rng.randint(*scene_x), rng.randint(80, SIZE[1] - 120))
                xdo("click", rng.choice([4, 5]))
            elif action == "space":
                xdo("key", "space")
            elif action == "step":
                xdo("key", rng.choice(["Left", "Right"]))
            elif action == "jump":
                xdo("key", rng.choice(["shift+Left", "shift+Right"]))
            elif action == "undo":
                xdo("key", "ctrl+z")
            elif action == "redo":
                xdo("key", rng.choice(["ctrl+shift+z", "ctrl+y"]))
            elif action == "pause":
                xdo("key", "p")
            elif action == "reset":
                xdo("key", "r")
            elif action == "save":  # Ctrl+S: the clip (and its edit); a second one asks
                xdo("key", "ctrl+s")
                time.sleep(0.2)
                xdo("key", "Escape")  # "Replace file?": keep the first save
            else:
                xdo("key", "f")
            time.sleep(rng.uniform(0.05, 0.4))
    finally:
        alive = viewer.poll() is None
        if alive:
            viewer.terminate()
            try:
                viewer.wait(timeout=10)
            except subprocess.TimeoutExpired:
                viewer.kill()
        log.close()
        server.stop()
    report(trace, folder / "stderr.txt", samples, counts, alive, args.minutes)


def report(trace: Path, stderr: Path, samples: list[tuple[float, float]],
           counts: dict[str, int], alive: bool, minutes: float) -> None:
    text = trace.read_text().split("\n")[:-1]
    records = [json.loads(line) for line in text if line]
    bad = 0

    def walk(value: object) -> None:
        nonlocal bad
        if isinstance(value, float) and not math.isfinite(value):
            bad += 1
        elif isinstance(value, dict):
            for item in value.values():
                walk(item)
        elif isinstance(value, list):
            for item in value:
                walk(item)

    for record in records:
        walk(record)
    times = [r["time"] for r in records]
    frame_ms = sorted((b - a) * 1000.0 for a, b in zip(times, times[1:], strict=False))
    p99 = frame_ms[int(0.99 * (len(frame_ms) - 1))] if frame_ms else float("nan")
    under = sum(1 for ms in frame_ms if ms < 33.0) / max(len(frame_ms), 1)
    warm = [mb for t, mb in samples if t >= WARM_UP_S]
    errors = stderr.read_text(errors="replace")
    internal = errors.count("internal error") + errors.count("Traceback")
    fps = sorted(r["fps"] for r in records if r["fps"] > 0)
    print(f"soak: {minutes:g} min of scripted use, {len(records)} frames, "
          f"actions {dict(sorted(counts.items()))}")
    print(f"viewer alive at the end: {alive}")
    if warm:
        print(f"resident memory: {warm[0]:.1f} MB after warm-up, max {max(warm):.1f}, end "
              f"{warm[-1]:.1f}: growth {max(warm) - warm[0]:+.1f} MB (target < 50 MB)")
    print(f"non-finite numbers in the trace: {bad} (target 0)")
    print(f"frame time: median {frame_ms[len(frame_ms) // 2]:.1f} ms, p99 {p99:.1f} ms, "
          f"{100 * under:.1f}% under 33 ms (target 99%)")
    if fps:
        print(f"fps: median {fps[len(fps) // 2]:.0f}")
    print(f"internal errors / tracebacks in the viewer's log: {internal} (target 0)")
    undo = max((r["undo_depth"] for r in records), default=0)
    played = sum(1 for r in records if r["playing"])
    print(f"max undo depth {undo}, frames playing {played}")
    turning = sum(1 for r in records if (r.get("gizmo") or {}).get("dragging"))
    edit = next((r["edit"] for r in reversed(records) if r.get("edit") is not None), None)
    keys = len(edit["keys"]) if edit else 0
    print(f"frames with the gizmo turning {turning}, keys at the end {keys}")


if __name__ == "__main__":
    main()
