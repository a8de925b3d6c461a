"""Many files at once: ``--out-dir DIR`` with ``--jobs N``, ``--force`` and ``--skeleton FILE.asf``.

Shared by `convert`, `edit` and `retarget`. Each input is a BVH file or an AMC file (its ASF:
``--skeleton``, else the CMU-named ASF beside it, ``07_05.amc`` -> ``07.asf``); the output is
``DIR/<input stem>.<suffix>``. The per-file work is a plain, picklable function
``work(job: FileJob, options) -> dict`` (the report), so it maps over anything that runs
functions: here a process pool, on a cluster Dask or Ray, e.g.::

    from dask.distributed import Client
    from ikviewer.commands._batch import plan_jobs
    from ikviewer.commands.convert import ConvertOptions, convert_file
    client = Client("scheduler:8786")
    jobs = plan_jobs(paths, out_dir="/shared/out", suffix="glb")  # a folder every worker sees
    reports = client.gather(client.map(convert_file, jobs, options=ConvertOptions()))

(Ray: ``ray.get([ray.remote(convert_file).remote(job, options) for job in jobs])``.)

Output: one JSON line per file on stdout as it finishes (``{"input", "out", "status":
"done"|"skipped"|"failed", ...the work's report, "error"}``), then a summary line
``{"summary": {"files", "done", "skipped", "failed", "seconds", "jobs"}}``; a tqdm bar on
stderr (files done, failed, time left; shown on a terminal only). Exit 0, or 1 when a file
failed. Outputs are written atomically, so a killed run leaves none half-written and the next
run skips the finished ones (``--force`` redoes them).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import NamedTuple

from ikviewer.commands._options import positive_int
from ikviewer.errors import IKViewerError, UsageError
from ikviewer.fileio import print_line


class FileJob(NamedTuple):
    """One file of a batch: what to open and where to write.

    Attributes:
        input: the file named on the command line (BVH, AMC, or ASF with `motion`).
        skeleton: the skeleton file (the BVH itself, or the AMC's ASF; None: not found).
        motion: the AMC file, or None.
        out: the output file.
    """

    input: Path
    skeleton: Path | None
    motion: Path | None
    out: Path


def add_batch_arguments(parser: argparse.ArgumentParser, out_help: str) -> None:
    """``--out`` / ``--out-dir`` (one of them), ``--skeleton``, ``--jobs``, ``--force``,
    ``--format``."""
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("--out", metavar="OUT", help=out_help)
    where.add_argument("--out-dir", metavar="DIR",
                       help="several inputs (BVH, or AMC with their ASF): one output each in DIR")
    parser.add_argument("--skeleton", metavar="FILE.asf",
                        help="with --out-dir: the ASF of every AMC input (default: the "
                        "CMU-named one beside each, 07_05.amc -> 07.asf)")
    parser.add_argument("--format", dest="out_format", metavar="EXT",
                        help="with --out-dir: the outputs' type (bvh, amc, glb, gltf; default: "
                        "see the command's help)")
    parser.add_argument("--jobs", type=positive_int, default=None, metavar="N",
                        help="with --out-dir: processes (default: the machine's cores)")
    parser.add_argument("--force", action="store_true",
                        help="with --out-dir: redo outputs that exist (default: skip them)")


def check_single(args: argparse.Namespace, inputs: Sequence[str]) -> None:
    """Refuse batch-only options and several inputs without ``--out-dir``."""
    if args.out_dir is not None:
        return
    if len(inputs) != 1:
        raise UsageError(f"{len(inputs)} inputs need --out-dir DIR (--out names one file)")
    for flag, value in (("--format", args.out_format), ("--jobs", args.jobs),
                        ("--skeleton", args.skeleton)):
        if value is not None:
            raise UsageError(f"{flag} goes with --out-dir")
    if args.force:
        raise UsageError("--force goes with --out-dir")


def asf_beside(amc: Path) -> Path | None:
    """The CMU-named ASF of an AMC: ``07_05.amc`` -> ``07.asf`` in the same folder (else the
    one ``07*.asf`` there, e.g. ``07-walk.asf``), or None."""
    subject = amc.stem.split("_", 1)[0]
    exact = amc.with_name(f"{subject}.asf")
    if exact.is_file():
        return exact
    candidates = sorted(p for p in amc.parent.glob(f"{subject}*.asf") if p.is_file())
    return candidates[0] if len(candidates) == 1 else None


def plan_jobs(paths: Sequence[str | Path], out_dir: str | Path, suffix: str | None,
              skeleton: str | Path | None = None) -> list[FileJob]:
    """One `FileJob` per input, output ``out_dir/<stem>.<suffix>`` (None: the input's type).

    Raises:
        UsageError: `out_dir` is not a folder; two inputs would write the same output.
    """
    folder = Path(out_dir)
    if not folder.is_dir():
        raise UsageError(f"--out-dir: not a folder: {folder}")
    jobs, seen = [], {}
    for raw in paths:
        path = Path(raw)
        kind = path.suffix.lower()
        if kind == ".amc":
            asf = Path(skeleton) if skeleton is not None else asf_beside(path)
            job = FileJob(path, asf, path, folder / f"{path.stem}.{suffix or 'amc'}")
        else:
            job = FileJob(path, path, None, folder / f"{path.stem}.{suffix or kind[1:]}")
        if job.out in seen:
            raise UsageError(f"{seen[job.out]} and {path} would both write {job.out}")
        seen[job.out] = path
        jobs.append(job)
    return jobs


def check_job(job: FileJob) -> tuple[Path, Path | None]:
    """(skeleton file, motion file) of a job, or the reason it cannot be opened."""
    if job.skeleton is None:
        raise UsageError(f"{job.input}: no ASF skeleton for this AMC (give --skeleton "
                         f"FILE.asf, or put {job.input.stem.split('_', 1)[0]}.asf beside it)")
    if job.input.suffix.lower() not in (".amc", ".bvh", ".asf"):
        raise UsageError(f"{job.input}: expected a .bvh file or an .amc motion")
    return job.skeleton, job.motion


def _guarded(work: Callable[[FileJob, object], dict], job: FileJob, options: object) -> dict:
    """`work`'s report with the job's names, or a failure report (never raises)."""
    head = {"input": str(job.input), "out": str(job.out)}
    try:
        return {**head, "status": "done", **work(job, options)}
    except IKViewerError as error:
        return {**head, "status": "failed", "error": str(error)}
    except Exception as error:  # noqa: BLE001 (one bad file must not stop the others)
        return {**head, "status": "failed", "error": f"{type(error).__name__}: {error}"}


def run_batch(work: Callable[[FileJob, object], dict], jobs: Sequence[FileJob],
              options: object, n_jobs: int | None = None, force: bool = False) -> int:
    """Run `work` on every job (N processes), print the JSON lines and summary; 0 or 1."""
    from tqdm import tqdm

    began = time.perf_counter()
    n_jobs = n_jobs or os.cpu_count() or 1
    counts = {"done": 0, "skipped": 0, "failed": 0}
    bar = tqdm(total=len(jobs), file=sys.stderr, unit="file", disable=None,
               dynamic_ncols=True)

    def report(record: dict) -> None:
        counts[record["status"]] += 1
        bar.update(1)
        bar.set_postfix(failed=counts["failed"], skipped=counts["skipped"], refresh=False)
        print_line(json.dumps(record, allow_nan=False))

    todo = []
    for job in jobs:
        if job.out.exists() and not force:
            report({"input": str(job.input), "out": str(job.out), "status": "skipped"})
        else:
            todo.append(job)
    try:
        if n_jobs == 1 or len(todo) <= 1:
            for job in todo:
                report(_guarded(work, job, options))
        else:
            with ProcessPoolExecutor(max_workers=min(n_jobs, len(todo))) as pool:
                futures = [pool.submit(_guarded, work, job, options) for job in todo]
                for future in as_completed(futures):
                    report(future.result())
    finally:
        bar.close()
    seconds = time.perf_counter() - began
    summary = {"files": len(jobs), **counts, "seconds": round(seconds, 3), "jobs": n_jobs}
    print_line(json.dumps({"summary": summary}))
    print(f"ikviewer: {counts['done']} done, {counts['skipped']} skipped (output exists), "
          f"{counts['failed']} failed of {len(jobs)} files in {seconds:.1f} s", file=sys.stderr)
    return 1 if counts["failed"] else 0
