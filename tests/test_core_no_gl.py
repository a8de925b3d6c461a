"""Tests that the core imports with the GL/window/UI libraries blocked, and the viewer doesn't."""

from __future__ import annotations

import ast
import json
import os
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "ikviewer"
BLOCKED = ("moderngl", "glfw", "imgui_bundle", "imgui", "OpenGL")

# The numpy-only layers (STYLE.md) and the command-line entry points, which import the
# viewer lazily so that `ikviewer fk` / `ikviewer solve` run on a machine without GL.
CORE_PACKAGES = ("model", "formats", "kinematics", "ik", "edit", "commands")
CORE_MODULES = ("ikviewer", "ikviewer.errors", "ikviewer.fileio", "ikviewer.resources",
                "ikviewer.cli")  # fmt: skip

_CHILD = """
import importlib, importlib.abc, json, sys, traceback

BLOCKED = {blocked!r}


class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ImportError(f"{{name}} is blocked in this test")
        return None


sys.meta_path.insert(0, Block())
try:
    import moderngl  # noqa: F401  (the block itself must work)
    sanity = "moderngl imported despite the block"
except ImportError:
    sanity = "ok"
results = {{}}
for name in {modules!r}:
    try:
        importlib.import_module(name)
        results[name] = "ok"
    except ImportError as error:
        results[name] = "ImportError: " + str(error)
    except Exception:
        results[name] = traceback.format_exc(limit=3)
leaked = sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED)
print(json.dumps({{"sanity": sanity, "results": results, "leaked": leaked}}))
"""


def _modules_under(folder: Path, prefix: str) -> list[str]:
    """Dotted names of every module and package below `folder` (found without importing)."""
    names = []
    for info in pkgutil.iter_modules([str(folder)]):
        dotted = f"{prefix}.{info.name}"
        names.append(dotted)
        if info.ispkg:
            names.extend(_modules_under(folder / info.name, dotted))
    return names


def _import_blocked(modules: list[str]) -> dict:
    """Import `modules` in a fresh interpreter whose finder refuses the GL/UI libraries."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    done = subprocess.run(
        [sys.executable, "-c", _CHILD.format(blocked=BLOCKED, modules=modules)],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["sanity"] == "ok", report["sanity"]
    return report


def _imports_blocked_library_at_top(path: Path) -> bool:
    """True when the module's top level (not a function body) imports a blocked library."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in tree.body:
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module]
        if any(n.split(".")[0] in BLOCKED for n in names):
            return True
    return False


def core_modules() -> list[str]:
    """Every core module, discovered from the source tree so new modules are covered."""
    found = list(CORE_MODULES)
    for package in CORE_PACKAGES:
        if (PACKAGE / package).is_dir():
            found.append(f"ikviewer.{package}")
            found.extend(_modules_under(PACKAGE / package, f"ikviewer.{package}"))
    return found


def test_discovery_finds_the_core_layers() -> None:
    """Discovery sees the model, formats, kinematics and FK modules (guards the walk itself)."""
    found = core_modules()
    for name in ("ikviewer.model.skeleton", "ikviewer.kinematics.fk", "ikviewer.formats.asf"):
        assert name in found


def test_core_imports_without_gl_window_or_ui_libraries() -> None:
    """model, formats, kinematics, ik, cli and commands import with GL/glfw/imgui blocked."""
    report = _import_blocked(core_modules())
    failed = {name: why for name, why in report["results"].items() if why != "ok"}
    assert not failed, json.dumps(failed, indent=2)
    assert report["leaked"] == []


def test_viewer_modules_that_use_gl_fail_under_the_same_block() -> None:
    """The block is real: viewer modules importing moderngl/glfw/imgui at top level fail."""
    viewer = PACKAGE / "viewer"
    gl_modules = [
        f"ikviewer.viewer.{p.stem}"
        for p in sorted(viewer.glob("*.py"))
        if _imports_blocked_library_at_top(p)
    ]
    if not gl_modules:
        pytest.skip("no ikviewer.viewer module imports a GL/window/UI library yet")
    report = _import_blocked(gl_modules)
    for name in gl_modules:
        assert report["results"][name].startswith("ImportError"), (name, report["results"][name])
        assert "blocked" in report["results"][name]
