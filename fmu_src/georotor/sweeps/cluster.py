"""Where a sweep runs: a dask Client on a running scheduler, or on a LocalCluster of
single-threaded worker processes (the FMUs run in the host's Python and hold its lock, so
threads would not run in parallel).

Every interaction with a scheduler is bounded in time (``timeout``, default
SCHEDULER_TIMEOUT): an address is checked before use (tcp://HOST[:PORT]), the port is probed
for a dask handshake (a dask scheduler speaks first, an 8-byte message length; a port that
accepts but stays silent, or answers with something else, e.g. HTTP, is refused with a clear
message before dask reads it), and the client's calls run under a deadline
(:func:`bounded`). A GeorotorError naming ``scheduler`` says what did not answer.
"""

from __future__ import annotations

import logging
import os
import signal
import socket
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

from ..errors import GeorotorError

T = TypeVar("T")
# dask's own connect timeout (distributed.comm.timeouts.connect defaults to 30 s); every
# scheduler interaction gets at most this long, --scheduler-timeout changes it.
SCHEDULER_TIMEOUT = 30.0
# The longest it may be: the waits are thread joins and lock timeouts, which the platform
# bounds (threading.TIMEOUT_MAX), and some add a second to it: half of that bound.
SCHEDULER_TIMEOUT_MAX = threading.TIMEOUT_MAX / 2
# The most worker processes of a local cluster: a point is CPU-bound in one process (the FMU
# holds that Python's lock), so workers beyond the cores only share them, and each starts its
# own Python with numpy, scipy and dask; 4 per core leaves room for points that wait rather
# than compute (a rig reading its FMUs from a shared file system).
MAX_WORKERS = 4 * (os.cpu_count() or 1)
# The longest a local worker process may take to start, per worker, against a hang only: its
# Python imports numpy, scipy and dask on a machine that may be busy.
WORKER_START = 60.0
DEFAULT_PORT = 8786  # dask's scheduler port
# A dask handshake message is a few hundred bytes (msgpack of versions and options); a first
# length above 1 MiB is no dask peer (HTTP's "HTTP/1.0" read as a length is 3.5e18).
HANDSHAKE_MAX = 1 << 20


def check_address(address: str) -> tuple[str, str, int]:
    """(tcp://HOST:PORT, host, port) of a scheduler address ``tcp://HOST[:PORT]`` or
    ``HOST[:PORT]`` (IPv6 in brackets); GeorotorError naming ``scheduler`` otherwise."""
    from distributed.comm.addressing import parse_address, parse_host_port, unparse_host_port

    text = (address or "").strip()
    if not text:
        raise GeorotorError("scheduler", "empty address; give tcp://HOST:PORT")
    full = text if "://" in text else "tcp://" + text
    try:
        scheme, loc = parse_address(full, strict=True)
        if scheme != "tcp":
            raise GeorotorError("scheduler", f"{text!r}: only tcp:// schedulers are supported "
                                f"(a {scheme}:// scheduler needs a dask security "
                                "configuration georotor does not take); give tcp://HOST:PORT")
        host, port = parse_host_port(loc, default_port=DEFAULT_PORT)
    except ValueError as e:
        raise GeorotorError("scheduler", f"{text!r} is not an address tcp://HOST:PORT "
                            f"({e})") from None
    if not host or not 0 < int(port) < 65536:
        raise GeorotorError("scheduler", f"{text!r} is not an address tcp://HOST:PORT (host "
                            "missing or port outside 1..65535)")
    return f"tcp://{unparse_host_port(host, int(port))}", host, int(port)


def probe_scheduler(address: str, timeout: float = SCHEDULER_TIMEOUT) -> str:
    """The checked address (:func:`check_address`) after a dask peer answered there within
    ``timeout``: the first 8 bytes it sends are a plausible dask message length."""
    addr, host, port = check_address(address)
    try:
        with socket.create_connection((host, port), timeout=timeout) as sock:
            sock.settimeout(timeout)
            head = b""
            while len(head) < 8:
                chunk = sock.recv(8 - len(head))
                if not chunk:
                    raise GeorotorError("scheduler", f"{addr} closed the connection without "
                                        "a dask handshake: not a dask scheduler")
                head += chunk
    except TimeoutError:  # socket.timeout
        raise GeorotorError("scheduler", f"no dask scheduler answered at {addr} within "
                            f"{timeout:g} s (the port sent nothing)") from None
    except OSError as e:
        raise GeorotorError("scheduler", f"cannot connect to {addr}: "
                            f"{e.strerror or e}") from None
    n = int.from_bytes(head, "little")
    if not 0 < n <= HANDSHAKE_MAX:
        raise GeorotorError("scheduler", f"{addr} does not speak dask's protocol (it began "
                            f"with {head!r}): not a dask scheduler")
    return addr


def bounded(what: str, fn: Callable[[], T], timeout: float) -> T:
    """fn() in a helper thread, waited for at most ``timeout`` s; GeorotorError naming
    ``scheduler`` and ``what`` if it takes longer or fails (the thread is a daemon: it cannot
    keep the process alive)."""
    box: dict[str, Any] = {}

    def run() -> None:
        try:
            box["value"] = fn()
        except BaseException as e:  # handed to the caller
            box["error"] = e

    th = threading.Thread(target=run, name=f"georotor-{what}", daemon=True)
    th.start()
    th.join(timeout)
    if th.is_alive():
        raise GeorotorError("scheduler", f"{what}: no answer within {timeout:g} s")
    if "error" in box:
        e = box["error"]
        if isinstance(e, GeorotorError) or not isinstance(e, Exception):
            raise e
        raise GeorotorError("scheduler", f"{what} failed: {type(e).__name__}: {e}") from None
    return box["value"]


def alive(client: Any, timeout: float = SCHEDULER_TIMEOUT) -> None:
    """GeorotorError unless the client's scheduler answers an identity call in time."""
    bounded("the scheduler's heartbeat",
            lambda: client.sync(client.scheduler.identity, callback_timeout=timeout),
            timeout + 1.0)


@contextmanager
def _sigint_ignored() -> Iterator[None]:
    """SIGINT ignored in this process while worker processes are spawned: they inherit the
    disposition through exec (not a blocked mask: multiprocessing's spawn clears that), so a
    terminal's Ctrl-C, which goes to the whole process group, reaches only this process."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


@contextmanager
def _sigint_deferred() -> Iterator[None]:
    """SIGINT held back in the block and raised after it (to the handler before it): dask's
    synchronous calls (starting, connecting to, closing a cluster) break on a KeyboardInterrupt
    inside them ("UnboundLocalError: ... 'result'"); each is bounded by dask's timeouts."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got: list[int] = []
    old = signal.signal(signal.SIGINT, lambda signum, frame: got.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
        if got:
            signal.raise_signal(signal.SIGINT)


def _spawned(n: int, before: int, timeout: float) -> None:
    """Wait (at most ``timeout`` s) until ``n`` more worker processes than ``before`` exist:
    multiprocessing lists a process once its exec is done, after which SIGINT's disposition
    no longer matters to it."""
    import multiprocessing
    import time

    deadline = time.monotonic() + timeout
    while len(multiprocessing.active_children()) < before + n and time.monotonic() < deadline:
        time.sleep(0.01)


@contextmanager
def _quiet_dask_logs(level: int = logging.ERROR) -> Iterator[None]:
    """The in-process scheduler's logs below ``level`` (e.g. INFO: comms closed while the
    cluster shuts down after Ctrl-C) off for the cluster's whole life, close included."""
    names = ["distributed"] + [n for n in logging.Logger.manager.loggerDict
                               if n.startswith("distributed.")]
    saved = {n: logging.getLogger(n).level for n in names}
    for n in names:
        logging.getLogger(n).setLevel(max(level, saved[n]))
    try:
        yield
    finally:
        for n, lvl in saved.items():
            logging.getLogger(n).setLevel(lvl)


@contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None,
                n_tasks: int | None = None, timeout: float = SCHEDULER_TIMEOUT
                ) -> Iterator[Any]:
    """A Client on a running scheduler (probed first, connected within ``timeout``), or on
    a LocalCluster of single-threaded processes that is closed (workers ended) when the block
    exits."""
    from ..host.console import require_extra

    require_extra("sweep", "a sweep")  # bad input, not a scheduler's failure
    from distributed import Client, LocalCluster

    if scheduler is not None and workers is not None:
        raise GeorotorError("workers", "give either workers (a local cluster) or scheduler "
                            "(an existing one), not both")
    if scheduler is not None:
        addr = probe_scheduler(scheduler, timeout)
        client = bounded(f"connecting to {addr}", lambda: Client(addr, timeout=f"{timeout}s"),
                         timeout + 1.0)
        try:
            yield client
        finally:
            try:
                bounded(f"closing the client of {addr}", lambda: client.close(timeout),
                        timeout + 1.0)
            except GeorotorError:
                pass  # the results are in; a scheduler that stopped answering is its own
        return
    n = workers if workers is not None else min(os.cpu_count() or 1, max(1, n_tasks or 1))
    check_workers(n)
    # Our own cluster, our own messages: a point's failure is in its row, and what dask would
    # log on a loaded machine at shutdown (a heartbeat racing the scheduler's close) is noise.
    with _quiet_dask_logs(logging.CRITICAL):
        import multiprocessing

        # no worker at first: SIGINT is ignored only while they are spawned (a Ctrl-C then is
        # lost), and held back (not lost) while they start and while the cluster closes
        with _sigint_deferred():
            cluster = LocalCluster(n_workers=0, threads_per_worker=1, processes=True,
                                   dashboard_address=":0", silence_logs=logging.CRITICAL)
        try:
            before = len(multiprocessing.active_children())
            with _sigint_ignored():
                cluster.scale(n)
                _spawned(n, before, timeout)
            client = None
            try:
                with _sigint_deferred():
                    client = Client(cluster)
                    client.wait_for_workers(n, timeout=timeout + WORKER_START * n)
                yield client
            finally:
                with _sigint_deferred():
                    if client is not None:
                        client.close()
        finally:
            with _sigint_deferred():
                cluster.close()


def check_workers(n: int, name: str = "workers") -> int:
    """``n`` if a local cluster may have that many worker processes (1..MAX_WORKERS), else
    GeorotorError naming ``name``."""
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_WORKERS:
        raise GeorotorError(name, f"must be a whole number in 1..{MAX_WORKERS} (4 per core: "
                            f"more processes than that only share the cores), got {n!r}")
    return n


def check_timeout(timeout: float, name: str = "scheduler_timeout") -> float:
    """``timeout`` if it is in (0, SCHEDULER_TIMEOUT_MAX] s, else GeorotorError naming
    ``name``."""
    if not 0 < timeout <= SCHEDULER_TIMEOUT_MAX:
        raise GeorotorError(name, f"must be in (0, {SCHEDULER_TIMEOUT_MAX:.4g}] s (half the "
                            f"longest wait this platform's locks support), got {timeout:g}")
    return float(timeout)


@contextmanager
def client_scope(client: Any, workers: int | None, scheduler: str | None,
                 n: int, timeout: float = SCHEDULER_TIMEOUT) -> Iterator[Any]:
    if client is not None:
        yield client
    else:
        with dask_client(workers, scheduler, n, timeout) as c:
            yield c
