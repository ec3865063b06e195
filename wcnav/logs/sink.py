"""Logging off the control loop: a child process that owns the MCAP ``Writer``.

The run's process makes a record of each control step (``wcnav.logs.writer``) and hands it, with
the writer's other calls, to :class:`Sink`, which queues them and, at every flush (about once per
simulated second), sends the batch down a pipe in one write. The child (``python -m
wcnav.logs.sink FD ...``) encodes each step's messages from its record
(:class:`wcnav.logs.encoder.StepEncoder`, pickled into it once, before the first step) and replays
the calls on the ``mcap`` Writer — the messages' encoding, records, chunking, zstd, file I/O — on
the other core. The file is the one the in-process writer makes (tests/test_logs.py).

Durability is that of a chunk: what was flushed is on disk. If the run's process dies, the
child reads end-of-file and exits, leaving every flushed chunk and no footer, as a killed
in-process writer would (``wcnav info`` says so and reads the prefix). If the child cannot write
(a full disk), it cuts the file back to the end of the last chunk it wrote whole — a readable
prefix, and the room of the torn chunk given back for the run's other files — and says why on
its last line ("No space left on device [ENOSPC] ..."). The run goes on without its log (later
calls are dropped), and ``finish`` raises :class:`SinkError` with that line.

(A thread cannot do this: MuJoCo's step holds the GIL, so a Python thread would stall the loop.)
"""
from __future__ import annotations

import errno
import json
import os
import pickle
import signal
import struct
import subprocess
import sys
from pathlib import Path
from typing import Any

_LEN = struct.Struct("<Q")


class SinkError(RuntimeError):
    pass


def compression_type(name: str):
    """``zstd``, ``lz4`` or ``none`` as mcap's ``CompressionType``."""
    from mcap.writer import CompressionType
    return {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}[name]


def _jsonable(o):
    import numpy as np
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, (set, tuple)):
        return list(o)
    return str(o)


def dumps(obj) -> bytes:
    """The JSON encoding of the JSON topics (compact; numpy values as Python numbers)."""
    return json.dumps(obj, separators=(",", ":"), default=_jsonable).encode()


class Sink:
    """The mcap ``Writer`` calls the run log makes, carried out by a child process.

    ``file`` is an open binary file (the child writes through its descriptor); ids of schemas
    and channels are assigned here exactly as ``mcap.writer.Writer`` assigns them (1, 2, ...)
    and checked by the child."""

    def __init__(self, file, chunk_size: int, compression: str):
        self._path = getattr(file, "name", "?")
        fd = file.fileno()
        root = str(Path(__file__).resolve().parents[2])
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([root, *filter(None, [os.environ.get("PYTHONPATH")])]))
        self._proc = subprocess.Popen([sys.executable, "-m", "wcnav.logs.sink", str(fd), str(chunk_size), compression],
                                      stdin=subprocess.PIPE, stderr=subprocess.PIPE, pass_fds=(fd,), env=env,
                                      bufsize=0)
        try:    # Linux: room for a whole second's batch, so that a flush does not wait for the child
            import fcntl
            fcntl.fcntl(self._proc.stdin.fileno(), getattr(fcntl, "F_SETPIPE_SZ", 1031), 1 << 20)
        except (ImportError, OSError):
            pass
        self._calls: list = []
        self._schemas = self._channels = 0
        self.error: str | None = None        # why the child failed, once it has

    # -- the Writer API used by RunLogWriter
    def start(self, profile: str, library: str):
        self._calls.append(("start", profile, library))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        self._schemas += 1
        self._calls.append(("register_schema", self._schemas, name, encoding, data))
        return self._schemas

    def register_channel(self, topic: str, message_encoding: str, schema_id: int, metadata=None) -> int:
        self._channels += 1
        self._calls.append(("register_channel", self._channels, topic, message_encoding, schema_id, metadata or {}))
        return self._channels

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0):
        self._calls.append(("add_message", channel_id, log_time, data, publish_time, sequence))

    def set_encoder(self, enc) -> None:
        """The run's :class:`wcnav.logs.encoder.StepEncoder`, for the child to encode the steps with."""
        self._calls.append(("set_encoder", enc))

    def add_step(self, rec: tuple) -> None:
        """One control step's record; the child encodes its messages (the record must not change afterwards)."""
        self._calls.append(("add_step", rec))

    def add_metadata(self, name: str, data: dict):
        self._calls.append(("add_metadata", name, dict(data)))

    def add_attachment(self, create_time: int, log_time: int, name: str, media_type: str, data: bytes):
        self._calls.append(("add_attachment", create_time, log_time, name, media_type, data))

    def flush(self):
        """Close the chunk in progress and write everything so far (in the child)."""
        self._calls.append(("flush",))
        self._send()

    def finish(self):
        """Summary and footer; waits for the child to finish the file. Raises :class:`SinkError`
        if the child failed (now or earlier)."""
        self._calls.append(("finish",))
        self._send()
        try:
            self._proc.stdin.close()
        except OSError:
            pass
        code = self._proc.wait()
        if self.error is None and code != 0:
            self.error = self._failure(self._proc.stderr.read().decode(errors="replace"), code)
        self._proc.stderr.close()
        if self.error is not None:
            raise SinkError(self.error)

    def abandon(self):
        """Stop the child without finishing the file (it keeps what was flushed)."""
        if self._proc.poll() is None:
            try:
                self._proc.stdin.close()
            except OSError:
                pass
            self._proc.wait()
        self._proc.stderr.close()

    def _send(self):
        if self.error is not None:           # the child is gone: the rest of the log is dropped
            self._calls = []
            return
        data = pickle.dumps(self._calls, protocol=pickle.HIGHEST_PROTOCOL)
        self._calls = []
        # a frame goes down whole: a Ctrl-C in the middle of the write would leave half a frame in
        # the pipe and the child out of step, so SIGINT waits until the write is done
        masked = hasattr(signal, "pthread_sigmask")
        if masked:
            old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            self._proc.stdin.write(_LEN.pack(len(data)) + data)
        except OSError:                  # the child is gone (broken pipe): finish() says why
            code = self._proc.wait()
            self.error = self._failure(self._proc.stderr.read().decode(errors="replace"), code)
        finally:
            if masked:
                signal.pthread_sigmask(signal.SIG_SETMASK, old)

    def _failure(self, err: str, code: int) -> str:
        last = err.strip().splitlines()[-1] if err.strip() else f"exit status {code}"
        return f"{self._path}: the log writer process failed: {last}"


def _serve(fd: int, chunk_size: int, compression: str) -> int:
    # Ctrl-C reaches the whole process group: the run's process decides (it closes the log)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    f = os.fdopen(fd, "wb")
    whole = [0]                          # where the last chunk written whole ends
    try:
        code = _replay(f, chunk_size, compression, whole)
        f.flush()                        # (a failure here leaves the descriptor open to cut)
        f.close()
        return code
    except OSError as e:
        # cut back to the last whole chunk (a readable prefix; the torn chunk's room given back)
        good = whole[0]
        try:
            os.ftruncate(fd, good)
        except OSError:
            pass
        name = errno.errorcode.get(e.errno, str(e.errno)) if e.errno else type(e).__name__
        sys.stderr.write(f"{e.strerror or e} [{name}] while writing the log; it keeps its first {good} bytes "
                         "(every chunk written before)\n")
        sys.stderr.flush()
        os._exit(1)                      # not through close(): the buffered rest cannot be written


def _replay(f, chunk_size: int, compression: str, whole: list) -> int:
    from mcap.writer import Writer

    inp = sys.stdin.buffer
    w = Writer(f, chunk_size=chunk_size, compression=compression_type(compression))
    enc: Any = None                      # the run's StepEncoder (set_encoder, before the first step)
    while True:
        head = inp.read(_LEN.size)
        n = _LEN.unpack(head)[0] if len(head) == _LEN.size else -1
        body = inp.read(n) if n >= 0 else b""
        if len(body) != n:
            return 0                     # the run's process is gone: keep what was flushed, no footer
        for name, *args in pickle.loads(body):
            if name == "add_step":
                enc.encode(w, args[0])
            elif name == "set_encoder":
                enc = args[0]
            elif name in ("register_schema", "register_channel"):
                want, *rest = args
                got = getattr(w, name)(*rest)
                if got != want:
                    raise SinkError(f"{name}: id {got}, expected {want}")
            elif name == "finish":
                w.finish()
                return 0
            else:
                getattr(w, name)(*args)
                if name == "flush":
                    f.flush()
                    whole[0] = f.tell()


if __name__ == "__main__":
    sys.exit(_serve(int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]))
