"""Runs Blender headless on tests/blender_bvh.py for the Blender tests (not a test module)."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np

SCRIPT = Path(__file__).resolve().parent / "blender_bvh.py"


def blender_executable() -> str | None:
    """The `blender` command, or None when Blender is not installed."""
    return shutil.which("blender")


def run_blender(jobs: list[dict[str, str]], folder: Path, timeout_s: float = 600.0) -> None:
    """Run the jobs of tests/blender_bvh.py in one Blender process (see its docstring).

    Raises:
        RuntimeError: Blender failed or did not write what the jobs ask for (with its output).
    """
    executable = blender_executable()
    assert executable is not None
    jobs_file = folder / "jobs.json"
    jobs_file.write_text(json.dumps([{k: str(v) for k, v in job.items()} for job in jobs]))
    done = subprocess.run(
        [executable, "-b", "--factory-startup", "--python-exit-code", "1", "--python",
         str(SCRIPT), "--", str(jobs_file)],
        capture_output=True, text=True, timeout=timeout_s, check=False,
    )
    missing = [job.get("json") or job.get("export") for job in jobs
               if not Path(job.get("json") or job.get("export")).is_file()]
    if done.returncode != 0 or missing:
        raise RuntimeError(f"Blender failed (exit {done.returncode}, missing {missing}):\n"
                           f"{done.stdout[-3000:]}\n{done.stderr[-3000:]}")


class BlenderPositions:
    """World heads and tails per frame of every bone Blender made from a BVH file."""

    def __init__(self, path: Path) -> None:
        data = json.loads(path.read_text())
        self.n_frames = int(data["frames"])
        self.heads = {k: np.array(v) for k, v in data["heads"].items()}
        self.tails = {k: np.array(v) for k, v in data["tails"].items()}

    def of_joints(self, skeleton) -> np.ndarray:
        """(F, n_bones, 3) in the order of a BVH skeleton: a joint is its bone's head, an End
        Site the tail of its joint's bone (Blender makes no bone of its own for it). An End
        Site at a zero OFFSET is its joint's head: Blender gives a zero-length bone a tail
        0.1 units up (import_bvh.py: rest_tail.y += global_scale / 10), which is no point of
        the file."""
        ends = set(skeleton.metadata["bvh_end_sites"])

        def column(bone) -> np.ndarray:
            if bone.name not in ends:
                return self.heads[bone.name]
            owner = skeleton.bones[bone.parent].name
            return self.heads[owner] if not np.any(bone.offset) else self.tails[owner]

        columns = [column(b) for b in skeleton.bones]
        return np.stack(columns, axis=1)
