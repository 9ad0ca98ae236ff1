"""A fit running on a worker thread while another thread (a screen) watches it converge.

    live = LiveFit.start(joints, joint_ids, fps, body_model, recipe="default")
    version, records = live.snapshot()   # None until the first iteration; then the
                                         # FitHistory.arrays() so far, copied
    live.stop()                          # ends it after the current iteration
    live.wait(); live.result             # a FitResult once finished (None when stopped)

The targets the fit sees (``target``: (T, F, 3) metres, NaN where missing, low-passed with
``lowpass_hz``) are prepared up front, so a viewer can show them before the first iteration.
The optimiser's history hook (``FitHistory.maybe_record``) publishes the records: at most
every ``PUBLISH_INTERVAL_S`` (a long clip's history is megabytes), always the first and the
last. Nothing here draws; ``viewer.ui.screens.fit_debugger`` only reads it.
"""

from __future__ import annotations

from typing import Any, Sequence, TYPE_CHECKING
import threading
import time

import numpy as np

from motionscope.engine.fitting.fit import FitResult
from motionscope.engine.fitting.history import FitHistory

if TYPE_CHECKING:
    from motionscope.engine.body_model import BodyModel
    from motionscope.engine.fitting.recipes import Recipe

#: A running fit hands its records to watchers at most this often, seconds.
PUBLISH_INTERVAL_S = 0.2


class FitStopped(Exception):
    """Raised inside the optimiser (from the history hook) when ``stop`` was asked for."""


class _PublishingHistory(FitHistory):
    """A ``FitHistory`` that publishes its records to its ``LiveFit`` and can stop the fit:
    ``fit_joints`` calls ``maybe_record`` every iteration, which is the hook."""

    def __init__(self, live: "LiveFit", *args: Any, **kwargs: Any):
        self._live = live
        self._published = 0.0
        super().__init__(*args, **kwargs)

    def maybe_record(self, iteration: int, joints: Any, error: Any, losses: dict[str, float]) -> None:
        if self._live._stop.is_set():
            raise FitStopped()
        super().maybe_record(iteration, joints, error, losses)
        self._live.iteration = int(iteration)
        now = time.perf_counter()
        if (
            self.iterations
            and self.iterations[-1] == iteration
            and (len(self.iterations) == 1 or now - self._published > PUBLISH_INTERVAL_S)
        ):
            self._published = now
            self._live._publish(self)


class LiveFit:
    """One fit on a worker thread (see the module docstring). Read-only attributes:

    recipe: the recipe's name; fps; fit_joint_ids (F,); target (T, F, 3) float32 metres, NaN
    where missing; max_iterations; iteration (the latest the optimiser reached); seconds (wall
    time once finished); error_message ("" unless the fit failed); result (``FitResult`` or
    None).
    """

    def __init__(self, recipe: Recipe, fps: float, fit_joint_ids: tuple[int, ...], target: np.ndarray):
        self.recipe = recipe.name
        self.max_iterations = int(recipe.max_iterations)
        self.fps = float(fps)
        self.fit_joint_ids = tuple(int(j) for j in fit_joint_ids)
        self.target = target
        self.iteration = 0
        self.seconds = 0.0
        self.error_message = ""
        self.result: FitResult | None = None
        self._lock = threading.Lock()
        self._records: dict | None = None
        self._version = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @classmethod
    def start(
        cls,
        joints: np.ndarray,
        joint_ids: Sequence[int],
        fps: float,
        body_model: BodyModel,
        recipe: str | Recipe = "default",
        lowpass_hz: float | None = None,
        fit_bones: bool = False,
        **recipe_overrides: Any,
    ) -> "LiveFit":
        """Start fitting ``joints`` (T, J, 3) metres (NaN = missing) with SMPL-X ids
        ``joint_ids``; arguments as ``fit_joints``. Returns at once; the fit runs on a daemon
        thread."""
        import torch

        from motionscope.engine.fitting import fit_joints, get_recipe
        from motionscope.engine.fitting.targets import prepare_targets

        rec = get_recipe(recipe, **recipe_overrides) if isinstance(recipe, str) else recipe
        targets = prepare_targets(
            joints, joint_ids, None, rec.fit_joint_ids, torch.device("cpu"), torch.float32, lowpass_hz, fps
        )
        target = np.where(targets.mask.numpy()[..., None], targets.joints.numpy(), np.nan).astype(np.float32)
        live = cls(rec, fps, targets.fit_ids, target)
        history = _PublishingHistory(
            live, target.shape[0], live.fit_joint_ids, rec.max_iterations, float(fps), recipe=rec.name
        )

        def work() -> None:
            t0 = time.perf_counter()
            try:
                live.result = fit_joints(
                    joints,
                    joint_ids,
                    fps,
                    body_model,
                    recipe=rec,
                    history=history,
                    lowpass_hz=lowpass_hz,
                    fit_bones=fit_bones,
                )
                live._publish(history)
            except FitStopped:
                history.finish()
                live._publish(history)
            except Exception as err:  # noqa: BLE001 - a watcher shows it; its thread keeps running
                live.error_message = f"{type(err).__name__}: {err}"
            live.seconds = time.perf_counter() - t0

        live._thread = threading.Thread(target=work, name=f"motionscope-fit-{rec.name}", daemon=True)
        live._thread.start()
        return live

    def _publish(self, history: FitHistory) -> None:
        if history.iterations:
            records = history.arrays()
            with self._lock:
                self._records = records
                self._version += 1

    def snapshot(self) -> tuple[int, dict | None]:
        """(version, the history arrays published so far or None): the version goes up with
        every publication, so a watcher copies only what is new."""
        with self._lock:
            return self._version, self._records

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def stop(self) -> None:
        """Ask the fit to end after its current iteration (its records so far are kept)."""
        self._stop.set()

    def wait(self, timeout: float = 120.0) -> None:
        if self._thread is not None:
            self._thread.join(timeout)
