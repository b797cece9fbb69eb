"""MLflow tracking in a process of its own, beside the flow.

Importing MLflow and opening its sqlite store cost the flow's process 6-8 s of CPU on the
2-core reference machine (``py-spy record --gil`` of a cold ``pcaimit run --case table``:
5.8 s of imports, 1.2 s of logging, 0.7 s of GitPython for the commit tag), every second
of it holding the GIL that the flow's threads need; a fully cached run spent 8 of its 20 s
of GIL there. So the flow logs through a :class:`RemoteRunTracker`, which sends the
values of :mod:`pcaimit_flows.run_metrics` to a :class:`TrackingProcess`, where a
:class:`pcaimit_flows.tracking.RunTracker` logs them. The process imports MLflow as soon
as it starts, while the flow's process imports Prefect; ``pcaimit run`` starts it together
with the Prefect server (:func:`launch_shared`).

The protocol is pickled requests on the process's stdin and length-prefixed pickled
replies on a copy of its stdout, in order, one reply per request; its own output (MLflow's
warnings, one line per request with its time) goes to ``<PREFECT_HOME>/tracking.log``.
Metrics are sent without waiting (a failure among them is raised by a later check, at the
latest when the run finishes); starting (:attr:`RemoteRunTracker.run_id`), finishing and
ending a run wait.

Ending:

- the flow ends its run (:meth:`RemoteRunTracker.finish` or ``fail``) and closes the
  process (or leaves it to ``pcaimit run``, which started it, for the next case);
- Ctrl-C reaches the whole process group: the tracking process ignores SIGINT, so it is
  still there to end the interrupted run as KILLED;
- if the flow's process dies (``kill -9``), the tracking process reads the end of its
  stdin, ends every run it still holds as KILLED (``error_type`` ``ProcessDied``) and
  exits.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import pickle
import queue
import select
import signal
import subprocess
import sys
import threading
import time
import traceback
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from pcaimit.errors import PcaimitError

from .environment import home_log
from .run_metrics import failure, final_metrics, final_tags, generation_metrics, start_metrics
from .stale_runs import process_tags
from .tracking_uri import default_tracking_uri

if TYPE_CHECKING:
    from pcaimit.case_study import CaseOutputs, CaseStudyResult
    from pcaimit.database import MotionDatabase
    from pcaimit.evolution import GenerationReport, Population
    from pcaimit.human_likeness import HumanLikenessSummary

    from .config import PipelineConfig

__all__ = ["RemoteRunTracker", "TrackingError", "TrackingProcess", "launch_shared"]

#: Seconds a closing process gets to end before it is killed.
_CLOSE_TIMEOUT = 30.0

#: Niceness the tracking process adds to its own: it runs on what the flow and the Prefect
#: server leave of the CPU (three busy processes on two cores slowed the server's boot
#: from 10-11 to 13-15 s before it was lowered).
_NICE = 10

#: Bytes of the length before each reply's pickle.
_PREFIX = 8


class TrackingError(PcaimitError, RuntimeError):
    """The MLflow tracking process failed a call (the message has its error) or is gone
    (the message names its log)."""


class TrackingProcess:
    """A process that logs MLflow runs of one store for this one.

    :meth:`launch` starts it (it imports MLflow at once, at a lower CPU priority, so that it
    takes what the flow and the Prefect server leave); :meth:`send` sends a request without
    waiting and returns its number, :meth:`result` waits for a request's reply,
    :meth:`call` does both; :meth:`check` (without waiting) and :meth:`sync` (waiting for
    everything sent) raise the failure of a request no one waits for;
    :meth:`close` ends the process. Thread-safe.

    Attributes:
        tracking_uri: the store.
        log: where the process's own output goes.
    """

    def __init__(
        self,
        tracking_uri: str,
        process: subprocess.Popen[bytes],
        log: Path,
        *,
        created_log: bool = False,
    ) -> None:
        self.tracking_uri = tracking_uri
        self.log = log
        self._process = process
        self._lock = threading.Lock()
        self._sent = 0  # requests sent, numbered 1, 2, ...
        self._read = 0  # replies read
        self._kept: dict[int, Any] = {}  # replies read and not claimed yet, by request
        self._wanted: set[int] = set()  # requests whose reply will be claimed (result)
        self._error: TrackingError | None = None  # the first failure no one claims
        self._created_log = created_log
        self._inbox = bytearray()  # reply bytes read and not parsed yet

    @classmethod
    def launch(cls, tracking_uri: str | None = None) -> TrackingProcess:
        """Start the process for ``tracking_uri`` (default
        :func:`~pcaimit_flows.tracking_uri.default_tracking_uri`); returns at once. The
        store is opened by the first request that needs it (:meth:`open` opens it ahead)."""
        uri = tracking_uri or default_tracking_uri()
        log = home_log("tracking.log")
        created = not log.exists()
        # the child finds pcaimit_flows where this process found it, and names the same
        # entry point in MLflow's source tags
        boot = (
            f"import os, sys; hasattr(os, 'nice') and os.nice({_NICE}); "
            f"sys.path[:0] = {json.dumps([p for p in sys.path if p])}; "
            f"sys.argv = {json.dumps([sys.argv[0] if sys.argv else ''])}; "
            "from pcaimit_flows.tracking_process import serve; serve()"
        )
        with open(log, "ab") as out:
            process = subprocess.Popen(
                [sys.executable, "-c", boot],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=out,
                close_fds=True,
            )
        return cls(uri, process, log, created_log=created)

    @property
    def alive(self) -> bool:
        """Whether the process runs."""
        return self._process.poll() is None

    def _gone(self) -> TrackingError:
        code = self._process.poll()
        state = "ended" if code is None else f"exited with status {code}"
        return TrackingError(f"the MLflow tracking process {state} (see {self.log})")

    def send(self, op: str, *args: Any, want: bool = False, **kwargs: Any) -> int:
        """Send request ``op`` without waiting; returns its number. With ``want``, its
        reply is kept for :meth:`result`; otherwise a failure is raised by a later
        :meth:`result`, :meth:`call` or :meth:`check`.

        Raises:
            TrackingError: the process is gone.
        """
        with self._lock:
            assert self._process.stdin is not None
            try:
                pickle.dump((op, args, kwargs), self._process.stdin, pickle.HIGHEST_PROTOCOL)
                self._process.stdin.flush()
            except (BrokenPipeError, OSError, ValueError) as exc:
                raise self._gone() from exc
            self._sent += 1
            if want:
                self._wanted.add(self._sent)
            return self._sent

    def _next_reply(self, wait: bool) -> tuple[Any, ...] | None:
        """The next reply (a length-prefixed pickle; the bytes are read from the pipe here,
        so that :meth:`check` sees by ``select`` whether more have arrived), or ``None``
        when ``wait`` is false and it has not arrived whole."""
        assert self._process.stdout is not None
        fd = self._process.stdout.fileno()
        while True:
            if len(self._inbox) >= _PREFIX:
                size = int.from_bytes(self._inbox[:_PREFIX], "little")
                if len(self._inbox) >= _PREFIX + size:
                    data = bytes(self._inbox[_PREFIX : _PREFIX + size])
                    del self._inbox[: _PREFIX + size]
                    return tuple(pickle.loads(data))
            if not wait and not select.select([fd], [], [], 0)[0]:
                return None
            try:
                chunk = os.read(fd, 1 << 16)
            except OSError as exc:
                raise self._gone() from exc
            if not chunk:
                raise self._gone()
            self._inbox += chunk

    def _read_one(self, wait: bool = True) -> bool:
        reply = self._next_reply(wait)
        if reply is None:
            return False
        self._read += 1
        value: Any = reply[1]
        if reply[0] == "error":
            _, kind, message, trace = reply
            value = TrackingError(
                f"MLflow tracking failed: {kind}: {message} (see {self.log})\n{trace}"
            )
        if self._read in self._wanted:
            self._kept[self._read] = value
        elif isinstance(value, TrackingError) and self._error is None:
            self._error = value
        return True

    def _raise_unclaimed(self) -> None:
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    def result(self, number: int) -> Any:
        """Wait for the reply of request ``number`` (sent with ``want``) and return it.

        Raises:
            TrackingError: it failed, or the process is gone.
        """
        with self._lock:
            while self._read < number:
                self._read_one()
            value = self._kept.pop(number)
            self._wanted.discard(number)
        if isinstance(value, TrackingError):
            raise value
        return value

    def sync(self) -> None:
        """Wait until every request sent so far is done, and raise the first failure among
        those no one waits for.

        Raises:
            TrackingError: a request failed, or the process is gone.
        """
        self.call("ping")
        with self._lock:
            self._raise_unclaimed()

    def call(self, op: str, *args: Any, **kwargs: Any) -> Any:
        """:meth:`send` ``op`` and wait for its :meth:`result`."""
        return self.result(self.send(op, *args, want=True, **kwargs))

    def check(self) -> None:
        """Read the replies that have arrived, without waiting, and raise the first failure
        among those no one waits for.

        Raises:
            TrackingError: a request failed, or the process is gone.
        """
        with self._lock:
            self._poll()
            self._raise_unclaimed()

    def _poll(self) -> None:
        while self._read < self._sent and self._read_one(wait=False):
            pass

    def arrived(self, number: int) -> bool:
        """Whether the reply of request ``number`` has arrived (read now, without waiting,
        with what else has)."""
        with self._lock:
            self._poll()
            return self._read >= number

    def open(self) -> None:
        """Open the store ahead (its schema check, or its creation), without waiting."""
        self.send("open", self.tracking_uri)

    def close(self) -> None:
        """End the process and wait for it: it finishes what it was sent and ends any run
        it still holds as KILLED. A process that was never sent anything (a refused
        command) is stopped at once and its new log removed, so that nothing is left."""
        with self._lock:
            unused = self._sent == 0
            if unused:
                self._process.terminate()
            if self._process.stdin is not None:
                with contextlib.suppress(OSError):
                    self._process.stdin.close()
            try:
                self._process.wait(timeout=_CLOSE_TIMEOUT)
            except subprocess.TimeoutExpired:
                self._process.kill()
                self._process.wait()
            if self._process.stdout is not None:
                self._process.stdout.close()
            if unused and self._created_log:
                with contextlib.suppress(OSError):
                    self.log.unlink()


#: The process ``pcaimit run`` started (:func:`launch_shared`), by tracking URI.
_SHARED: dict[str, TrackingProcess] = {}


@contextlib.contextmanager
def launch_shared(tracking_uri: str | None = None) -> Iterator[TrackingProcess]:
    """Start a tracking process that the runs of ``tracking_uri`` in this process use
    (:meth:`RemoteRunTracker.start` takes it instead of starting one); closed on exit."""
    process = TrackingProcess.launch(tracking_uri)
    _SHARED[process.tracking_uri] = process
    try:
        yield process
    finally:
        if _SHARED.get(process.tracking_uri) is process:
            del _SHARED[process.tracking_uri]
        process.close()


#: Numbers the runs this process starts (their handles in the tracking process).
_HANDLES = itertools.count(1)


class RemoteRunTracker:
    """:class:`pcaimit_flows.tracking.RunTracker`'s interface, logging through a
    :class:`TrackingProcess`. Nothing but :attr:`run_id`, :meth:`finish` and :meth:`fail`
    waits for the process: the run starts there while the flow goes on, and metrics are
    queued behind it.

    Attributes:
        process: the tracking process.
        tracking_uri: the store.
        model_uri: ``models:/pcaimit-<case>/<version>`` after :meth:`finish`.
    """

    def __init__(self, process: TrackingProcess, handle: str, started: int, owned: bool) -> None:
        self.process = process
        self.tracking_uri = process.tracking_uri
        self.model_uri: str | None = None
        self._handle = handle
        self._started = started
        self._run_id: str | None = None
        self._owned = owned

    @classmethod
    def start(
        cls,
        config: PipelineConfig,
        robot: str,
        *,
        n_demos: int,
        task_runner: str,
        tracking_uri: str | None = None,
        files: Sequence[Path] = (),
    ) -> RemoteRunTracker:
        """Start the run as :meth:`pcaimit_flows.tracking.RunTracker.start` does, owned by
        this process (its host, pid and start time), in the shared process of the store
        (:func:`launch_shared`) or in one of its own; returns without waiting."""
        uri = tracking_uri or default_tracking_uri()
        process = _SHARED.get(uri)
        owned = process is None or not process.alive
        if owned:
            process = TrackingProcess.launch(uri)
        assert process is not None
        from .cache_keys import code_version  # the flow's process has Prefect loaded

        handle = f"{os.getpid()}-{next(_HANDLES)}"
        started = process.send(
            "start",
            handle,
            config,
            robot,
            n_demos=n_demos,
            task_runner=task_runner,
            tracking_uri=uri,
            files=list(files),
            owner=process_tags(),
            code=code_version(),
            want=True,
        )
        return cls(process, handle, started, owned)

    @property
    def run_id(self) -> str:
        """The MLflow run's id (waits for the run to start).

        Raises:
            TrackingError: it could not start.
        """
        if self._run_id is None:
            self._run_id = str(self.process.result(self._started))
        return self._run_id

    def check(self) -> None:
        """Raise a failure of the tracking so far, the run's start among them, without
        waiting (:meth:`TrackingProcess.check`).

        Raises:
            TrackingError: the run did not start, a metric failed, or the process is gone.
        """
        if self._run_id is None and self.process.arrived(self._started):
            self.run_id  # noqa: B018  (raises the start's failure, before what followed it)
        self.process.check()

    def log_start(self, population: Population) -> None:
        """Generation 0 (:func:`pcaimit_flows.run_metrics.start_metrics`), not waited for."""
        self.process.send("metrics", self._handle, start_metrics(population), 0)

    def log_generation(
        self, report: GenerationReport, human_likeness: HumanLikenessSummary | None = None
    ) -> None:
        """A generation's metrics (:func:`pcaimit_flows.run_metrics.generation_metrics`),
        not waited for; raises a failure of the tracking so far (:meth:`check`)."""
        values = generation_metrics(report, human_likeness)
        self.process.send("metrics", self._handle, values, report.generation)
        self.check()

    def prepare(self, database: MotionDatabase) -> None:
        """Have the tracking process load what registering ``database`` as a model needs
        (its compiled online kernels: :func:`pcaimit_flows.served_model.warm_up`) while the
        flow makes its outputs; not waited for."""
        self.process.send("warm", self._handle, database)

    def finish(
        self,
        result: CaseStudyResult,
        outputs: CaseOutputs,
        files: Mapping[str, Path],
        *,
        states: Mapping[str, str],
    ) -> None:
        """As :meth:`pcaimit_flows.tracking.RunTracker.finish`; waits for it, then closes
        the process if this tracker started it."""
        try:
            self.run_id  # noqa: B018  (a run that did not start raises its own error)
            self.process.sync()  # a metric that failed fails the run, not its finish
            self.model_uri = self.process.call(
                "finish",
                self._handle,
                final_metrics(result, outputs, states),
                final_tags(result, files),
                dict(files),
                step=len(result.evolution.reports),
                database=result.database,
                case=result.case,
            )
        finally:
            self.close()

    def fail(self, error: BaseException) -> None:
        """As :meth:`pcaimit_flows.tracking.RunTracker.fail` (never raises); then closes
        the process if this tracker started it."""
        try:
            self.process.call("end", self._handle, *failure(error))
        except TrackingError:
            pass
        finally:
            self.close()

    def close(self) -> None:
        """Close the process if this tracker started it (a shared one stays)."""
        if self._owned:
            self._owned = False
            self.process.close()


# ---------------------------------------------------------------- the tracking process


def _serve_requests(requests: IO[bytes], replies: IO[bytes]) -> None:
    from .served_model import warm_up
    from .tracking import RunTracker, open_store

    trackers: dict[str, RunTracker] = {}

    def handle(op: str, args: tuple[Any, ...], kwargs: dict[str, Any]) -> Any:
        if op == "ping":
            return None
        if op == "open":
            open_store(*args)
            return None
        handle, *rest = args
        if op == "start":
            tracker = RunTracker.start(*rest, **kwargs)
            trackers[handle] = tracker
            return tracker.run_id
        if handle not in trackers:
            raise LookupError(f"no run {handle!r} (it did not start, or it ended)")
        tracker = trackers[handle]
        if op == "metrics":
            tracker.log_metrics(*rest, **kwargs)
            return None
        if op == "warm":
            warm_up(*rest)
            return None
        if op == "finish":
            del trackers[handle]
            tracker.finish_with(*rest, **kwargs)
            return tracker.model_uri
        if op == "end":
            del trackers[handle]
            tracker.end(*rest)
            return None
        raise ValueError(f"unknown request {op!r}")

    # a reader thread takes every request off the pipe as soon as it is written, so that
    # the flow's process never blocks on a send while this one is busy (the database for
    # the model's warm-up is a pickle of about a megabyte, the pipe holds 64 KiB; the
    # flow's send of it waited 0.8 s in a cached run)
    inbox: queue.SimpleQueue[tuple[str, tuple[Any, ...], dict[str, Any]] | None]
    inbox = queue.SimpleQueue()

    def read() -> None:
        try:
            while True:
                inbox.put(pickle.load(requests))
        except EOFError:
            pass
        except BaseException:
            traceback.print_exc()
        finally:
            inbox.put(None)

    threading.Thread(target=read, name="pcaimit-tracking-requests", daemon=True).start()
    try:
        while True:
            request = inbox.get()
            if request is None:
                break
            op, args, kwargs = request
            began = time.perf_counter()
            try:
                reply: tuple[Any, ...] = ("ok", handle(op, args, kwargs))
            except Exception as exc:
                traceback.print_exc()
                reply = ("error", type(exc).__name__, str(exc), traceback.format_exc())
            data = pickle.dumps(reply, protocol=pickle.HIGHEST_PROTOCOL)
            replies.write(len(data).to_bytes(_PREFIX, "little") + data)
            replies.flush()
            took = time.perf_counter() - began
            print(
                f"{time.strftime('%H:%M:%S')} {op}: {reply[0]} in {took:.2f} s",
                file=sys.stderr,
                flush=True,
            )
    finally:
        for tracker in trackers.values():  # the flow's process ended without ending them
            tracker.end(
                "KILLED",
                "ProcessDied",
                "the pipeline process ended before its run did; marked KILLED by its "
                "tracking process",
            )


def serve() -> None:
    """The tracking process's main: requests on stdin, replies on stdout (see the module
    docstring), started at CPU priority ``nice`` + 10 (:meth:`TrackingProcess.launch`).
    MLflow is imported before the first request is read. Ends with :func:`os._exit` once
    every run is ended and the replies are flushed: MLflow's interpreter teardown took
    1.4-2 s, and there is nothing left to write."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the flow's to handle
    replies = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # anything printed goes to the log, not into the replies
    requests = os.fdopen(os.dup(0), "rb")
    import logging

    # MLflow and what finishing a run needs, while the flow's process imports Prefect
    import mlflow.pyfunc  # noqa: F401

    from . import served_model, tracking  # noqa: F401

    logging.getLogger("mlflow").setLevel(logging.WARNING)
    print(
        f"{time.strftime('%H:%M:%S')} tracking process {os.getpid()}: imports done "
        f"({time.process_time():.1f} s of CPU)",
        file=sys.stderr,
        flush=True,
    )
    code = 0
    try:
        _serve_requests(requests, replies)
    except BaseException:
        traceback.print_exc()
        code = 1
    finally:
        with contextlib.suppress(OSError):
            replies.close()
        sys.stderr.flush()
        os._exit(code)
