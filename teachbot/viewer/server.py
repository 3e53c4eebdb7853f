"""Start, find and stop meshcat servers.

`start_server` launches `_bridge.py` as a child process with its output going to a log file
(never an undrained pipe), reads the two URLs from that file, and registers the process so
that it is stopped on `ServerProcess.stop`, at interpreter exit and on SIGTERM / SIGHUP.
The server also watches its parent and exits when it is gone (a killed teachbot).
`probe` checks that a meshcat server answers at a zmq URL, without ever blocking: a zmq
client connected to nothing would wait forever.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from teachbot.errors import InputError

BRIDGE_SCRIPT = Path(__file__).with_name("_bridge.py")
START_TIMEOUT = 20.0
STOP_TIMEOUT = 3.0
PROBE_TIMEOUT = 2.0
LOCAL_HOST = "127.0.0.1"
_ZMQ_URL = re.compile(r"^tcp://(?P<host>[^:/\s]+):(?P<port>\d{1,5})$")


class ViewerUnavailable(RuntimeError):
    """No meshcat server can be used; the message says why, in one line."""


def parse_zmq_url(url: str) -> tuple[str, int]:
    """Host and port of a meshcat zmq URL such as ``tcp://127.0.0.1:6000``.

    Raises
    ------
    InputError
        For anything else (a web URL is the usual mistake).
    """
    match = _ZMQ_URL.match(url.strip())
    if match is None or not 0 < int(match["port"]) < 65536:
        raise InputError(
            "--meshcat expects the zmq URL that meshcat-server prints "
            f"(like tcp://127.0.0.1:6000), "
            f"got {url!r}"
        )
    return match["host"], int(match["port"])


def probe(zmq_url: str, timeout: float = PROBE_TIMEOUT) -> str:
    """Ask the meshcat server at ``zmq_url`` for its web URL.

    Raises
    ------
    ViewerUnavailable
        Nothing listens there, or what listens does not answer like meshcat.
    """
    try:
        host, port = parse_zmq_url(zmq_url)
    except InputError as exc:
        raise ViewerUnavailable(str(exc)) from None
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except OSError as exc:
        raise ViewerUnavailable(f"no meshcat server at {zmq_url} ({exc.strerror or exc})") from None

    import zmq

    context = zmq.Context.instance()
    client = context.socket(zmq.REQ)
    client.setsockopt(zmq.LINGER, 0)
    client.setsockopt(zmq.RCVTIMEO, int(timeout * 1000))
    client.setsockopt(zmq.SNDTIMEO, int(timeout * 1000))
    try:
        client.connect(zmq_url)
        client.send(b"url")
        answer = client.recv().decode("utf-8", "replace")
    except zmq.ZMQError:
        raise ViewerUnavailable(f"the server at {zmq_url} does not answer like meshcat") from None
    finally:
        client.close()
    if not answer.startswith("http"):
        raise ViewerUnavailable(f"the server at {zmq_url} does not answer like meshcat")
    return answer


@dataclass
class ServerProcess:
    """A meshcat server this process started (and must stop)."""

    process: subprocess.Popen
    zmq_url: str
    web_url: str
    log_path: Path
    _stopped: bool = field(default=False, repr=False)

    @property
    def pid(self) -> int:
        return self.process.pid

    def alive(self) -> bool:
        if self.process.poll() is not None:
            return False
        # A killed process shows as a zombie while its other threads are still being torn
        # down, before waitpid can reap it: it is gone all the same.
        try:
            stat = Path(f"/proc/{self.pid}/stat").read_text()
        except OSError:
            return True  # no /proc (not Linux): poll() is all we have
        return stat.rsplit(")", 1)[-1].split()[0] not in ("Z", "X")

    def stop(self, timeout: float = STOP_TIMEOUT) -> None:
        """Terminate the server (kill it if it does not exit in ``timeout`` s); idempotent."""
        with _REGISTRY_LOCK:
            if self._stopped:
                return
            self._stopped = True
            _RUNNING.discard(self)
        _end_process(self.process, timeout)
        with contextlib.suppress(OSError):
            self.log_path.unlink()

    __hash__ = object.__hash__


_RUNNING: set[ServerProcess] = set()
_REGISTRY_LOCK = threading.Lock()
_ATEXIT_INSTALLED = False
_SIGNALS_INSTALLED = False


def _end_process(process: subprocess.Popen, timeout: float) -> None:
    if process.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            process.terminate()
        try:
            process.wait(timeout)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                process.kill()
            process.wait()


def stop_all() -> None:
    """Stop every server this process started (atexit and signal handler)."""
    with _REGISTRY_LOCK:
        running = list(_RUNNING)
    for server in running:
        server.stop()


def _on_signal(signum: int, frame: object) -> None:
    stop_all()
    # Then die of the same signal, as the default handler would have.
    signal.signal(signum, signal.SIG_DFL)
    os.kill(os.getpid(), signum)


def _install_exit_hooks() -> None:
    global _ATEXIT_INSTALLED, _SIGNALS_INSTALLED
    with _REGISTRY_LOCK:
        if not _ATEXIT_INSTALLED:
            atexit.register(stop_all)
            _ATEXIT_INSTALLED = True
        # Signal handlers can only be set from the main thread (a server started from a
        # worker thread still has its own watchdog); so try again on every start.
        if _SIGNALS_INSTALLED or threading.current_thread() is not threading.main_thread():
            return
        _SIGNALS_INSTALLED = True
    for signum in (signal.SIGTERM, signal.SIGHUP):
        # Leave handlers that someone else installed alone.
        if signal.getsignal(signum) is signal.SIG_DFL:
            signal.signal(signum, _on_signal)


def _read_urls(log_path: Path) -> tuple[str | None, str | None]:
    try:
        text = log_path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return None, None
    zmq_url = re.search(r"^zmq_url=(\S+)$", text, re.MULTILINE)
    web_url = re.search(r"^web_url=(\S+)$", text, re.MULTILINE)
    return (zmq_url and zmq_url[1]), (web_url and web_url[1])


def _last_line(log_path: Path) -> str:
    try:
        lines = [line for line in log_path.read_text(errors="replace").splitlines() if line.strip()]
    except OSError:
        return ""
    return lines[-1].strip() if lines else ""


def start_server(timeout: float = START_TIMEOUT, listen: str = LOCAL_HOST) -> ServerProcess:
    """Launch a meshcat server on free ports and wait until it prints its URLs.

    The web server listens on ``listen`` only (127.0.0.1 by default), the zmq socket on
    127.0.0.1; the web URL carries this run's secret token (see `_bridge`).

    Raises
    ------
    ViewerUnavailable
        meshcat is missing, the server exited, or it did not start within ``timeout`` s.
    """
    fd, name = tempfile.mkstemp(prefix="teachbot-meshcat-", suffix=".log")
    log_path = Path(name)
    command = [sys.executable, "-u", str(BRIDGE_SCRIPT), "--parent", str(os.getpid())]
    command += ["--log", str(log_path), "--host", listen]
    with os.fdopen(fd, "wb") as log:
        process = subprocess.Popen(
            command, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT, close_fds=True
        )
    _install_exit_hooks()
    deadline = time.monotonic() + timeout
    while True:
        zmq_url, web_url = _read_urls(log_path)
        if zmq_url and web_url:
            break
        if process.poll() is not None:
            reason = _last_line(log_path) or f"exit code {process.returncode}"
            with contextlib.suppress(OSError):
                log_path.unlink()
            raise ViewerUnavailable(f"the meshcat server failed to start: {reason}")
        if time.monotonic() > deadline:
            _end_process(process, STOP_TIMEOUT)
            with contextlib.suppress(OSError):
                log_path.unlink()
            raise ViewerUnavailable(f"the meshcat server did not start within {timeout:g} s")
        time.sleep(0.02)
    server = ServerProcess(process, zmq_url, web_url, log_path)
    with _REGISTRY_LOCK:
        _RUNNING.add(server)
    return server
