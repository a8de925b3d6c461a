"""The project's error types: one root, `IKViewerError`, with specific subclasses."""

from __future__ import annotations

from pathlib import Path


class IKViewerError(Exception):
    """Root of every error ikviewer raises on purpose (bad input, bad choices)."""


class SkeletonFormatError(IKViewerError):
    """A skeleton or motion file (ASF, AMC, BVH) could not be read.

    Attributes:
        path: the file that was being read (or "<string>").
        line: 1-based line number where the problem was found (0 when no line applies, e.g.
            a file that cannot be read; the text is then ``path: message``).
        message: a plain description of the problem, without path or line.
    """

    def __init__(self, path: str | Path, line: int, message: str) -> None:
        self.path = str(path)
        self.line = int(line)
        self.message = message
        where = f"{self.path}:{self.line}" if self.line > 0 else self.path
        super().__init__(f"{where}: {message}")


class ChainError(IKViewerError):
    """An impossible IK chain: unknown bone name, start == end, or no degree of freedom."""


class PoseError(IKViewerError):
    """A pose or frame that does not fit the skeleton (wrong size, missing frame, NaN)."""


class UsageError(IKViewerError):
    """A command-line or API argument that makes no sense (bad value, conflicting options)."""


class ResourceError(IKViewerError):
    """A bundled file (shader, asset) could not be found or loaded."""


class TruncatedFileError(SkeletonFormatError):
    """A file that ends in the middle of its content (cut off while copying or downloading).

    Attributes:
        partial: what the complete part of the file holds, when that is usable on its own
            (AMC: a `Motion` of the complete frames), else None.
    """

    def __init__(
        self, path: str | Path, line: int, message: str, partial: object | None = None
    ) -> None:
        super().__init__(path, line, message)
        self.partial = partial


class GoalError(UsageError):
    """An impossible IK goal: unknown bone, a target on a bone that cannot move,
    contradictory goals on one bone, a matrix that is not a rotation, NaN or huge numbers."""


class SolverParamsError(UsageError, ValueError):
    """A solver parameter with a value that makes no sense (an unknown method name, say)."""
