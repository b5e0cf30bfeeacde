"""Feasibility maps on request: one store lookup, then a queue of computations (ROS-free).

* :func:`lookup`: the map request of a problem -- its path, settings, the map key (computed
  once per request) and the stored map if there is one;
* :func:`obtain_map`: the map of one request in the caller's thread: the stored map, else
  computed (and stored); what ``rcdpr map`` does; :func:`local_fetch` the same as the fetch
  of a :class:`rcdpr.app.planning.PlanningService` (``rcdpr plan``);
* :class:`MapService`: what the feasibility node serves, for many concurrent requests:

  - a stored map is answered at once, never behind a computation;
  - **one computation per map key**: a request for a map that is being computed or waits in
    the queue joins that computation (a client that timed out and asked again, two clients
    asking for the same map) instead of computing it again;
  - computations run one at a time, in arrival order, each in its own thread; up to
    ``max_queued`` wait behind the running one, a request for another map beyond that is
    refused (:class:`MapBusy`);
  - a request ends when its ``cancelled()`` says so: while queued with
    :class:`QueueCancelled`; a computation that no request waits for any longer stops between
    chunks (:class:`rcdpr.errors.Cancelled`) and leaves nothing in the store (its chunk work
    directory is removed); ``compute_timeout`` bounds each computation from its start;
  - :meth:`MapService.close` ends every wait and computation (shutdown).

The requests' listeners hear the state of their computation (queued with a position,
computing with the engine's progress, storing).
"""

from __future__ import annotations

import collections
import logging
import threading
from dataclasses import dataclass
from typing import Callable, Optional

from rcdpr.deadline import Deadline
from rcdpr.errors import Cancelled, RcdprError
from rcdpr.progress import fanout

_LOG = logging.getLogger(__name__)


class MapBusy(RcdprError):
    """The queue of computations is full; the request may be repeated later."""


class QueueCancelled(Cancelled):
    """The request was cancelled (or the service closed) while its computation waited."""


@dataclass(frozen=True)
class MapRequest:
    """One map request: the problem, its discretized path, map settings, key, stored map."""

    problem: object
    path: object
    settings: object
    key: str
    cached: object = None         # FeasibilityMap from the store (meta["cache_hit"]) or None


def lookup(problem, store=None, settings=None, path=None) -> MapRequest:
    """The :class:`MapRequest` of ``problem`` (:func:`rcdpr.mapping.lookup.cached_map`)."""
    from rcdpr.mapping.lookup import cached_map

    path, settings, key, cached = cached_map(problem, path, settings, store)
    return MapRequest(problem, path, settings, key, cached)


def compute(request: MapRequest, store=None, **compute_kw):
    """The map of ``request`` computed (and stored in ``store``) without reading the store
    again; ``compute_kw`` go to :func:`rcdpr.mapping.engine.compute_map`.
    """
    from rcdpr.mapping.engine import compute_map

    return compute_map(request.problem, request.path, key=request.key, store=store,
                       settings=request.settings, **compute_kw)


def obtain_map(problem, store=None, settings=None, path=None, **compute_kw):
    """The map of ``problem``: stored, else computed and stored (the caller's thread)."""
    req = lookup(problem, store, settings, path)
    return req.cached if req.cached is not None else compute(req, store, **compute_kw)


def local_fetch(store=None, settings=None, **compute_kw):
    """A :class:`rcdpr.app.planning.PlanningService` fetch that computes the map of the
    problem it is given in the caller's thread (and stores it in ``store``); what
    ``rcdpr plan`` uses. ``compute_kw`` go to :func:`rcdpr.mapping.engine.compute_map`.
    """
    from rcdpr.mapping.key import MapSettings

    settings = MapSettings() if settings is None else settings

    def fetch(problem, key, timeout):
        # the service looked the key up in memory and in the store already
        return compute(MapRequest(problem, problem.discretized_path(), settings, key), store,
                       **compute_kw)

    return fetch


class MapListener:
    """What a request hears of its computation (every method optional, called from the
    service's threads).
    """

    def queued(self, position: int) -> None:
        """Waiting; ``position`` computations are ahead (0: it is next)."""

    def computing(self) -> None:
        """The computation started."""

    def progress(self, update) -> None:
        """A :class:`rcdpr.progress.Update` of the computation (the map and its stages)."""

    def storing(self) -> None:
        """Computed; the map is being handed over."""


class _Job:
    """One computation and the requests waiting for it (guarded by the service's lock)."""

    def __init__(self, request: MapRequest):
        self.request = request
        self.waiters: list = []        # (cancelled, listener) of the requests waiting
        self.started = self.done = False
        self.fmap = self.error = None

    def wanted(self) -> bool:
        return any(not cancelled() for cancelled, _ in self.waiters)

    def tell(self, event: str, *args) -> None:
        for _, listener in list(self.waiters):
            try:
                getattr(listener, event)(*args)
            except Exception as exc:  # noqa: BLE001 -- a listener never stops the work
                _LOG.warning("map listener %s failed: %r", event, exc)


class MapService:
    """Feasibility maps for concurrent requests (module docstring).

    Parameters
    ----------
    store : rcdpr.mapping.store.MapStore, optional
        Stored maps are served from it; computed maps are saved into it.
    settings : rcdpr.mapping.key.MapSettings, optional
    max_queued : int
        Computations that may wait behind the running one [-].
    workers, chunk_size : int, optional
        Of the map engine (:func:`rcdpr.mapping.engine.compute_map`).
    compute_timeout : float, optional
        Deadline of one computation from its start [s]; None or 0: none.
    progress : callable ``(request) -> ProgressCallback``, optional
        A consumer of every computation's progress besides its requests' listeners (e.g. a
        rate-bounded logger naming the problem).
    on_estimate : callable ``(request, rcdpr.admission.MapTimeEstimate)``, optional
        Called with a computation's time estimate before its first chunk.
    compute : callable ``(request, should_cancel, progress) -> FeasibilityMap``, optional
        The computation (default: the map engine with the store); for tests.
    log : callable ``(str) -> None``, optional
        Where unexpected failures of a computation are reported.
    poll : float
        Period at which waiting requests check their ``cancelled()`` [s].
    """

    def __init__(self, store=None, settings=None, *, max_queued: int = 8, workers=None,
                 chunk_size=None, compute_timeout=None, progress=None, on_estimate=None,
                 compute=None, log=None, poll: float = 0.5):
        Deadline("feasibility map computation", compute_timeout, "compute_timeout")
        self.store, self.settings = store, settings
        self.max_queued, self.poll = int(max_queued), float(poll)
        self.compute_timeout = compute_timeout
        self._engine_kw = {"workers": workers, "chunk_size": chunk_size}
        self._progress, self._on_estimate = progress, on_estimate
        self._compute = compute or self._engine
        self._log = log or _LOG.error
        self._cond = threading.Condition()
        self._queue: collections.deque = collections.deque()   # [0] runs
        self._jobs: dict = {}                                  # key -> _Job
        self._closed = False
        self.n_computations = 0

    def lookup(self, problem, path=None) -> MapRequest:
        """The :class:`MapRequest` of ``problem`` in this service's store and settings."""
        return lookup(problem, self.store, self.settings, path)

    def _engine(self, request, should_cancel, progress):
        estimate = self._on_estimate
        return compute(request, self.store, progress=progress, should_cancel=should_cancel,
                       on_estimate=None if estimate is None else lambda e: estimate(request, e),
                       **self._engine_kw)

    # ------------------------------------------------------------------ requests
    def obtain(self, request: MapRequest, cancelled: Callable[[], bool] = lambda: False,
               listener: Optional[MapListener] = None):
        """The map of ``request``; raises :class:`MapBusy`, :class:`QueueCancelled`, or the
        computation's error (:class:`rcdpr.errors.Cancelled` once nobody wants it).
        """
        if request.cached is not None:
            return request.cached
        listener = listener or MapListener()
        waiter = (cancelled, listener)
        with self._cond:
            job = self._jobs.get(request.key)
            if job is None:
                if self._closed:
                    raise QueueCancelled("the map service is shutting down")
                if len(self._queue) > self.max_queued:
                    raise MapBusy(f"{len(self._queue)} goals running or queued (max_queued_goals "
                                  f"= {self.max_queued}); retry later")
                job = self._jobs[request.key] = _Job(request)
                self._queue.append(job)
            job.waiters.append(waiter)
            self._start_next()
            while not job.done:
                if cancelled() or self._closed:
                    job.waiters.remove(waiter)
                    if not job.started:
                        if not job.waiters:
                            self._drop(job)
                        raise QueueCancelled("cancelled while queued")
                    if not job.waiters or self._closed:
                        while not job.done:         # stops at the engine's next chunk
                            self._cond.wait(self.poll)
                        if job.error is not None:
                            raise job.error
                    raise Cancelled("feasibility map computation: cancelled")
                if not job.started:
                    listener.queued(self._queue.index(job))
                self._cond.wait(self.poll)
        if job.error is not None:
            raise job.error
        return job.fmap

    def close(self) -> None:
        """End every wait now; running computations stop at their next chunk."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    @property
    def queued(self) -> int:
        """Computations running or waiting."""
        with self._cond:
            return len(self._queue)

    # ------------------------------------------------------------------ computations
    def _drop(self, job) -> None:
        """Forget a job that never started (caller holds the lock)."""
        self._queue.remove(job)
        del self._jobs[job.request.key]
        self._cond.notify_all()

    def _start_next(self) -> None:
        """Start the head of the queue unless it runs (caller holds the lock)."""
        if self._queue and not self._queue[0].started:
            job = self._queue[0]
            job.started = True
            self.n_computations += 1
            threading.Thread(target=self._run, args=(job,), daemon=True,
                             name=f"map-{job.request.key[:12]}").start()

    def _run(self, job) -> None:
        key = job.request.key

        def unwanted():
            with self._cond:
                return self._closed or not job.wanted()

        should_cancel = Deadline("feasibility map computation", self.compute_timeout,
                                 "compute_timeout", unwanted)
        job.tell("computing")
        try:
            fmap = self._compute(job.request, should_cancel, fanout(
                lambda update: job.tell("progress", update),
                None if self._progress is None else self._progress(job.request)))
            job.tell("storing")
            job.fmap = fmap
        except BaseException as exc:  # noqa: BLE001 -- handed to the waiting requests
            if isinstance(exc, Cancelled) and self.store is not None:
                self.store.clear_work(key)           # a cancelled map leaves nothing behind
            elif not isinstance(exc, RcdprError):
                self._log(f"map computation failed: {exc!r}")
            job.error = exc
        finally:
            with self._cond:
                job.done = True
                self._queue.remove(job)
                del self._jobs[key]
                self._start_next()
                self._cond.notify_all()
