"""Window tests: run `ikviewer view` under Xvfb, drive the real mouse with xdotool, and check
what the `--trace` recorded (the ball follows the cursor, the arm converges, unreachable
targets settle). Also the exit codes: 0 after --frames, 2 for a bad file or no display."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from xvfb import drag, start_xvfb

REPO_ROOT = Path(__file__).resolve().parents[1]
EPSILON = 1e-3  # GoalParams' default epsilon, in file units
SIZE = (1280, 720)

pytestmark = pytest.mark.gui


def _env(display: str | None) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["PYTHONPATH"] = str(REPO_ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    if display is not None:
        env["DISPLAY"] = display
    return env


@pytest.fixture(scope="module")
def display() -> Iterator[str]:
    """A private Xvfb server on a free display number (Xvfb picks it: -displayfd)."""
    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb is not installed (apt-get install xvfb)")
    server = start_xvfb(1280, 800)
    if server is None:
        pytest.skip("Xvfb did not start")
    try:
        yield server.display
    finally:
        server.stop()


@pytest.fixture
def xdotool(display: str):
    """Run xdotool commands on the test's display."""
    if shutil.which("xdotool") is None:
        pytest.skip("xdotool is not installed")

    def run(*args: object) -> None:
        subprocess.run(["xdotool", *map(str, args)], env=_env(display), check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=10)

    return run


class Viewer:
    """A running `ikviewer view` and its trace."""

    def __init__(self, display: str | None, trace: Path, *args: str, frames: int = 100000):
        self.trace = trace
        command = [sys.executable, "-m", "ikviewer", "view", "--size", f"{SIZE[0]}x{SIZE[1]}",
                   "--no-vsync", "--trace", str(trace), "--frames", str(frames), *args]
        self.process = subprocess.Popen(command, env=_env(display), cwd=REPO_ROOT,
                                        stdout=subprocess.PIPE, stderr=subprocess.PIPE)

    def records(self) -> list[dict]:
        """Every complete line of the trace so far."""
        if not self.trace.exists():
            return []
        text = self.trace.read_text()
        lines = text.split("\n")[:-1]  # the last piece may be a partial line
        return [json.loads(line) for line in lines if line]

    def wait_frames(self, count: int, timeout_s: float = 30.0) -> list[dict]:
        """Wait until the trace holds at least `count` frames."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            records = self.records()
            if len(records) >= count:
                return records
            if self.process.poll() is not None:
                _, err = self.process.communicate()
                pytest.fail(f"viewer exited with {self.process.returncode}: {err.decode()}")
            time.sleep(0.02)
        pytest.fail(f"the trace did not reach {count} frames in {timeout_s} s")

    def wait_for(self, predicate, after: int, timeout_s: float = 20.0) -> list[dict]:
        """Wait for a record past frame `after` that satisfies `predicate`; return all."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            records = self.records()
            if any(predicate(r) for r in records[after:]):
                return records
            time.sleep(0.02)
        return self.records()

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()


@pytest.fixture
def viewer(display: str, tmp_path: Path) -> Iterator[Viewer]:
    """The viewer on the built-in skeleton, already drawing frames."""
    running = Viewer(display, tmp_path / "trace.jsonl")
    try:
        running.wait_frames(10)
        yield running
    finally:
        running.stop()


def _last_drag_frame(records: list[dict]) -> int:
    dragging = [r["frame"] for r in records if r["dragging"]]
    assert dragging, "no frame was recorded with dragging true"
    return dragging[-1]


def test_exits_zero_after_frames_with_a_trace_line_per_frame(display: str, tmp_path: Path):
    """`--frames 40` draws 40 frames, exits 0, and the trace has one exact record per frame."""
    run = Viewer(display, tmp_path / "t.jsonl", frames=40)
    _, err = run.process.communicate(timeout=60)
    assert run.process.returncode == 0, err.decode()
    records = run.records()
    assert [r["frame"] for r in records] == list(range(40))
    assert list(records[0]) == ["frame", "time", "fps", "target", "target_screen", "end",
                                "end_screen", "distance", "ik_iterations", "ik_ms", "state",
                                "dragging", "clip_frame", "playing", "undo_depth", "goals",
                                "windows", "widgets", "gizmo", "edit", "error", "kernels"]
    assert {r["kernels"] for r in records} <= {"idle", "caching", "loading", "ready", "on",
                                               "off"}
    goal = records[0]["goals"][0]
    assert list(goal) == ["bone", "kind", "target", "screen", "position_error",
                          "orientation_error_deg", "reached", "rotation"]
    # The two side panels are windows in the trace, at the layout's widths.
    names = [w["name"] for w in records[-1]["windows"]]
    assert "Inverse kinematics" in names and "Status and files" in names
    assert records[-1]["gizmo"] is None and records[-1]["edit"] is None
    assert goal["bone"] == "rhand" and goal["kind"] == "position"
    assert goal["target"] == records[0]["target"]
    assert goal["screen"] == pytest.approx(records[0]["target_screen"], abs=1e-9)
    assert goal["orientation_error_deg"] is None and goal["reached"] is True
    assert records[0]["clip_frame"] == 1 and records[0]["playing"] is False
    assert records[0]["time"] == 0.0
    assert all(b["time"] > a["time"] for a, b in zip(records[:-1], records[1:], strict=True))
    assert records[-1]["fps"] > 0
    # The built-in skeleton opens with the ball on the hand, in the free centre of the
    # window (the side panels take about 300 px each), and nothing moves.
    x, y = records[0]["target_screen"]
    assert 310 < x < SIZE[0] - 300 and 0 < y < SIZE[1]
    assert all(r["state"] == "converged" and r["distance"] == 0.0 for r in records)
    assert all(r["end"] == records[0]["end"] and r["ik_iterations"] == 0 for r in records)


def test_a_bad_file_exits_2_with_path_and_line(tmp_path: Path):
    """A broken ASF fails before any window opens: exit 2, "path:line: message", no traceback."""
    bad = tmp_path / "bad.asf"
    bad.write_text(":version 1.10\n:name x\n:units\n  length oops\n")
    result = subprocess.run([sys.executable, "-m", "ikviewer", "view", str(bad)],
                            env=_env(None), cwd=REPO_ROOT, capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 2
    assert result.stderr.startswith(f"{bad}:4:"), result.stderr
    assert "Traceback" not in result.stderr


@pytest.mark.parametrize("bad", ["nan", "-inf", "1e13"])
def test_a_bad_target_exits_2_before_any_window(bad: str):
    """`view --target` with a non-finite or absurd number: exit 2, one error line, no window."""
    result = subprocess.run([sys.executable, "-m", "ikviewer", "view", "--target", "1", bad,
                             "0", "--frames", "1"],
                            env=_env(None), cwd=REPO_ROOT, capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 2
    assert result.stderr.startswith("ikviewer: error: --target"), result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert "cannot open a window" not in result.stderr


def test_no_display_exits_2_with_a_clear_message(tmp_path: Path):
    """Without a display the viewer says it cannot open a window and exits 2 (no traceback)."""
    result = subprocess.run([sys.executable, "-m", "ikviewer", "view", "--frames", "1"],
                            env=_env(None), cwd=REPO_ROOT, capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 2
    assert "cannot open a window" in result.stderr
    assert "Traceback" not in result.stderr


def test_dragging_the_ball_moves_it_under_the_cursor_and_the_arm_follows(viewer: Viewer,
                                                                          xdotool) -> None:
    """The ball stays under the cursor while dragged; after release the arm converges on it."""
    start = viewer.records()[-1]
    assert start["state"] == "converged"
    x0, y0 = start["target_screen"]
    # A short drag toward the body: an easily reachable spot.
    final = drag(xdotool, (x0, y0), (x0 + 45, y0 + 60))
    records = viewer.wait_for(lambda r: not r["dragging"], after=len(viewer.records()) - 1)
    release = _last_drag_frame(records)
    held = records[release]
    assert held["target_screen"] == pytest.approx(final, abs=2.0)
    assert held["target"] != start["target"]
    records = viewer.wait_for(
        lambda r: r["frame"] > release and r["state"] == "converged", after=release
    )
    after = [r for r in records if r["frame"] > release]
    converged = [r for r in after if r["state"] == "converged"]
    assert converged, f"no convergence after the drag: {after[-1] if after else None}"
    first = converged[0]
    assert first["distance"] <= EPSILON
    assert first["frame"] - release <= 60, "took more than 60 frames after mouse-up"
    assert first["target_screen"] == pytest.approx(final, abs=2.0)
    assert first["end_screen"] == pytest.approx(final, abs=2.0)


def test_dragging_far_away_becomes_unreachable_and_settles(viewer: Viewer, xdotool) -> None:
    """A target out of reach turns the state unreachable and the distance stops changing."""
    start = viewer.records()[-1]
    x0, y0 = start["target_screen"]
    # Far below and to the right of the right hand, beyond the arm's reach.
    final = drag(xdotool, (x0, y0), (SIZE[0] - 340, SIZE[1] - 30), steps=16)
    records = viewer.wait_for(lambda r: not r["dragging"], after=len(viewer.records()) - 1)
    release = _last_drag_frame(records)
    assert records[release]["target_screen"] == pytest.approx(final, abs=2.0)
    records = viewer.wait_for(
        lambda r: r["frame"] > release and r["state"] == "unreachable", after=release
    )
    first = next((r for r in records[release:] if r["state"] == "unreachable"), None)
    assert first is not None, f"never unreachable: {records[-1]}"
    viewer.wait_frames(first["frame"] + 40)
    tail = viewer.records()[first["frame"]:first["frame"] + 40]
    assert all(r["state"] == "unreachable" for r in tail)
    distances = [r["distance"] for r in tail]
    assert distances[0] > 10 * EPSILON
    assert max(distances) - min(distances) <= 1e-9 * distances[0], "the distance jitters"
    assert all(r["ik_iterations"] == 0 for r in tail[1:])


def test_dragging_empty_space_orbits_the_camera(viewer: Viewer, xdotool) -> None:
    """A left-drag away from the ball and the skeleton turns the view; the target stays put."""
    before = viewer.records()[-1]
    drag(xdotool, (SIZE[0] - 420, 120), (SIZE[0] - 340, 140), hold_s=0.2)
    time.sleep(0.3)
    after = viewer.records()[-1]
    assert after["target"] == before["target"]
    moved = abs(after["target_screen"][0] - before["target_screen"][0])
    assert moved > 5.0, "the ball did not move on screen: the camera did not orbit"
    assert not any(r["dragging"] for r in viewer.records()[before["frame"]:])


def test_escape_during_a_drag_puts_the_ball_back(viewer: Viewer, xdotool) -> None:
    """Esc while dragging cancels: the ball returns to where the drag started."""
    start = viewer.records()[-1]
    x0, y0 = start["target_screen"]
    xdotool("mousemove", round(x0), round(y0))
    time.sleep(0.15)
    xdotool("mousedown", 1)
    for i in range(1, 9):
        xdotool("mousemove", round(x0 + 8 * i), round(y0 + 6 * i))
        time.sleep(0.03)
    time.sleep(0.2)
    moved = viewer.records()[-1]
    assert moved["dragging"] and moved["target"] != start["target"]
    xdotool("key", "Escape")
    time.sleep(0.3)
    xdotool("mouseup", 1)
    time.sleep(0.3)
    after = viewer.records()[-1]
    assert not after["dragging"]
    assert after["target"] == pytest.approx(start["target"], abs=1e-9)


def test_p_pauses_and_clicking_a_bone_makes_it_the_end(viewer: Viewer, xdotool) -> None:
    """P pauses the IK; a click on the left forearm moves the effector to that bone's tip."""
    from ikviewer.viewer import actions
    from ikviewer.viewer.camera import OrbitCamera
    from ikviewer.viewer.document import Document
    from ikviewer.viewer.scene import DisplayOptions
    from ikviewer.viewer.session import VIEWER_PARAMS

    # The same document in the same window size frames the same way: find the forearm.
    state = actions.create_state(Document.open(), VIEWER_PARAMS, OrbitCamera(),
                                 DisplayOptions())
    state.view.viewport_px = SIZE
    actions.frame_scene(state)
    forearm = state.session.document.loaded.skeleton.index("lradius")
    middle = (state.session.fk.start_world[forearm] + state.session.fk.end_world[forearm]) / 2.0
    x, y = state.view.camera.project(middle[None], SIZE).screen_px[0]
    xdotool("mousemove", round(x), round(y))
    time.sleep(0.2)
    xdotool("key", "p")
    records = viewer.wait_for(lambda r: r["state"] == "paused", after=len(viewer.records()) - 1)
    assert records[-1]["state"] == "paused"
    xdotool("click", 1)
    time.sleep(0.4)
    after = viewer.records()[-1]
    assert after["state"] == "paused"
    tip = state.session.fk.end_world[forearm]
    assert after["end"] == pytest.approx(tip.tolist(), abs=1e-6)


def test_r_after_a_drag_brings_the_loaded_pose_back_and_keeps_it(viewer: Viewer,
                                                                   xdotool) -> None:
    """R puts the arm back as loaded with the ball on the hand, and the IK leaves it there
    (it used to pull the arm straight back to the ball within a frame)."""
    from ikviewer.viewer.document import Document

    document = Document.open()
    loaded_hand = document.fk().end_world[document.chain.end]
    start = viewer.records()[-1]
    x0, y0 = start["target_screen"]
    drag(xdotool, (x0, y0), (x0 + 45, y0 + 60))
    records = viewer.wait_for(lambda r: not r["dragging"], after=len(viewer.records()) - 1)
    release = _last_drag_frame(records)
    moved = viewer.wait_for(lambda r: r["frame"] > release and r["state"] == "converged",
                            after=release)[-1]
    assert moved["end"] != pytest.approx(loaded_hand.tolist(), abs=1.0)
    xdotool("mousemove", SIZE[0] - 400, SIZE[1] - 60)  # away from the ball and the panels
    time.sleep(0.2)
    xdotool("key", "r")
    records = viewer.wait_for(
        lambda r: r["end"] == pytest.approx(loaded_hand.tolist(), abs=1e-9), after=moved["frame"])
    reset = next((r for r in records[moved["frame"]:]
                  if r["end"] == pytest.approx(loaded_hand.tolist(), abs=1e-9)), None)
    assert reset is not None, f"the hand never went back: {records[-1]}"
    tail = viewer.wait_frames(reset["frame"] + 30)[reset["frame"]:reset["frame"] + 30]
    assert all(r["end"] == pytest.approx(loaded_hand.tolist(), abs=1e-9) for r in tail)
    assert all(r["target"] == pytest.approx(loaded_hand.tolist(), abs=1e-9) for r in tail)
    assert all(r["state"] == "converged" for r in tail)


def test_a_file_opens_with_its_own_pose(display: str, tmp_path: Path) -> None:
    """`view 02.asf --motion 02_01.amc`: every frame of the trace has the hand exactly where
    `ikviewer fk --frame 1` puts it, the ball on it, and no IK iteration ran."""
    mocap = REPO_ROOT.parent / "shared" / "mocap"
    asf, amc = mocap / "02.asf", mocap / "02_01.amc"
    if not (asf.is_file() and amc.is_file()):
        pytest.skip("real mocap file not available (../shared/mocap is absent)")
    out = subprocess.run([sys.executable, "-m", "ikviewer", "fk", "--json", str(asf),
                          "--motion", str(amc), "--frame", "1"], env=_env(None),
                         cwd=REPO_ROOT, capture_output=True, text=True, timeout=60, check=True)
    hand = json.loads(out.stdout)["bones"]["rhand"]["end"]
    run = Viewer(display, tmp_path / "t.jsonl", str(asf), "--motion", str(amc), frames=30)
    _, err = run.process.communicate(timeout=60)
    assert run.process.returncode == 0, err.decode()
    records = run.records()
    assert len(records) == 30
    for record in records:
        assert record["end"] == pytest.approx(hand, abs=1e-6)
        assert record["target"] == pytest.approx(hand, abs=1e-6)
        assert record["ik_iterations"] == 0 and record["state"] == "converged"


def test_playback_advances_at_the_clip_rate_and_loops(display: str, tmp_path: Path) -> None:
    """`--play` on a 120-frame AMC (120 fps): clip_frame follows the time at 120 frames per
    second and wraps from 120 to 1."""
    import numpy as np

    from ikviewer.formats.amc import write_amc
    from ikviewer.model import Motion
    from ikviewer.resources import default_skeleton_path
    from ikviewer.viewer.document import Document

    skeleton = Document.open().skeleton
    values = np.zeros((120, skeleton.n_dofs))
    values[:, skeleton.dof_slice(skeleton.index("rhumerus"))] = np.linspace(0, 1, 120)[:, None]
    amc = tmp_path / "second.amc"
    write_amc(amc, Motion(skeleton, values, np.arange(1, 121), 1.0 / 120.0))
    run = Viewer(display, tmp_path / "t.jsonl", str(default_skeleton_path()), "--motion",
                 str(amc), "--play")
    try:
        records = run.wait_for(lambda r: r["time"] > 2.6, after=0, timeout_s=40)
    finally:
        run.stop()
    playing = [r for r in records if r["playing"]]
    assert len(playing) > 20 and all(r["clip_frame"] is not None for r in playing)
    pairs = list(zip(playing, playing[1:], strict=False))
    wraps = sum(1 for a, b in pairs if b["clip_frame"] < a["clip_frame"])
    assert wraps >= 2
    rates, run = [], [playing[0]]
    for a, b in pairs:  # the rate over each stretch between two wraps longer than 0.3 s
        if b["clip_frame"] < a["clip_frame"]:
            run = [b]
            continue
        run.append(b)
        if run[-1]["time"] - run[0]["time"] > 0.3:
            rates.append((run[-1]["clip_frame"] - run[0]["clip_frame"])
                         / (run[-1]["time"] - run[0]["time"]))
            run = [b]
    # Each record's time is taken before the frame's playback update: allow one frame's jitter.
    assert rates and 90.0 < float(np.median(rates)) < 150.0, rates


def test_dragging_a_second_goal_with_both_feet_pinned_then_undo(display: str, tmp_path: Path,
                                                                xdotool) -> None:
    """`--goals` with both hands reaching and both feet pinned: the left hand's ball stays
    under the cursor (2 px) while dragged, both feet stay within epsilon in every frame, and
    Ctrl+Z puts the ball back where it was."""
    from ikviewer.viewer.document import Document

    document = Document.open()
    fk = document.fk()
    skeleton = document.skeleton
    tip = {name: fk.end_world[skeleton.index(name)].tolist() for name in ("rhand", "lhand")}
    goals = tmp_path / "goals.json"
    goals.write_text(json.dumps({"goals": [
        {"bone": "rhand", "position": tip["rhand"]}, {"bone": "lhand", "position": tip["lhand"]},
        {"bone": "lfoot", "pin": "pose"}, {"bone": "rfoot", "pin": "pose"}]}))
    run = Viewer(display, tmp_path / "t.jsonl", "--goals", str(goals))
    try:
        start = run.wait_frames(10)[-1]
        assert [g["kind"] for g in start["goals"]] == ["position", "position", "pin", "pin"]
        x0, y0 = start["goals"][1]["screen"]
        final = drag(xdotool, (x0, y0), (x0 - 40, y0 - 30))
        records = run.wait_for(lambda r: not r["dragging"], after=len(run.records()) - 1)
        held = [r for r in records if r["dragging"]]
        assert held, "the drag was not recorded"
        assert held[-1]["goals"][1]["screen"] == pytest.approx(final, abs=2.0)
        moved = held[-1]["goals"][1]["target"]
        assert moved != start["goals"][1]["target"]
        for record in records:  # every frame of the trace
            for pin in record["goals"][2:]:
                assert pin["position_error"] <= EPSILON * 1.001, record["frame"]
        after = run.wait_for(lambda r: r["undo_depth"] >= 1 and not r["dragging"],
                             after=len(run.records()) - 1)[-1]
        assert after["undo_depth"] >= 1
        xdotool("mousemove", SIZE[0] - 420, SIZE[1] - 200)  # off the handles and panels
        xdotool("key", "ctrl+z")
        records = run.wait_for(lambda r: r["goals"][1]["target"] == start["goals"][1]["target"],
                               after=len(run.records()) - 1)
        assert records[-1]["goals"][1]["target"] == pytest.approx(start["goals"][1]["target"],
                                                                  abs=1e-9)
    finally:
        run.stop()


_LONG_FRAMES = 240


def _long_clip(tmp_path: Path, frames: int = _LONG_FRAMES) -> Path:
    """A `frames`-frame AMC on the built-in skeleton (120 fps), the right arm swinging."""
    import numpy as np

    from ikviewer.formats.amc import write_amc
    from ikviewer.model import Motion
    from ikviewer.viewer.document import Document

    skeleton = Document.open().skeleton
    values = np.zeros((frames, skeleton.n_dofs))
    values[:, skeleton.dof_slice(skeleton.index("rhumerus"))] = np.linspace(0, 1, frames)[:, None]
    amc = tmp_path / "long.amc"
    write_amc(amc, Motion(skeleton, values, np.arange(1, frames + 1), 1.0 / 120.0))
    return amc


def test_a_step_after_a_pause_moves_one_frame_from_the_frame_shown(
        display: str, tmp_path: Path, xdotool) -> None:
    """Real keys, four play/pause cycles: Space pauses on a frame, then Right shows exactly
    that frame + 1 and Left that frame again (a step used to start from the clock's time,
    3-4 frames past the picture)."""
    from ikviewer.resources import default_skeleton_path

    run = Viewer(display, tmp_path / "t.jsonl", str(default_skeleton_path()), "--motion",
                 str(_long_clip(tmp_path)), "--play")
    try:
        run.wait_frames(10)
        xdotool("mousemove", SIZE[0] // 2, SIZE[1] // 3)  # over the scene, off the panels
        for _ in range(4):
            time.sleep(0.3)
            xdotool("key", "space")
            records = run.wait_for(lambda r: not r["playing"], after=len(run.records()) - 1)
            time.sleep(0.2)
            paused = run.records()[-1]
            assert not paused["playing"]
            shown = paused["clip_frame"]
            # (on the last frame Right wraps to the first when looping: step back first there)
            keys, moves = (("Left", "Right"), (-1, 0)) if shown == _LONG_FRAMES else (
                ("Right", "Left"), (1, 0))
            steps = []
            for key in keys:
                count = len(run.records())
                xdotool("key", key)
                records = run.wait_for(lambda r, s=shown: r["clip_frame"] != s, after=count)
                time.sleep(0.2)
                steps.append(run.records()[-1]["clip_frame"])
                shown = steps[-1]
            assert steps == [paused["clip_frame"] + m for m in moves], steps
            assert not any(r["playing"] for r in records[count:])
            xdotool("key", "space")  # play again
            run.wait_for(lambda r: r["playing"], after=len(run.records()) - 1)
    finally:
        run.stop()
