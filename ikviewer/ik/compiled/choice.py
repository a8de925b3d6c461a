"""Which engine runs a job: ``auto`` (the default), ``compiled`` or ``numpy``.

- ``numpy``: the numpy engine (the readable reference), nothing compiled or loaded.
- ``compiled``: the kernels are loaded from numba's cache, or compiled first (a note and a
  progress line on the way); an error when numba is missing or ``IKVIEWER_COMPILED=0``.
- ``auto``: the compiled engine when its kernels are in the cache (they load in under a
  second). On a cold cache, a job that numpy finishes sooner than a compile runs on numpy
  while a detached child process fills the cache for the next run (one note); a larger job
  compiles first, as ``compiled``. Without numba, or with ``IKVIEWER_COMPILED=0``: numpy.

The choice is made once per process, at the first job (`prepare`), or when asked
(`use_engine`); `enable` / `enable(False)` (tests, benchmarks) count as a choice. The cache
is known to be warm by a marker file written beside numba's cache after the kernels loaded
(its name carries a digest of the kernels' sources, numba's and Python's versions, so it
goes stale with them). Warm it ahead with ``python -m ikviewer.ik.compiled``.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.metadata
import importlib.util
import logging
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from enum import Enum
from pathlib import Path

from ikviewer.errors import UsageError

logger = logging.getLogger(__name__)

COMPILE_SECONDS = 15.0  # a cold compile, on both cores (benchmarks/bench_compile.py)
_SOURCES = ("abi.py", "entry.py", "goal_rows.py", "kernels.py", "units.py")


class EngineChoice(str, Enum):
    """`--engine`: which engine runs the IK."""

    AUTO = "auto"
    COMPILED = "compiled"
    NUMPY = "numpy"


def parse_choice(value: str | EngineChoice) -> EngineChoice:
    """The choice named `value` (UsageError listing the names otherwise)."""
    try:
        return EngineChoice(value)
    except ValueError:
        names = ", ".join(c.value for c in EngineChoice)
        raise UsageError(f"unknown engine {value!r}; choose one of {names}") from None


def _marker() -> Path:
    """The file that says the kernels of these sources are in numba's cache: beside it."""
    here = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for name in _SOURCES:
        with contextlib.suppress(OSError):
            digest.update((here / name).read_bytes())
    with contextlib.suppress(importlib.metadata.PackageNotFoundError):
        digest.update(importlib.metadata.version("numba").encode())
    digest.update(sys.version.encode())
    name = f"ikviewer-kernels-{digest.hexdigest()[:16]}.cached"
    cache_dir = os.environ.get("NUMBA_CACHE_DIR")
    if cache_dir:  # (numba keeps every cache there)
        return Path(cache_dir) / name
    in_tree = here / "__pycache__"  # (numba's own choice when it can write beside the source)
    if os.access(here, os.W_OK) and (not in_tree.exists() or os.access(in_tree, os.W_OK)):
        return in_tree / name
    return Path.home() / ".cache" / "ikviewer" / name


def forget_cached_kernels(folder: Path | None = None,
                          names: tuple[str, ...] = _SOURCES) -> int:
    """Delete numba's cache entries of the kernel sources in the cache numba uses now (the
    first of its locators that applies: NUMBA_CACHE_DIR, else beside the source, else the
    user's cache); how many files went. Only that one: another cache keeps its entries with
    its own marker (a cold load under a NUMBA_CACHE_DIR that emptied the cache beside the
    source too left that cache's marker saying warm, and its next load compiled in one
    process, 12-21 s).

    numba stamps a cache entry with the content of its own function's file only, while the
    code it keeps includes what it compiled in from the other files: after kernels.py alone
    changes (an upgrade, a ``git pull``, an edit), entry.py's cached entry would still run the
    old kernels. `compiled.load` calls this when the marker of these sources is missing, so
    the kernels of other sources are never loaded. Best effort: what cannot be removed stays
    (numba then loads it, as before)."""
    try:
        from numba.core import caching  # noqa: PLC0415 (numba is optional)
    except ImportError:
        return 0
    here = folder or Path(__file__).resolve().parent

    def probe() -> None:  # (the locators read a function's first line; any will do)
        """A stand-in function."""

    removed = 0
    for name in names:
        source = here / name
        cache_path = _cache_in_use(caching.CacheImpl._locator_classes, probe, source)
        if cache_path is None:
            continue
        for entry in cache_path.glob(f"{source.stem}.*.nb[ic]"):
            with contextlib.suppress(OSError):
                entry.unlink()
                removed += 1
    return removed


def _cache_in_use(locator_classes, function, source: Path) -> Path | None:
    """The folder numba caches `source`'s functions in: its first locator that applies, as
    numba's own `CacheImpl` chooses (None: none applies)."""
    for locator_class in locator_classes:
        try:
            locator = locator_class.from_function(function, str(source))
            if locator is not None:
                return Path(locator.get_cache_path())
        except Exception:  # noqa: BLE001,S112 (a locator that does not apply here)
            continue
    return None


def cache_is_warm() -> bool:
    """True when the kernels were loaded before from this cache (they load in < 1 s)."""
    return _marker().is_file()


def mark_cache_warm() -> None:
    """Record that the kernels are in the cache (after they loaded)."""
    marker = _marker()
    with contextlib.suppress(OSError):
        marker.parent.mkdir(parents=True, exist_ok=True)
        marker.touch()


def numba_available() -> bool:
    """numba is installed (not imported: that takes a while)."""
    return importlib.util.find_spec("numba") is not None


def fill_cache_detached() -> bool:
    """Start a detached child that compiles the kernels into the cache (at most one at a
    time: a lock file beside the marker, stale after 10 minutes); True when one started."""
    lock = _marker().with_suffix(".compiling")
    with contextlib.suppress(OSError):
        if lock.exists() and time.time() - lock.stat().st_mtime < 600:
            return False
    try:
        lock.parent.mkdir(parents=True, exist_ok=True)
        lock.touch()
        subprocess.Popen(  # noqa: S603 (our own interpreter and module)
            [sys.executable, "-m", "ikviewer.ik.compiled", "--quiet", "--lock", str(lock)],
            env=child_env(), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL, start_new_session=True)
    except OSError:
        return False
    return True


def child_env() -> dict[str, str]:
    """The environment for a child Python that imports this ikviewer (the same package)."""
    import ikviewer  # noqa: PLC0415

    package_parent = os.path.dirname(os.path.dirname(os.path.abspath(ikviewer.__file__)))
    path = os.environ.get("PYTHONPATH")
    return {**os.environ, "PYTHONPATH": package_parent + (os.pathsep + path if path else "")}


def load_with_progress(note: Callable[[str], None]) -> bool:
    """`compiled.load()`, with a note first when it has to compile and, on a terminal, the
    seconds so far on one line; True when the kernels are ready."""
    from ikviewer.ik import compiled  # noqa: PLC0415

    if compiled.loaded() or cache_is_warm():
        return compiled.load()
    note(f"compiling the IK kernels (once: they are cached for the next runs; about "
         f"{COMPILE_SECONDS:.0f}-{2 * COMPILE_SECONDS:.0f} s on 2 cores)...")
    began = time.perf_counter()
    done = threading.Event()
    ticker = None
    if sys.stderr.isatty():
        def tick() -> None:
            while not done.wait(1.0):
                print(f"\r  compiling... {time.perf_counter() - began:.0f} s", end="",
                      file=sys.stderr, flush=True)

        ticker = threading.Thread(target=tick, name="ikviewer-progress", daemon=True)
        ticker.start()
    ok = compiled.load()
    done.set()
    if ticker is not None:
        ticker.join()
        print("\r", end="", file=sys.stderr)
    seconds = time.perf_counter() - began
    note(f"compiled the IK kernels in {seconds:.1f} s" if ok else
         f"the compiled engine is not available: {compiled.status()}")
    return ok


def decide(choice: EngineChoice | str, numpy_seconds: float,
           note: Callable[[str], None]) -> str:
    """Switch the engine for a job numpy would take about `numpy_seconds` for; returns the
    engine that runs it, "compiled" or "numpy" (see the module docstring). Raises
    UsageError for ``compiled`` when it cannot be had."""
    from ikviewer.ik import compiled  # noqa: PLC0415

    choice = parse_choice(choice)
    if choice is EngineChoice.NUMPY:
        compiled.enable(False)
        return "numpy"
    if choice is EngineChoice.COMPILED:
        if compiled.switched_off():
            raise UsageError("--engine compiled: the compiled engine is switched off by "
                             "IKVIEWER_COMPILED=0")
        if not numba_available():
            raise UsageError("--engine compiled: numba is not installed "
                             "(pip install numba, or use --engine numpy)")
        if not load_with_progress(note):
            raise UsageError(f"--engine compiled: {compiled.status()}")
        compiled.enable()
        return "compiled"
    if compiled.switched_off() or not numba_available():
        compiled.enable(False)
        return "numpy"
    if compiled.loaded() or cache_is_warm() or numpy_seconds >= COMPILE_SECONDS:
        if load_with_progress(note):
            compiled.enable()
            return "compiled"
        compiled.enable(False)
        return "numpy"
    compiled.enable(False)
    if fill_cache_detached():
        note("running on the numpy engine; the compiled engine is being compiled in the "
             f"background for the next runs (about {COMPILE_SECONDS:.0f}-"
             f"{2 * COMPILE_SECONDS:.0f} s; --engine numpy skips it)")
    return "numpy"


_chosen: EngineChoice = EngineChoice.AUTO
_decided = False


def use_engine(choice: EngineChoice | str = EngineChoice.AUTO,
               note: Callable[[str], None] = logger.info) -> str:
    """The Python API's `--engine`: ``"compiled"`` compiles or loads the kernels now
    (UsageError when it cannot), ``"numpy"`` switches them off, ``"auto"`` leaves the
    choice to the first job (`prepare`). Returns the engine now on ("compiled" or "numpy")
    (for "auto": the current one)."""
    global _chosen, _decided
    _chosen = parse_choice(choice)
    _decided = _chosen is not EngineChoice.AUTO
    if not _decided:
        from ikviewer.ik import compiled  # noqa: PLC0415

        return "compiled" if compiled.is_enabled() else "numpy"
    return decide(_chosen, 0.0, note)


def prepare(numpy_seconds: float, note: Callable[[str], None] = logger.info) -> None:
    """Called by the driver before a job: the first job of a process decides the engine
    (auto) when nothing has chosen it yet; later jobs change nothing."""
    global _decided
    if _decided:
        return
    _decided = True
    decide(_chosen, numpy_seconds, note)


def mark_decided() -> None:
    """An explicit `compiled.enable` call: auto does not override it."""
    global _decided
    _decided = True


_background = False


def defer_to_background() -> None:
    """Auto in the viewer: numpy now, the kernels loaded by a background thread after the
    first frame (`compiled.enable_in_background`); no job decides otherwise meanwhile."""
    global _decided, _background
    _decided = _background = True


def loads_in_background() -> bool:
    """The viewer should load the kernels in the background: auto, and nothing has
    decided on an engine for this process yet (or `defer_to_background` asked for it)."""
    return _background or not _decided
