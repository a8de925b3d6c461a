"""Keys and plants (the clip edit of `ikviewer.edit.session`): keys, plants, recovery."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from ikviewer.edit.data import Edit, Plant
from ikviewer.errors import IKViewerError
from ikviewer.formats.clips import Clip
from ikviewer.viewer.actions.goals import _chain_goals
from ikviewer.viewer.actions.history import _track_edit, snapshot
from ikviewer.viewer.actions.playback import has_timeline
from ikviewer.viewer.actions.pose import ball_to_effector
from ikviewer.viewer.actions.solve import (
    _refresh_fk,
    _settle_if_reached,
    clip_derive_params,
    rest_on_pose,
)
from ikviewer.viewer.goals import ViewerGoalKind
from ikviewer.viewer.history import Snapshot
from ikviewer.viewer.lengths import format_length
from ikviewer.viewer.state import AppState


def tick_recovery(state: AppState) -> None:
    """Once per frame: let the clip edit write a pending change to its recovery file when it
    is due (at most every few seconds), so a crash loses at most that much."""
    if state.session.clip_edit is not None:
        state.session.clip_edit.tick()


def open_clip_edit(state: AppState, edit: object | None = None) -> bool:
    """Start the clip edit (keys, plants, recovery) of a motion with several frames; with
    `edit` (an `Edit`, e.g. from --edits) derived at once. False, error shown, if it does not
    fit the clip."""
    from ikviewer.edit.data import Edit
    from ikviewer.edit.session import EditSession
    from ikviewer.viewer.actions.saved_edit import offer_saved_edit

    session = state.session
    document = session.document
    session.clip_edit = None
    state.ui.saved_edit_offer = None
    if not has_timeline(state):
        return edit is None
    document.store()
    params = clip_derive_params(session.params)  # (the Solver section's, as `_rebuild` keeps)
    try:
        session.clip_edit = EditSession(document.clip, edit or Edit(), params)
    except IKViewerError as error:
        state.ui.error_message = str(error)
        session.clip_edit = EditSession(document.clip, params=params)
        return False
    if edit is None:  # an edit given (--edits) replaces any saved beside the clip
        offer_saved_edit(state)
    _reload_row(state)
    return True


def _reload_row(state: AppState) -> None:
    """The current row's values changed in the clip (derived): show them (the chain's ball
    onto the hand; goals keep their targets)."""
    document = state.session.document
    document.values = document.clip.values[document.row].copy()
    _refresh_fk(state)
    if not state.session.goals_mode:
        ball_to_effector(state)
    _settle_if_reached(state)


def _clip_do(state: AppState, command: object, label: str,
             before: Snapshot | None = None) -> bool:
    """Apply a key/plant command to the clip edit as one undo step (undo puts back
    `before`, default: the state as it is now)."""
    session = state.session
    if session.clip_edit is None:
        return False
    if session.keying is not None:  # (`viewer.actions.keying`)
        state.ui.info_message = f"{label}: wait, {session.keying.label} is still being solved"
        return False
    session.document.store()
    session.undo.seal()
    session.undo.begin(label, snapshot(state) if before is None else before, clip_op=True)
    try:
        session.clip_edit.do(command)
    except IKViewerError as error:
        session.undo.take_open()  # the refused change leaves no step (nor a redo)
        state.ui.error_message = str(error)
        return False
    _reload_row(state)
    _track_edit(state)
    session.undo.seal()
    state.ui.error_message = ""
    return True


FOOT_NAMES = ("lfoot", "rfoot", "leftfoot", "rightfoot", "footl", "footr", "ltoes", "rtoes",
              "lefttoebase", "righttoebase")


def foot_bones(state: AppState) -> list[str]:
    """The feet of the skeleton (CMU lfoot/rfoot, BVH LeftFoot/RightFoot, any prefix)."""
    from ikviewer.viewer.document import _normalise

    skeleton = state.session.document.skeleton
    found: dict[str, str] = {}
    for bone in skeleton.bones:
        norm = _normalise(bone.name)
        if norm in FOOT_NAMES:
            found.setdefault(norm, bone.name)
    for pair in (("lfoot", "rfoot"), ("leftfoot", "rightfoot"), ("footl", "footr"),
                 ("ltoes", "rtoes"), ("lefttoebase", "righttoebase")):
        if all(name in found for name in pair):
            return [found[name] for name in pair]
    return list(found.values())[:2]


def detect_foot_plants(state: AppState) -> bool:
    """Plants section: find the feet's plants in the original clip and add them (one step).

    A foot that a key holds (a pin, a goal, or fixed) is planted around that key's window,
    not through it; the Plants section says where, in plain words (`UiState.plants_note`).
    """
    from ikviewer.edit.commands import add_plants
    from ikviewer.edit.plants import DetectParams, detect

    session = state.session
    feet = foot_bones(state)
    if session.clip_edit is None or not feet:
        state.ui.error_message = "no feet found to plant" if not feet else "no clip to plant"
        return False
    clip = session.document.clip
    detection = detect(clip, feet, DetectParams(up=session.document.up))
    plants, notes = plants_around_keys(detection.plants, session.clip_edit.edit, clip)
    state.ui.plants_note = " ".join(notes)
    if not plants:
        state.ui.info_message = (f"no plants found ({detection.figure.describe()})"
                                 if not detection.plants else "no plants outside the keys")
        return False
    done = _clip_do(state, add_plants(session.clip_edit.edit, plants), "detect plants")
    if done:
        state.ui.info_message = f"{len(plants)} plants: {detection.describe()}"
    return done


def add_plant_here(state: AppState, bone: str, half_frames: int = 10) -> bool:
    """Plants section: plant `bone` over the current frame +- `half_frames` (clipped), around
    the windows of keys that hold `bone` (said in the Plants section)."""
    from ikviewer.edit.commands import add_plants
    from ikviewer.edit.data import Plant

    session = state.session
    if session.clip_edit is None:
        return False
    clip = session.document.clip
    numbers = clip.frame_numbers
    row = session.document.row
    first = int(numbers[max(0, row - half_frames)])
    last = int(numbers[min(len(numbers) - 1, row + half_frames)])
    plants, notes = plants_around_keys([Plant(bone, first, last)], session.clip_edit.edit, clip)
    state.ui.plants_note = " ".join(notes)
    if not plants:
        state.ui.info_message = f"{bone} not planted: a key holds it at this frame"
        return False
    return _clip_do(state, add_plants(session.clip_edit.edit, plants), f"plant {bone}")


def plants_around_keys(plants: Sequence[Plant], edit: Edit,
                       clip: Clip) -> tuple[list[Plant], list[str]]:
    """`plants` cut (or split) so that none acts in a row where a key acts on its bone.

    A key holding a foot (a pin or goal on it, or the foot fixed) and a plant of that foot
    would be two goals on one bone in one row, which the clip core refuses; the key, made by
    hand, wins. A plant's rows with any weight are its frames plus ``blend - 1`` on each side
    (`ikviewer.edit.resolve`), so the frames stop ``blend`` rows short of the key's window.

    Returns:
        (the plants kept, each at least one frame long, in the given order; one plain
        sentence per plant that was cut, e.g. "lfoot is planted around the key at frame 100
        (not in frames 71..129)").
    """
    from ikviewer.edit.resolve import resolve

    resolved = resolve(edit, clip)
    held: dict[str, list[tuple[int, int, int]]] = {}
    for key, act in zip(resolved.edit.keys, resolved.keys, strict=True):
        if not act.rows.size:
            continue
        for bone in {g.bone for g in key.goals} | set(key.fixed):
            held.setdefault(bone, []).append((int(act.rows[0]), int(act.rows[-1]), key.frame))
    numbers = clip.frame_numbers
    kept: list[Plant] = []
    notes: list[str] = []
    for plant in plants:
        pieces = [(clip.index(plant.first), clip.index(plant.last))]
        reach = max(plant.blend - 1, 0)  # rows a plant's blend acts on beyond its frames
        for low, high, frame in held.get(plant.bone, ()):
            cut: list[tuple[int, int]] = []
            for a, b in pieces:
                if b + reach < low or a - reach > high:
                    cut.append((a, b))
                    continue
                if a <= low - 1 - reach:
                    cut.append((a, low - 1 - reach))
                if b >= high + 1 + reach:
                    cut.append((high + 1 + reach, b))
                notes.append(f"{plant.bone} is planted around the key at frame {frame} "
                             f"(not in frames {numbers[low]}..{numbers[high]}, where the key "
                             "holds it).")
            pieces = cut
        kept += [dataclasses.replace(plant, first=int(numbers[a]), last=int(numbers[b]))
                 for a, b in pieces]
    return kept, list(dict.fromkeys(notes))


def remove_plant(state: AppState, index: int) -> bool:
    """Plants section: delete plant `index`."""
    from ikviewer.edit.commands import remove_plant as remove

    clip_edit = state.session.clip_edit
    if clip_edit is None or not 0 <= index < len(clip_edit.edit.plants):
        return False
    return _clip_do(state, remove(clip_edit.edit, index), f"remove plant {index}")


def remove_key(state: AppState, index: int) -> bool:
    """Delete key `index` of the clip edit."""
    from ikviewer.edit.commands import remove_key as remove

    clip_edit = state.session.clip_edit
    if clip_edit is None or not 0 <= index < len(clip_edit.edit.keys):
        return False
    return _clip_do(state, remove(clip_edit.edit, index), f"remove key {index}")


KEY_WINDOW_FRAMES = 30  # a key made by a drag fades in and out over this many frames


def key_index_at(state: AppState, frame_number: int) -> int | None:
    """The index of the clip edit's key at `frame_number` (None: no key there)."""
    clip_edit = state.session.clip_edit
    if clip_edit is None:
        return None
    return next((i for i, k in enumerate(clip_edit.edit.keys) if k.frame == frame_number), None)


def _key_of_goals(state: AppState, before: int, after: int) -> object:
    """A clip key at the current frame holding the current goals (the chain's in simple
    mode, where the bones off the chain are held fixed, as the chain solver holds them)."""
    from ikviewer.edit.data import Key, Posture
    from ikviewer.viewer.goals import key_goals, posture_stiffness

    session = state.session
    document = session.document
    frame = int(document.clip.frame_numbers[document.row])
    if session.goals_mode:
        goals, fixed = session.goals, tuple(sorted(session.fixed))
    else:
        goals = _chain_goals(state)
        skeleton, chain = document.skeleton, document.chain
        on_chain = {int(b) for b in chain.dof_bones}
        ends = (chain.end, chain.start) if chain.through_ancestor else (chain.end,)
        off = {b for end in ends for b in skeleton.ancestors(end)[:-1]  # not the root
               if b not in on_chain and skeleton.dof_start[b + 1] > skeleton.dof_start[b]}
        fixed = tuple(sorted(skeleton.bones[b].name for b in off))
    posture = None
    if session.goals_mode and session.posture_weight > 0:
        stiffness = posture_stiffness(document.skeleton, session.stiffness)
        posture = Posture(float(session.posture_weight), session.posture_reference,
                          tuple(sorted((k, float(v)) for k, v in stiffness.items())))
    root = session.root_mode if session.goals_mode else "auto"  # (a --goals file's)
    return Key(frame, before, after, key_goals(goals), posture, fixed, root)


def key_this_frame(state: AppState) -> bool:
    """A finished edit at a frame of a clip (a handle's drag released, the gizmo let go, a
    Target or rotation value typed or dragged): the clip edit gets a key at that frame
    holding the current goals (or its key there is updated, keeping its window), one undo
    step, noted for the recovery file. Every such edit comes here, so none changes one frame
    alone (which playback would show as a one-frame jump).

    A new key fades in and out over `KEY_WINDOW_FRAMES` frames, cut to the rows the clip has
    on each side (the first and last rows are then the window's untouched ends). The drag's
    own step is replaced by the key's: undo restores the clip, the pose and the goals from
    before the drag. The frame then shows the clip core's solve of the key (the edited clip,
    as playback shows it) and the viewer's IK rests. False (the drag stays a plain edit of
    the frame) without a clip edit, when nothing moved, or when the key does not fit the edit
    (the reason shown).
    """
    from ikviewer.edit.commands import add_key, replace_key
    from ikviewer.edit.resolve import resolve

    session = state.session
    clip_edit, document = session.clip_edit, session.document
    if clip_edit is None:
        return False
    document.store()
    history = session.undo
    history.update(snapshot(state))
    drag_step = history.take_open()
    if drag_step is None:
        return False
    if drag_step.before.row != document.row or drag_step.before.same_as(drag_step.after):
        history.begin(drag_step.label, drag_step.before)  # put it back as it was
        history.update(drag_step.after)
        return False
    row, last = document.row, document.clip.n_frames - 1
    index = key_index_at(state, int(document.clip.frame_numbers[row]))
    note = ""
    try:
        if index is None:
            key = _key_of_goals(state, min(KEY_WINDOW_FRAMES, row),
                                min(KEY_WINDOW_FRAMES, last - row))
            key = _clear_of_others(key, row, clip_edit.edit, document.clip)
            key, note = _fitted(clip_edit, key, len(clip_edit.edit.keys), clip_edit.edit)
            command, label = add_key(clip_edit.edit, key), f"key frame {key.frame}"
        else:
            old = clip_edit.edit.keys[index]
            key, note = _fitted(clip_edit, _key_of_goals(state, old.before, old.after), index,
                                clip_edit.edit.with_key(index, None))
            command, label = replace_key(clip_edit.edit, index, key), f"change key {index}"
        resolve(command.apply(clip_edit.edit), document.clip)
    except IKViewerError as error:
        history.begin(drag_step.label, drag_step.before)
        history.update(drag_step.after)
        state.ui.error_message = f"not keyed: {error}"
        return False
    # The row goes back to its values from before the drag, so the key's undo restores them.
    document.values = drag_step.before.values.copy()
    document.store()
    done = _clip_do(state, command, label, before=drag_step.before)
    if done:
        missed = _rest_on_key(state)
        note = "; ".join(n for n in (missed, note, _window_check(state, key),
                                     _masses_note(state)) if n)
        if note:
            state.ui.info_message = f"{label}: {note}"
    return done


def _masses_note(state: AppState) -> str:
    """A note when the key's Balance is solved with another mass model than the viewer's: the
    clip core's keys take no ``masses`` (EDITS.json), so their centre of mass is the length
    rule's, while the viewer's Balance follows the --goals file's masses."""
    session = state.session
    if session.masses and any(g.kind is ViewerGoalKind.BALANCE for g in session.goals):
        return ("its Balance is solved with the length mass model (keys take no masses; the "
                "viewer's Balance uses the goals file's)")
    return ""


def _window_check(state: AppState, key: object) -> str:
    """A note when a step inside `key`'s window grew more than the 1-degree bound beyond
    the original's in the derived clip (another key close by, a window cut short), else ''."""
    from ikviewer.edit.fade import STEP_BOUND_DEG, window_growth_deg
    from ikviewer.edit.resolve import resolve

    clip_edit, clip = state.session.clip_edit, state.session.document.clip
    resolved = resolve(clip_edit.edit, clip)  # type: ignore[union-attr]
    index = next(i for i, k in enumerate(resolved.edit.keys)
                 if k.frame == key.frame)  # type: ignore[attr-defined]
    growth = window_growth_deg(clip, clip.values, resolved.keys[index].rows)
    if growth <= STEP_BOUND_DEG:
        return ""
    return (f"a step in its window grows {growth:.1f} degrees beyond the original's (more "
            f"than {STEP_BOUND_DEG:g}: a window cut short, or another key close by)")


def _fitted(clip_edit: object, key: object, index: int, others: object) -> tuple[object, str]:
    """`key` (to be key `index` of the clip edit) with the pose fade, its root held still
    where the goals are reached so (`ikviewer.edit.still_root`), and its window lengthened
    to what the 1-degree step bound needs (`ikviewer.edit.fade`) and then kept short of
    the windows of `others` (the edit's other keys and plants) on the same bones; and the
    note that says so ('' when the default window is enough and the root moves)."""
    clip = clip_edit.clip  # type: ignore[attr-defined]
    key = dataclasses.replace(key, fade="pose")  # type: ignore[type-var]
    edit = clip_edit.edit.with_key(index, key)  # type: ignore[attr-defined]
    still = clip_edit.hold_root(edit, index)  # type: ignore[attr-defined]
    held = still.root != key.root  # type: ignore[attr-defined]
    fitted = clip_edit.fit_window(edit.with_key(index, still), index)  # type: ignore
    window = (key.before, key.after)  # type: ignore[attr-defined]
    key = _clear_of_others(dataclasses.replace(still, before=fitted.before, after=fitted.after),
                           clip.index(key.frame), others, clip)  # type: ignore[attr-defined]
    fitted = fitted._replace(before=key.before, after=key.after)  # type: ignore[attr-defined]
    longer = fitted.frames_needed > min(window)  # (lengthened, or cut short of the need)
    notes = ([fitted.note()] if longer else []) + (
        ["the root stays still (the goals are reached without it)"] if held else [])
    return key, "; ".join(notes)


def set_key_window(state: AppState, index: int, before: int, after: int) -> bool:
    """Timeline: key `index` fades in over `before` and out over `after` rows (cut at the
    clip's ends), one undo step; False (the reason shown) when it would overlap another key
    or plant acting on the same bones. A pose-fade key's window shorter than its change
    needs for the 1-degree step bound is kept, with a note saying so."""
    from ikviewer.edit.commands import replace_key

    clip_edit = state.session.clip_edit
    if clip_edit is None or not 0 <= index < len(clip_edit.edit.keys):
        return False
    key = clip_edit.edit.keys[index]
    clip = state.session.document.clip
    row = clip.index(key.frame)
    before = int(np.clip(before, 0, row))
    after = int(np.clip(after, 0, clip.n_frames - 1 - row))
    if (before, after) == (key.before, key.after):
        return False
    new = dataclasses.replace(key, before=before, after=after)
    done = _clip_do(state, replace_key(clip_edit.edit, index, new), f"window of key {index}")
    if done:
        state.ui.info_message = f"window of key {index}: {before}/{after} frames"
    if done and new.fade == "pose":  # (the key frame is solved: its change is known)
        from ikviewer.edit.fade import STEP_BOUND_DEG, fit_to_values

        fitted = fit_to_values(clip, new, clip.values[row])
        if min(before, after) < fitted.frames_needed:
            state.ui.info_message += (
                f", shorter than the {fitted.frames_needed} {fitted.dof}'s "
                f"{fitted.change_deg:.1f}-degree change needs: steps may grow more than "
                f"{STEP_BOUND_DEG:g} degree beyond the original's")
    return done


def _clear_of_others(key: object, row: int, edit: object, clip: object) -> object:
    """`key` with its window shortened so that it stops before the windows of the keys and
    plants acting on the same bones (the clip core refuses two goals on one bone in a row).
    A key whose own row is inside such a window is returned unchanged (resolve refuses it,
    naming the other key or plant)."""
    from ikviewer.edit.resolve import resolve

    mine_goals = {g.bone for g in key.goals}  # type: ignore[attr-defined]
    mine_fixed = set(key.fixed)  # type: ignore[attr-defined]
    resolved = resolve(edit, clip)  # type: ignore[arg-type]
    others = [(
        {g.bone for g in k.goals}, set(k.fixed), a.rows)
        for k, a in zip(resolved.edit.keys, resolved.keys, strict=True)]
    others += [({p.bone}, set(), a.rows)
               for p, a in zip(resolved.edit.plants, resolved.plants, strict=True)]
    before, after = key.before, key.after  # type: ignore[attr-defined]
    for goals, fixed, rows in others:
        if not rows.size or not (mine_goals & (goals | fixed) or mine_fixed & goals):
            continue
        if rows[0] <= row <= rows[-1]:
            return key
        if rows[-1] < row:  # my rows row-before+1..row must start after it
            before = min(before, row - int(rows[-1]))
        else:  # my rows row..row+after-1 must end before it
            after = min(after, int(rows[0]) - row)
    return dataclasses.replace(key, before=before, after=after)  # type: ignore[type-var]


def _rest_on_key(state: AppState) -> str:
    """After a key: the frame shows the derived values, the goals keep their targets (the
    chain's ball goes onto the hand), and the viewer's IK rests with the Status describing
    the goals as they are now (`rest_on_pose`). Returns a note naming the key's goals that
    its solve did not reach ('' when it reached them all): the key holds what was reached."""
    session = state.session
    clip_edit = session.clip_edit
    frame = int(session.document.clip.frame_numbers[session.document.row])
    reports = [] if clip_edit is None or clip_edit.report is None else [
        r for r in clip_edit.report.keys if r.frame == frame]
    missed = [g for r in reports for g in r.goals if not g.reached]
    rest_on_pose(state)
    if not missed:
        return ""
    skeleton = session.document.loaded.skeleton
    return "not reached, the key holds the closest pose: " + ", ".join(
        f"{g.bone} {format_length(g.position_error, skeleton)} short" if g.position_error else
        f"{g.bone} ({g.orientation_error_deg or 0.0:.3g} degrees off)" for g in missed)


def answer_recovery(state: AppState, restore: bool) -> None:
    """The recovery prompt: restore the unsaved edit found for these files, or discard it."""
    clip_edit = state.session.clip_edit
    if clip_edit is None or clip_edit.recovered is None:
        return
    if restore:
        from ikviewer.edit.session import replace_all

        _clip_do(state, replace_all(clip_edit.edit, clip_edit.recovered), "recover")
        clip_edit.recovered = None
    else:
        clip_edit.recovered = None
        if clip_edit.recovery is not None:
            clip_edit.recovery.discard()
