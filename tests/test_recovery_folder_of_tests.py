"""The test run keeps its recovery files out of the user's cache folder (tests/conftest.py)."""

from __future__ import annotations

import os
from pathlib import Path

from ikviewer.edit import recovery


def test_the_suite_writes_recovery_files_outside_the_users_cache():
    users = (Path(os.path.expanduser("~")) / ".cache").resolve()
    folder = recovery.cache_folder().resolve()
    assert users not in folder.parents
    assert Path(os.environ["XDG_CACHE_HOME"]).resolve() in folder.parents
