"""Shared text handling for the line-based readers: safe decoding, line splitting, tokens."""

from __future__ import annotations

import re
from pathlib import Path

from ikviewer.errors import SkeletonFormatError

# Control characters that never occur in a text skeleton file (tab, LF, CR, FF, VT are fine).
_BINARY = re.compile(r"[\x00-\x08\x0e-\x1f\x7f]")
# "(", ")" and "," count as white space in ASF/AMC.
_SEPARATORS = str.maketrans({"(": " ", ")": " ", ",": " "})


def read_bytes(path: str | Path) -> bytes:
    """The whole file, never raising OSError.

    Raises:
        SkeletonFormatError: the file cannot be read (line 0: ``path: cannot read file (...)``).
    """
    try:
        return Path(path).read_bytes()
    except OSError as error:
        reason = error.strerror or type(error).__name__
        raise SkeletonFormatError(path, 0, f"cannot read file ({reason})") from None


def decode(data: bytes, path: str | Path) -> str:
    """`data` as UTF-8 text, never raising UnicodeDecodeError.

    Raises:
        SkeletonFormatError: an invalid UTF-8 byte, reported at its line.
    """
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        line = data.count(b"\n", 0, error.start) + 1
        byte = data[error.start]
        raise SkeletonFormatError(
            path, line, f"not a text file: invalid UTF-8 byte 0x{byte:02x}"
        ) from None


def read_text(path: str | Path) -> str:
    """Read a whole file as UTF-8 text without ever raising OSError or UnicodeDecodeError.

    Raises:
        SkeletonFormatError: the file cannot be read, is not UTF-8, or holds binary data.
    """
    text = decode(read_bytes(path), path)
    check_text(text, path)
    return text


def check_text(text: str, path: str | Path) -> None:
    """Reject text holding binary control characters (e.g. NUL), reporting their line."""
    found = _BINARY.search(text)
    if found is not None:
        line = text.count("\n", 0, found.start()) + 1
        raise SkeletonFormatError(
            path, line, f"not a text file: control character 0x{ord(found.group()):02x}"
        )


def split_lines(text: str) -> list[str]:
    """Lines of `text` split on LF only (CR dropped), so numbers match what editors show."""
    if text.startswith("\ufeff"):
        text = text[1:]
    return text.replace("\r\n", "\n").replace("\r", "\n").split("\n")


def strip_comment(line: str) -> str:
    """`line` without its ``#`` comment."""
    cut = line.find("#")
    return line if cut < 0 else line[:cut]


def tokens(line: str) -> list[str]:
    """White-space separated tokens of a line, comments removed, ``( ) ,`` as white space."""
    line = strip_comment(line)
    if "(" in line or ")" in line or "," in line:  # rare in AMC frames: skip the translate
        line = line.translate(_SEPARATORS)
    return line.split()


def is_number(token: str) -> bool:
    """True when `float` reads `token` (inf and nan included)."""
    try:
        float(token)
    except ValueError:
        return False
    return True


def parse_int(token: str, max_digits: int = 15) -> int | None:
    """The integer `token` spells (optional sign, ASCII digits, at most `max_digits`), or None."""
    body = token[1:] if token[:1] in "+-" else token
    if body.isascii() and body.isdigit() and len(body) <= max_digits:
        return int(token)
    return None
