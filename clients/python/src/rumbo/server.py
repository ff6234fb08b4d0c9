"""Starting rumbo's server binaries locally, for tests, examples and scripts.

>>> with start_server("rumbo-planner") as srv:
...     planner = Planner(srv.address)

The binary is looked up in ``bin_dir`` or, if not given, ``$RUMBO_BIN_DIR`` (either is
then the only place looked in); with neither, in ``target/debug`` of the nearest parent
of the working directory that has one, then on ``$PATH``. The server
listens on an ephemeral port of 127.0.0.1; its address is read from the
``listening on ADDR`` line it prints, and :func:`start_server` returns once its health
service answers SERVING. Each server gets its own temporary ``XDG_STATE_HOME``, so it
never reads or writes the user's state (the planner's map store).
"""

from __future__ import annotations

import atexit
import os
import shutil
import sys
import subprocess
import tempfile
import threading
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import IO, Optional, Union

import grpc

from rumbo._base import wait_serving

__all__ = ["Server", "start_server", "find_binary", "ServerError"]


_RUNNING: "set[Server]" = set()


def _stop_all() -> None:
    for server in list(_RUNNING):
        server.stop(timeout=2.0)


atexit.register(_stop_all)


def _die_with_parent(argv: list) -> list:
    """Linux: ``argv`` run through util-linux's ``setpriv --pdeathsig TERM``, so the kernel
    SIGTERMs the server if this process dies (e.g. pytest killed); elsewhere ``argv``.

    Not a ``preexec_fn``: that makes Python fork() instead of vfork(), and gRPC's fork
    handlers then hung a test run's fork forever (seen in the fixtures, grpcio 1.86)."""
    setpriv = shutil.which("setpriv")
    if sys.platform.startswith("linux") and setpriv:
        return [setpriv, "--pdeathsig", "TERM", "--", *argv]
    return argv


class ServerError(RuntimeError):
    """A server binary could not be found or did not start."""


def find_binary(name: str, bin_dir: Optional[Union[str, os.PathLike[str]]] = None) -> Path:
    """Where the binary ``name`` is: in ``bin_dir`` if given, else in ``$RUMBO_BIN_DIR``
    if set (either is then the only place looked in), else in ``target/debug`` of the
    nearest parent of the working directory that has one, else on ``$PATH``."""
    explicit = bin_dir if bin_dir is not None else os.environ.get("RUMBO_BIN_DIR") or None
    if explicit is not None:
        candidate = Path(explicit) / name
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return candidate
        raise ServerError(
            f"cannot find {name} at {candidate}. Build it (cargo build --workspace --bins) "
            "or point RUMBO_BIN_DIR (or bin_dir=) at the directory that holds it."
        )
    tried: list[str] = []
    for parent in [Path.cwd(), *Path.cwd().parents]:
        if (parent / "target" / "debug").is_dir():
            candidate = parent / "target" / "debug" / name
            tried.append(str(candidate))
            if candidate.is_file() and os.access(candidate, os.X_OK):
                return candidate
            break
    on_path = shutil.which(name)
    if on_path:
        return Path(on_path)
    raise ServerError(
        f"cannot find {name}; tried {tried or 'no target/debug'} and $PATH. Build it "
        "(cargo build --workspace --bins) or set RUMBO_BIN_DIR."
    )


class Server:
    """A running server process; stop it with :meth:`stop` (or use it as a context
    manager). ``address`` is its ``host:port``."""

    def __init__(self, name: str, process: subprocess.Popen[str], address: str,
                 state_dir: tempfile.TemporaryDirectory[str], stderr: IO[str]) -> None:  # fmt: skip
        self.name = name
        self.process = process
        self.address = address
        self._state_dir = state_dir
        self._stderr = stderr

    def stderr(self) -> str:
        """What the server has logged so far."""
        if self._stderr.closed:
            return ""
        self._stderr.flush()
        with open(self._stderr.name, encoding="utf-8", errors="replace") as f:
            return f.read()

    def stop(self, timeout: float = 10.0) -> int:
        """SIGTERM (the server drains), then SIGKILL after ``timeout`` s; returns the exit code."""
        _RUNNING.discard(self)
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        if not self._stderr.closed:
            self._stderr.close()
        try:
            os.unlink(self._stderr.name)
        except OSError:
            pass
        self._state_dir.cleanup()
        return self.process.returncode

    def __enter__(self) -> "Server":
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def __repr__(self) -> str:
        return f"Server({self.name!r}, address={self.address!r}, pid={self.process.pid})"


def start_server(
    name: str,
    args: Sequence[str] = (),
    *,
    bin_dir: Optional[Union[str, os.PathLike[str]]] = None,
    env: Optional[Mapping[str, str]] = None,
    timeout: float = 30.0,
) -> Server:
    """Starts ``name`` (e.g. ``"rumbo-planner"``) with ``--listen 127.0.0.1:0`` and
    ``args``, and waits (at most ``timeout`` s) until it serves."""
    binary = find_binary(name, bin_dir)
    state_dir = tempfile.TemporaryDirectory(prefix=f"{name}-state-")
    stderr = tempfile.NamedTemporaryFile("w+", prefix=f"{name}-", suffix=".log", delete=False)
    child_env = dict(os.environ)
    child_env["XDG_STATE_HOME"] = state_dir.name
    child_env.setdefault("RUST_LOG", "info")
    if env:
        child_env.update(env)
    process = subprocess.Popen(
        _die_with_parent([str(binary), "--listen", "127.0.0.1:0", *args]),
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=stderr,
        text=True,
        env=child_env,
    )
    server = Server(name, process, "", state_dir, stderr)
    _RUNNING.add(server)
    found = threading.Event()

    def read_stdout() -> None:
        assert process.stdout is not None
        for line in process.stdout:  # keeps draining, so the child never blocks
            if not found.is_set() and line.startswith("listening on "):
                server.address = line[len("listening on "):].strip()
                found.set()
        found.set()

    threading.Thread(target=read_stdout, name=f"{name}-stdout", daemon=True).start()
    started = time.monotonic()
    if not found.wait(timeout) or not server.address:
        code = process.poll()
        log = server.stderr()
        server.stop()
        raise ServerError(
            f"{name} did not print `listening on ADDR` within {timeout} s "
            f"(exit code {code}); stderr:\n{log}"
        )
    channel = grpc.insecure_channel(server.address)
    try:
        wait_serving(channel, timeout=max(1.0, timeout - (time.monotonic() - started)))
    except Exception as e:
        log = server.stderr()
        server.stop()
        raise ServerError(f"{name} at {server.address} is not serving: {e}; stderr:\n{log}") from e
    finally:
        channel.close()
    return server
