"""Camera frames rendered on a thread of their own, off the control tick's path.

A 480x640 frame takes most of a real-time control step to render here (Mesa's software
rasteriser); rendered inside the tick, it makes a step that shares the CPU with the policy run
late. :class:`FrameThread` takes a copy of the state a frame shows (:class:`FrameState`, a few
hundred floats), gives the tick back at once, and renders that state on its own thread, with its
own ``MjData`` and GL context, into the same picture the sim would have rendered (mujoco's
rendering calls release the GIL, so the tick's thread runs meanwhile). What it rendered it hands
to ``deliver`` on its thread. One frame is rendered at a time and one waits: a newer state
replaces the one waiting, which is counted in :attr:`FrameThread.dropped`.
"""

from __future__ import annotations

import atexit
import threading
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Final, Generic, Protocol, TypeVar

import mujoco
import numpy as np

from acorn.errors import SimError
from acorn.sim.config import SimConfig

Key = TypeVar("Key")

#: Camera the observation image comes from.
TOP_CAMERA: Final = "top"

#: How long :meth:`FrameThread.render` and :meth:`FrameThread.drain` wait for the thread [s].
WAIT_S: Final = 10.0


@dataclass(frozen=True)
class FrameState:
    """What a frame shows: the positions of every joint and mocap body (copies)."""

    qpos: np.ndarray
    mocap_pos: np.ndarray
    mocap_quat: np.ndarray

    @classmethod
    def of(cls, data: mujoco.MjData) -> FrameState:
        return cls(data.qpos.copy(), data.mocap_pos.copy(), data.mocap_quat.copy())


class Frames(Protocol):
    """What renders frames off the control tick's path (:class:`FrameThread`,
    :class:`acorn.sim.frame_process.FrameProcess`), keyed by the caller's int (the sim stage: a stamp)."""

    def submit(self, key: int, state: FrameState) -> None: ...
    def render(self, state: FrameState) -> np.ndarray: ...
    def drain(self) -> None: ...
    def take_dropped(self) -> int: ...
    def close(self) -> None: ...


def render_state(model: mujoco.MjModel, data: mujoco.MjData, renderer: mujoco.Renderer, state: FrameState) -> np.ndarray:
    """The top camera's ``(H, W, 3)`` uint8 frame of ``state``, through ``data`` (overwritten)."""
    data.qpos[:] = state.qpos
    data.mocap_pos[:] = state.mocap_pos
    data.mocap_quat[:] = state.mocap_quat
    mujoco.mj_forward(model, data)  # every position-dependent quantity the scene reads
    renderer.update_scene(data, camera=TOP_CAMERA)
    return np.asarray(renderer.render())


def make_renderer(model: mujoco.MjModel, config: SimConfig) -> mujoco.Renderer:
    """A renderer of ``config``'s size and quality for ``model``, its GL context current in the
    calling thread (only that thread may render with it)."""
    height, width = config.image_height, config.image_width
    visual = model.vis
    # The offscreen buffer must hold the frame; the model asks for 640x480 only.
    visual.global_.offwidth = max(int(visual.global_.offwidth), width)
    visual.global_.offheight = max(int(visual.global_.offheight), height)
    fast = config.render_quality == "fast"
    if fast:
        # Read when the GL context is made: no multisampling, no shadow map.
        visual.quality.offsamples = 0
        visual.quality.shadowsize = 0
    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    except Exception as error:  # GL context creation errors come in several types
        raise SimError(
            f"cannot create a {width}x{height} MuJoCo renderer ({error}); headless rendering needs "
            "MUJOCO_GL=egl and Debian's libegl1 libegl-mesa0 libgl1-mesa-dri (see `make setup`)"
        ) from error
    if fast:
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
    return renderer


def _close_at_exit(frames: weakref.ref[FrameThread[Any]]) -> None:
    alive = frames()
    if alive is not None:
        alive.close()


class FrameThread(Generic[Key]):
    """See the module docstring. ``deliver(key, frame)`` runs on the frame thread; ``Key`` is what
    the caller tags a frame with (the sim stage: its stamp in ns)."""

    def __init__(
        self, model: mujoco.MjModel, config: SimConfig, deliver: Callable[[Key, np.ndarray], None], *,
        setup: Callable[[], object] | None = None,
    ) -> None:
        """``setup`` runs first on the new thread (its scheduling: the renderer's own threads,
        Mesa's, are started after it and inherit it)."""
        self._setup = setup
        self._model = model
        self._config = config
        self._deliver = deliver
        self._data = mujoco.MjData(model)
        self._lock = threading.Condition()
        self._waiting: tuple[Key, FrameState] | None = None  # the next frame to render
        self._busy = False  # a frame is being rendered or delivered
        self._closed = False
        self._error: BaseException | None = None
        self._wanted: FrameState | None = None  # render(): a frame the caller waits for
        self._result: np.ndarray | None = None
        self.dropped = 0  # frames replaced while waiting, since the last take_dropped()
        self._thread = threading.Thread(target=self._run, name="frames", daemon=True)
        self._ready = threading.Event()
        self._thread.start()
        self._ready.wait(WAIT_S)
        self._raise_error()

    def submit(self, key: Key, state: FrameState) -> None:
        """Render ``state`` and deliver it with ``key``, without waiting."""
        with self._lock:
            self._raise_error()
            if self._waiting is not None:
                self.dropped += 1
            self._waiting = (key, state)
            self._lock.notify_all()

    def render(self, state: FrameState) -> np.ndarray:
        """The frame of ``state``, waiting for it (rendered before a submitted one that waits)."""
        with self._lock:
            self._raise_error()
            self._wanted, self._result = state, None
            self._lock.notify_all()
            if not self._lock.wait_for(lambda: self._result is not None or self._error is not None, WAIT_S):
                raise SimError(f"the frame thread rendered no frame within {WAIT_S:g} s")
            self._raise_error()
            frame, self._result = self._result, None
            assert frame is not None
            return frame

    def drain(self) -> None:
        """Wait until every submitted frame is delivered."""
        with self._lock:
            if not self._lock.wait_for(lambda: (self._waiting is None and not self._busy) or self._error is not None, WAIT_S):
                raise SimError(f"the frame thread delivered no frame within {WAIT_S:g} s")
            self._raise_error()

    def take_dropped(self) -> int:
        """Frames dropped since the last call."""
        with self._lock:
            dropped, self.dropped = self.dropped, 0
            return dropped

    def close(self) -> None:
        """Stop the thread (after the frame it renders) and release its GL context."""
        with self._lock:
            self._closed = True
            self._lock.notify_all()
        self._thread.join(WAIT_S)

    # -- the frame thread -----------------------------------------------------------------------

    def _raise_error(self) -> None:
        if self._error is not None:
            raise SimError(f"the frame thread failed: {self._error}") from self._error

    def _frame(self, renderer: mujoco.Renderer, state: FrameState) -> np.ndarray:
        return render_state(self._model, self._data, renderer, state)

    def _run(self) -> None:
        try:
            if self._setup is not None:
                self._setup()
            renderer = make_renderer(self._model, self._config)
        except BaseException as error:
            self._error = error
            self._ready.set()
            return
        # After the renderer made its GL context, so it runs before mujoco.egl's eglTerminate.
        atexit.register(_close_at_exit, weakref.ref(self))
        self._ready.set()
        try:
            while True:
                with self._lock:
                    self._lock.wait_for(lambda: self._closed or self._wanted is not None or self._waiting is not None)
                    if self._closed:
                        return
                    wanted, job = self._wanted, self._waiting
                    self._wanted = None
                    if wanted is None:
                        self._waiting = None
                    self._busy = True
                try:
                    if wanted is not None:
                        frame = self._frame(renderer, wanted)
                        with self._lock:
                            self._result = frame
                            self._lock.notify_all()
                    elif job is not None:
                        self._deliver(job[0], self._frame(renderer, job[1]))
                finally:
                    with self._lock:
                        self._busy = False
                        self._lock.notify_all()
        except BaseException as error:
            with self._lock:
                self._error = error
                self._lock.notify_all()
        finally:
            renderer.close()
