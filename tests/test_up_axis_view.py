"""The viewer's world up follows the document's up axis (issue 18 defect 4, the viewer's side).

A Z-up copy of the CMU walk (its whole world turned +90 degrees about x by
`clip_variants.turned`, nothing else changed) must open upright: measured Z up, the camera
orbiting about +z, the grid and the shadows on its floor, the head drawn above the feet and
the same picture as the Y-up original; Balance's marker and support polygon lie on that
floor. The Y-up original is unchanged.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from clip_variants import Y_TO_Z, turned
from conftest import mocap_file

from ikviewer.cli import build_parser
from ikviewer.formats.clips import Clip
from ikviewer.kinematics.fk import forward_kinematics_batch
from ikviewer.viewer.document import Document

SIZE = (640, 360)


@pytest.fixture(scope="module")
def walk_files(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path]:
    """(ASF, the Y-up AMC, a Z-up AMC of the same walk) for the CMU 07_05 walk."""
    asf, amc = mocap_file("07-walk.asf"), mocap_file("07_05-walk.amc")
    z_amc = tmp_path_factory.mktemp("zup") / "07_05-walk-z-up.amc"
    turned(Clip.open(asf, amc)).save(z_amc)
    return asf, amc, z_amc


@pytest.fixture(scope="module")
def documents(walk_files: tuple[Path, Path, Path]) -> tuple[Document, Document]:
    """(the Y-up walk, its Z-up copy) opened as the viewer opens them."""
    asf, amc, z_amc = walk_files
    return Document.open(asf, motion=amc), Document.open(asf, motion=z_amc)


def _head_and_feet(document: Document) -> tuple[np.ndarray, np.ndarray]:
    """(3,) the head's tip and (2, 3) the two toes' tips in the current pose (world)."""
    fk = document.fk()
    skeleton = document.skeleton
    feet = fk.end_world[[skeleton.index("ltoes"), skeleton.index("rtoes")]]
    return fk.end_world[skeleton.index("head")], feet


def test_z_up_copy_measures_z_and_its_floor_along_z(documents: tuple[Document, Document],
                                                     walk_files: tuple[Path, Path, Path]) -> None:
    """The Z-up copy opens with up z (measured) and the floor at the lowest z of the whole
    motion (independent batch FK), the Y-up walk's floor; ``up="y"`` overrides the axis."""
    y_doc, z_doc = documents
    assert (y_doc.up_axis, z_doc.up_axis) == ("y", "z")
    assert z_doc.figure.source == "motion"
    fk = forward_kinematics_batch(z_doc.skeleton, z_doc.loaded.motion.frames)
    lowest_z = min(fk.start_world[..., 2].min(), fk.end_world[..., 2].min())
    assert z_doc.floor_y == pytest.approx(lowest_z, abs=1e-9)
    assert z_doc.floor_y == pytest.approx(y_doc.floor_y, abs=1e-6)
    asf, _, z_amc = walk_files
    forced = Document.open(asf, motion=z_amc, up="y")
    assert (forced.up_axis, forced.figure.source) == ("y", "override")
    lowest_y = min(fk.start_world[..., 1].min(), fk.end_world[..., 1].min())
    assert forced.floor_y == pytest.approx(lowest_y, abs=1e-9)


def test_up_option_on_view_and_render() -> None:
    """``view --up z`` and ``render --up z`` parse; without it the axis is measured (None)."""
    parser = build_parser()
    for command in ("view", "render"):
        extra = ["--out", "x.png"] if command == "render" else []
        assert parser.parse_args([command, *extra, "--up", "z"]).up == "z"
        assert parser.parse_args([command, *extra]).up is None
    with pytest.raises(SystemExit):
        parser.parse_args(["render", "--out", "x.png", "--up", "x"])


def test_viewer_state_on_a_z_up_file_frames_it_upright(
        documents: tuple[Document, Document]) -> None:
    """The window's state on the Z-up copy orbits about +z, draws the grid across z at the
    floor, shows the head above the feet, and keeps the head above after an orbit."""
    from test_actions import make_state

    _, z_doc = documents
    state = make_state(z_doc)
    camera, scene = state.view.camera, state.view.scene
    assert camera.up_axis == "z" and scene.up_axis == "z"
    np.testing.assert_allclose(scene.grid_vertices[:, 2], z_doc.floor_y)
    head, feet = _head_and_feet(z_doc)
    viewport = state.view.viewport_px
    for _ in range(3):
        head_px = camera.project(head, viewport).screen_px
        feet_px = camera.project(feet, viewport).screen_px
        assert head_px[1] < feet_px[:, 1].min() - 0.3 * viewport[1]
        camera.orbit(300.0, 0.0)  # turning about the up axis keeps the figure upright


def test_z_up_balance_marker_and_support_polygon_lie_on_its_floor(
        documents: tuple[Document, Document]) -> None:
    """Balance on the Z-up copy: the marker sits on the floor (z = floor) under the feet's
    centroid (x, y), and the support polygon's line lies on that floor."""
    from test_actions import make_state

    from ikviewer.viewer import actions
    from ikviewer.viewer.actions.framing import balance_lines

    _, z_doc = documents
    state = make_state(z_doc)
    for foot in ("lfoot", "rfoot"):
        assert actions.add_goal(state, "pin position", foot), state.ui.error_message
    assert actions.set_balance(state, True), state.ui.error_message
    tips = np.array([g.target_world for g in state.session.goals if g.kind.is_pin])
    marker = actions.handles(state)[-1].centre_world
    assert marker[2] == pytest.approx(z_doc.floor_y)
    np.testing.assert_allclose(marker[:2], tips.mean(axis=0)[:2], atol=1e-9)
    lines = balance_lines(state)
    assert lines is not None and lines.shape == (2, 7)
    np.testing.assert_allclose(lines[:, 2], z_doc.floor_y)
    np.testing.assert_allclose(np.sort(lines[:, 0]), np.sort(tips[:, 0]), atol=1e-9)


@pytest.fixture(scope="module")
def ctx():  # noqa: ANN201
    """A standalone EGL context, or a clean skip when this machine has none."""
    moderngl = pytest.importorskip("moderngl")
    try:
        context = moderngl.create_standalone_context(require=330, backend="egl")
    except Exception as error:  # noqa: BLE001 - any failure means "no headless GL here"
        pytest.skip(f"no headless OpenGL 3.3 (EGL) context: {error}")
    yield context
    context.release()


def test_z_up_copy_renders_as_the_y_up_walk(ctx: object,
                                            documents: tuple[Document, Document]) -> None:
    """Rendered offscreen (as ``ikviewer render``), both files show the head above the feet
    and the grid at the feet, and the two images differ only in a few pixels (the floor's
    second axis line is green y instead of blue z, and the corner gizmo's labels)."""
    from ikviewer.viewer.offscreen import render_document

    images, cameras = [], []
    for document in documents:
        rendered = render_document(ctx, document, "converged", SIZE, samples=1)
        cameras.append(rendered.camera)
        head, feet = _head_and_feet(document)
        up = rendered.camera.up
        head_px = rendered.camera.project(head, SIZE).screen_px
        feet_px = rendered.camera.project(feet, SIZE).screen_px
        assert head_px[1] < feet_px[:, 1].min() - 0.4 * SIZE[1]
        # The ground under the feet: the floor point below each toe projects at or below it,
        # within a small part of the figure's height.
        below = feet - np.outer(feet @ up - document.floor_y, up)
        below_px = rendered.camera.project(below, SIZE).screen_px
        assert np.all(below_px[:, 1] >= feet_px[:, 1] - 1e-6)
        assert np.all(below_px[:, 1] - feet_px[:, 1] < 0.15 * (feet_px[:, 1].min() - head_px[1]))
        images.append(rendered.image_rgb.astype(int))
    y_image, z_image = images
    rendered_y_camera = cameras[0]
    differs = np.abs(y_image - z_image).max(axis=2) > 12
    assert differs.mean() < 0.005, f"{differs.mean():.2%} of the pixels differ"
    # The figure is drawn: the thigh's middle is not the background of its row's left end.
    femur = documents[0].fk()
    index = documents[0].skeleton.index("lfemur")
    thigh_px = rendered_y_camera.project((femur.start_world[index] + femur.end_world[index])
                                         / 2, SIZE).screen_px
    x, y = int(thigh_px[0]), int(thigh_px[1])
    patch = y_image[y - 1:y + 2, x - 1:x + 2].reshape(-1, 3)
    assert np.abs(patch - y_image[y, 2]).max() > 30


def test_y_up_document_keeps_the_y_up_view(documents: tuple[Document, Document]) -> None:
    """A Y-up walk: the camera, the grid (at the floor along y) and the shadows' up are y."""
    from test_actions import make_state

    y_doc, _ = documents
    state = make_state(y_doc)
    assert state.view.camera.up_axis == "y" and state.view.scene.up_axis == "y"
    np.testing.assert_allclose(state.view.camera.up, [0.0, 1.0, 0.0])
    np.testing.assert_allclose(state.view.scene.grid_vertices[:, 1], y_doc.floor_y)
    # The Z-up copy's first pose is the Y-up one turned (the fixture is what it claims).
    _, z_doc = documents
    np.testing.assert_allclose(z_doc.fk().end_world, y_doc.fk().end_world @ Y_TO_Z.T,
                               atol=1e-6)
