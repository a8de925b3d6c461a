"""Safe file I/O: atomic writes (temporary file, fsync, rename), checked stdout lines, and strict
JSON input files (no NaN or Infinity, messages with the file and line)."""

from __future__ import annotations

import json
import os
import secrets
import stat
import sys
from collections.abc import Callable, Iterable
from pathlib import Path

from ikviewer.errors import UsageError


def check_destination(path: str | Path, protect: Iterable[str | Path] = ()) -> Path:
    """The resolved path a write to `path` would replace, once it is known to be allowed.

    Args:
        path: destination (a symlink is followed: its target is what gets replaced).
        protect: paths that must never be overwritten (e.g. the opened input files).

    Raises:
        UsageError: when `path` is one of `protect` (after resolving links and ``..``), is a
            folder, or its folder does not exist.
    """
    resolved = Path(path).resolve()
    for other in protect:
        if Path(other).resolve() == resolved:
            raise UsageError(f"refusing to overwrite the input file {other}")
    if not resolved.parent.is_dir():
        raise UsageError(f"folder does not exist: {resolved.parent}")
    if resolved.is_dir():
        raise UsageError(f"{path} is a folder; give a file name to write")
    return resolved


def atomic_write_bytes(path: str | Path, data: bytes, protect: Iterable[str | Path] = ()) -> None:
    """Write `data` to `path` atomically: a crash leaves the old file or the new, never half.

    Args:
        path: destination; its folder must exist.
        data: the whole content.
        protect: paths that must never be overwritten (e.g. the opened input files).

    Raises:
        UsageError: see `check_destination`.
        OSError: the folder is not writable or the disk is full (nothing is left behind).
    """
    resolved = check_destination(path, protect)
    fd, temporary = _create_beside(resolved)
    try:
        if resolved.exists():  # a replaced file keeps its permissions
            os.chmod(temporary, stat.S_IMODE(resolved.stat().st_mode))
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, resolved)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def _create_beside(destination: Path) -> tuple[int, Path]:
    """A new, empty hidden file in the destination's folder, open for writing.

    Created with mode 0o666 less the umask, as any new file (``tempfile.mkstemp`` would make
    it 0o600, and the rename would hand that to the output).
    """
    while True:
        candidate = destination.with_name(f".{destination.name}.{secrets.token_hex(4)}.tmp")
        try:
            return os.open(candidate, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), candidate
        except FileExistsError:
            continue


def atomic_write_text(path: str | Path, text: str, protect: Iterable[str | Path] = ()) -> None:
    """Write `text` (UTF-8, LF line ends) atomically; see `atomic_write_bytes`."""
    atomic_write_bytes(path, text.encode("utf-8"), protect)


def print_line(text: str) -> None:
    """Write `text` and a newline to stdout and flush, so a failed write is reported here.

    Raises:
        BrokenPipeError: the reader closed the pipe (the CLI then stops quietly).
        UsageError: the output cannot be written, e.g. a full disk; stdout is then pointed
            at the null device so the unwritten rest does not fail again at exit.
    """
    try:
        sys.stdout.write(text + "\n")
        sys.stdout.flush()
    except BrokenPipeError:
        raise
    except OSError as error:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        raise UsageError(f"cannot write the output: {error.strerror or error}") from None


def read_json_file(path: str | Path, what: str,
                   error: type[UsageError] = UsageError,
                   parse_constant: Callable[[str], object] | None = None) -> object:
    """The content of a JSON input file, strictly: NaN, Infinity and -Infinity are refused.

    Args:
        path: the file.
        what: what the file is, for the message ("goals file", "targets file").
        error: the error raised for a non-finite constant (a subclass of `UsageError`).
        parse_constant: instead of refusing them here, what to put in their place (called
            with "NaN", "Infinity" or "-Infinity"), for a reader that refuses them itself
            with the field they stand in.

    Raises:
        UsageError: unreadable file (``cannot read <what> <path>: reason``), invalid JSON
            (``path:line: not valid JSON: ...``), nesting too deep.
    """
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise UsageError(f"cannot read {what} {path}: {reason}") from None

    def reject_constant(name: str) -> None:
        raise error(f"{path}: {name} is not a finite number")

    try:
        return json.loads(text, parse_constant=parse_constant or reject_constant)
    except json.JSONDecodeError as exc:
        raise UsageError(f"{path}:{exc.lineno}: not valid JSON: {exc.msg}") from None
    except RecursionError:
        raise UsageError(f"{path}: JSON nested too deeply") from None
