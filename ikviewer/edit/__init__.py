"""Whole-clip editing, numpy only (no GL): the edit as data, derived with the batch IK.

- `data`: `Edit` = keys (goals at a frame, faded in and out) and plants, frozen; EDITS.json.
- `resolve`: an edit checked against a clip; blend weights and per-frame targets.
- `plants`: foot-plant detection against the local floor.
- `commands`, `history`: apply/revert commands and an undo/redo history (drags coalesce).
- `recovery`: the recovery file of unsaved edits.
- `clock`: the playback clock.
"""
