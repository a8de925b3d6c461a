"""Benchmark of the offscreen renderer: milliseconds per frame at 1280x720 (prints a table).

Run from anywhere: ``python benchmarks/bench_render.py [--frames N] [--size WxH]``. Each row
renders the same frame N times into an offscreen framebuffer of a standalone EGL context
(no window, no vsync) and reports the median and 90th percentile of build_scene + render +
glFinish. On this project's machine that is Mesa's llvmpipe (software), shared by 2 cores, so
figures vary with the machine's load. This is a script, not a test: nothing asserts on time.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # run from a checkout without installing

from ikviewer.viewer.camera import OrbitCamera  # noqa: E402
from ikviewer.viewer.document import Document  # noqa: E402
from ikviewer.viewer.offscreen import OffscreenTarget, create_standalone_context  # noqa: E402
from ikviewer.viewer.renderer import Renderer  # noqa: E402
from ikviewer.viewer.scene import DisplayOptions, build_scene, target_handle  # noqa: E402

MOCAP = REPO.parent / "shared" / "mocap"


def _documents() -> list[tuple[str, Document]]:
    documents = [("built-in (31 bones)", Document.open())]
    if (MOCAP / "131_01.bvh").is_file():
        bvh = Document.open(MOCAP / "131_01.bvh")
        documents.append((f"131_01.bvh ({bvh.skeleton.n_bones} bones)", bvh))
    return documents


def _time_frames(ctx: object, renderer: Renderer, document: Document, options: DisplayOptions,
                 size: tuple[int, int], samples: int, frames: int) -> list[float]:
    target = OffscreenTarget(ctx, size, samples)
    target.use()
    camera = OrbitCamera()
    times = []
    for i in range(frames + 5):
        start = time.perf_counter()
        ball = target_handle(document.skeleton, document.target_world, "moving", options)
        scene = build_scene(document.skeleton, document.fk(), document.chain, [ball],
                            options=options)
        if i == 0:
            camera.frame_points(scene.framing_points, aspect=size[0] / size[1])
        renderer.render(scene, camera, size, size)
        ctx.finish()
        if i >= 5:  # warm-up frames excluded
            times.append((time.perf_counter() - start) * 1000.0)
    target.release()
    return times


def main() -> None:
    """Print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--size", default="1280x720")
    args = parser.parse_args()
    size = tuple(int(v) for v in args.size.lower().split("x"))
    ctx = create_standalone_context()
    renderer = Renderer(ctx)
    print(f"renderer: {ctx.info['GL_RENDERER']}, {size[0]}x{size[1]}, {args.frames} frames")
    print(f"{'skeleton':26s} {'options':34s} {'samples':>7s} {'median ms':>10s} {'p90 ms':>8s}")
    variants = [
        ("window defaults", DisplayOptions(), 0),
        ("no shadows", DisplayOptions(show_shadows=False), 0),
        ("gradient background", DisplayOptions(background_gradient=True), 0),
        ("render command (gradient, 4x MSAA)", DisplayOptions(background_gradient=True), 4),
    ]
    for name, document in _documents():
        for label, options, samples in variants:
            times = _time_frames(ctx, renderer, document, options, size, samples, args.frames)
            print(f"{name:26s} {label:34s} {samples:7d} {statistics.median(times):10.2f} "
                  f"{float(np.percentile(times, 90)):8.2f}")
    renderer.release()
    ctx.release()


if __name__ == "__main__":
    main()
