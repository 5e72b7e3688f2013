"""Camera frames rendered and sent by a process of their own, off the control tick's process.

A frame rendered on a thread of the sim's own (:class:`acorn.sim.frames.FrameThread`) still
shares the sim's interpreter: what the thread does in Python, and rclpy's ``publish`` of a 921 KB
Image, which holds the interpreter lock for 1-4 ms, delays the tick's thread by as much
(measured: docs/results/realtime/README.md). :class:`FrameProcess` moves the renderer and the
frame's delivery into a child process: the tick writes a frame's state (:class:`FrameState`, a
few hundred bytes) into a pipe and goes on; the child renders it with its own model, ``MjData``
and GL context (the same picture, bit for bit) and hands it to a *deliverer* made in the child
from a ``"module:function"`` name and JSON arguments (the sim node's publishes a sensor_msgs/Image;
:func:`save_frames` writes ``.npy`` files). The child reports each frame delivered or dropped back
through a second pipe, read by the parent whenever it submits, renders or drains.

One frame is rendered at a time; of the states waiting when the child is free, the newest is
rendered and the others are dropped (:meth:`FrameProcess.take_dropped`), as FrameThread does.
The child leaves an inherited SCHED_FIFO (:func:`acorn.deploy.scheduling.use_background_thread`)
and runs at the nice value it is given (under SCHED_IDLE when told so). A child that fails or
exits is reported by the parent's next call as a :class:`~acorn.errors.SimError` with its exit
status (its traceback is on the stderr it shares with the parent).
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import select
import signal
import struct
import subprocess
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any, Final

import mujoco
import numpy as np

from acorn.errors import SimError
from acorn.sim.config import SimConfig
from acorn.sim.frames import FrameState, make_renderer, render_state
from acorn.sim.tasks import task_spec

#: How long the parent waits for the child to start (imports, model, GL context, deliverer) [s].
START_WAIT_S: Final = 60.0
#: How long :meth:`FrameProcess.render` and :meth:`FrameProcess.drain` wait for the child [s].
WAIT_S: Final = 10.0

# Records on both pipes: kind (u8), key (i64), payload length (u32), then the payload.
_HEADER = struct.Struct("<BqI")
# parent -> child
_SUBMIT, _RENDER, _CLOSE = 1, 2, 3
# child -> parent
_READY, _DELIVERED, _DROPPED, _FRAME, _ERROR = 11, 12, 13, 14, 15

#: What the child calls with each frame: ``deliver(key, frame)``; made by a factory
#: ``factory(**arguments) -> (deliver, close)``.
Deliverer = tuple[Callable[[int, np.ndarray], None], Callable[[], None]]


def _state_bytes(state: FrameState) -> bytes:
    return np.concatenate([state.qpos, state.mocap_pos.reshape(-1), state.mocap_quat.reshape(-1)]).astype("<f8").tobytes()


def _state_of(payload: bytes, model: mujoco.MjModel) -> FrameState:
    values = np.frombuffer(payload, dtype="<f8")
    nq, nmocap = model.nq, model.nmocap
    if values.size != nq + 7 * nmocap:
        raise SimError(f"a frame state of {values.size} values; this model needs {nq + 7 * nmocap}")
    return FrameState(values[:nq].copy(), values[nq:nq + 3 * nmocap].reshape(nmocap, 3).copy(),
                      values[nq + 3 * nmocap:].reshape(nmocap, 4).copy())


class _Pipe:
    """Records over one pipe end: ``send`` whole records, ``receive`` one (waiting up to a time)."""

    def __init__(self, fd: int) -> None:
        self.fd = fd
        self._buffer = bytearray()

    def send(self, kind: int, key: int = 0, payload: bytes = b"") -> None:
        view = memoryview(_HEADER.pack(kind, key, len(payload)) + payload)
        while view:
            written = os.write(self.fd, view)
            view = view[written:]

    def receive(self, timeout_s: float | None) -> tuple[int, int, bytes] | None:
        """The next record; None when none came within ``timeout_s`` (0: only one already here).

        Raises:
            EOFError: the other end closed.
        """
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            record = self._take()
            if record is not None:
                return record
            left = None if deadline is None else max(0.0, deadline - time.monotonic())
            ready, _, _ = select.select([self.fd], [], [], left)
            if not ready:
                return None
            chunk = os.read(self.fd, 1 << 20)
            if not chunk:
                raise EOFError
            self._buffer += chunk

    def _take(self) -> tuple[int, int, bytes] | None:
        if len(self._buffer) < _HEADER.size:
            return None
        kind, key, length = _HEADER.unpack_from(self._buffer)
        end = _HEADER.size + length
        if len(self._buffer) < end:
            return None
        payload = bytes(self._buffer[_HEADER.size:end])
        del self._buffer[:end]
        return kind, key, payload


class FrameProcess:
    """See the module docstring. ``delivered(key)`` runs in the parent (in the call that read
    the child's report) for each frame the child delivered; ``deliverer`` is the child's
    factory, ``"module:function"``, called with ``arguments``."""

    def __init__(
        self, config: SimConfig, deliverer: str, arguments: dict[str, Any] | None = None, *,
        delivered: Callable[[int], None] | None = None, nice: int = 0, idle: bool = False,
    ) -> None:
        self._delivered = delivered
        self._shape = (config.image_height, config.image_width, 3)
        self.dropped = 0  # frames dropped since the last take_dropped()
        self._submitted = 0  # frames submitted ...
        self._accounted = 0  # ... and reported delivered or dropped
        self._frame: np.ndarray | None = None
        requests_read, requests_write = os.pipe()
        reports_read, reports_write = os.pipe()
        command = [sys.executable, "-m", "acorn.sim.frame_process", "--config", json.dumps(asdict(config)),
                   "--deliverer", deliverer, "--arguments", json.dumps(arguments or {}), "--nice", str(int(nice)),
                   *(["--idle"] if idle else []),
                   "--requests", str(requests_read), "--reports", str(reports_write)]
        try:
            self._child = subprocess.Popen(command, pass_fds=(requests_read, reports_write), stdin=subprocess.DEVNULL)
        finally:
            os.close(requests_read)
            os.close(reports_write)
        self._requests = _Pipe(requests_write)
        self._reports = _Pipe(reports_read)
        os.set_blocking(requests_write, False)  # a tick never waits for the child (see submit)
        self._closed = False
        self._expect(_READY, START_WAIT_S, "started")

    @property
    def pid(self) -> int:
        """The child's process id."""
        return self._child.pid

    def submit(self, key: int, state: FrameState) -> None:
        """Render ``state`` and deliver it with ``key``, without waiting."""
        self._read_reports(0.0)
        try:
            self._requests.send(_SUBMIT, key, _state_bytes(state))
        except BlockingIOError:
            raise SimError(f"the frame process (pid {self.pid}) has taken no frame for "
                           f"{self._submitted - self._accounted} submits: it is stuck") from None
        except BrokenPipeError:
            raise self._gone() from None
        self._submitted += 1

    def render(self, state: FrameState) -> np.ndarray:
        """The frame of ``state``, waiting for it (rendered before the submitted ones that wait)."""
        self._send_blocking(_RENDER, 0, _state_bytes(state))
        self._frame = None
        deadline = time.monotonic() + WAIT_S
        while self._frame is None:
            if not self._read_reports(max(0.0, deadline - time.monotonic())):
                raise SimError(f"the frame process (pid {self.pid}) rendered no frame within {WAIT_S:g} s")
        frame, self._frame = self._frame, None
        return frame

    def drain(self) -> None:
        """Wait until every submitted frame is delivered or dropped."""
        deadline = time.monotonic() + WAIT_S
        while self._accounted < self._submitted:
            if not self._read_reports(max(0.0, deadline - time.monotonic())):
                raise SimError(f"the frame process (pid {self.pid}) delivered no frame within {WAIT_S:g} s "
                               f"({self._submitted - self._accounted} outstanding)")

    def take_dropped(self) -> int:
        """Frames dropped since the last call (reported so far: :meth:`drain` first for all)."""
        self._read_reports(0.0)
        dropped, self.dropped = self.dropped, 0
        return dropped

    def close(self) -> None:
        """Stop the child (after the frame it renders) and wait for it to exit."""
        if self._closed:
            return
        self._closed = True
        try:
            self._send_blocking(_CLOSE)
        except SimError:
            pass
        try:
            self._child.wait(WAIT_S)
        except subprocess.TimeoutExpired:
            self._child.kill()
            self._child.wait()
        os.close(self._requests.fd)
        os.close(self._reports.fd)

    def __enter__(self) -> FrameProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- the parent's side of the pipes ------------------------------------------------------

    def _send_blocking(self, kind: int, key: int = 0, payload: bytes = b"") -> None:
        os.set_blocking(self._requests.fd, True)
        try:
            self._requests.send(kind, key, payload)
        except BrokenPipeError:
            raise self._gone() from None
        finally:
            os.set_blocking(self._requests.fd, False)

    def _gone(self) -> SimError:
        try:
            code = self._child.wait(WAIT_S)
        except subprocess.TimeoutExpired:
            code = None
        return SimError(f"the frame process (pid {self.pid}) exited with status {code}; its error is on "
                        "the node's stderr")

    def _read_reports(self, timeout_s: float) -> bool:
        """Handle the reports that came within ``timeout_s``; whether there was one."""
        got = False
        while True:
            try:
                record = self._reports.receive(timeout_s if not got else 0.0)
            except EOFError:
                raise self._gone() from None
            if record is None:
                return got
            got = True
            kind, key, payload = record
            if kind == _DELIVERED:
                self._accounted += 1
                if self._delivered is not None:
                    self._delivered(key)
            elif kind == _DROPPED:
                self._accounted += 1
                self.dropped += 1
            elif kind == _FRAME:
                self._frame = np.frombuffer(payload, dtype=np.uint8).reshape(self._shape).copy()
            elif kind == _ERROR:
                raise SimError(f"the frame process (pid {self.pid}) failed: {payload.decode(errors='replace')}")

    def _expect(self, kind: int, timeout_s: float, what: str) -> None:
        try:
            record = self._reports.receive(timeout_s)
        except EOFError:
            raise self._gone() from None
        if record is None:
            self.close()
            raise SimError(f"the frame process (pid {self.pid}) had not {what} within {timeout_s:g} s")
        if record[0] == _ERROR:
            self.close()
            raise SimError(f"the frame process (pid {self.pid}) failed: {record[2].decode(errors='replace')}")
        if record[0] != kind:
            raise SimError(f"the frame process (pid {self.pid}) sent record {record[0]}, expected {kind}")


def save_frames(directory: str) -> Deliverer:
    """A deliverer that writes each frame to ``<directory>/<key>.npy`` (for tests and inspection)."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)

    def deliver(key: int, frame: np.ndarray) -> None:
        np.save(out / f"{key}.npy", frame)

    return deliver, lambda: None


# -- the child ---------------------------------------------------------------------------------


def _load(name: str) -> Callable[..., Deliverer]:
    module, _, function = name.partition(":")
    if not module or not function:
        raise SimError(f"a deliverer is named 'module:function', got {name!r}")
    factory = getattr(importlib.import_module(module), function, None)
    if not callable(factory):
        raise SimError(f"{module} has no function {function!r} to make a frame deliverer")
    return factory  # type: ignore[no-any-return]


def _serve(config: SimConfig, deliverer: str, arguments: dict[str, Any], requests: _Pipe, reports: _Pipe) -> None:
    model = mujoco.MjModel.from_xml_path(str(task_spec(config.task).joint_model_xml))
    data = mujoco.MjData(model)
    renderer = make_renderer(model, config)
    deliver, close = _load(deliverer)(**arguments)

    def frame(state: FrameState) -> np.ndarray:
        return render_state(model, data, renderer, state)

    reports.send(_READY)
    try:
        while True:
            try:
                first = requests.receive(None)
            except EOFError:
                return
            assert first is not None
            waiting = [first]
            while (more := requests.receive(0.0)) is not None:
                waiting.append(more)
            newest: tuple[int, bytes] | None = None
            for kind, key, payload in waiting:
                if kind == _CLOSE:
                    return
                if kind == _RENDER:
                    reports.send(_FRAME, 0, np.ascontiguousarray(frame(_state_of(payload, model))).tobytes())
                elif kind == _SUBMIT:
                    if newest is not None:
                        reports.send(_DROPPED, newest[0])
                    newest = (key, payload)
            if newest is not None:
                deliver(newest[0], frame(_state_of(newest[1], model)))
                reports.send(_DELIVERED, newest[0])
    finally:
        close()
        renderer.close()


def main(argv: Sequence[str] | None = None) -> int:
    """The child: ``python -m acorn.sim.frame_process`` (started by :class:`FrameProcess`)."""
    parser = argparse.ArgumentParser(prog="acorn.sim.frame_process", description=__doc__.split("\n")[0])
    parser.add_argument("--config", required=True, help="the SimConfig as JSON")
    parser.add_argument("--deliverer", required=True, help="module:function making (deliver, close)")
    parser.add_argument("--arguments", default="{}", help="the deliverer factory's keyword arguments as JSON")
    parser.add_argument("--nice", type=int, default=0, help="this process's nice value")
    parser.add_argument("--idle", action="store_true", help="run under SCHED_IDLE (it never preempts the tick on waking)")
    parser.add_argument("--requests", type=int, required=True, help="fd of the requests pipe")
    parser.add_argument("--reports", type=int, required=True, help="fd of the reports pipe")
    args = parser.parse_args(argv)
    # A Ctrl-C reaches the whole process group: the parent closes this child itself (its frames
    # first); the child also ends when the parent's end of the requests pipe closes.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    requests, reports = _Pipe(args.requests), _Pipe(args.reports)
    try:
        from acorn.deploy.scheduling import use_background_thread, use_idle_scheduling, use_niceness

        use_background_thread()
        if args.nice:
            use_niceness(args.nice)
        if args.idle and (refused := use_idle_scheduling()):
            print(f"acorn.sim.frame_process: {refused}; rendering under normal scheduling", file=sys.stderr, flush=True)
        _serve(SimConfig(**json.loads(args.config)), args.deliverer, json.loads(args.arguments), requests, reports)
    except BaseException as error:
        traceback.print_exc()
        try:
            reports.send(_ERROR, 0, f"{type(error).__name__}: {error}".encode())
        except OSError:
            pass
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
