"""Real-window smoke test: under Xvfb the glfw app opens, draws frames, captures, closes cleanly.

Xvfb (Debian package ``xvfb``, installed by scripts/setup.sh) is started here on a free display
number; the app runs in a subprocess through the real command line, so a crash in the window
system cannot take pytest down with it.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import imageio.v3 as iio
import pytest
from ui_helpers import walking_joints

from motionscope.engine.io import save_motion

pytestmark = pytest.mark.skipif(
    shutil.which("Xvfb") is None, reason="Xvfb not installed (scripts/setup.sh installs Debian's xvfb)"
)


def _free_display() -> int:
    for number in range(90, 200):
        if not Path(f"/tmp/.X11-unix/X{number}").exists() and not Path(f"/tmp/.X{number}-lock").exists():
            return number
    raise RuntimeError("no free X display number in 90..199")


@pytest.fixture(scope="module")
def xvfb():
    number = _free_display()
    proc = subprocess.Popen(
        ["Xvfb", f":{number}", "-screen", "0", "1280x800x24", "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    socket = Path(f"/tmp/.X11-unix/X{number}")
    deadline = time.monotonic() + 20
    while not socket.exists():
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"Xvfb :{number} did not start: {proc.stderr.read().decode(errors='replace')}")
        time.sleep(0.05)
    yield f":{number}"
    proc.terminate()
    proc.wait(timeout=10)


def test_window_opens_draws_captures_and_closes(xvfb, tmp_path):
    clip = tmp_path / "walk.npz"
    save_motion(walking_joints(frames=60), clip)
    shot = tmp_path / "window.png"
    env = dict(os.environ, DISPLAY=xvfb, MOTIONSCOPE_CONFIG_DIR=str(tmp_path / "config"))
    env.pop("WAYLAND_DISPLAY", None)
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "motionscope",
            "view",
            str(clip),
            "--size",
            "800x500",
            "--play",
            "--frames",
            "20",
            "--screenshot",
            str(shot),
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert "Traceback" not in result.stderr
    image = iio.imread(shot)
    assert image.shape[:2] == (500, 800)
    # A real frame: dark chrome, the lighter ground in the viewport, the skeleton in colour.
    assert image[5:20].mean() < 60  # menu bar
    assert image.std() > 20
    blue = (image[..., 2].astype(int) - image[..., 0] > 60) & (image[..., 2] > 150)
    assert blue.sum() > 100, "no skeleton pixels (the first motion is drawn in blue)"
    # Closed cleanly and persisted nothing unexpected: recent files went to the test's config dir.
    assert (tmp_path / "config" / "recent.json").is_file()


def test_no_display_is_a_clear_error(tmp_path, monkeypatch, capsys):
    from motionscope.cli import main

    clip = tmp_path / "walk.npz"
    save_motion(walking_joints(frames=10), clip)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["view", str(clip)]) == 2
    err = capsys.readouterr().err
    assert "no display" in err and "--headless" in err


def test_headless_screenshot_needs_no_display(tmp_path, monkeypatch):
    from motionscope.cli import main

    clip = tmp_path / "walk.npz"
    save_motion(walking_joints(frames=10), clip)
    shot = tmp_path / "headless.png"
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setenv("MOTIONSCOPE_CONFIG_DIR", str(tmp_path / "config"))
    assert main(["view", str(clip), "--headless", "--size", "640x400", "--frames", "3", "--screenshot", str(shot)]) == 0
    image = iio.imread(shot)
    assert image.shape[:2] == (400, 640) and image.std() > 20
    assert not (tmp_path / "config").exists()  # headless runs do not touch user settings
    assert main(["view", str(clip), "--headless"]) == 2  # nothing to show, no window to run


GLFW_SCRIPT = r"""
import sys
import glfw
from ui_helpers import walking_joints
from motionscope.engine.io import save_motion
from motionscope.viewer.ui.app import App
from motionscope.viewer.ui.platform_glfw import GlfwPlatform

platform = GlfwPlatform((640, 400), vsync=False)
app = App(platform, persist=False)
app.add_motion(walking_joints(frames=60), "walk")
for _ in range(3):
    app.step()
w = platform.window

def key(code, action):
    platform._on_key(w, code, 0, action, 0)
    app.step()

key(glfw.KEY_RIGHT, glfw.PRESS); key(glfw.KEY_RIGHT, glfw.RELEASE)
key(glfw.KEY_RIGHT, glfw.PRESS); key(glfw.KEY_RIGHT, glfw.RELEASE)
assert app.state.playback.frame == 2, app.state.playback.frame
key(glfw.KEY_2, glfw.PRESS); key(glfw.KEY_2, glfw.RELEASE)
assert app.viewports.preset_names[0] == "side"

# The callbacks the platform registered with glfw, called as glfw calls them.
on_drop, on_cursor = platform._on_drop, platform._on_cursor
on_button, on_scroll = platform._on_mouse_button, platform._on_scroll
save_motion(walking_joints(frames=20), sys.argv[1])
on_drop(w, [sys.argv[1]])
app.step()
app.wait_for_loads()
assert [it.name for it in app.state.items] == ["walk", "dropped.npz"], app.state.items

r = app.viewports.rects[0]
distance = app.viewports.cameras[0].distance
on_cursor(w, r.x + r.w / 2, r.y + r.h / 2); app.step()
on_scroll(w, 0.0, 3.0); app.step()
assert app.viewports.cameras[0].distance < distance
yaw = app.viewports.cameras[0].yaw
on_button(w, glfw.MOUSE_BUTTON_LEFT, glfw.PRESS, 0); app.step()
on_cursor(w, r.x + r.w / 2 + 80, r.y + r.h / 2); app.step()
on_button(w, glfw.MOUSE_BUTTON_LEFT, glfw.RELEASE, 0); app.step()
assert abs(app.viewports.cameras[0].yaw - yaw) > 10

# Resize: the next frames lay out and draw at the new size.
glfw.set_window_size(w, 800, 520)
for _ in range(20):
    app.step()
    if platform.framebuffer_size == (800, 520):
        break
image = app.capture()
assert image.shape == (520, 800, 3), image.shape
assert app.viewports.rects[0].w > 500

platform.request_close()
assert not app.step()
app.close()
print("glfw platform ok")
"""


def test_glfw_platform_events_resize_and_drop(xvfb, tmp_path):
    env = dict(
        os.environ, DISPLAY=xvfb, MOTIONSCOPE_CONFIG_DIR=str(tmp_path / "config"), PYTHONPATH=str(Path(__file__).parent)
    )
    env.pop("WAYLAND_DISPLAY", None)
    result = subprocess.run(
        [sys.executable, "-c", GLFW_SCRIPT, str(tmp_path / "dropped.npz")],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert "glfw platform ok" in result.stdout


def test_view_refuses_bad_arguments_naming_them(tmp_path, capsys):
    from motionscope.cli import main

    missing = tmp_path / "nope.bvh"
    assert main(["view", str(missing), "--headless", "--screenshot", str(tmp_path / "a.png")]) == 2
    assert f"{missing}: no such file" in capsys.readouterr().err
    clip = tmp_path / "walk.npz"
    save_motion(walking_joints(frames=10), clip)
    bad_body = tmp_path / "body.npz"
    bad_body.write_text("not a model")
    assert (
        main(["view", str(clip), "--body-model", str(bad_body), "--headless", "--screenshot", str(tmp_path / "a.png")])
        == 2
    )
    assert str(bad_body) in capsys.readouterr().err
    assert main(["view", str(clip), "--size", "12x34000", "--headless", "--frames", "1"]) == 2
    assert "--size" in capsys.readouterr().err


def test_headless_screenshot_json_reports_what_was_shown(tmp_path, monkeypatch, capsys):
    from motionscope.cli import main

    clip = tmp_path / "walk.npz"
    save_motion(walking_joints(frames=10), clip)
    broken = tmp_path / "broken.npz"
    broken.write_bytes(b"PK\x03\x04 not really a zip")
    monkeypatch.setenv("MOTIONSCOPE_CONFIG_DIR", str(tmp_path / "config"))
    shot = tmp_path / "s.png"
    assert (
        main(
            [
                "view",
                str(clip),
                str(broken),
                "--headless",
                "--size",
                "320x240",
                "--frames",
                "2",
                "--screenshot",
                str(shot),
                "--json",
            ]
        )
        == 2
    )  # one file could not be read: bad input
    import json

    out = json.loads(capsys.readouterr().out)
    assert out["screenshot"] == str(shot) and out["size"] == [320, 240]
    assert out["motions"] == [str(clip)]
    assert len(out["errors"]) == 1 and out["errors"][0].startswith(str(broken))
