"""Keys solved off the render thread: a whole-pose key (Mirror pose, Paste pose, Reset pose,
a typed joint value) re-solves its window of frames, which can take longer than a frame.

In the window (`ViewerSession.background_keys`, set by the viewer's loop) such a key is
solved by `EditSession.prepare` on a worker thread while the window keeps drawing the clip as
it was, with a status line ("mirror pose: solving the key's frames, 0.4 s"); `poll`, once
per frame, swaps the result in (`EditSession.commit`): one undo step, noted for the recovery
file, exactly as a key solved at once. While a key is being solved the clip edit takes no
other change (undo, redo and other keys say "wait"), and saving waits for it (`finish`).
Without a window (scripts, tests, benchmarks) the key is solved at once.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from ikviewer.errors import IKViewerError
from ikviewer.viewer.actions.clip import _clip_do, _reload_row
from ikviewer.viewer.actions.history import _track_edit
from ikviewer.viewer.history import Snapshot
from ikviewer.viewer.state import AppState


@dataclass
class Keying:
    """A key being solved on the worker thread."""

    label: str
    before: Snapshot
    then: Callable[[AppState], None] | None
    refused: Callable[[AppState], None] | None
    clip_edit: object  # the EditSession it was started on
    started_s: float = field(default_factory=time.perf_counter)
    thread: threading.Thread | None = None
    prepared: object | None = None  # EditSession.prepare's answer, once done
    error: str | None = None


def key_in_background(state: AppState, command: object, label: str, before: Snapshot,
                      then: Callable[[AppState], None] | None = None,
                      refused: Callable[[AppState], None] | None = None) -> bool:
    """Apply a key command as one undo step (undo puts back `before`), then run `then`. In
    the window it is solved on a worker thread (True: started; `poll` finishes it, or runs
    `refused` when the solve refuses it); otherwise at once (True: done). False (said) when
    refused at once."""
    session = state.session
    clip_edit = session.clip_edit
    if clip_edit is None:
        return False
    if busy(state, label):
        return False
    if not session.background_keys:
        done = _clip_do(state, command, label, before=before)
        if done and then is not None:
            then(state)
        return done
    session.document.store()
    session.undo.seal()
    job = Keying(label, before, then, refused, clip_edit)

    def work() -> None:
        try:
            job.prepared = clip_edit.prepare(command)  # type: ignore[attr-defined]
        except IKViewerError as error:
            job.error = str(error)
        except Exception as error:  # noqa: BLE001 (shown, never lost in a thread)
            job.error = f"{type(error).__name__}: {error}"

    job.thread = threading.Thread(target=work, name="ikviewer-key", daemon=True)
    session.keying = job
    state.ui.info_message = f"{label}: solving the key's frames"
    job.thread.start()
    return True


def busy(state: AppState, what: str) -> bool:
    """True (and said) when a key is still being solved: the clip edit takes no change."""
    job = state.session.keying
    if job is None:
        return False
    state.ui.info_message = f"{what}: wait, {job.label} is still being solved"
    return True


def poll(state: AppState, wait_s: float | None = 0.0) -> bool:
    """Once per frame: swap a finished key in (True then); a running one updates the status
    line. `wait_s` None waits for it to finish."""
    job = state.session.keying
    if job is None or job.thread is None:
        return False
    job.thread.join(wait_s)
    if job.thread.is_alive():
        elapsed = time.perf_counter() - job.started_s
        state.ui.info_message = f"{job.label}: solving the key's frames, {elapsed:.1f} s"
        return False
    session = state.session
    session.keying = None
    if job.clip_edit is not session.clip_edit:  # another file was opened meanwhile
        return False
    if job.error is not None:
        state.ui.error_message = f"not keyed: {job.error}"
        state.ui.info_message = ""
        if job.refused is not None:
            job.refused(state)
        return False
    session.document.store()
    session.undo.seal()
    session.undo.begin(job.label, job.before, clip_op=True)
    try:
        session.clip_edit.commit(job.prepared)  # type: ignore[union-attr]
    except ValueError as error:  # (cannot happen while `busy` guards the clip edit)
        session.undo.take_open()
        state.ui.error_message = f"not keyed: {error}"
        return False
    _reload_row(state)
    _track_edit(state)
    session.undo.seal()
    state.ui.error_message = ""
    state.ui.info_message = job.label
    if job.then is not None:
        job.then(state)
    return True


def finish(state: AppState) -> bool:
    """Wait for a key being solved and swap it in (before a save or a quit)."""
    return poll(state, wait_s=None)
