"""Tests for `ikviewer render` run as a subprocess: a real PNG of the asked size, errors exit 2."""

from __future__ import annotations

import struct
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest
from conftest import mocap_file

from ikviewer.viewer.offscreen import encode_png

REPO_ROOT = Path(__file__).resolve().parents[1]


def _egl_available() -> str | None:
    """None when a headless EGL context can be made, else the reason."""
    try:
        import moderngl

        moderngl.create_standalone_context(require=330, backend="egl").release()
    except Exception as error:  # noqa: BLE001 - any failure means "no headless GL here"
        return str(error)
    return None


_NO_EGL = _egl_available()
needs_egl = pytest.mark.skipif(_NO_EGL is not None, reason=f"no headless EGL context: {_NO_EGL}")


def run_render(*args: str | Path) -> subprocess.CompletedProcess[str]:
    """Run ``python -m ikviewer render ...`` in the repository root."""
    return subprocess.run(
        [sys.executable, "-m", "ikviewer", "render", *map(str, args)],
        cwd=REPO_ROOT, capture_output=True, text=True, timeout=120,
    )


def decode_png(data: bytes) -> np.ndarray:
    """A small independent PNG decoder for 8-bit RGB (all five row filters): (h, w, 3)."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, header = 8, b"", None
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        kind = data[pos + 4:pos + 8]
        payload = data[pos + 8:pos + 8 + length]
        (crc,) = struct.unpack(">I", data[pos + 8 + length:pos + 12 + length])
        assert crc == zlib.crc32(kind + payload), kind
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", payload)
        elif kind == b"IDAT":
            idat += payload
        pos += 12 + length
    assert header is not None
    width, height, depth, colour_type, _, _, interlace = header
    assert (depth, colour_type, interlace) == (8, 2, 0)
    raw = zlib.decompress(idat)
    stride = width * 3
    out = np.zeros((height, stride), dtype=np.int32)
    previous = np.zeros(stride, dtype=np.int32)
    for y in range(height):
        kind = raw[y * (stride + 1)]
        row = np.frombuffer(raw, np.uint8, stride, y * (stride + 1) + 1).astype(np.int32)
        line = np.zeros(stride, dtype=np.int32)
        for x in range(stride):
            a = line[x - 3] if x >= 3 else 0
            b = previous[x]
            c = previous[x - 3] if x >= 3 else 0
            if kind == 0:
                predictor = 0
            elif kind == 1:
                predictor = a
            elif kind == 2:
                predictor = b
            elif kind == 3:
                predictor = (a + b) // 2
            else:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                predictor = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
            line[x] = (row[x] + predictor) & 0xFF
        out[y] = line
        previous = line
    return out.reshape(height, width, 3).astype(np.uint8)


def _count(image: np.ndarray, colour: str) -> int:
    """Pixels clearly of one hue (outside the bottom-left corner where the axes gizmo sits)."""
    r, g, b = (image[..., k].astype(int) for k in range(3))
    mask = {
        "green": (g > r + 60) & (g > b + 60),
        "yellow": (r > 150) & (g > 0.75 * r) & (b < 0.35 * r),
    }[colour]
    corner = int(image.shape[0] * 0.4)
    mask[-corner:, :corner] = False
    return int(mask.sum())


def test_encode_png_round_trip() -> None:
    """The writer's PNG decodes (independently) back to the same pixels."""
    rng = np.random.default_rng(5)
    image = rng.integers(0, 256, size=(7, 11, 3), dtype=np.uint8)
    np.testing.assert_array_equal(decode_png(encode_png(image)), image)


@needs_egl
def test_render_writes_png_of_requested_size(tmp_path: Path) -> None:
    """`render --size 200x120` writes a 200x120 PNG with a yellow (moving) ball, atomically."""
    out = tmp_path / "shot.png"
    result = run_render("--out", out, "--size", "200x120", "--target", "-13", "26", "1.2")
    assert result.returncode == 0, result.stderr
    image = decode_png(out.read_bytes())
    assert image.shape == (120, 200, 3)
    assert image.std() > 5  # not a blank frame
    assert _count(image, "yellow") > 10
    assert _count(image, "green") == 0
    assert [p.name for p in tmp_path.iterdir()] == ["shot.png"]  # no temporary file left


@needs_egl
def test_solve_turns_ball_converged_green(tmp_path: Path) -> None:
    """With --solve the chain reaches the target and the ball is drawn green, not yellow."""
    out = tmp_path / "solved.png"
    result = run_render("--out", out, "--size", "320x180", "--solve")
    assert result.returncode == 0, result.stderr
    assert "converged" in result.stdout
    image = decode_png(out.read_bytes())
    assert _count(image, "green") > 20
    assert _count(image, "yellow") < 5


@needs_egl
def test_render_real_files(tmp_path: Path) -> None:
    """A CMU ASF/AMC frame and a BVH render to PNGs with their chains named."""
    out = tmp_path / "cmu.png"
    result = run_render(mocap_file("02.asf"), "--motion", mocap_file("02_01.amc"),
                        "--frame", "100", "--out", out, "--size", "160x90")
    assert result.returncode == 0, result.stderr
    assert "rclavicle -> rhand" in result.stdout
    assert decode_png(out.read_bytes()).shape == (90, 160, 3)
    out = tmp_path / "bvh.png"
    result = run_render(mocap_file("131_01.bvh"), "--out", out, "--size", "160x90")
    assert result.returncode == 0, result.stderr
    assert "RightCollar -> rhand" in result.stdout


def test_errors_exit_2(tmp_path: Path) -> None:
    """Missing input, missing output folder, an unknown bone: exit 2 with a message, no file."""
    result = run_render(tmp_path / "missing.asf", "--out", tmp_path / "a.png")
    assert result.returncode == 2
    assert "missing.asf" in result.stderr
    result = run_render("--out", tmp_path / "no" / "such" / "dir.png")
    assert result.returncode == 2 and result.stderr.startswith("ikviewer: error:")
    result = run_render("--end", "nosuchbone", "--out", tmp_path / "b.png")
    assert result.returncode == 2 and "nosuchbone" in result.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("bad", ["nan", "inf", "1e300", "-2e12"])
def test_bad_target_exits_2_with_one_line(tmp_path: Path, bad: str) -> None:
    """--target with a non-finite or absurdly large number: exit 2, one error line, no file."""
    result = run_render("--target", "0", bad, "0", "--out", tmp_path / "t.png")
    assert result.returncode == 2
    assert result.stderr.startswith("ikviewer: error: --target")
    assert len(result.stderr.strip().splitlines()) == 1
    assert "Traceback" not in result.stderr
    assert list(tmp_path.iterdir()) == []


def test_refuses_to_overwrite_input(tmp_path: Path) -> None:
    """--out naming the input skeleton file is refused and the file is untouched."""
    source = REPO_ROOT / "assets" / "default.asf"
    copy = tmp_path / "skel.asf"
    copy.write_bytes(source.read_bytes())
    result = run_render(copy, "--out", copy)
    assert result.returncode == 2
    assert copy.read_bytes() == source.read_bytes()
