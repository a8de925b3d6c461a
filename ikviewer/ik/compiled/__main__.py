"""``python -m ikviewer.ik.compiled``: load the compiled kernels, compiling them into numba's
cache first when it has none (what the first run of a compiled job would do), and say how
long it took. Exit status 0 when the kernels are ready, 1 when they are not (why is printed).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import time


def main(argv: list[str] | None = None) -> int:
    """Warm the cache; returns the exit status."""
    parser = argparse.ArgumentParser(prog="python -m ikviewer.ik.compiled",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--quiet", action="store_true", help="print nothing")
    parser.add_argument("--lock", metavar="PATH", help=argparse.SUPPRESS)  # (the detached
    # child's lock file, removed when it is done)
    args = parser.parse_args(argv)
    os.environ.setdefault("IKVIEWER_COMPILED", "1")
    from ikviewer.ik import compiled  # noqa: PLC0415
    from ikviewer.ik.compiled import choice  # noqa: PLC0415

    def note(text: str) -> None:
        if not args.quiet:
            print(f"ikviewer: {text}", file=sys.stderr)

    began = time.perf_counter()
    try:
        warm = choice.cache_is_warm()
        ok = choice.load_with_progress(note)
    finally:
        if args.lock:
            with contextlib.suppress(OSError):
                os.unlink(args.lock)
    if not args.quiet:
        if ok and warm:
            print(f"the compiled kernels load from the cache ({time.perf_counter() - began:.2f}"
                  " s)")
        elif ok:
            print(f"the compiled kernels are compiled and cached "
                  f"({time.perf_counter() - began:.1f} s)")
        else:
            print(f"the compiled kernels are not available: {compiled.status()}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
