"""Tests of viewer/compiled_switch.py: the compiled engine starts loading only while the loop
is idle (at once at the start, after IDLE_S once something moved) and is switched on by the
loop's own poll, between frames."""

from __future__ import annotations

import threading
import time

import pytest

from ikviewer.ik import compiled
from ikviewer.viewer import compiled_switch
from ikviewer.viewer.compiled_switch import CompiledSwitch, Phase


class Clock:
    """A time source moved by hand (seconds)."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


@pytest.fixture
def fake_engine(monkeypatch: pytest.MonkeyPatch) -> dict:
    """`compiled.enable`/`is_enabled` recorded instead of loading numba."""
    seen: dict = {"enabled": False, "enable_thread": None}
    monkeypatch.setenv("IKVIEWER_COMPILED", "1")

    def enable(on: bool = True) -> bool:
        seen["enabled"] = on
        seen["enable_thread"] = threading.current_thread()
        return on

    monkeypatch.setattr(compiled, "enable", enable)
    monkeypatch.setattr(compiled, "is_enabled", lambda: seen["enabled"])
    return seen


def _wait(predicate, timeout_s: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.005)
    return predicate()


def test_the_load_waits_for_an_idle_loop_and_the_loop_swaps(fake_engine: dict) -> None:
    """While the loop is busy (a drag) the kernels are not loaded, whatever the time; after
    IDLE_S of idle frames they load in the background, and the next poll, on the loop's
    thread, switches the engine on (not the loading thread)."""
    clock = Clock()
    loads: list[str] = []
    switch = CompiledSwitch(now=clock, fill_cache=lambda: None,
                            load=lambda: loads.append(threading.current_thread().name) or True)
    switch.start()
    for _ in range(50):  # a long drag
        clock.now += 0.1
        assert not switch.poll(idle=False)
    time.sleep(0.1)
    assert loads == [] and not fake_engine["enabled"]
    assert switch.progress().startswith("the IK kernels are ready: they load when nothing")
    switch.poll(idle=True)
    clock.now += compiled_switch.IDLE_S
    switch.poll(idle=True)
    assert _wait(lambda: switch.phase is Phase.READY)
    assert loads == ["ikviewer-compile"] and not fake_engine["enabled"]
    assert switch.poll(idle=False)  # the swap itself happens in any frame, between frames
    assert fake_engine["enabled"] and fake_engine["enable_thread"] is threading.main_thread()
    assert switch.phase is Phase.ON and switch.progress() == ""


def test_a_warm_start_loads_in_the_first_idle_frame(fake_engine: dict) -> None:
    """Nothing has moved since the start: the load begins in the first idle poll, with no
    `IDLE_S` wait (the clock never moves here: the old rule never loaded), and the next poll
    switches the engine on; meanwhile the switch interval is short, and restored after."""
    clock = Clock()
    intervals: list[float] = []
    import sys

    def load() -> bool:
        intervals.append(sys.getswitchinterval())
        return True

    before = sys.getswitchinterval()
    switch = CompiledSwitch(now=clock, fill_cache=lambda: None, load=load)
    switch.start()
    assert not switch.poll(idle=True)
    assert _wait(lambda: switch.phase is Phase.READY)
    assert switch.poll(idle=True) and fake_engine["enabled"] and switch.swapped_at == 0.0
    assert intervals == [compiled_switch.SWITCH_INTERVAL_S]
    assert sys.getswitchinterval() == before


def test_a_load_under_way_finishes_when_the_loop_is_busy_again(fake_engine: dict) -> None:
    """A load started while idle is not paused by a drag (pausing it cost more than the
    load): it finishes, and the swap happens at the next poll, between frames."""
    clock = Clock()
    steps: list[int] = []
    go_on = threading.Event()

    def load() -> bool:
        for i in range(100):
            steps.append(i)
            time.sleep(0.001)
            if i == 5:
                go_on.set()
        return True

    switch = CompiledSwitch(now=clock, fill_cache=lambda: None, load=load)
    switch.start()
    switch.poll(idle=True)
    assert go_on.wait(5.0)
    assert not switch.poll(idle=False)  # a drag begins
    assert _wait(lambda: switch.phase is Phase.READY) and len(steps) == 100
    assert switch.poll(idle=False) and switch.phase is Phase.ON


def test_switched_off_never_starts(monkeypatch: pytest.MonkeyPatch) -> None:
    """IKVIEWER_COMPILED=0: the switch stays off and nothing loads (the engine not already
    on, as it is in an IKVIEWER_TEST_COMPILED=1 run)."""
    monkeypatch.setenv("IKVIEWER_COMPILED", "0")
    monkeypatch.setattr(compiled, "is_enabled", lambda: False)
    called: list[bool] = []
    switch = CompiledSwitch(fill_cache=lambda: called.append(True), load=lambda: True)
    switch.start()
    assert switch.phase is Phase.OFF and switch.progress() == "" and called == []


def test_a_warm_cache_needs_no_child(monkeypatch: pytest.MonkeyPatch) -> None:
    """With the kernels' cache marked warm, filling the cache starts no child Python (it
    only checked, for 1-1.5 s of CPU, and the switch waited for it); with a cold cache one
    child runs the niced load."""
    runs: list[list[str]] = []
    monkeypatch.setattr(compiled_switch.subprocess, "run",
                        lambda command, **_: runs.append(command))
    monkeypatch.setattr(compiled_switch.choice, "cache_is_warm", lambda: True)
    compiled_switch._fill_cache()
    assert runs == []
    monkeypatch.setattr(compiled_switch.choice, "cache_is_warm", lambda: False)
    compiled_switch._fill_cache()
    assert len(runs) == 1 and runs[0][-1] == compiled_switch.child_code()


def test_the_child_compiles_at_a_lower_priority() -> None:
    """The child's code lowers its own priority before it imports anything heavy (a cold
    compile on both cores otherwise halves the viewer's frame rate); run here with the
    load left out, it reports its raised niceness."""
    import os
    import subprocess
    import sys

    if not hasattr(os, "nice"):
        pytest.skip("no os.nice on this platform")
    code = compiled_switch.child_code().replace(
        "from ikviewer.ik import compiled\ncompiled.load()\n", "print(os.nice(0))\n")
    assert "compiled" not in code
    shown = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True, timeout=60).stdout
    assert int(shown) >= os.nice(0) + compiled_switch.CHILD_NICENESS or int(shown) == 19


def test_the_status_line_says_compiling_only_while_the_child_compiles(
        fake_engine: dict) -> None:
    """While the child fills the cache the line counts the seconds against the estimate, and
    past it says it takes longer (it runs niced, behind the frames), never "ready"; once the
    child is done and the loop is busy it says the kernels wait for a still moment."""
    clock = Clock()
    release = threading.Event()
    switch = CompiledSwitch(now=clock, fill_cache=lambda: release.wait(5.0),
                            load=lambda: True)
    switch.start()
    clock.now += 5.0
    assert switch.progress().startswith("compiling the IK kernels: 5 s of about 20")
    clock.now += compiled_switch.COMPILE_ESTIMATE_S
    assert switch.progress().startswith("compiling the IK kernels: 25 s, longer than")
    switch.poll(idle=False)
    release.set()
    assert _wait(lambda: switch.progress().startswith("the IK kernels are ready"))
    switch.poll(idle=True)
    clock.now += compiled_switch.IDLE_S
    switch.poll(idle=True)
    assert _wait(lambda: switch.phase is Phase.READY)
