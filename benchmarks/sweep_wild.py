"""Every real file through every command a user runs, as a user runs them (subprocesses).

    python benchmarks/sweep_wild.py [--only SUBSTRING] [--skip-render] [--keep DIR]

Files: ../shared/wild/**/*.bvh and ../shared/mocap (ASF/AMC, BVH); a folder that is absent
is left out. For each file: `info --json`; `fk --json` at the first and last frame; `solve`
of the left arm chain to a point 5% of the height above the hand; `solve --goals` (left hand
up, both feet pinned, posture from the start pose); `convert --out X.glb` (then the Khronos
glTF-Validator when npm's gltf-validator is installed); `edit --detect-plants` on the two
feet; `retarget --to` the GAMES-105 walk60 skeleton (and 07-walk.asf for BVH sources);
`render --frame 1`. Then the folder forms (`convert/edit/retarget --out-dir`) over all files.

Each run is judged: exit status, a traceback on stderr, NaN/Infinity in the JSON, a written
file read back by `info`. Prints one row per (file, command) and a table of failures.
Exit 0 when nothing broke.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
WILD = REPO.parent / "shared" / "wild"
MOCAP = REPO.parent / "shared" / "mocap"
VALIDATOR_JS = REPO / "tests" / "gltf_validator.js"
RETARGET_ANGLE_DEG = 15.0  # a retarget whose mean limb-direction angle is above this is wrong
NUMBER_BAD = re.compile(r"\b(NaN|-?Infinity|nan|-?inf)\b")


@dataclass(frozen=True)
class Source:
    label: str
    file: Path
    motion: Path | None = None  # the AMC of an ASF

    def args(self) -> list[str]:
        return [str(self.file)] + (["--motion", str(self.motion)] if self.motion else [])


@dataclass
class Run:
    source: str
    command: str
    status: str  # ok | FAIL | note
    seconds: float
    detail: str


def sources() -> list[Source]:
    found: list[Source] = []
    if WILD.is_dir():
        found += [Source(str(p.relative_to(WILD)), p) for p in sorted(WILD.rglob("*.bvh"))]
    if MOCAP.is_dir():
        pairs = [("02.asf", "02_01.amc"), ("07-walk.asf", "07_05-walk.amc"),
                 ("02_lowerbody_trimmed.asf", None)]
        for asf, amc in pairs:
            if (MOCAP / asf).exists():
                found.append(Source(f"mocap/{asf}" + (f"+{amc}" if amc else ""), MOCAP / asf,
                                    MOCAP / amc if amc else None))
        found += [Source(f"mocap/{p.name}", p) for p in sorted(MOCAP.glob("*.bvh"))]
    return found


LOGS: list[Path] = []  # where each run's command line, stdout and stderr go (--keep)


def ikviewer(*args: str, timeout: float = 300) -> tuple[int, str, str, float]:
    env = dict(os.environ, PYTHONPATH=str(REPO), IKVIEWER_COMPILED=os.environ.get(
        "IKVIEWER_COMPILED", "0"))
    start = time.perf_counter()
    try:
        done = subprocess.run([sys.executable, "-m", "ikviewer", *args], capture_output=True,
                              text=True, env=env, timeout=timeout, check=False)
    except subprocess.TimeoutExpired:
        return -9, "", f"timed out after {timeout} s", time.perf_counter() - start
    if LOGS:
        with LOGS[0].open("a") as log:
            log.write(json.dumps({"args": list(args), "exit": done.returncode,
                                  "stdout": done.stdout[-4000:], "stderr": done.stderr[-4000:]})
                      + "\n")
    return done.returncode, done.stdout, done.stderr, time.perf_counter() - start


def judge(label: str, command: str, result: tuple[int, str, str, float],
          ok_codes: tuple[int, ...] = (0,)) -> tuple[Run, object]:
    code, out, err, seconds = result
    parsed: object = None
    problems: list[str] = []
    if "Traceback" in err:
        problems.append("traceback: " + err.strip().splitlines()[-1])
    if code not in ok_codes:
        last = err.strip().splitlines()[-1] if err.strip() else out.strip()[-200:]
        problems.append(f"exit {code}: {last}")
    text = out.strip()
    if text.startswith(("{", "[")):
        try:
            parsed = json.loads(text.splitlines()[-1]) if "\n" in text and not text.startswith(
                "[") and _is_json_lines(text) else json.loads(text)
        except json.JSONDecodeError as error:
            problems.append(f"stdout is not JSON: {error}")
        if NUMBER_BAD.search(text):
            problems.append("NaN/Infinity in the output")
    status = "FAIL" if problems else "ok"
    detail = "; ".join(problems)
    if code == 1 and 1 in ok_codes and not problems:
        status, detail = "note", "exit 1 (not every goal reached)"
    return Run(label, command, status, seconds, detail), parsed


def _is_json_lines(text: str) -> bool:
    lines = text.splitlines()
    try:
        json.loads(lines[0])
    except json.JSONDecodeError:
        return False
    return True


def read_back(label: str, command: str, path: Path, skeleton: Path | None = None,
              rate_hz: float | None = None, frames: int | None = None) -> Run | None:
    """`info` on a written file (an AMC with its ASF `skeleton`): it must open, with finite
    figures, and when given the source's frame rate and frame count."""
    if not path.exists():
        return Run(label, command + " (read back)", "FAIL", 0.0, f"{path.name} not written")
    if path.suffix in (".glb", ".gltf"):
        return validate_gltf(label, command, path)
    args = [str(skeleton), "--motion", str(path)] if path.suffix == ".amc" else [str(path)]
    result = ikviewer("info", "--json", *args)
    run, parsed = judge(label, command + " (read back)", result)
    if isinstance(parsed, dict) and run.status == "ok":
        wrong = []
        if rate_hz and abs(float(parsed["frame_rate_hz"]) - rate_hz) > 1e-6 * rate_hz:
            wrong.append(f"plays at {parsed['frame_rate_hz']:.6g} fps, the source at "
                         f"{rate_hz:.6g}")
        if frames and int(parsed["frames"]) != frames:
            wrong.append(f"{parsed['frames']} frames, the source {frames}")
        if wrong:
            run.status, run.detail = "FAIL", "; ".join(wrong)
    return run


def validate_gltf(label: str, command: str, path: Path) -> Run | None:
    node = shutil.which("node")
    npm = shutil.which("npm")
    if not (node and npm):
        return None
    root = subprocess.run([npm, "root", "-g"], capture_output=True, text=True, check=False)
    modules = root.stdout.strip()
    if not (Path(modules) / "gltf-validator").is_dir():
        return None
    start = time.perf_counter()
    done = subprocess.run([node, str(VALIDATOR_JS), str(path)], capture_output=True, text=True,
                          env={"NODE_PATH": modules, "PATH": ""}, timeout=120, check=False)
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        return Run(label, command + " (validator)", "FAIL", seconds, done.stderr.strip()[-200:])
    issues = json.loads(done.stdout)["issues"]
    counts = f"{issues['numErrors']} errors, {issues['numWarnings']} warnings"
    bad = issues["numErrors"] or issues["numWarnings"]
    messages = sorted({m["code"] for m in issues["messages"] if m["severity"] <= 1})
    return Run(label, command + " (validator)", "FAIL" if bad else "ok", seconds,
               counts + (f": {', '.join(messages)}" if messages else ""))


def finite_json(value: object) -> bool:
    if isinstance(value, float):
        return value == value and abs(value) != float("inf")
    if isinstance(value, dict):
        return all(finite_json(v) for v in value.values())
    if isinstance(value, list):
        return all(finite_json(v) for v in value)
    return True


FEET: dict[str, tuple[str, str]] = {}  # label -> (left foot, right foot), from info's roles


def sweep_file(source: Source, out: Path, render: bool, targets: list[Source]) -> list[Run]:
    runs: list[Run] = []
    label = source.label
    stem = re.sub(r"[^A-Za-z0-9_]+", "_", label)
    run, info = judge(label, "info", ikviewer("info", "--json", *source.args()))
    runs.append(run)
    if not isinstance(info, dict):
        return runs
    roles = info.get("roles", {})
    frames = int(info.get("frames") or 1)
    rate = float(info.get("frame_rate_hz") or 0.0) or None
    height = float(info.get("height_units") or 1.0)
    up = 1 if info.get("up_axis", "y") == "y" else 2
    if info.get("warnings"):
        runs.append(Run(label, "info", "note", 0.0, "warnings: " + "; ".join(info["warnings"])))
    if info.get("metres_per_unit") is None:
        runs.append(Run(label, "info", "note", 0.0, "no metres: " + str(info.get("metres_how"))))

    # BVH: data row 1; ASF/AMC: the AMC's first frame; an ASF alone: its rest pose
    frame_args = ["--frame", "1"] if source.file.suffix.lower() == ".bvh" else []
    positions: dict[str, list[float]] = {}
    for name, frame in (("fk first", frame_args), ("fk last", ["--frame", str(frames)])):
        if source.file.suffix.lower() != ".bvh" and name == "fk last":
            continue  # (AMC frame numbers are the file's own; the first is enough)
        run, fk = judge(label, name, ikviewer("fk", "--json", *source.args(), *frame))
        if isinstance(fk, dict):
            if not finite_json(fk):
                run.status, run.detail = "FAIL", "non-finite positions"
            if name == "fk first":
                positions = fk.get("joints") or {
                    bone: part["end"] for bone, part in fk.get("bones", {}).items()}
        runs.append(run)

    hand, arm = roles.get("left hand 0"), roles.get("left upper_arm")
    lfoot, rfoot = roles.get("left foot"), roles.get("right foot")
    if hand and arm and hand in positions:
        target = list(positions[hand])
        target[up] += 0.05 * height
        run, solved = judge(label, "solve chain", ikviewer(
            "solve", *source.args(), *frame_args, "--start", arm, "--end", hand,
            "--target", *(f"{v:.6g}" for v in target), "--json"), ok_codes=(0, 1))
        if isinstance(solved, dict) and not finite_json(solved):
            run.status, run.detail = "FAIL", "non-finite pose"
        runs.append(run)
        goals = {"goals": [{"bone": hand, "position": target}],
                 "posture": {"weight": 0.1, "reference": "start"}}
        if lfoot and rfoot:
            goals["goals"] += [{"bone": lfoot, "pin": "pose"}, {"bone": rfoot, "pin": "pose"}]
        goals_path = out / f"{stem}.goals.json"
        goals_path.write_text(json.dumps(goals))
        saved = out / f"{stem}.solved{'.amc' if source.motion else '.bvh'}"
        save = ["--save-amc" if source.motion else "--save-bvh", str(saved)]
        run, solved = judge(label, "solve --goals", ikviewer(
            "solve", *source.args(), *frame_args, "--goals", str(goals_path), "--json", *save),
            ok_codes=(0, 1))
        runs.append(run)
        if saved.suffix == ".bvh" and run.status != "FAIL":
            back = read_back(label, "solve --goals", saved)
            if back:
                runs.append(back)
    else:
        runs.append(Run(label, "solve", "note", 0.0, "no left arm roles: not solved"))

    glb = out / f"{stem}.glb"
    run, _ = judge(label, "convert glb", ikviewer("convert", *source.args(), "--out", str(glb)))
    runs.append(run)
    if run.status == "ok":
        back = read_back(label, "convert glb", glb)
        if back:
            runs.append(back)
    if source.motion is not None:
        bvh = out / f"{stem}.bvh"
        run, _ = judge(label, "convert bvh", ikviewer("convert", *source.args(), "--out",
                                                      str(bvh)))
        runs.append(run)
        if run.status == "ok":
            runs.append(read_back(label, "convert bvh", bvh))

    if lfoot and rfoot:
        FEET[label] = (lfoot, rfoot)
    if lfoot and rfoot and (source.motion is not None or frames > 1):
        edited = out / f"{stem}.edited{'.amc' if source.motion else '.bvh'}"
        run, _ = judge(label, "edit plants", ikviewer(
            "edit", *source.args(), "--detect-plants", f"{lfoot},{rfoot}", "--out", str(edited),
            "--json"), ok_codes=(0, 1))
        runs.append(run)
        if run.status != "FAIL" and edited.exists():
            runs.append(read_back(label, "edit plants", edited, source.file, rate, frames))

    for target in targets:
        if target.file == source.file or (source.file.suffix.lower() == ".asf"
                                          and source.motion is None):
            continue
        name = f"retarget to {target.file.name}"
        suffix = ".amc" if target.file.suffix.lower() == ".asf" else ".bvh"
        result_path = out / f"{stem}.to_{target.file.stem}{suffix}"
        run, report = judge(label, name, ikviewer("retarget", *source.args(), "--to",
                                                  str(target.file), "--out", str(result_path),
                                                  "--json"))
        if isinstance(report, dict) and run.status == "ok":
            angle = float(report.get("angle_mean_deg") or 0.0)
            figures = (f"mean angle {angle:.2f} deg, p95 {report.get('angle_p95_deg', 0):.1f}, "
                       f"planted {report.get('planted_share')}")
            # CMU ASF onto another CMU ASF, limits and all: 1.2 deg; onto a BVH: under 1
            run.status = "FAIL" if angle > RETARGET_ANGLE_DEG else "ok"
            run.detail = ("limbs turned away: " if run.status == "FAIL" else "") + figures
        runs.append(run)
        if run.status != "FAIL" or "limbs turned away" in run.detail:
            runs.append(read_back(label, name, result_path, target.file, rate, frames))

    if render:
        png = out / f"{stem}.png"
        run, _ = judge(label, "render", ikviewer("render", *source.args(), *frame_args,
                                                 "--size", "160x120", "--out", str(png)))
        if run.status == "ok" and not png.exists():
            run.status, run.detail = "FAIL", "no PNG written"
        runs.append(run)
    return [r for r in runs if r is not None]


def sweep_batch(all_sources: list[Source], out: Path, targets: list[Source],
                feet: dict[str, tuple[str, str]]) -> list[Run]:
    """The --out-dir forms: convert and retarget over every BVH (and the AMCs); edit over each
    corpus folder, whose files share a skeleton (the feet of its first file)."""
    runs: list[Run] = []
    bvh = [s for s in all_sources if s.motion is None and s.file.suffix == ".bvh"]
    amc = [str(s.motion) for s in all_sources if s.motion is not None]
    groups: dict[str, list[Source]] = {}
    for source in bvh:
        groups.setdefault(source.file.parent.name, []).append(source)
    jobs: list[tuple[str, str, list[str], list[str]]] = [
        ("(all BVH)", "convert", [str(s.file) for s in bvh], []),
        ("(all BVH)", "retarget", [str(s.file) for s in bvh],
         ["--to", str(targets[0].file), "--json"])]
    if amc:
        jobs += [("(all AMC)", "convert", amc, []),
                 ("(all AMC)", "retarget", amc, ["--to", str(targets[0].file), "--json"])]
    for folder_name, members in groups.items():
        foot = feet.get(members[0].label)
        if foot:
            jobs.append((f"({folder_name}/*.bvh)", "edit", [str(s.file) for s in members],
                         ["--detect-plants", ",".join(foot), "--json"]))
    for label, command, inputs, extra in jobs:
        folder = out / f"batch_{command}_{re.sub(r'[^A-Za-z0-9]+', '_', label)}"
        folder.mkdir(parents=True, exist_ok=True)
        result = ikviewer(command, *inputs, "--out-dir", str(folder), "--jobs", "1", *extra,
                          timeout=900)
        run, _ = judge(label, f"{command} --out-dir", result)
        lines = [json.loads(line) for line in result[1].splitlines() if line.startswith("{")]
        failed = [line for line in lines if line.get("status") == "failed"]
        if failed:
            run.status = "FAIL"
            run.detail = "; ".join(f"{Path(f['input']).name}: {f.get('error')}" for f in failed)
        runs.append(run)
    return runs


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", help="only the files whose label contains this")
    parser.add_argument("--skip-render", action="store_true")
    parser.add_argument("--skip-batch", action="store_true")
    parser.add_argument("--keep", type=Path, help="write the outputs here (else a temp dir)")
    args = parser.parse_args()
    found = sources()
    if not found:
        print("no real files: ../shared/wild and ../shared/mocap are absent")
        return 0
    targets = [s for s in found if s.file.name in ("walk60.bvh",)]
    if MOCAP.joinpath("07-walk.asf").exists():
        targets.append(Source("mocap/07-walk.asf", MOCAP / "07-walk.asf"))
    chosen = [s for s in found if not args.only or args.only in s.label]
    out = args.keep or Path(tempfile.mkdtemp(prefix="sweep_wild_"))
    out.mkdir(parents=True, exist_ok=True)
    if args.keep:
        LOGS.append(out / "runs.jsonl")
    runs: list[Run] = []
    start = time.perf_counter()
    for source in chosen:
        for run in sweep_file(source, out, not args.skip_render, targets):
            runs.append(run)
            print(f"{run.status:4s} {run.seconds:6.2f}s {run.source:45s} {run.command:34s} "
                  f"{run.detail}", flush=True)
    if not args.skip_batch and not args.only:
        for run in sweep_batch(chosen, out, targets, FEET):
            runs.append(run)
            print(f"{run.status:4s} {run.seconds:6.2f}s {run.source:45s} {run.command:34s} "
                  f"{run.detail}", flush=True)
    failures = [r for r in runs if r.status == "FAIL"]
    notes = [r for r in runs if r.status == "note"]
    print(f"\n{len(runs)} runs over {len(chosen)} files in {time.perf_counter() - start:.0f} s: "
          f"{len(runs) - len(failures) - len(notes)} ok, {len(notes)} notes, "
          f"{len(failures)} failed (outputs in {out})")
    if failures:
        print("\n| file | command | what broke |\n|---|---|---|")
        for run in failures:
            print(f"| {run.source} | {run.command} | {run.detail} |")
    if not args.keep:
        shutil.rmtree(out, ignore_errors=True)
    return 1 if failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
