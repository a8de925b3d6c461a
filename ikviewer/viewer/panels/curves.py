"""The Curves section (ImPlot): the selected bone's joint angles over the clip, original and
edited, the limit band, the current frame and the edited frames."""

from __future__ import annotations

import math

import numpy as np
from imgui_bundle import imgui, implot

from ikviewer.viewer.panels.widgets import tip
from ikviewer.viewer.state import AppState

MAX_EDITED_DOTS = 60  # more edited frames than this: the two curves say it, no dots


def curve_bone(state: AppState) -> int:
    """The bone whose curves show: the hovered-then-clicked end bone of the chain."""
    return int(state.session.document.chain.end)


def draw_curves_section(state: AppState) -> None:
    """One plot of the end bone's DOFs over the clip (degrees; lengths in file units)."""
    document = state.session.document
    clip = document.clip
    skeleton = document.skeleton
    bone = skeleton.bones[curve_bone(state)]
    if not bone.dofs or clip.n_frames < 2:
        imgui.text_disabled(f"{bone.name}: " + ("no joint angles" if not bone.dofs
                                                else "one frame"))
        return
    columns = skeleton.dof_slice(bone.index)
    frames = np.asarray(clip.frame_numbers, dtype=float)
    limits = skeleton.limits()[columns]
    flags = implot.Flags_.no_menus | implot.Flags_.no_mouse_text | implot.Flags_.no_box_select
    if implot.begin_plot(f"{bone.name}##curves", imgui.ImVec2(-1, 190), flags):
        implot.setup_axes("frame", "deg", implot.AxisFlags_.no_menus, implot.AxisFlags_.no_menus)
        implot.setup_legend(implot.Location_.north,
                            implot.LegendFlags_.horizontal | implot.LegendFlags_.outside)
        edited_rows = np.flatnonzero(clip.changed_rows())
        quiet = implot.Spec()
        quiet.flags = implot.ItemFlags_.no_legend
        for k, dof in enumerate(bone.dofs):
            name = str(getattr(dof, "value", dof))
            scale = 180.0 / math.pi if name.startswith("r") else 1.0
            original = clip.original[:, columns][:, k] * scale
            edited = clip.values[:, columns][:, k] * scale
            low, high = limits[k] * scale
            if math.isfinite(low) and math.isfinite(high):
                band = implot.Spec()
                band.fill_alpha = 0.10
                band.flags = implot.ItemFlags_.no_legend
                implot.plot_shaded(f"##{name} limits", frames[[0, -1]],
                                   np.array([low, low]), np.array([high, high]), band)
            original_style = implot.Spec()
            original_style.flags = implot.ItemFlags_.no_legend
            original_style.line_color = imgui.ImVec4(0.6, 0.6, 0.65, 0.7)
            implot.plot_line(f"##{name} original", frames, original, original_style)
            implot.plot_line(name, frames, edited)
            if 0 < edited_rows.size <= MAX_EDITED_DOTS:
                implot.plot_scatter(f"##{name} edited", frames[edited_rows],
                                    edited[edited_rows], quiet)
        implot.plot_inf_lines("##frame", np.array([float(document.frame or frames[0])]), quiet)
        implot.end_plot()
    tip(f"{bone.name}'s joint angles over the clip: the original and the edited curve per DOF, "
        "its limit band, the current frame (vertical line) and the edited frames (dots).")
