"""The fit debugger: watch a joints -> SMPL-X fit converge, frame by frame and iteration by
iteration.

``FitRun`` is one fit's recorded optimisation (a ``motionscope fit --history`` file, or a fit
running on a worker thread right now); ``FitDebugger`` holds one or two of them (two: the
same input under two recipes, side by side, cameras linked) and the shown record. No imgui in
either, so tests drive them directly; ``panel(debugger)`` is the screen:

    debugger = FitDebugger.from_files(["walk.npz"])                   # walk.history.npz beside it
    debugger = FitDebugger.start(joints_motion, body, ["paper", "default"])   # live, off the UI thread
    app = App(platform, panels=[panel(debugger)], layout="side-by-side")

In each view: target joints (green skeleton), predicted fitting joints at the shown record
(orange), error vectors between them coloured by length (green 0 -> red at 10 cm), the
joint's name and error under the mouse. The panel: iteration slider per fit and play
through iterations, loss curves of every term with a cursor at the shown iteration, the
per-joint error of the current frame; above the timeline, a per-frame error strip (click a
frame to go there; the red triangle marks the worst).
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from imgui_bundle import imgui

from motionscope.engine.fitting.history import history_path, load_history
from motionscope.engine.fitting.live import LiveFit
from motionscope.engine.motion import Motion
from motionscope.engine.skeleton import SMPLX_JOINT_NAMES
from motionscope.viewer.scene import LinesNode, SkeletonNode
from motionscope.viewer.ui import actions as A
from motionscope.viewer.ui.panel import Panel
from motionscope.viewer.ui.probe import mark
from motionscope.viewer.ui.screens._fit_plots import joint_error_bars, loss_plots
from motionscope.viewer.ui.screens.registry import ScreenEntry
from motionscope.viewer.ui.strips import timeline_strip, u32, value_strip

TARGET_COLOUR = (0.30, 0.82, 0.45)
PREDICTED_COLOUR = (0.98, 0.55, 0.18)
#: Error vectors and strips are red at this error, metres.
ERROR_FULL = 0.10
#: Records shown per second when playing through iterations.
ITERATION_RATE = 8.0
HOVER_PX = 14.0
FIT_CHOICES = ("default", "paper", "both")


class FitRun:
    """One fit's records. Arrays as in ``engine.fitting.history``: ``iterations`` (R,),
    ``target`` (T, F, 3), ``joints`` (R, T, F, 3), ``error`` (R, T, F) metres, ``losses``
    (R, L) with ``loss_names``, ``joint_ids`` (F,). ``version`` goes up when records arrive."""

    def __init__(
        self, data: dict, name: str, result: Motion | None = None, source: str = "", live: LiveFit | None = None
    ):
        self.name = name
        self.result = result
        self.source = source
        self.version = 0
        #: The fit running now (``engine.fitting.live``), whose records ``refresh`` copies.
        self.live = live
        self._live_version = 0
        self._set(data)

    def _set(self, data: dict) -> None:
        self.recipe = str(data["recipe"])
        self.fps = float(data["fps"])
        self.iterations = np.asarray(data["iterations"], np.int64)
        self.joint_ids = tuple(int(j) for j in data["joint_ids"])
        self.target = np.asarray(data["target"], np.float32)
        self.joints = np.asarray(data["joints"], np.float32)
        self.error = np.asarray(data["error"], np.float32)
        self.loss_names = [str(n) for n in data["loss_names"]]
        self.losses = np.asarray(data["losses"], np.float64)
        self.version += 1

    # ------------------------------------------------------------------ files
    @classmethod
    def from_file(cls, path: str) -> "FitRun":
        """A fit result ``DIR/<stem>.npz`` (its history beside it), or a history file itself."""
        from motionscope.engine.io import load_motion

        path = str(path)
        result = None
        if path.endswith(".history.npz"):
            hist = path
        else:
            hist = history_path(path)
            if not Path(hist).exists():
                raise ValueError(f"{path}: no fit history beside it ({hist}); run 'motionscope fit --history'")
            result = load_motion(path)
        data = load_history(hist)
        if len(data["iterations"]) == 0:
            raise ValueError(f"{hist}: the history has no records")
        return cls(data, name=f"{Path(path).name.split('.')[0]} ({data['recipe']})", result=result, source=path)

    # ------------------------------------------------------------------ live
    @classmethod
    def start(
        cls,
        motion: Motion,
        body_model,
        recipe: str = "default",
        name: str | None = None,
        lowpass_hz: float | None = None,
        fit_bones: bool = False,
        **recipe_overrides,
    ) -> "FitRun":
        """Fit ``motion``'s joints (or its body's joints) live (``engine.fitting.live.LiveFit``);
        ``refresh`` brings in the records the optimiser has made. ``lowpass_hz``, ``fit_bones``:
        as in ``fit_joints``; the targets shown are then the filtered ones, the predicted joints
        the fitted skeleton's."""
        if not motion.has_joints:
            motion = motion.with_joints(body_model)
        live = LiveFit.start(
            motion.joints,
            motion.joint_ids,
            motion.fps,
            body_model,
            recipe,
            lowpass_hz=lowpass_hz,
            fit_bones=fit_bones,
            **recipe_overrides,
        )
        t, f = live.target.shape[:2]
        empty = {
            "recipe": live.recipe,
            "fps": motion.fps,
            "iterations": np.zeros(0, np.int64),
            "joint_ids": live.fit_joint_ids,
            "target": live.target,
            "joints": np.zeros((0, t, f, 3), np.float32),
            "error": np.zeros((0, t, f), np.float32),
            "loss_names": [],
            "losses": np.zeros((0, 0)),
        }
        stem = Path(str(motion.meta.get("source") or "joints")).name.split(".")[0]
        extras = ([f"low-pass {lowpass_hz:g} Hz"] if lowpass_hz is not None else []) + (["bones"] if fit_bones else [])
        return cls(empty, name=name or f"{stem} ({', '.join([live.recipe, *extras])})", live=live)

    def refresh(self) -> bool:
        """Take the records a live fit has published since the last call (on the UI thread);
        True when there were new ones."""
        if self.live is None:
            return False
        version, records = self.live.snapshot()
        if self.live.result is not None and self.result is None:
            self.result = self.live.result.to_motion()
        if version == self._live_version or records is None:
            return False
        self._live_version = version
        self._set(records)
        return True

    @property
    def running(self) -> bool:
        return self.live is not None and self.live.running

    @property
    def iteration(self) -> int:
        return self.live.iteration if self.live is not None else int(self.iterations[-1]) if len(self.iterations) else 0

    @property
    def max_iterations(self) -> int:
        return self.live.max_iterations if self.live is not None else 0

    @property
    def error_message(self) -> str:
        return self.live.error_message if self.live is not None else ""

    @property
    def seconds(self) -> float:
        return self.live.seconds if self.live is not None else 0.0

    def stop(self) -> None:
        if self.live is not None:
            self.live.stop()

    def wait(self, timeout: float = 120.0) -> None:
        if self.live is not None:
            self.live.wait(timeout)
            self.refresh()

    # ------------------------------------------------------------------ views
    @property
    def num_records(self) -> int:
        return len(self.iterations)

    @property
    def num_frames(self) -> int:
        return int(self.target.shape[0])

    def frame_error(self, record: int) -> np.ndarray:
        """(T,) mean joint error per frame at ``record``, metres (NaN: nothing observed)."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN frames stay NaN
            return np.nanmean(self.error[record], axis=1)

    def joint_names(self) -> list[str]:
        return [SMPLX_JOINT_NAMES[j] for j in self.joint_ids]

    def target_motion(self) -> Motion:
        """The targets as a joint motion (what the app's clock and camera follow)."""
        return Motion(
            fps=self.fps,
            joints=np.nan_to_num(self.target, nan=np.nan),
            joint_ids=self.joint_ids,
            meta={"source": self.source or self.name},
        )


class _FitView:
    """The scene nodes of one fit in one viewport, updated in place when the record changes."""

    def __init__(self, run: FitRun, viewport: int):
        self.run = run
        self.viewport = viewport
        self.record = max(run.num_records - 1, 0)
        #: Records there were when the view last looked (a live fit adds more).
        self.seen_records = run.num_records
        self.item_uid: int | None = None
        self.shown: tuple | None = None
        self.predicted = SkeletonNode(
            self._predicted(),
            run.joint_ids,
            color=PREDICTED_COLOUR,
            joint_color=(1.0, 0.75, 0.45),
            joint_radius=0.022,
            bone_radius=0.011,
            name="predicted",
        )
        self.errors = LinesNode.error_vectors(run.target, self._predicted(), ramp_length=ERROR_FULL, radius=0.005)

    def _predicted(self) -> np.ndarray:
        run = self.run
        if run.num_records == 0:
            return run.target.copy()
        return run.joints[min(self.record, run.num_records - 1)]

    def follow(self) -> None:
        """Take a live fit's new records; a view showing the newest record (the user has not
        moved its slider back) moves on to the newest again, to the last one when it ends."""
        self.run.refresh()
        if self.run.num_records != self.seen_records:
            if self.record >= self.seen_records - 1:
                self.record = max(self.run.num_records - 1, 0)
            self.seen_records = self.run.num_records
        self.sync()

    def sync(self) -> None:
        """Point the nodes at the shown record (re-upload only when it changed)."""
        key = (self.run.version, self.record)
        if key == self.shown:
            return
        self.shown = key
        pred = self._predicted()
        self.predicted.data = np.ascontiguousarray(pred, np.float32)
        self.predicted.touch()
        fresh = LinesNode.error_vectors(self.run.target, pred, ramp_length=ERROR_FULL, radius=0.005)
        self.errors.data = fresh.data
        self.errors.touch()


class FitDebugger:
    """One or two fits and what is shown of them."""

    def __init__(self, runs: list[FitRun] = ()):
        self.runs: list[FitRun] = []
        self.views: list[_FitView] = []
        self.playing_iterations = False
        #: The fraction of their records every fit is shown at (``set_progress``).
        self.progress = 1.0
        self.hovered: str | None = None
        self.set_runs(list(runs))

    def set_runs(self, runs: list[FitRun]) -> None:
        """Show these fits instead (none, one, or two side by side); running ones are stopped."""
        if len(runs) > 2:
            raise ValueError(f"the fit debugger shows one or two fits, got {len(runs)}")
        self.stop()
        self.runs = list(runs)
        self.views = [_FitView(run, i) for i, run in enumerate(self.runs)]
        self.progress = 1.0

    @classmethod
    def from_files(cls, paths: list[str]) -> "FitDebugger":
        return cls([FitRun.from_file(p) for p in paths])

    @classmethod
    def start(
        cls,
        motion: Motion,
        body_model,
        recipes=("default",),
        lowpass_hz: float | None = None,
        fit_bones: bool = False,
        **overrides,
    ) -> "FitDebugger":
        """One live run per recipe; ``fit_bones`` applies to the default recipe's (the paper's
        has no bone lengths)."""
        return cls(
            [
                FitRun.start(
                    motion, body_model, r, lowpass_hz=lowpass_hz, fit_bones=fit_bones and r == "default", **overrides
                )
                for r in recipes
            ]
        )

    @property
    def layout(self) -> str:
        return "side-by-side" if len(self.runs) == 2 else "single"

    def set_record(self, view: int, record: int) -> None:
        v = self.views[view]
        v.record = int(min(max(record, 0), max(v.run.num_records - 1, 0)))
        v.sync()

    def set_progress(self, fraction: float) -> None:
        """Show every fit at the same fraction of its recorded iterations (0 = start, 1 = end)."""
        self.progress = float(min(max(fraction, 0.0), 1.0))
        for i, v in enumerate(self.views):
            self.set_record(i, int(round(self.progress * max(v.run.num_records - 1, 0))))

    def advance(self, dt: float) -> None:
        """Play through iterations (called every frame); stops at the last record."""
        longest = max((v.run.num_records for v in self.views), default=0)
        if not self.playing_iterations or longest < 2:
            return
        self.set_progress(self.progress + dt * ITERATION_RATE / (longest - 1))
        if self.progress >= 1.0:
            self.playing_iterations = False

    def overlay(self, viewport: int) -> list:
        return [
            n for v in self.views if v.viewport == viewport or len(self.views) == 1 for n in (v.errors, v.predicted)
        ]

    def stop(self) -> None:
        for run in self.runs:
            run.stop()


# ---------------------------------------------------------------------- the panel
@dataclass(frozen=True)
class _Show:
    """Put each fit's targets in its viewport and hook its nodes into the scene."""

    screen: "_Screen"

    def apply(self, app) -> None:
        dbg = self.screen.debugger
        self.screen.app = app
        for uid in self.screen.item_uids:
            app.remove_item(uid)
        app.set_layout(dbg.layout)
        self.screen.item_uids = []
        for view in dbg.views:
            item = app.add_motion(view.run.target_motion(), view.run.name, viewport=view.viewport)
            item.colour = TARGET_COLOUR
            view.item_uid = item.uid
            self.screen.item_uids.append(item.uid)
            view.sync()
        if dbg.overlay not in app.overlays:
            app.overlays.append(dbg.overlay)
        app.state.playback.seek_frame(0)


@dataclass(frozen=True)
class _StartFit:
    """Read a joints file and fit it live with the given recipes (replaces what is shown)."""

    screen: "_Screen"
    path: str
    recipes: tuple[str, ...]

    def apply(self, app) -> None:
        from motionscope.engine.io import load_motion

        if not os.path.exists(self.path):
            raise ValueError(f"{self.path}: no such file")
        motion = load_motion(self.path, body_model=app.body_model)
        name = Path(self.path).name.split(".")[0]
        runs = [FitRun.start(motion, app.body_model, r, name=f"{name} ({r})") for r in self.recipes]
        self.screen.debugger.set_runs(runs)
        _Show(self.screen).apply(app)


class _Screen:
    def __init__(self, debugger: FitDebugger):
        self.debugger = debugger
        self.app = None
        self.installed = False
        self.item_uids: list[int] = []
        self.fit_path = ""
        self.fit_recipe = 0  # index into FIT_CHOICES

    def draw(self, state) -> list:
        dbg = self.debugger
        out: list = []
        if not self.installed:
            self.installed = True
            return [_Show(self)]
        out += self._fit_form()
        if not dbg.views:
            return out
        dbg.advance(imgui.get_io().delta_time)
        frame = state.playback.frame
        for i, view in enumerate(dbg.views):
            view.follow()
            self._fit_header(i, view, frame)
        imgui.separator()
        if imgui.button("Play iterations" if not dbg.playing_iterations else "Pause iterations"):
            if not dbg.playing_iterations and dbg.progress >= 1.0:
                dbg.set_progress(0.0)
            dbg.playing_iterations = not dbg.playing_iterations
        mark("fit.play_iterations")
        imgui.same_line()
        if imgui.button("First"):
            dbg.set_progress(0.0)
        mark("fit.first_iteration")
        imgui.same_line()
        if imgui.button("Last"):
            dbg.set_progress(1.0)
        mark("fit.last_iteration")
        if any(r.running for r in dbg.runs):
            imgui.same_line()
            if imgui.button("Stop fit"):
                dbg.stop()
            mark("fit.stop")
        loss_plots(dbg.views)
        joint_error_bars(dbg.views, frame)
        self._hover(state)
        out += self._strip(state)
        return out

    def _fit_form(self) -> list:
        """Fit a joints file now: path, recipe(s), Fit."""
        out: list = []
        flags = imgui.TreeNodeFlags_.default_open if not self.debugger.views else 0
        expanded = imgui.collapsing_header("Fit a joints file", flags)
        mark("fit.form")
        if expanded:
            imgui.set_next_item_width(-1)
            _, self.fit_path = imgui.input_text_with_hint("##fit_path", "joints file (.npz, .npy, .bvh)", self.fit_path)
            mark("fit.path")
            for k, choice in enumerate(FIT_CHOICES):
                if k:
                    imgui.same_line()
                if imgui.radio_button(f"{choice}##fit_recipe", self.fit_recipe == k):
                    self.fit_recipe = k
                mark(f"fit.recipe.{choice}")
            imgui.same_line()
            imgui.begin_disabled(not self.fit_path.strip())
            if imgui.button("Fit"):
                choice = FIT_CHOICES[self.fit_recipe]
                recipes = ("paper", "default") if choice == "both" else (choice,)
                out.append(_StartFit(self, self.fit_path.strip(), recipes))
            imgui.end_disabled()
            mark("fit.start")
            imgui.separator()
        return out

    def _fit_header(self, i: int, view: _FitView, frame: int) -> None:
        run = view.run
        imgui.push_id(f"fit{i}")
        r, g, b = PREDICTED_COLOUR
        imgui.text_colored(imgui.ImVec4(r, g, b, 1.0), run.name)
        if run.running:
            imgui.same_line()
            total = run.max_iterations or "?"
            imgui.text_disabled(f"running: iteration {run.iteration} / {total}")
        elif run.error_message:
            imgui.text_colored(imgui.ImVec4(1, 0.4, 0.4, 1), run.error_message)
        if run.num_records:
            rec = min(view.record, run.num_records - 1)
            it = int(run.iterations[rec])
            imgui.set_next_item_width(-1)
            changed, value = imgui.slider_int(
                "##record", rec, 0, max(run.num_records - 1, 0), f"iteration {it} (record {rec + 1}/{run.num_records})"
            )
            mark(f"fit.iteration.{i}", str(it))
            if changed:
                self.debugger.playing_iterations = False
                self.debugger.set_record(i, value)
            err = run.frame_error(rec)
            f = min(frame, run.num_frames - 1)
            total = float(np.nanmean(run.error[rec])) * 1e3
            imgui.text(f"MPJPE {total:.1f} mm   frame {f}: {err[f] * 1e3:.1f} mm")
            mark(f"fit.mpjpe.{i}", f"{total:.3f}")
            if run.loss_names:
                imgui.text_disabled("  ".join(f"{n} {run.losses[rec, k]:.4g}" for k, n in enumerate(run.loss_names)))
        else:
            imgui.text_disabled("waiting for the first iteration...")
        imgui.pop_id()

    def _hover(self, state) -> None:
        """Name (and error) of the joint under the mouse in a 3D view."""
        app, dbg = self.app, self.debugger
        dbg.hovered = None
        io = imgui.get_io()
        if app is None or io.want_capture_mouse:
            return
        mx, my = io.mouse_pos.x, io.mouse_pos.y
        for index, rect in enumerate(app.viewports.rects):
            if not rect.contains(mx, my):
                continue
            best = None
            for v in dbg.views:
                if len(dbg.views) > 1 and v.viewport != index:
                    continue
                run = v.run
                f = min(state.playback.frame, run.num_frames - 1)
                pred = v.predicted.data[min(f, v.predicted.num_frames - 1)]
                for kind, pts in (("predicted", pred), ("target", run.target[f])):
                    px = app.viewports.cameras[index].project(pts, (rect.w, rect.h))
                    d = np.hypot(px[:, 0] + rect.x - mx, px[:, 1] + rect.y - my)
                    d = np.where(np.isfinite(d), d, np.inf)
                    j = int(np.argmin(d))
                    if d[j] < HOVER_PX and (best is None or d[j] < best[0]):
                        rec = min(v.record, max(run.num_records - 1, 0))
                        err = run.error[rec, f, j] if run.num_records else np.nan
                        best = (d[j], kind, run.joint_names()[j], err, px[j] + (rect.x, rect.y))
            if best is not None:
                _, kind, name, err, p = best
                dbg.hovered = name
                fg = imgui.get_foreground_draw_list()
                fg.add_circle((float(p[0]), float(p[1])), 9.0, u32(1, 1, 1, 0.9), 0, 2.0)
                imgui.set_tooltip(
                    f"{name} ({kind})\nerror {err * 1e3:.1f} mm" if np.isfinite(err) else f"{name} ({kind})"
                )
            break

    def _strip(self, state) -> list:
        out: list = []
        dbg = self.debugger
        for i, v in enumerate(dbg.views):
            run = v.run
            if not run.num_records:
                continue
            rec = min(v.record, run.num_records - 1)
            with timeline_strip(self.app, f"fit{i}", 30.0, rows_above=len(dbg.views) - 1 - i) as axis:
                if axis is None:
                    continue
                x0, width = axis
                label = f"{run.recipe}: per-frame error at iteration {int(run.iterations[rec])}"
                clicked = value_strip(
                    f"fit.error_strip.{i}",
                    run.frame_error(rec),
                    state.playback.frame,
                    x0,
                    width,
                    30.0,
                    ERROR_FULL / 2,
                    label=label,
                )
                if clicked is not None:
                    out += [A.SetPlaying(False), A.SeekFrame(clicked)]
        return out


def panel(debugger: FitDebugger) -> Panel:
    """The fit debugger as a panel docked on the right of the app."""
    return Panel(SCREEN.title, _Screen(debugger).draw, dock="right")


SCREEN = ScreenEntry(
    "fit-debugger",
    "Fit debugger",
    "a joints -> SMPL-X fit, iteration by iteration (motionscope debug-fit)",
    panel,
    layout=lambda debugger: debugger.layout,
)

__all__ = ["FitRun", "FitDebugger", "panel", "SCREEN"]
