"""Recovery file: unsaved edits written at most every few seconds, offered again on reopening.

Where: beside the output, ``.<out name>.ikviewer-recovery.json``, when the output is known,
else in the user's cache folder (``$XDG_CACHE_HOME`` or ``~/.cache``, then
``ikviewer/recovery/<hash of the input paths>.json``). The file holds the input paths, a
SHA-256 of each input's bytes and the edit (`edit_to_json`), so a recovery is offered only
for the very files it was made from. It is written atomically (a crash during the write
leaves the previous one) and removed when the edit is saved.

Usage (the session does this)::

    recovery = Recovery(inputs=(asf, amc), out=out_path)
    recovery.note(edit)          # after each change: writes now or when `interval_s` passed
    recovery.tick()              # once per viewer frame: writes a pending change when due
    edit = recovery.load()       # on opening the same files: the edit to offer, or None
    recovery.discard()           # after saving
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from ikviewer.edit.data import Edit, edit_from_json, edit_to_json
from ikviewer.errors import IKViewerError
from ikviewer.fileio import atomic_write_text

VERSION = 1
DEFAULT_INTERVAL_S = 2.0


def cache_folder() -> Path:
    """The user's cache folder for ikviewer recovery files (not created here)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "ikviewer" / "recovery"


def _digest(path: Path) -> str:
    hasher = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            hasher.update(block)
    return hasher.hexdigest()


class Recovery:
    """The recovery file of one set of opened files.

    Args:
        inputs: the opened files (skeleton, motion).
        out: the output path when known (the recovery goes beside it).
        interval_s: the shortest time between two writes.
        cache_dir: the folder used without `out` (default `cache_folder()`).
        now: time source in seconds (tests pass a fake).
    """

    def __init__(self, inputs: Sequence[str | Path], out: str | Path | None = None,
                 interval_s: float = DEFAULT_INTERVAL_S, cache_dir: str | Path | None = None,
                 now: Callable[[], float] = time.monotonic) -> None:
        self.inputs = tuple(Path(p).resolve() for p in inputs)
        self.interval_s = interval_s
        self._now = now
        self._last_write: float | None = None
        self._pending: Edit | None = None
        self._digests: list[str] | None = None
        key = hashlib.sha256("\n".join(map(str, self.inputs)).encode()).hexdigest()[:16]
        self.cache_path = Path(cache_dir or cache_folder()) / f"{key}.json"
        self.beside_path = (None if out is None else
                            Path(out).resolve().with_name(f".{Path(out).name}.ikviewer-recovery.json"))

    @property
    def path(self) -> Path:
        """Where the next write goes."""
        return self.beside_path if self.beside_path is not None else self.cache_path

    @property
    def pending(self) -> bool:
        """True when a change is waiting for its write."""
        return self._pending is not None

    def digests(self) -> list[str]:
        """SHA-256 of each input (computed once)."""
        if self._digests is None:
            self._digests = [_digest(p) for p in self.inputs]
        return self._digests

    def note(self, edit: Edit) -> bool:
        """Record a change; write it now if `interval_s` has passed since the last write.

        Returns:
            True when the file was written.
        """
        self._pending = edit
        return self.tick()

    def tick(self) -> bool:
        """Write the pending change when it is due; returns True when written."""
        if self._pending is None:
            return False
        now = self._now()
        if self._last_write is not None and now - self._last_write < self.interval_s:
            return False
        self.write(self._pending)
        self._last_write = now
        self._pending = None
        return True

    def write(self, edit: Edit) -> None:
        """Write `edit` now (atomically; the folder is created when missing)."""
        record = {"version": VERSION, "inputs": [str(p) for p in self.inputs],
                  "sha256": self.digests(), "saved_at": time.time(), "edit": edit_to_json(edit)}
        self.path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(self.path, json.dumps(record) + "\n", protect=self.inputs)

    def load(self) -> Edit | None:
        """The edit of a recovery file made from these same inputs (beside the output
        first, then the cache), or None. A file for other or changed inputs is ignored."""
        for candidate in (self.beside_path, self.cache_path):
            if candidate is None or not candidate.is_file():
                continue
            try:
                record = json.loads(candidate.read_text(encoding="utf-8"))
                if (record.get("version") != VERSION
                        or record.get("inputs") != [str(p) for p in self.inputs]
                        or record.get("sha256") != self.digests()):
                    continue
                return edit_from_json(record["edit"])
            except (OSError, ValueError, KeyError, TypeError, IKViewerError):
                continue  # a damaged or foreign file is not offered
        return None

    def discard(self) -> None:
        """Remove the recovery files (after a save) and forget a pending change."""
        self._pending = None
        for candidate in (self.beside_path, self.cache_path):
            if candidate is not None:
                candidate.unlink(missing_ok=True)
