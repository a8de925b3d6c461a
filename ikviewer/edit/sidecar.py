"""The edit saved with a clip: ``NAME.ikedit.json`` beside ``NAME.amc|bvh``.

Saving an edited clip writes the clip and, beside it, the edit that made it (keys and
plants): the same JSON as ``ikviewer edit --edits`` reads, plus a ``"source"`` object naming
the files the edit was made on (paths relative to the sidecar's folder when they share a
drive), so the saved clip can be edited again::

    {"keys": [...], "plants": [...],
     "source": {"file": "07-walk.asf", "motion": "07_05-walk.amc"}}

Reopening ``NAME.amc`` finds ``NAME.ikedit.json`` (`find_saved_edit`); the viewer offers to
open the source files with the edit (keys and plants act on the original motion, as when the
edit was made) and to save back to ``NAME.amc``. Both files are written atomically, the clip
first; an empty edit writes no sidecar and removes a stale one.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from ikviewer.edit.data import Edit, edit_from_json, edit_to_json
from ikviewer.errors import UsageError
from ikviewer.fileio import atomic_write_text, check_destination, read_json_file

if TYPE_CHECKING:
    from ikviewer.formats.clips import Clip

SUFFIX = ".ikedit.json"


@dataclass(frozen=True)
class SavedEdit:
    """An edit read from a sidecar.

    Attributes:
        path: the sidecar file.
        edit: its keys and plants.
        source: the files the edit was made on (skeleton, then motion when there is one),
            resolved; () when the sidecar does not say (e.g. a hand-written EDITS.json).
    """

    path: Path
    edit: Edit
    source: tuple[Path, ...] = ()

    def source_exists(self) -> bool:
        """True when the sidecar names its source files and all of them exist."""
        return bool(self.source) and all(p.is_file() for p in self.source)

    def summary(self) -> str:
        """E.g. "2 keys, 4 plants"."""
        keys, plants = len(self.edit.keys), len(self.edit.plants)
        return (f"{keys} key{'s' * (keys != 1)}, {plants} plant{'s' * (plants != 1)}")


def sidecar_path(clip_path: str | Path) -> Path:
    """Where the edit of the clip saved at `clip_path` goes: ``walk_edited.amc`` ->
    ``walk_edited.ikedit.json`` in the same folder."""
    clip_path = Path(clip_path)
    return clip_path.with_name(clip_path.stem + SUFFIX)


def _relative(path: Path, folder: Path) -> str:
    try:
        return os.path.relpath(path, folder)
    except ValueError:  # another drive (Windows): keep it absolute
        return str(path)


def edit_json_with_source(edit: Edit, source: tuple[Path, ...], folder: Path) -> dict:
    """`edit_to_json(edit)` with a ``"source"`` object, its paths relative to `folder`."""
    data = edit_to_json(edit)
    if source:
        resolved = [Path(p).resolve() for p in source]
        data["source"] = {"file": _relative(resolved[0], folder.resolve())}
        if len(resolved) > 1:
            data["source"]["motion"] = _relative(resolved[1], folder.resolve())
    return data


def write_saved_edit(clip_path: str | Path, edit: Edit, source: tuple[Path, ...] = (),
                     protect: tuple[str | Path, ...] = ()) -> Path | None:
    """Write (or, for an empty edit, remove) the sidecar of the clip at `clip_path`.

    Args:
        clip_path: the saved clip.
        edit: the edit the clip was derived with.
        source: the files the edit was made on (skeleton, motion).
        protect: paths never to overwrite (the opened files).

    Returns:
        The sidecar written, or None (empty edit: no sidecar, a stale one removed).

    Raises:
        UsageError: the sidecar's path is a protected file or a folder.
        OSError: the folder cannot be written.
    """
    path = sidecar_path(clip_path)
    guarded = tuple(protect) + tuple(source)
    check_destination(path, guarded)
    if edit.is_empty:
        path.unlink(missing_ok=True)
        return None
    data = edit_json_with_source(edit, source, path.parent)
    atomic_write_text(path, json.dumps(data, indent=1) + "\n", protect=guarded)
    return path


def read_saved_edit(path: str | Path) -> SavedEdit:
    """Read a sidecar (or any EDITS.json: then `source` is ()).

    Raises:
        UsageError: unreadable file, invalid JSON, a bad edit or a bad ``source``; the
            message starts with the path.
    """
    path = Path(path)
    data = read_json_file(path, "edits file")
    try:
        edit = edit_from_json(data)
        source = _source_of(data, path.parent)
    except UsageError as exc:
        raise UsageError(f"{path}: {exc}") from None
    return SavedEdit(path, edit, source)


def _source_of(data: object, folder: Path) -> tuple[Path, ...]:
    if not isinstance(data, dict) or "source" not in data:
        return ()
    source = data["source"]
    if not isinstance(source, dict) or not isinstance(source.get("file"), str):
        raise UsageError('source: expected {"file": PATH, "motion": PATH (optional)}')
    unknown = [k for k in source if k not in ("file", "motion")]
    if unknown:
        raise UsageError(f"source: unknown field {unknown[0]!r} (expected file, motion)")
    names = [source["file"]] + ([source["motion"]] if "motion" in source else [])
    if not all(isinstance(n, str) and n for n in names):
        raise UsageError("source.motion: expected a path")
    return tuple((folder / n).resolve() for n in names)


def find_saved_edit(clip_path: str | Path) -> Path | None:
    """The sidecar beside the clip file at `clip_path` (for an ASF clip: its AMC), or None."""
    path = sidecar_path(clip_path)
    return path if path.is_file() else None


def save_clip_with_edit(clip: Clip, edit: Edit, path: str | Path,
                        protect: tuple[str | Path, ...] = ()) -> tuple[Path, Path | None]:
    """Write the whole clip (`Clip.save`), then its edit beside it (`write_saved_edit`).

    Returns:
        (the clip written, the sidecar written or None for an empty edit).

    Raises:
        UsageError: as `Clip.save`; or the sidecar cannot be written (the clip is then
            already saved, and the message says so).
    """
    written = clip.save(path, protect=protect)
    source = clip.source.inputs if clip.source is not None else ()
    try:
        sidecar = write_saved_edit(written, edit, source, protect)
    except (UsageError, OSError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise UsageError(f"saved {written}, but not its edit {sidecar_path(written)}: "
                         f"{reason}") from None
    return written, sidecar


__all__ = [
    "SUFFIX", "SavedEdit", "edit_json_with_source", "find_saved_edit", "read_saved_edit",
    "save_clip_with_edit", "sidecar_path", "write_saved_edit",
]
