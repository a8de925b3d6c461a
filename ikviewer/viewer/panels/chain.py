"""The Chain section: start and end bone pickers."""

from __future__ import annotations

from imgui_bundle import imgui

from ikviewer.viewer import actions
from ikviewer.viewer.panels.widgets import (
    bone_picker,
    tip,
)
from ikviewer.viewer.requests import post
from ikviewer.viewer.state import AppState


def draw_chain_section(state: AppState) -> None:
    """Start and end bone pickers and a summary of the chain."""
    chain = state.session.document.chain
    skeleton = state.session.document.loaded.skeleton
    picked, state.ui.start_filter = bone_picker(
        "Start bone", state, chain.start, state.ui.start_filter,
        "The last bone that moves (its parent frame stays fixed). Shift/Ctrl-click a bone in "
        "the scene to pick it.",
    )
    if picked is not None:
        post(state, actions.set_start_bone, skeleton.bones[picked].name)
    picked, state.ui.end_filter = bone_picker(
        "End bone", state, state.session.document.chain.end, state.ui.end_filter,
        "The bone whose tip reaches for the ball (the ball moves onto it). Click a bone in "
        "the scene to pick it.",
    )
    if picked is not None:
        post(state, actions.set_end_bone, skeleton.bones[picked].name)
    chain = state.session.document.chain
    kind = "through a common ancestor" if chain.through_ancestor else "down the tree"
    imgui.text_disabled(f"{len(chain.bone_indices)} bones, {len(chain.dof_indices)} DOFs, {kind}")
    tip(" > ".join(chain.names))
