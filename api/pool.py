"""The solver pool: worker processes under a hard per-request deadline, a bounded queue, and slots that always heal.

A solver call cannot be interrupted from Python: toppra's stages, OSQP's setup, qpOASES and matplotlib's
rendering run in C or hold the interpreter until they return. So the computations that can run long
(min-time, plots, ``enforce_limits`` QPs, plans above ``Settings.inprocess_max_*``) run in persistent
worker processes, each warmed by ``planner.qp.warm_up()`` (the QP plugins; the compiled kernels load on first use). Small plans stay in the server process: the
process hop costs about a millisecond, several times a seed plan's whole solve.

How a request is served (``SolverPool.run_async``; ``run`` is the same for a plain thread):

- **Admission.** At most ``size`` requests run and ``queue_size`` wait; one more is refused at once with
  ``SolverQueueFull`` (503, Retry-After), never parked behind the others.
- **Deadline from arrival.** A request's deadline is its arrival time (stamped by the app's first
  middleware) plus ``deadline_s``. A queued request that is still waiting then gets its 503 at that instant;
  a running one has its worker killed (SIGKILL) and replaced. Each task is given the time it has left
  (``time_budget_s``: the deadline minus now minus ``budget_margin_s``), so an anytime method can return
  its best answer before the kill.
- **No thread held while waiting.** Each worker has one driver thread in the server process (a slot) that
  sends the task, waits on the pipe and decodes the answer; the request awaits a future. A thousand queued
  requests hold no thread of the server's pool, so cheap plans never wait behind the workers.
- **A disconnected client cancels its task.** The request watches its ASGI ``receive`` channel; on
  ``http.disconnect`` the job leaves the queue, or its worker is killed and replaced.
- **Healing.** Each slot (``api.pool_slot``) keeps a worker it knows to be healthy or replaces it, whatever a
  task or the pipe did; a slot whose replacement cannot start is reported down: ``status()`` feeds ``/healthz``.
- **A task table.** A worker runs only the tasks of the pool's table (``tasks``, default ``api.tasks.TASKS``),
  named in the message; ``api.worker_process`` says how the workers import them.

Workers come from a ``forkserver`` that has imported the planner once, so a replacement is ready in
about 0.1-0.3 s (a fork plus the warm-up) rather than the seconds of a fresh interpreter. ``join`` after
``kill`` collects the exit status, so no zombie is left.
"""

from __future__ import annotations

import asyncio
import collections
import concurrent.futures
import contextlib
import logging
import multiprocessing
import threading
import time
from collections.abc import Awaitable, Callable
from typing import Any

from api.pool_slot import IDLE_CHECK_S, Job, Slot
from api.tasks import TASKS
from api.worker_process import PRELOAD, READY_TIMEOUT_S, STOP_TIMEOUT_S, WORKER_NICENESS, TaskTable, importable_in_a_worker
from planner.errors import RequestCancelled, RequestDeadlineExceeded, SolverQueueFull, WorkerUnavailable

logger = logging.getLogger("api.pool")

EXPIRY_GRACE_S = 2.0
"""After its deadline, how long a request waits for its slot to report the kill before giving up on it."""
ARRIVAL_KEY = "planner.arrival_s"
"""ASGI scope key holding ``time.monotonic()`` at the request's arrival (set by ``api.app``'s middleware)."""


def budget_margin_s(deadline_s: float) -> float:
    """Time kept back from a task's budget [s] for what follows the budgeted work (the last round's checks, the
    answer's serialization and transfer): a quarter of the deadline, in [0.25, 2] s."""
    return min(2.0, max(0.25, 0.25 * deadline_s))


class SolverPool:
    """``size`` worker slots and a queue of at most ``queue_size`` waiting jobs (default 8 per worker).

    ``await run_async(task, *args, arrival=, receive=)`` (the routes) or ``run(task, *args)`` (a thread)
    answers ``tasks[task](*args, time_budget_s=...)`` by the deadline or raises a 503 error (SolverTimeout).
    Slots start on first use (``start()`` starts them all, as the app's lifespan does) and are all
    stopped by ``close()``.
    """

    def __init__(
        self,
        size: int,
        deadline_s: float,
        max_tasks: int = 500,
        start_method: str = "forkserver",
        queue_size: int | None = None,
        niceness: int = WORKER_NICENESS,
        tasks: TaskTable | None = None,
    ) -> None:
        """tasks: {name: module-level function} the workers may run (default ``api.tasks.TASKS``)."""
        if size < 1:
            raise ValueError(f"solver_workers must be at least 1, got {size}")
        if not deadline_s > 0:
            raise ValueError(f"request_deadline_s must be > 0, got {deadline_s}")
        self.tasks = dict(TASKS if tasks is None else tasks)
        importable_in_a_worker(self.tasks)
        self.size = size
        self.deadline_s = deadline_s
        self.max_tasks = max_tasks
        self.niceness = niceness
        self.queue_size = 8 * size if queue_size is None else queue_size
        if self.queue_size < 0:
            raise ValueError(f"solver_queue_size must be >= 0, got {self.queue_size}")
        self._context = multiprocessing.get_context(start_method)
        if start_method == "forkserver":
            # a forkserver already running keeps its preload; a task module outside it is imported by each worker as it starts
            self._context.set_forkserver_preload(list(dict.fromkeys([*PRELOAD, *(task.__module__ for task in self.tasks.values())])))
        self._lock = threading.Lock()
        self._changed = threading.Condition(self._lock)
        """Notified when a job is queued, a slot changes state, or the pool closes."""
        self._queue: collections.deque[Job] = collections.deque()
        self._slots: list[Slot] = []
        self._closed = False
        self._logged: dict[str, float] = {}
        self.killed = 0
        """Workers killed at a deadline (for tests and logs)."""

    # --- life cycle ---

    def start(self, wait: bool = True) -> None:
        """Start every slot's worker; with ``wait``, return when each has warmed up (or failed to once)."""
        slots = self._ensure_started()
        if wait:
            for slot in slots:
                slot.settled.wait(READY_TIMEOUT_S)

    def _ensure_started(self) -> list[Slot]:
        with self._lock:
            if self._closed:
                raise WorkerUnavailable("the service is shutting down; retry")
            if not self._slots:
                self._slots = [Slot(self, index) for index in range(self.size)]
                for slot in self._slots:
                    slot.thread.start()
            return list(self._slots)

    def close(self) -> None:
        """Stop every worker (idle ones are asked, busy or starting ones killed); queued jobs get 503. Idempotent."""
        with self._lock:
            self._closed = True
            queued, self._queue = list(self._queue), collections.deque()
            slots = list(self._slots)
            for job in queued:
                job.state = "done"
            for slot in slots:
                if slot.state in ("busy", "warming") and slot.worker is not None:
                    with contextlib.suppress(BaseException):
                        slot.worker.process.kill()
            self._changed.notify_all()
        for job in queued:
            job.settle(error=WorkerUnavailable("the service is shutting down; retry"))
        for slot in slots:
            slot.thread.join(timeout=STOP_TIMEOUT_S + 10)

    def pids(self) -> list[int]:
        """Process ids of the slots' current workers (warming ones included)."""
        with self._lock:
            workers = [slot.worker for slot in self._slots if slot.worker is not None]
        return sorted(w.process.pid for w in workers if w.process.pid is not None)

    def status(self) -> dict:
        """{size, alive, busy, warming, down, queued, queue_size, started}: the pool's strength, for /healthz."""
        with self._lock:
            states = collections.Counter(slot.state for slot in self._slots)
            return {
                "size": self.size,
                "alive": states["idle"] + states["busy"],
                "busy": states["busy"],
                "warming": states["warming"],
                "down": states["down"],
                "queued": len(self._queue),
                "queue_size": self.queue_size,
                "started": bool(self._slots),
            }

    def _sleep(self, seconds: float) -> None:
        """Sleep ``seconds``, or less if the pool closes."""
        until = time.monotonic() + seconds
        with self._lock:
            while not self._closed and time.monotonic() < until:
                self._changed.wait(until - time.monotonic())

    def _log_once(self, cause: str, level: int, message: str, every_s: float = 60.0) -> None:
        """Log ``message`` once per ``cause`` per ``every_s`` (a failing spawn would otherwise log per attempt)."""
        now = time.monotonic()
        with self._lock:
            if now - self._logged.get(cause, -1e9) < every_s:
                return
            self._logged[cause] = now
        logger.log(level, message)

    # --- jobs ---

    def _next_job(self, slot: Slot) -> Job | None:
        """The oldest queued job still within its deadline (now running on ``slot``), or None after IDLE_CHECK_S."""
        expired = []
        with self._lock:
            job = None
            if not self._queue and not self._closed:
                self._changed.wait(IDLE_CHECK_S)
            now = time.monotonic()
            while self._queue and not self._closed:
                candidate = self._queue.popleft()
                if candidate.deadline <= now:
                    candidate.state = "done"
                    expired.append(candidate)
                    continue
                job = candidate
                job.state, job.slot, slot.state = "running", slot, "busy"
                break
        for stale in expired:
            stale.settle(error=self._queue_timeout())
        return job

    def _queue_timeout(self) -> WorkerUnavailable:
        """The error of a job that waited for a worker until its deadline."""
        down = sum(slot.state == "down" for slot in self._slots)  # read without the lock: a message, not a decision
        if down == self.size:
            return WorkerUnavailable(
                f"no solver worker could be started within the request deadline of {self.deadline_s:g} s (GET /healthz shows the pool); retry later"
            )
        return WorkerUnavailable(f"all {self.size} solver workers stayed busy for the whole request deadline of {self.deadline_s:g} s; retry later")

    def budget_s(self, deadline: float) -> float:
        """The time budget [s] of a task due by ``deadline`` (monotonic s) started now: what is left, less ``budget_margin_s``."""
        return deadline - time.monotonic() - budget_margin_s(self.deadline_s)

    def _deadline_error(self) -> RequestDeadlineExceeded:
        return RequestDeadlineExceeded(
            f"the computation ran past the request deadline of {self.deadline_s:g} s (PLANNER_REQUEST_DEADLINE_S) and was stopped"
        )

    def submit(self, task: str, args: tuple, deadline: float) -> Job:
        """Queue a job, or raise SolverQueueFull at once when ``size`` run and ``queue_size`` wait already."""
        if task not in self.tasks:
            raise KeyError(f"unknown solver task {task!r}")
        self._ensure_started()
        with self._lock:
            if self._closed:
                raise WorkerUnavailable("the service is shutting down; retry")
            running = sum(slot.state == "busy" for slot in self._slots)
            if len(self._queue) + running >= self.size + self.queue_size:
                raise SolverQueueFull(
                    f"all {self.size} solver workers are busy and the queue of {self.queue_size} waiting requests "
                    "is full (PLANNER_SOLVER_WORKERS, PLANNER_SOLVER_QUEUE_SIZE); retry later"
                )
            job = Job(task, args, deadline)
            self._queue.append(job)
            self._changed.notify_all()
        return job

    def cancel(self, job: Job, reason: str) -> None:
        """Drop ``job``: out of the queue now, or its worker killed (its slot replaces it). No-op once done."""
        settle = False
        with self._lock:
            if job.state == "queued":
                with contextlib.suppress(ValueError):
                    self._queue.remove(job)
                job.state, settle = "done", True
            elif job.state == "running" and job.cancel_reason is None:
                job.cancel_reason = reason
                worker = job.slot.worker if job.slot is not None else None
                if worker is not None:
                    logger.info("request cancelled (%s): killing solver worker %s", reason, worker.process.pid)
                    with contextlib.suppress(BaseException):
                        worker.process.kill()
        if settle:
            job.settle(error=RequestCancelled(f"the request was cancelled ({reason}) while it waited for a solver worker"))

    def _expire(self, job: Job) -> None:
        """At the deadline: a job still queued leaves with its 503 now (a running one is killed by its slot)."""
        with self._lock:
            if job.state != "queued":
                return
            with contextlib.suppress(ValueError):
                self._queue.remove(job)
            job.state = "done"
        job.settle(error=self._queue_timeout())

    def run(self, task: str, *args: Any, deadline_s: float | None = None) -> Any:
        """``tasks[task](*args)`` in a worker, from a plain thread, within ``deadline_s`` (default the pool's) from now.

        Raises the task's PlannerError, RequestDeadlineExceeded or WorkerUnavailable (503 both)."""
        deadline = time.monotonic() + (self.deadline_s if deadline_s is None else deadline_s)
        job = self.submit(task, args, deadline)
        try:
            return job.future.result(timeout=max(0.0, deadline - time.monotonic()))
        except concurrent.futures.TimeoutError:
            self._expire(job)
        try:
            return job.future.result(timeout=EXPIRY_GRACE_S)
        except concurrent.futures.TimeoutError:
            self.cancel(job, "past its deadline")
            raise self._deadline_error() from None

    async def run_async(self, task: str, *args: Any, arrival: float | None = None, receive: Callable[[], Awaitable[dict]] | None = None) -> Any:
        """``tasks[task](*args)`` in a worker, awaited without holding a thread, answered by ``arrival + deadline_s``.

        ``arrival``: ``time.monotonic()`` when the request arrived (default now). ``receive``: the request's
        ASGI receive channel, watched for ``http.disconnect`` (then the job is cancelled)."""
        deadline = (time.monotonic() if arrival is None else arrival) + self.deadline_s
        job = self.submit(task, args, deadline)
        answer = asyncio.wrap_future(job.future)
        answer.add_done_callback(_retrieve)
        gone = asyncio.ensure_future(_client_gone(receive)) if receive is not None else None
        try:
            while not answer.done():
                waiting = {answer} if gone is None else {answer, gone}
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    break
                await asyncio.wait(waiting, timeout=remaining, return_when=asyncio.FIRST_COMPLETED)
                if gone is not None and gone.done() and not answer.done():
                    if not gone.cancelled() and gone.exception() is None:
                        self.cancel(job, "the client disconnected")
                        raise RequestCancelled("the client disconnected; its computation was stopped")
                    gone = None  # the channel failed: stop watching it, keep waiting
            if not answer.done():
                self._expire(job)
                await asyncio.wait({answer}, timeout=EXPIRY_GRACE_S)
                if not answer.done():
                    self.cancel(job, "past its deadline")
                    raise self._deadline_error()
            return answer.result()
        except asyncio.CancelledError:
            self.cancel(job, "the request task was cancelled")
            raise
        finally:
            if gone is not None:
                gone.cancel()


def _retrieve(future: asyncio.Future) -> None:
    """Mark an abandoned answer's exception as seen (no 'exception was never retrieved' noise)."""
    if not future.cancelled():
        future.exception()


async def _client_gone(receive: Callable[[], Awaitable[dict]]) -> None:
    """Return when the ASGI channel says ``http.disconnect`` (the body has been read: nothing else comes)."""
    while True:
        message = await receive()
        if message.get("type") == "http.disconnect":
            return
        await asyncio.sleep(0.05)  # a server that answers other messages at once: do not spin
