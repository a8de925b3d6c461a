"""A private Xvfb server for window tests and the viewer benchmark (not a test module)."""

from __future__ import annotations

import os
import subprocess
import time
from collections.abc import Callable
from typing import NamedTuple

import numpy as np


class XvfbServer(NamedTuple):
    """A running Xvfb: its process and the DISPLAY string (e.g. ":7")."""

    process: subprocess.Popen
    display: str

    def stop(self) -> None:
        """Terminate the server (kill it if it does not exit within 5 s)."""
        self.process.terminate()
        try:
            self.process.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self.process.kill()


def start_xvfb(width: int, height: int, timeout_s: float = 10.0) -> XvfbServer | None:
    """Start Xvfb on a free display number (Xvfb picks it and reports it through -displayfd).

    Returns:
        The server, or None when it did not report a display within `timeout_s` (it is killed).
    """
    read_fd, write_fd = os.pipe()
    process = subprocess.Popen(
        ["Xvfb", "-displayfd", str(write_fd), "-screen", "0", f"{width}x{height}x24",
         "-nolisten", "tcp", "-noreset"],
        pass_fds=(write_fd,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    os.close(write_fd)
    number = b""
    deadline = time.monotonic() + timeout_s
    while not number.endswith(b"\n") and time.monotonic() < deadline:
        chunk = os.read(read_fd, 16)
        if not chunk:
            break
        number += chunk
    os.close(read_fd)
    if not number.strip().isdigit():
        process.kill()
        return None
    return XvfbServer(process, f":{int(number)}")


def drag(xdotool: Callable[..., None], start: tuple[float, float], end: tuple[float, float],
         steps: int = 12, *, before_s: float = 0.15, pressed_s: float = 0.1,
         step_s: float = 0.03, hold_s: float = 0.3) -> tuple[int, int]:
    """Press the left button at `start`, move in `steps` to `end`, wait, release.

    Args:
        xdotool: runs one xdotool command on the right display, e.g. ``xdotool("mouseup", 1)``.
        start, end: window pixels.
        steps: intermediate cursor moves.
        before_s, pressed_s, step_s, hold_s: pauses before the press, after it, after each
            move, and before the release.

    Returns:
        The final cursor position (rounded pixels).
    """
    x0, y0 = round(start[0]), round(start[1])
    x1, y1 = round(end[0]), round(end[1])
    xdotool("mousemove", x0, y0)
    time.sleep(before_s)
    xdotool("mousedown", 1)
    time.sleep(pressed_s)
    for i in range(1, steps + 1):
        xdotool("mousemove", round(x0 + (x1 - x0) * i / steps), round(y0 + (y1 - y0) * i / steps))
        time.sleep(step_s)
    time.sleep(hold_s)
    xdotool("mouseup", 1)
    return x1, y1


def click(xdotool: Callable[..., None], at: tuple[int, int], button: int = 1,
          hover_s: float = 0.3) -> None:
    """Move the cursor to `at` (window pixels), wait `hover_s` (Dear ImGui sees the hover on
    a frame before the press), click `button`."""
    xdotool("mousemove", *at)
    time.sleep(hover_s)
    xdotool("click", button)


def replace_text(xdotool: Callable[..., None], text: str) -> None:
    """In the text field that has the keyboard: select all (Ctrl+A), type `text`, Enter."""
    xdotool("key", "ctrl+a")
    xdotool("type", text)
    xdotool("key", "Return")


def ctrl_click_and_type(xdotool: Callable[..., None], at: tuple[int, int], text: str, *,
                        hover_s: float = 0.3, settle_s: float = 0.3) -> None:
    """Type `text` into the Dear ImGui number field (a drag or slider) at `at`: Ctrl+click it
    (it turns into a text input) after `hover_s` over it, wait `settle_s` for the input to
    take the keyboard, then `replace_text`.

    Args:
        xdotool: runs one xdotool command on the right display.
        at: window pixels inside the field (e.g. `centre` of its trace rect).
        text: what to type (e.g. "100", "30").
        hover_s, settle_s: pauses before the click and before the typing.
    """
    xdotool("mousemove", *at)
    time.sleep(hover_s)
    xdotool("keydown", "ctrl")
    xdotool("click", 1)
    xdotool("keyup", "ctrl")
    time.sleep(settle_s)
    replace_text(xdotool, text)


def screenshot(display: str) -> np.ndarray:
    """The whole screen of `display` as an (height, width, 3) uint8 array (ImageMagick's
    `import -window root`, as a binary PPM)."""
    env = {k: v for k, v in os.environ.items() if k != "WAYLAND_DISPLAY"}
    env["DISPLAY"] = display
    raw = subprocess.run(["import", "-window", "root", "-depth", "8", "ppm:-"], env=env,
                         check=True, capture_output=True, timeout=20).stdout
    fields, start = [], 0
    while len(fields) < 4:  # "P6", width, height, maxval, separated by whitespace
        while raw[start:start + 1].isspace():
            start += 1
        end = start
        while not raw[end:end + 1].isspace():
            end += 1
        fields.append(raw[start:end])
        start = end
    width, height = int(fields[1]), int(fields[2])
    pixels = np.frombuffer(raw[start + 1:start + 1 + width * height * 3], dtype=np.uint8)
    return pixels.reshape(height, width, 3)


def modal_buttons(image: np.ndarray, scene_px: tuple[int, int, int, int],
                  dark_max: int = 30, min_button_px: int = 90) -> list[tuple[int, int]]:
    """The centres of the buttons of the modal dialog shown over the scene, left to right.

    A modal (Dear ImGui's popup, centred on the window) is the only near-black area over the
    grey scene: its rows are those holding pixels darker than `dark_max` inside `scene_px`
    (left, top, right, bottom), its columns the run around the window's centre of columns at
    least a quarter dark over those rows (it may be wider than the scene). Its buttons are
    its lowest row holding two or more runs of non-dark pixels at least `min_button_px`
    wide. Empty when no modal shows.
    """
    left, top, right, bottom = scene_px
    dark_all = image.astype(int).max(axis=2) <= dark_max
    rows = np.flatnonzero(dark_all[top:bottom, left:right].any(axis=1))
    if rows.size == 0:
        return []
    y0, y1 = top + rows[0], top + rows[-1]
    mostly = dark_all[y0:y1 + 1].mean(axis=0) >= 0.25
    centre = image.shape[1] // 2
    if y1 - y0 < 30 or not mostly[centre]:
        return []
    x0, x1 = centre, centre
    while x0 > 0 and mostly[x0 - 1]:
        x0 -= 1
    while x1 < mostly.size - 1 and mostly[x1 + 1]:
        x1 += 1
    if x1 - x0 < 2 * min_button_px:
        return []
    for y in range(y1, y0, -1):
        line = ~dark_all[y, x0:x1 + 1]
        edges = np.flatnonzero(np.diff(np.concatenate(([0], line.astype(int), [0]))))
        runs = [(a, b) for a, b in zip(edges[::2], edges[1::2], strict=True)
                if b - a >= min_button_px and a > 0 and b < line.size]
        if len(runs) >= 2:
            column = x0 + runs[0][0] + 2  # inside the first button, left of its label
            y_top = y
            while y_top > y0 and not dark_all[y_top - 1, column]:
                y_top -= 1
            return [(int(x0 + (a + b - 1) / 2), int((y_top + y) // 2)) for a, b in runs]
    return []


Rect = tuple[float, float, float, float]


def centre(rect: Rect, fraction_x: float = 0.5) -> tuple[int, int]:
    """A point inside a trace rect (left, top, right, bottom): `fraction_x` across, mid-height."""
    left, top, right, bottom = rect
    return round(left + fraction_x * (right - left)), round((top + bottom) / 2.0)


def widget(record: dict, name: str) -> Rect | None:
    """The rect the trace record reports for the widget `name` (None: not drawn)."""
    return next((tuple(w["rect"]) for w in record.get("widgets", []) if w["name"] == name), None)


def window(record: dict, name: str) -> Rect | None:
    """The rect of the first window whose name starts with `name` (None: not shown)."""
    return next((tuple(w["rect"]) for w in record.get("windows", [])
                 if w["name"].startswith(name)), None)


def wait_widget(run, name: str, timeout_s: float = 10.0, frames: int = 3) -> Rect:
    """The rect of the widget `name` once the last `frames` trace records of `run` (an object
    with ``records()``, such as test_app_xvfb's Viewer) report it at the same place: a popup's
    first frame may draw it elsewhere before the popup is placed. Fails the test after
    `timeout_s`."""
    import pytest

    deadline = time.monotonic() + timeout_s
    recent: list[Rect | None] = []
    while time.monotonic() < deadline:
        records = run.records()
        recent = [widget(r, name) for r in records[-frames:]]
        if len(recent) == frames and recent[0] is not None and all(
                rect == recent[0] for rect in recent):
            return recent[0]
        time.sleep(0.05)
    names = [w["name"] for w in run.records()[-1].get("widgets", [])] if run.records() else []
    pytest.fail(f"no steady widget {name!r} in {timeout_s} s (last {recent}; shown {names})")
