"""Central's recording in a process of its own, at a lower priority than the routing.

Recording a message to MCAP (decoding its payload, JSON, the chunk's compression) costs
30 to 90 us, and in realtime the controllers wait for their poses behind it: on two cores
the realtime demo's pose age p99 was 5.4 ms recording, 4.2 ms not. A
:class:`RecordingProcess` takes the same calls as the recorders of :mod:`ipc.record` and
:mod:`ipc.mcap` (``write``, ``close``), hands each record to a child process over a ZeroMQ
pair (a msgpack list: 2 to 3 us at central), and the child, niced, writes the file. The
order is kept (one pipe), nothing is dropped (central waits when the child is
``HWM_RECORDS`` behind), and the file is complete after :meth:`RecordingProcess.close`,
or when central dies (the child is told, drains what reached it, and closes the file).

Run by central: ``python -m ipc.recorder --input ENDPOINT --output FILE [...]``.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import importlib
import logging
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import msgpack
import zmq

from ipc.child import child_setup
from ipc.record import open_recorder
from ipc.schema import pack

log = logging.getLogger("ipc.recorder")

# The recording child runs this much nicer than central: routing and the control loop are
# served first, and it catches up in the idle moments of two cores.
RECORDER_NICE = 10
HWM_RECORDS = 100_000  # records on their way before central waits for the child
READY_TIMEOUT_S = 20.0  # for the child to start and open its file
CLOSE_TIMEOUT_S = 60.0  # for it to write what is left, and the file's summary
_READY, _CLOSED, _ERROR = b"ready", b"closed", b"error:"


class RecordingProcess:
    """An :class:`ipc.record.Recorder` whose writing is done by a
    child process; pass it as ``Central(record=...)``.

    Args:
        path: the recording (MCAP if it ends in ``.mcap``, else the ``.ipclog`` format).
        types: Python modules declaring message types, imported by the child so that an
            MCAP recording can name every field.
        log_time: an MCAP recording's log times, ``"wall"`` or ``"sim"`` (see
            :class:`ipc.mcap.McapRecorder`).
        annotate: annotators for an MCAP recording, as ``MODULE:NAME``.
        nice: how much nicer than this process the child runs.

    Raises:
        ValueError: the child could not start or open the file (its reason in the text).
    """

    def __init__(
        self,
        path: str | Path,
        *,
        types: Sequence[str] = (),
        log_time: str = "wall",
        annotate: Sequence[str] = (),
        nice: int = RECORDER_NICE,
    ) -> None:
        self.path = Path(path)
        self.count = 0
        self._dir = tempfile.mkdtemp(prefix="syn-rec-")
        self._ctx = zmq.Context()
        self._sock = self._ctx.socket(zmq.PAIR)
        self._sock.setsockopt(zmq.LINGER, 0)
        self._sock.setsockopt(zmq.SNDHWM, HWM_RECORDS)
        endpoint = f"ipc://{self._dir}/recorder"
        self._sock.bind(endpoint)
        command = [sys.executable, "-m", "ipc.recorder", "--input", endpoint, "--dir", self._dir]
        command += ["--output", str(self.path), "--types", ",".join(types)]
        command += ["--log-time", log_time]
        for spec in annotate:
            command += ["--annotate", spec]
        self._proc: subprocess.Popen | None = subprocess.Popen(
            command, stdin=subprocess.DEVNULL, preexec_fn=functools.partial(child_setup, nice)
        )
        self._lost = 0
        self._next_look = 0.0
        self._written: int | None = None  # what the child wrote, once it has said
        self.error = ""  # why the recording failed ("" while it has not)
        try:
            self._await(_READY, READY_TIMEOUT_S)
        except BaseException:
            self._stop_child()
            raise

    def _await(self, word: bytes, timeout: float) -> None:
        """Wait for the child's ``word``; its error or its exit raises ValueError."""
        assert self._proc is not None
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self._sock.poll(50):
                got = self._sock.recv()
                if got == word:
                    return
                raise ValueError(got[len(_ERROR) :].decode(errors="replace"))
            if self._proc.poll() is not None:
                raise ValueError(f"the recording process exited (code {self._proc.returncode})")
        raise ValueError(f"the recording process did not say {word.decode()!r} in {timeout} s")

    def write(
        self,
        kind: str,
        sender: str,
        topic: str,
        receivers: list[str],
        header: bytes = b"",
        payload: bytes = b"",
        at: float | None = None,
    ) -> None:
        """Hand one event to the child (``at``: when central routed it; default: now).
        Waits while the child is ``HWM_RECORDS`` behind; if the child is gone, the event is
        counted lost (:attr:`lost`) and logged."""
        frame = pack(
            [time.time() if at is None else at, kind, sender, topic, receivers, header, payload]
        )
        if self._hand(frame):
            self.count += 1
        else:
            self._lost += 1

    def _hand(self, frame: bytes) -> bool:
        """Send ``frame`` to the child, waiting while it is behind; False if it is gone."""
        now = time.monotonic()
        if now >= self._next_look and self._proc is not None:
            # A child that failed (a full disk) stops reading; what is handed meanwhile
            # would wait in the pipe for nobody: look at least twice a second.
            self._next_look = now + 0.5
            if self._sock.poll(0) or self._proc.poll() is not None:
                self._gone()
        while self._proc is not None:
            try:
                self._sock.send(frame, zmq.NOBLOCK)
                return True
            except zmq.Again:
                if self._proc.poll() is not None:
                    self._gone()
                    break
                self._sock.poll(100, zmq.POLLOUT)  # behind: wait for it
        return False

    def _gone(self) -> None:
        """The child stopped: its reason (and how much it wrote) if it said, else its exit."""
        assert self._proc is not None
        if self._sock.poll(1000):
            got = self._sock.recv()
            if got.startswith(_ERROR):
                written, _, why = got[len(_ERROR) :].decode(errors="replace").partition(":")
                self._written, self.error = int(written or 0), why
        self._proc.wait()
        self.error = self.error or f"the recording process exited (code {self._proc.returncode})"
        log.error("recording to %s failed: %s", self.path, self.error)
        self._proc = None

    @property
    def pid(self) -> int | None:
        """The recording process's pid (None once it is known to be gone)."""
        return self._proc.pid if self._proc is not None else None

    @property
    def lost(self) -> int:
        """Events not recorded: handed after the recording process had stopped, or handed
        and never written (it failed first)."""
        if self._written is None:
            return self._lost
        return self._lost + max(0, self.count - self._written)

    @property
    def written(self) -> int:
        """What the file holds: as the child said, once it has; what was handed, before."""
        return self.count if self._written is None else self._written

    def close(self) -> None:
        """Have the child write what is left and close the file; wait for it. A child that
        failed leaves :attr:`error` set (what was written before stays readable)."""
        if self._hand(b""):  # the end
            try:
                self._await(_CLOSED, CLOSE_TIMEOUT_S)
                self._written = self.count
            except ValueError as exc:
                self.error = self.error or str(exc)
                if self._written is None and ":" in self.error and self.error[0].isdigit():
                    written, _, why = self.error.partition(":")
                    self._written, self.error = int(written), why
                log.error("recording to %s failed: %s", self.path, self.error)
        self._stop_child()

    def _stop_child(self) -> None:
        if self._proc is not None:
            try:
                self._proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
            self._proc = None
        self._sock.close(0)
        self._ctx.term()
        shutil.rmtree(self._dir, ignore_errors=True)


def _open(args: argparse.Namespace) -> Any:
    """The recorder the child's arguments ask for (ValueError: a bad argument, named)."""
    for name in filter(None, args.types.split(",")):
        try:
            importlib.import_module(name)
        except ImportError as exc:
            raise ValueError(f"--types: cannot import {name!r}: {exc}") from None
    return open_recorder(args.output, log_time=args.log_time, annotate=args.annotate)


def main(argv: list[str] | None = None) -> int:
    """``python -m ipc.recorder``: write the records central sends until it says the end
    (or dies)."""
    parser = argparse.ArgumentParser(prog="ipc.recorder", description=__doc__.split("\n")[0])
    parser.add_argument("--input", required=True, help="the endpoint central bound")
    parser.add_argument(
        "--dir", default="", help="the endpoint's folder: removed if central dies first"
    )
    parser.add_argument("--output", required=True, help="the recording")
    parser.add_argument("--types", default="", help="modules declaring message types")
    parser.add_argument("--log-time", choices=("wall", "sim"), default="wall")
    parser.add_argument("--annotate", action="append", default=[], metavar="MODULE:NAME")
    args = parser.parse_args(argv)
    # Central handles a Ctrl-C (and closes us); its death reaches us as SIGTERM.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    orphaned = []
    signal.signal(signal.SIGTERM, lambda signum, frame: orphaned.append(signum))
    ctx = zmq.Context()
    sock = ctx.socket(zmq.PAIR)
    sock.setsockopt(zmq.LINGER, 2000)
    sock.connect(args.input)
    try:
        recorder = _open(args)
    except (ValueError, OSError) as exc:
        sock.send(_ERROR + str(exc).encode())
        sock.close()
        ctx.term()
        return 2
    sock.send(_READY)
    write = recorder.write
    written, failed = 0, ""
    try:
        while True:
            if not sock.poll(200):
                if orphaned:
                    break  # central is gone, and what reached us is written
                continue
            frame = sock.recv()
            if not frame:
                break
            at, *event = msgpack.unpackb(frame)
            try:
                write(*event, at=at)
            except OSError as exc:  # a full disk, say: what was written stays readable
                failed = f"writing {args.output}: {exc}"
                break
            written += 1
    finally:
        if not failed:
            try:
                recorder.close()
            except OSError as exc:
                failed = f"closing {args.output}: {exc}"
        if failed:
            print(f"ipc.recorder: {failed}", file=sys.stderr, flush=True)
        if not orphaned:
            word = _ERROR + f"{written}:{failed}".encode() if failed else _CLOSED
            with contextlib.suppress(zmq.ZMQError):
                sock.send(word, zmq.NOBLOCK)
        sock.close()
        ctx.term()
        if orphaned and args.dir:  # central, killed, could not remove its socket's folder
            shutil.rmtree(args.dir, ignore_errors=True)
    return 3 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
