"""The compiled IK engine switched in without blocking a frame: prepared off the loop, swapped
in by the loop between two frames.

`ikviewer.ik.compiled` loads the numba kernels in two steps: a child process compiles them
into numba's cache (only when the cache is cold), then this process imports numba and loads
them (`compiled.load`: 0.5-0.8 s of CPU warm). That load runs in a thread, but it holds the
interpreter lock in long stretches, and the loop, which needs the lock back after every call
that releases it, waits for it. It starts once the loop is idle (no drag, no playback, the IK
settled): at once when nothing has moved yet since the start, else after `IDLE_S` of idle
frames, so it does not begin under a drag. While it runs the interpreter's switch interval
is `SWITCH_INTERVAL_S` (instead of 5 ms), so the loop waits at most that long for the lock
after each release; the load is not slowed further (a profile hook that paused it every
2 ms doubled its CPU time and tripled its wall time: a warm cache switched on 4.7 s after
the first frame). The switch itself (`compiled.enable`, cheap once loaded) is made by the
loop in `CompiledSwitch.poll`, between frames, so no engine changes under a running
iteration. Measured with ``benchmarks/bench_viewer.py`` and ``benchmarks/bench_first_drag.py``.

Usage (the loop does this)::

    switch = CompiledSwitch()
    switch.start()                      # after the first frame is up
    while running:
        switch.poll(idle)               # once per frame: swaps when the kernels are ready
        status_line = switch.progress() # "compiling the IK kernels: 12 s of about 35"
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from enum import Enum

from ikviewer.ik import compiled
from ikviewer.ik.compiled import choice

SWITCH_INTERVAL_S = 0.0005  # the interpreter's switch interval while the kernels load
IDLE_S = 0.5  # once the loop has been busy, the in-process load waits for this much idle
COMPILE_ESTIMATE_S = 20.0  # a first compile on the 2-core machine, on both cores (README:
# "Compile time"), with the viewer drawing beside it


class Phase(str, Enum):
    """Where the switch is."""

    IDLE = "idle"  # not started
    CACHING = "caching"  # the child compiles the kernels or finds them cached
    LOADING = "loading"  # this process imports numba and loads them
    READY = "ready"  # loaded: the loop swaps at its next poll
    ON = "on"  # the compiled engine runs
    OFF = "off"  # switched off (IKVIEWER_COMPILED=0) or failed: numpy runs


class CompiledSwitch:
    """Loads the compiled engine in a background thread and switches it on in `poll`.

    Args:
        now: the time source in seconds (tests pass a fake).
        fill_cache: runs the child that fills numba's cache (tests pass a stand-in).
        load: loads the kernels in this process (default `compiled.load`).
    """

    def __init__(self, now: Callable[[], float] = time.monotonic,
                 fill_cache: Callable[[], None] | None = None,
                 load: Callable[[], bool] | None = None) -> None:
        self._now = now
        self._fill_cache = fill_cache or _fill_cache
        self._load = load or compiled.load
        self.phase = Phase.IDLE
        self._began: float | None = None
        self._thread: threading.Thread | None = None
        self.swapped_at: float | None = None
        self._idle = threading.Event()  # set while the loop has been idle for IDLE_S
        self._cache_filled = threading.Event()  # the child is done (or was not needed)
        self._idle_since: float | None = None
        self._was_busy = False  # the loop has had a busy frame since the start

    def start(self) -> None:
        """Begin preparing the kernels in a daemon thread (once)."""
        if self._thread is not None:
            return
        if compiled.is_enabled():
            self.phase = Phase.ON
            return
        if _switched_off():
            self.phase = Phase.OFF
            return
        self._began = self._now()
        self.phase = Phase.CACHING
        self._thread = threading.Thread(target=self._work, name="ikviewer-compile",
                                        daemon=True)
        self._thread.start()

    def _work(self) -> None:
        self._fill_cache()
        self._cache_filled.set()
        self._idle.wait()  # not in the middle of a drag or a playback
        self.phase = Phase.LOADING
        previous = sys.getswitchinterval()
        sys.setswitchinterval(SWITCH_INTERVAL_S)  # (the whole process: the loop's waits)
        try:
            loaded = self._load()
        finally:
            sys.setswitchinterval(previous)
        self.phase = Phase.READY if loaded else Phase.OFF

    def poll(self, idle: bool = True) -> bool:
        """Once per loop frame, between frames: switch the compiled engine on when it is
        ready. `idle`: nothing moves this frame (no drag, no playback, the IK settled); the
        in-process load starts in the first idle frame when nothing has moved since the
        start, else after `IDLE_S` of idle frames. True in the frame it switched."""
        now = self._now()
        if not idle:
            self._was_busy = True
            self._idle_since = None
            self._idle.clear()
        elif not self._was_busy:
            self._idle.set()
        elif self._idle_since is None:
            self._idle_since = now
        elif now - self._idle_since >= IDLE_S:
            self._idle.set()
        if self.phase is not Phase.READY:
            return False
        compiled.enable()
        self.phase = Phase.ON if compiled.is_enabled() else Phase.OFF
        self.swapped_at = now
        return self.phase is Phase.ON

    def progress(self) -> str:
        """A status line while the kernels are prepared ('' before and after), e.g.
        "compiling the IK kernels: 12 s of about 20 (numpy meanwhile)"."""
        if self.phase not in (Phase.CACHING, Phase.LOADING, Phase.READY) or \
                self._began is None:
            return ""
        elapsed = self._now() - self._began
        if self.phase is Phase.CACHING and self._cache_filled.is_set():
            return "the IK kernels are ready: they load when nothing moves (numpy meanwhile)"
        if self.phase is Phase.CACHING and elapsed > COMPILE_ESTIMATE_S:
            return (f"compiling the IK kernels: {elapsed:.0f} s, longer than the usual "
                    f"{COMPILE_ESTIMATE_S:.0f} (the viewer's frames come first; numpy "
                    "meanwhile)")
        if self.phase is Phase.CACHING:
            return (f"compiling the IK kernels: {elapsed:.0f} s of about "
                    f"{COMPILE_ESTIMATE_S:.0f} (numpy meanwhile)")
        return f"loading the IK kernels: {elapsed:.0f} s (numpy meanwhile)"


def _switched_off() -> bool:
    return os.environ.get("IKVIEWER_COMPILED", "1").strip().lower() in ("0", "false", "no",
                                                                         "off")


CHILD_NICENESS = 10  # a compile beside the viewer runs at this lower priority


def child_code() -> str:
    """What the child Python runs: lower its priority (the worker it starts inherits it),
    then load the kernels, compiling them into numba's cache if they are not there."""
    return ("import os\n"
            "if hasattr(os, 'nice'):\n"
            f"    os.nice({CHILD_NICENESS})\n"
            "from ikviewer.ik import compiled\n"
            "compiled.load()\n")


def _fill_cache() -> None:
    """Make sure numba's cache holds the kernels before this process loads them: nothing to
    do when `choice.cache_is_warm` (they were loaded from it before); otherwise a child
    Python compiles them there (its failures are left to the in-process load, which
    reports them).

    A cold compile takes both cores for 15-25 s (the child starts a worker,
    `ikviewer.ik.compiled.parallel`); at the viewer's priority the viewer drew at about half
    its rate meanwhile (README: "Viewer"). At a lower priority it takes what the viewer
    leaves (most of both cores with vsync on). With a warm cache the child only checked,
    for 1-1.5 s of CPU, and the switch waited for it."""
    if choice.cache_is_warm():
        return
    with contextlib.suppress(OSError, subprocess.SubprocessError):
        subprocess.run([sys.executable, "-c", child_code()],
                       check=False, timeout=600, env=choice.child_env(),
                       stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL)
