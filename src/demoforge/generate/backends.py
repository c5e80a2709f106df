"""Execution backends: where attempts run. Each keeps up to ``capacity`` attempts in flight.

A backend provides :meth:`Backend.submit` and :meth:`Backend.next_outcome`; the generation
loop decides what to submit. ``inline`` runs in this process (one worker), ``local`` in
spawned processes, ``ray`` on Ray actors (a cluster, or a local instance).
"""

from __future__ import annotations

import functools
import importlib.util
import logging
import multiprocessing
import os
import secrets
import tempfile
from abc import ABC, abstractmethod
from collections import deque
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any

from typing_extensions import override

from demoforge.errors import DemoforgeError, DependencyNotInstalled
from demoforge.generate.worker import (
    AttemptJob,
    AttemptOutcome,
    AttemptRunner,
    WorkerSettings,
    init_worker,
    run_attempt,
)

if TYPE_CHECKING:
    from demoforge.robot.operator import Operator


log = logging.getLogger(__name__)


class Backend(ABC):
    """Runs attempts; subclasses provide :meth:`submit`, :meth:`next_outcome`, :meth:`close`."""

    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self.in_flight = 0

    @property
    def has_room(self) -> bool:
        """Whether another attempt may be submitted now."""
        return self.in_flight < self.capacity

    def start(self) -> None:  # noqa: B027 - only pools of workers have anything to wait for
        """Return once every worker is up and can take attempts (start-up is not run time)."""

    @abstractmethod
    def submit(self, job: AttemptJob) -> None:
        """Start ``job``."""

    @abstractmethod
    def next_outcome(self) -> AttemptOutcome:
        """Block until one submitted attempt finishes, and return it."""

    @abstractmethod
    def close(self) -> None:
        """Stop the workers (attempts still in flight are abandoned)."""

    def __enter__(self) -> Backend:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


class InlineBackend(Backend):
    """One worker: the attempt runs in this process when its outcome is asked for.

    The only backend for a robot (``operator``: who is in its loop; see ``AttemptRunner``).
    """

    def __init__(self, settings: WorkerSettings, operator: Operator | None = None) -> None:
        super().__init__(1)
        self._runner = AttemptRunner(settings, operator)
        self._queue: deque[AttemptJob] = deque()

    @override
    def submit(self, job: AttemptJob) -> None:
        self._queue.append(job)
        self.in_flight += 1

    @override
    def next_outcome(self) -> AttemptOutcome:
        outcome = self._runner.run(self._queue.popleft())
        self.in_flight -= 1
        return outcome

    @override
    def close(self) -> None:
        self._runner.close()


class ProcessBackend(Backend):
    """``workers`` spawned processes (spawn: no simulator state is forked)."""

    def __init__(self, settings: WorkerSettings, workers: int) -> None:
        super().__init__(workers)
        context = multiprocessing.get_context("spawn")
        self._ready = context.Semaphore(0)
        self._pool = ProcessPoolExecutor(
            workers, mp_context=context, initializer=init_worker, initargs=(settings, self._ready)
        )
        self._futures: set[Future[AttemptOutcome]] = set()

    @override
    def start(self) -> None:
        # the pool spawns a process per task it cannot hand to an idle one
        probes = [self._pool.submit(os.getpid) for _ in range(self.capacity)]
        for _ in range(self.capacity):
            while not self._ready.acquire(timeout=0.2):
                for probe in probes:  # a worker that failed to start breaks the pool
                    if probe.done() and probe.exception() is not None:
                        probe.result()
        wait(probes)

    @override
    def submit(self, job: AttemptJob) -> None:
        self._futures.add(self._pool.submit(run_attempt, job))
        self.in_flight += 1

    @override
    def next_outcome(self) -> AttemptOutcome:
        done, _ = wait(self._futures, return_when=FIRST_COMPLETED)
        future = min(done, key=lambda f: f.result().job.attempt)  # deterministic among ties
        self._futures.discard(future)
        self.in_flight -= 1
        return future.result()

    @override
    def close(self) -> None:
        for future in self._futures:
            future.cancel()
        self._pool.shutdown(wait=True, cancel_futures=True)


class RayWorkersLost(DemoforgeError):
    """Every Ray worker of a run was lost (their nodes died); the run stops, resumable."""


class RayBackend(Backend):
    """``workers`` Ray actors, each with its own runner, on a cluster or a local instance.

    With no ``address`` a local Ray instance starts with its temporary files under
    ``temp_dir`` (inside the run folder) and stops with the run. Ray's servers listen on
    every interface whatever address they are given, so that instance demands a token
    (Ray's token authentication, with a random token made once per process, where the
    installed Ray has it): another machine that reaches its ports cannot use them.
    """

    def __init__(
        self, settings: WorkerSettings, workers: int, address: str | None, temp_dir: Path
    ) -> None:
        super().__init__(workers)
        try:
            import ray
        except ImportError:
            raise DependencyNotInstalled(
                "--backend ray needs Ray: pip install 'demoforge[ray]'"
            ) from None
        self._ray = ray
        self._owns_instance = address is None
        self._saved_env: dict[str, str | None] = {}
        if address is None:
            self._require_a_token()
            ray.init(
                num_cpus=workers,
                _temp_dir=str(_ray_temp_dir(temp_dir)),
                include_dashboard=False,
                log_to_driver=False,
                configure_logging=False,
            )
        else:
            ray.init(address=address, log_to_driver=False)
        actor = ray.remote(num_cpus=1)(_RayRunner)
        self._idle: list[Any] = [actor.remote(settings) for _ in range(workers)]
        self._pending: dict[Any, tuple[Any, AttemptJob]] = {}  # result ref -> (actor, job)
        self._lost: deque[AttemptJob] = deque()  # jobs of a lost worker, waiting for another

    @override
    def start(self) -> None:
        self._ray.get([actor.ready.remote() for actor in self._idle])

    @override
    def submit(self, job: AttemptJob) -> None:
        self._run_on(self._idle.pop(), job)
        self.in_flight += 1

    def _run_on(self, actor: Any, job: AttemptJob) -> None:
        self._pending[actor.run.remote(job)] = (actor, job)

    @override
    def next_outcome(self) -> AttemptOutcome:
        """The next finished attempt; an attempt whose worker was lost runs again elsewhere.

        A lost worker (its node died, its process was killed) returned nothing, and the
        coordinator saves every shard itself, so nothing of that attempt was kept: it runs
        again, with the same attempt number and scene, on the next free worker, and the
        pool goes on one worker smaller. Losing every worker is an error.
        """
        while True:
            ready, _ = self._ray.wait(list(self._pending), num_returns=1)
            actor, job = self._pending.pop(ready[0])
            try:
                outcome: AttemptOutcome = self._ray.get(ready[0])
            except self._ray.exceptions.RayActorError as exc:
                self.capacity -= 1
                if self.capacity == 0:
                    raise RayWorkersLost(f"every Ray worker was lost (last: {exc})") from None
                log.warning("a Ray worker was lost (%s); attempt %d runs again", exc, job.attempt)
                self._lost.append(job)
                if self._idle:
                    self._run_on(self._idle.pop(), self._lost.popleft())
                continue
            if self._lost:  # this worker is free: the lost attempt goes first
                self._run_on(actor, self._lost.popleft())
            else:
                self._idle.append(actor)
            self.in_flight -= 1
            return outcome

    def _require_a_token(self) -> None:
        """Make the local instance Ray starts (its processes inherit our env) ask a token."""
        if importlib.util.find_spec("ray._private.authentication") is None:
            return  # a Ray without token authentication: the README says what that exposes
        if os.environ.get("RAY_AUTH_MODE"):
            return  # the user chose Ray's authentication mode themselves
        token = {"RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": _process_token()}
        self._saved_env = {name: os.environ.get(name) for name in token}
        os.environ.update(token)

    @override
    def close(self) -> None:
        if self._owns_instance:
            self._ray.shutdown()
        for name, value in self._saved_env.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


@functools.cache
def _process_token() -> str:
    """The token of the Ray instances this process starts (Ray reads it once per process)."""
    return secrets.token_hex(32)


RAY_SOCKET_SUFFIX = 72  # what Ray appends to its temp dir for its longest socket path
AF_UNIX_MAX = 107  # bytes in a Unix socket path


def _ray_temp_dir(wanted: Path) -> Path:
    """``wanted``, or where its path is too long for Ray's sockets, a short dir it links to."""
    wanted = wanted.resolve()
    if len(str(wanted).encode()) + RAY_SOCKET_SUFFIX <= AF_UNIX_MAX:
        wanted.mkdir(parents=True, exist_ok=True)
        return wanted
    short = Path(tempfile.mkdtemp(prefix="demoforge-ray-"))
    if not wanted.exists():
        wanted.symlink_to(short, target_is_directory=True)
    return short


class _RayRunner:
    """A Ray actor body: an :class:`AttemptRunner` that lives as long as the actor."""

    def __init__(self, settings: WorkerSettings) -> None:
        self._runner = AttemptRunner(settings)

    def ready(self) -> bool:
        """Answers once the actor's runner is built."""
        return True

    def run(self, job: AttemptJob) -> AttemptOutcome:
        return self._runner.run(job)
