"""Tests for many files at once (ikviewer.commands._batch): `--out-dir`, `--jobs`, `--force`,
`--skeleton` and the CMU-named ASF beside an AMC, one JSON line per file, failures skipped."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REPO_ROOT, mocap_file

from ikviewer.commands._batch import asf_beside, plan_jobs
from ikviewer.errors import UsageError
from ikviewer.formats.bvh import read_bvh

DATA = Path(__file__).resolve().parent / "data"


def run_cli(*args) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "ikviewer", *map(str, args)], cwd=REPO_ROOT,
                          capture_output=True, text=True, timeout=300, check=False)


def lines(done: subprocess.CompletedProcess[str]) -> tuple[list[dict], dict]:
    records = [json.loads(line) for line in done.stdout.splitlines()]
    return records[:-1], records[-1]["summary"]


@pytest.fixture
def inputs(tmp_path: Path) -> Path:
    """A folder with a CMU-named pair (07.asf + 07_05.amc), a BVH and a broken BVH."""
    folder = tmp_path / "in"
    folder.mkdir()
    shutil.copy(mocap_file("07-walk.asf"), folder / "07.asf")
    amc = mocap_file("07_05-walk.amc").read_text().splitlines()
    (folder / "07_05.amc").write_text("\n".join(amc[: 3 + 30 * 30]) + "\n")  # ~30 frames
    shutil.copy(DATA / "root_offset.bvh", folder / "small.bvh")
    (folder / "broken.bvh").write_text("HIERARCHY\nROOT a\n{\n OFFSET 0 0\n")
    return folder


def test_asf_beside_follows_the_cmu_names(tmp_path: Path) -> None:
    """07_05.amc -> 07.asf; else the one 07*.asf beside it; else None."""
    (tmp_path / "07_05.amc").write_text("")
    assert asf_beside(tmp_path / "07_05.amc") is None
    (tmp_path / "07-walk.asf").write_text("")
    assert asf_beside(tmp_path / "07_05.amc") == tmp_path / "07-walk.asf"
    (tmp_path / "07.asf").write_text("")
    assert asf_beside(tmp_path / "07_05.amc") == tmp_path / "07.asf"


def test_plan_refuses_two_inputs_with_one_output(tmp_path: Path) -> None:
    """a/x.bvh and b/x.bvh would both write DIR/x.glb: refused before any work."""
    with pytest.raises(UsageError, match="would both write"):
        plan_jobs([tmp_path / "a" / "x.bvh", tmp_path / "b" / "x.bvh"], tmp_path, "glb")
    with pytest.raises(UsageError, match="not a folder"):
        plan_jobs([tmp_path / "x.bvh"], tmp_path / "missing", "glb")


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_convert_many_files(inputs: Path, tmp_path: Path, jobs: str) -> None:
    """Each good file is written and reported, the broken one reported as failed and
    skipped, exit 1 and a summary; a second run skips what exists, --force redoes it."""
    out = tmp_path / "out"
    out.mkdir()
    files = [inputs / "07_05.amc", inputs / "small.bvh", inputs / "broken.bvh"]
    done = run_cli("convert", *files, "--out-dir", out, "--jobs", jobs)
    assert done.returncode == 1, done.stderr
    records, summary = lines(done)
    by_input = {Path(r["input"]).name: r for r in records}
    assert by_input["07_05.amc"]["status"] == "done" and by_input["07_05.amc"]["frames"] == 30
    assert by_input["small.bvh"]["status"] == "done"
    assert by_input["broken.bvh"]["status"] == "failed"
    assert "broken.bvh" in by_input["broken.bvh"]["error"]
    assert summary == {"files": 3, "done": 2, "skipped": 0, "failed": 1,
                       "seconds": summary["seconds"], "jobs": int(jobs)}
    assert sorted(p.name for p in out.iterdir()) == ["07_05.glb", "small.glb"]
    assert "2 done, 0 skipped (output exists), 1 failed of 3 files" in done.stderr
    again = run_cli("convert", *files[:2], "--out-dir", out, "--jobs", jobs)
    assert again.returncode == 0
    assert [r["status"] for r in lines(again)[0]] == ["skipped", "skipped"]
    forced = run_cli("convert", *files[:2], "--out-dir", out, "--jobs", jobs, "--force")
    assert sorted(r["status"] for r in lines(forced)[0]) == ["done", "done"]


def test_skeleton_option_and_bvh_format(inputs: Path, tmp_path: Path) -> None:
    """--skeleton names the ASF of every AMC; --format bvh writes BVH files."""
    amc = tmp_path / "walk.amc"  # a name with no CMU subject beside it
    shutil.copy(inputs / "07_05.amc", amc)
    out = tmp_path / "out"
    out.mkdir()
    missing = run_cli("convert", amc, "--out-dir", out, "--format", "bvh")
    assert missing.returncode == 1 and "no ASF skeleton" in lines(missing)[0][0]["error"]
    done = run_cli("convert", amc, "--out-dir", out, "--format", "bvh",
                   "--skeleton", inputs / "07.asf")
    assert done.returncode == 0, done.stderr
    assert read_bvh(out / "walk.bvh").motion.n_frames == 30


def test_batch_options_need_out_dir(inputs: Path, tmp_path: Path) -> None:
    """Several inputs with --out, or --jobs without --out-dir: exit 2 and a reason."""
    two = run_cli("convert", inputs / "small.bvh", inputs / "small.bvh", "--out",
                  tmp_path / "x.glb")
    assert two.returncode == 2 and "need --out-dir" in two.stderr
    jobs = run_cli("convert", inputs / "small.bvh", "--out", tmp_path / "x.glb", "--jobs", "2")
    assert jobs.returncode == 2 and "--jobs goes with --out-dir" in jobs.stderr


def test_edit_many_files(inputs: Path, tmp_path: Path) -> None:
    """edit --out-dir: each AMC edited as a single run would (same report), written as AMC;
    the JSON line adds "ok" and the notes."""
    second = inputs / "07_06.amc"
    shutil.copy(inputs / "07_05.amc", second)
    out = tmp_path / "out"
    out.mkdir()
    done = run_cli("edit", inputs / "07_05.amc", second, "--out-dir", out, "--detect-plants",
                   "lfoot,rfoot", "--json", "--jobs", "2")
    assert done.returncode == 0, done.stderr
    records, summary = lines(done)
    assert summary["done"] == 2
    single = run_cli("edit", inputs / "07.asf", "--motion", inputs / "07_05.amc", "--out",
                     tmp_path / "one.amc", "--detect-plants", "lfoot,rfoot", "--json")
    expected = json.loads(single.stdout)
    for record in records:
        assert record["ok"] is True and isinstance(record["notes"], list)
        assert record["plants"] == expected["plants"]
        assert Path(record["out"]).suffix == ".amc" and Path(record["out"]).is_file()
    assert (out / "07_05.amc").read_text() == (tmp_path / "one.amc").read_text()
