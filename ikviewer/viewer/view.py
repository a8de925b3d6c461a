"""`ViewState`: how the session is looked at (camera, display options, the window's sizes,
the last scene drawn and the frame clock). Nothing here changes what is edited."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from ikviewer.viewer.onion import OnionSettings

if TYPE_CHECKING:
    from ikviewer.viewer.camera import OrbitCamera
    from ikviewer.viewer.scene import DisplayOptions, SceneArrays


@dataclass
class ViewState:
    """The view of the session.

    Attributes:
        camera: the orbit camera.
        display: scene display options (colours, sizes, grid...).
        scene: the scene arrays last built (drawn, and used for picking sizes).
        viewport_px: window size in window pixels (mouse coordinates).
        framebuffer_px: framebuffer size in pixels (HiDPI: larger than viewport_px).
        ui_scale: the UI's enlargement for the monitor's DPI (panel widths scale with it).
        camera_moved_by_user: the user orbited, panned or zoomed since the last framing (a
            window resize then keeps the view instead of framing again).
        framed_rect_px: the visible rectangle (left, top, right, bottom) the last framing
            fitted into (None: never framed); the loop frames again when the drawn panels
            and timeline leave a different one and the user has not moved the camera.
        time_s: seconds since the first frame.
        fps: frames per second over the last second.
        frame: frames drawn so far.
        onion: the onion skin setting (ghosts of the frames before and after).
    """

    camera: OrbitCamera
    display: DisplayOptions
    scene: SceneArrays | None = None
    viewport_px: tuple[int, int] = (1280, 720)
    framebuffer_px: tuple[int, int] = (1280, 720)
    ui_scale: float = 1.0
    camera_moved_by_user: bool = False
    framed_rect_px: tuple[float, float, float, float] | None = None
    time_s: float = 0.0
    fps: float = 0.0
    frame: int = 0
    onion: OnionSettings = field(default_factory=OnionSettings)
