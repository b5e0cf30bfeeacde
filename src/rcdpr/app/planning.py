"""PlanningService: feasibility maps and plans for many concurrent requests (ROS-free).

What the planner node wraps (``rcdpr_planner.planner_node`` only translates messages); the same
object serves any front end that gets maps from somewhere else (an action, a queue, a local
computation). For every request it

1. resolves the problem once per request digest (:meth:`PlanningService.problem`) and
   remembers the map key of every problem it has seen, so a later request may name the map
   by its key alone (:meth:`PlanningService.known`);
2. gets the map from memory (LRU of ``max_maps``), else from the persistent ``store``, else
   from the ``fetch`` callable. Concurrent requests for one missing map share **one** fetch:
   all of them get its map or the same exception; a failure is not remembered, the next
   request fetches again. A fetch that got no answer (:class:`FetchRetry`) is repeated up to
   ``fetch_attempts`` times within the request's timeout. With an ``alive`` callable (the map
   source's liveness, e.g. a heartbeat) the service waits for the source to be alive before
   each attempt (at most ``source_timeout``) and, while an attempt runs, fails it -- and so
   every request waiting for that map -- as soon as the source is no longer alive
   (:class:`MapUnavailable`); the next request sends a new fetch, so a restarted source serves
   it. :meth:`PlanningService.close` ends every wait at once (node shutdown);
3. plans with :func:`rcdpr.planning.plan`, memoized per (map key, :class:`PlanSettings`); two
   concurrent requests with the same key and settings plan once. Step VII (the selection) is
   memoized per (map key, h1, h2), so a new objective on a known map does not select again.
   Step VII, the planner and the check each run under their own deadline
   (``selection_timeout``, ``planner_timeout``, ``verify_timeout``;
   :class:`rcdpr.deadline.Deadline`) and stop with :class:`rcdpr.errors.DeadlineExceeded`
   naming the stage when it passes, or with :class:`rcdpr.errors.Cancelled` on
   :meth:`PlanningService.close`. A deadline belongs to the computation, not to a request:
   concurrent requests share one computation (memoized), and a computation stopped by its
   deadline is not remembered;
4. with a ``plan_cache`` (:class:`rcdpr.app.plan_cache.PlanCache`, next to the map store),
   keeps every checked plan without a violation under its plan key
   (:func:`rcdpr.app.plan_cache.plan_key`: the problem, the map settings, the plan settings,
   the check's sampling, the code), and :meth:`PlanningService.stored_plan` answers a repeat
   request from it without the map (:meth:`PlanningService.serve` too: a restarted node
   answers a plan it stored without fetching the map). ``rcdpr plan CASE`` and the planner
   node run this one flow.

Problems (per digest), selections and plans are each computed once for concurrent callers
(:class:`SingleFlight`) and kept in an LRU.

Thread safety: every public method may be called from any number of threads; one lock guards
the caches, and no computation or fetch runs while it is held.
"""

from __future__ import annotations

import collections
import logging
import math
import threading
import time
from dataclasses import dataclass

from rcdpr.deadline import Deadline
from rcdpr.errors import ProblemError, RcdprError
from rcdpr.app.plan_cache import plan_key, plan_text
from rcdpr.mapping.key import jsonable, map_key, MapSettings
from rcdpr.planning.settings import SettingsError

_LOG = logging.getLogger(__name__)


# ----------------------------------------------------------------------------- failures
class MapFetchError(RcdprError):
    """The map could not be obtained: the fetch failed, or returned a different map."""


class MapUnavailable(MapFetchError):
    """The map source cannot be reached (or never answered within the attempts)."""


class MapTimeout(MapFetchError, TimeoutError):
    """The map was not ready within the request's timeout."""


class UnknownMapError(RcdprError):
    """A map key this service has never resolved a problem for, or no longer holds."""


class FetchRetry(RcdprError):
    """Raised by a fetch callable when an attempt got no answer and may be repeated."""


def check_and_annotate(problem, plan, path=None, refine=None, map_settings=None,
                       should_cancel=None, progress=None):
    """:func:`rcdpr.execution.check.check_plan` of ``plan``, recorded in it
    (``PlanCheck.annotate``: ``plan.check``, the steps' changes in the sequences' order);
    returns the check. What ``rcdpr plan`` and :class:`PlanningService` both do with a new plan.
    """
    from rcdpr.execution.check import check_plan
    from rcdpr.planning.verify import DEFAULT_REFINE

    check = check_plan(problem, plan, path, DEFAULT_REFINE if refine is None else refine,
                       settings=map_settings, should_cancel=should_cancel, progress=progress)
    check.annotate(plan)
    return check


def check_timeout(timeout, field="timeout") -> float:
    """``timeout`` [s] as a float if it is finite and > 0, else :class:`SettingsError`.

    A request's timeout <= 0 made the planner node send every goal attempt at once and answer
    a misleading "did not answer (3 attempts)"; it is invalid instead.
    """
    try:
        t = float(timeout)
    except (TypeError, ValueError):
        raise SettingsError(field, f"must be a time in seconds, got {timeout!r}") from None
    if isinstance(timeout, bool) or not math.isfinite(t) or t <= 0.0:
        raise SettingsError(field, f"must be a finite time > 0 [s], got {t!r}")
    return t


# ----------------------------------------------------------------------------- helpers
class _Lru:
    """A small LRU mapping; the caller holds the service lock."""

    def __init__(self, size: int):
        self.size = int(size)
        self._d = collections.OrderedDict()

    def get(self, key):
        if key not in self._d:
            return None
        self._d.move_to_end(key)
        return self._d[key]

    def put(self, key, value) -> None:
        self._d[key] = value
        self._d.move_to_end(key)
        while len(self._d) > self.size:
            self._d.popitem(last=False)

    def __len__(self):
        return len(self._d)


class _Flight:
    __slots__ = ("done", "value", "error", "waiters")

    def __init__(self):
        self.done = threading.Event()
        self.value = None
        self.error = None
        self.waiters = 0


class SingleFlight:
    """Run ``fn`` once for all concurrent callers of the same key.

    The first caller of a key (the owner) runs ``fn``; callers arriving while it runs wait
    (up to their ``timeout``) and get the same value, or the same exception. Nothing is kept
    once the owner is done: a later call runs ``fn`` again.
    """

    def __init__(self):
        self._lock = threading.Lock()
        self._flights = {}

    def run(self, key, fn, timeout=None, on_timeout=None):
        """``fn()`` for the owner, its value (or exception) for the waiters.

        ``on_timeout()`` builds the exception a waiter raises when ``timeout`` [s] passes.
        """
        with self._lock:
            flight = self._flights.get(key)
            owner = flight is None
            if owner:
                flight = self._flights[key] = _Flight()
            else:
                flight.waiters += 1
        if owner:
            try:
                flight.value = fn()
                return flight.value
            except BaseException as exc:
                flight.error = exc
                raise
            finally:
                with self._lock:
                    del self._flights[key]
                flight.done.set()
        if not flight.done.wait(timeout):
            raise on_timeout() if on_timeout else TimeoutError(f"not done within {timeout} s")
        if flight.error is not None:
            raise flight.error
        return flight.value

    def waiters(self, key) -> int:
        """Callers waiting for the running ``fn`` of ``key`` (0 when none runs)."""
        with self._lock:
            flight = self._flights.get(key)
            return flight.waiters if flight is not None else 0


# ----------------------------------------------------------------------------- the service
@dataclass(frozen=True)
class Known:
    """A resolved problem: its discretized path and the key of its feasibility map."""

    problem: object
    path: object
    key: str


def map_shape(known: Known):
    """(n_configs, n_points) of ``known``'s map (None without its path)."""
    if known.path is None:
        return None
    return len(known.problem.configurations()), len(known.path.positions)


@dataclass(frozen=True)
class Served:
    """The answer to one request."""

    plan: object          # rcdpr.planning.Plan
    known: Known
    map_from_cache: bool  # the map was in memory or in the store before this request
    check: object = None  # rcdpr.execution.check.PlanCheck (service with a verify_refine)


class PlanningService:
    """Feasibility maps and plans for concurrent requests (see the module docstring).

    Parameters
    ----------
    fetch : callable ``(source, key, timeout) -> FeasibilityMap``
        Gets a missing map: ``source`` is what the request passed (a problem, a message ...),
        ``key`` the expected map key, ``timeout`` the seconds left [s]. Raises
        :class:`MapFetchError` (or any :class:`rcdpr.errors.RcdprError`) on failure,
        :class:`FetchRetry` when an attempt may be repeated (the next attempt may reuse what
        the previous one sent). A ``fetch_over(key)`` method, if it has one, is called once
        the attempts for ``key`` are over (map or failure).
    store : rcdpr.mapping.store.MapStore, optional
        Persistent maps: read before fetching, fetched maps are saved into it.
    map_settings : rcdpr.mapping.key.MapSettings, optional
        Part of every map key (must match the map source's).
    max_maps, max_problems, max_known, max_plans, max_selections : int
        Sizes of the in-memory caches [-]. A selection holds the cleaned map (n_C x n_P
        bools, 6.5 MB on tubular-outer), hence the small default.
    fetch_attempts : int
        Attempts per fetch when it raises :class:`FetchRetry` [-].
    log : callable ``(str) -> None``, optional
        Where warnings go (default: the ``logging`` module).
    alive : callable ``() -> bool``, optional
        Whether the map source is alive now (e.g. its heartbeat is recent). Given, every
        fetch attempt runs in its own thread and ``fetch`` is called with the keyword
        ``abort`` (a :class:`threading.Event` set when the service gives the attempt up: the
        source died, the request timed out, or :meth:`close`); the fetch should then return
        soon (raise anything). Without it, the fetch runs in the caller's thread, as before.
    source_timeout : float
        Max wait for a source that is not alive before an attempt [s] (``alive`` only).
    liveness_poll : float
        Period of the ``alive`` checks while an attempt runs [s].
    verify_refine : int, optional
        Given, every new plan is checked once (memoized with it) by
        :func:`rcdpr.execution.check.check_plan` with this many samples per interval: the
        verification between the path points and the reconfiguration sequences. The check is
        written into the plan (``PlanCheck.annotate``) and :meth:`serve` refuses a plan it
        finds violated unless ``allow_violations``. None: plans are not checked.
    selection_timeout, planner_timeout, verify_timeout : float or None
        Deadlines of Step VII, of the planner and of the check [s], each per computation;
        ``None`` or 0: none (module docstring).
    progress : rcdpr.progress.ProgressCallback, optional
        Receives the progress of Step VII and of the planner (e.g. a rate-bounded logger,
        :func:`rcdpr.progress.log_reporter`).
    plan_cache : rcdpr.app.plan_cache.PlanCache, optional
        Persistent plans (with a ``verify_refine``): a new plan whose check finds no violation
        is stored with the text ``describe(plan, check)`` and its map key (module docstring).
    describe : callable ``(plan, check) -> str``, optional
        The text stored with a plan (default :func:`rcdpr.app.plan_cache.plan_text`, what
        ``rcdpr plan`` prints: a node and the command then serve each other's plans).
    """

    def __init__(self, fetch, *, store=None, map_settings=None, max_maps=4, max_problems=64,
                 max_known=256, max_plans=256, max_selections=8, fetch_attempts=3, log=None,
                 verify_refine=None, alive=None, source_timeout=10.0, liveness_poll=0.2,
                 selection_timeout=None, planner_timeout=None, verify_timeout=None,
                 progress=None, plan_cache=None, describe=None):
        if int(fetch_attempts) < 1:
            raise ProblemError("fetch_attempts", f"must be >= 1, got {fetch_attempts!r}")
        self._fetch = fetch
        self._alive = alive
        self.source_timeout = float(source_timeout)
        self.liveness_poll = float(liveness_poll)
        self._closed = threading.Event()
        self.verify_refine = verify_refine
        self.progress = progress
        self.timeouts = {"selection": selection_timeout, "planner": planner_timeout,
                         "verify": verify_timeout}
        for name, t in self.timeouts.items():
            Deadline(name, t, f"{name}_timeout")           # a bad value fails here, at once
        self.store = store
        self.plan_cache = plan_cache
        self.describe = describe or plan_text
        self.map_settings = map_settings if map_settings is not None else MapSettings()
        self.fetch_attempts = int(fetch_attempts)
        self._warn = log or _LOG.warning
        self._lock = threading.Lock()
        self._maps = _Lru(max_maps)          # key -> FeasibilityMap
        self._problems = _Lru(max_problems)  # request digest -> Known
        self._known = _Lru(max_known)        # key -> Known
        self._plans = _Lru(max_plans)        # (key, settings) -> (Plan, PlanCheck or None)
        self._selections = _Lru(max_selections)  # (key, h1, h2) -> Selection
        self._map_flights = SingleFlight()
        self._problem_flights = SingleFlight()
        self._selection_flights = SingleFlight()
        self._plan_flights = SingleFlight()
        self.n_fetches = 0                   # fetch calls made (for tests and logs)

    # ------------------------------------------------------------------ memo
    def _memoized(self, cache, flights, key, compute):
        """``cache[key]``, else ``compute()`` once for all concurrent callers, then cached."""
        with self._lock:
            hit = cache.get(key)
        if hit is not None:
            return hit

        def once():
            with self._lock:                 # a caller that finished just before us
                hit = cache.get(key)
            if hit is not None:
                return hit
            value = compute()
            with self._lock:
                cache.put(key, value)
            return value

        return flights.run(key, once)

    # ------------------------------------------------------------------ problems
    def problem(self, build, digest=None) -> Known:
        """The resolved problem of a request.

        ``build()`` returns the :class:`rcdpr.model.Problem`; with a ``digest`` (a string
        naming the request's content, e.g. a hash) it is built only once per digest.
        """
        if digest is None:
            return self._resolve(build)
        return self._memoized(self._problems, self._problem_flights, digest,
                              lambda: self._resolve(build))

    def _resolve(self, build) -> Known:
        problem = build()
        path = problem.discretized_path()
        known = Known(problem, path, map_key(problem, path, self.map_settings))
        with self._lock:
            self._known.put(known.key, known)
        return known

    def known(self, key: str) -> Known:
        """The problem of a map key resolved before; :class:`UnknownMapError` otherwise."""
        with self._lock:
            hit = self._known.get(key)
        if hit is None:
            raise UnknownMapError(f"map {key!r} is unknown to this planner; send the problem "
                                  "once")
        return hit

    # ------------------------------------------------------------------ maps
    def _held(self, key, shape=None):
        """The map of ``key`` from memory or the store, or None.

        With ``shape`` (n_configs, n_points), a stored map of another shape is deleted and
        reported absent (:meth:`rcdpr.mapping.store.MapStore.load`): it is fetched again.
        """
        with self._lock:
            fmap = self._maps.get(key)
        if fmap is None and self.store is not None:
            t0 = time.perf_counter()
            fmap = self.store.load(key, shape=shape)
            if fmap is not None:
                fmap.meta["cache_hit"] = True
                fmap.meta["load_seconds"] = time.perf_counter() - t0
                with self._lock:
                    self._maps.put(key, fmap)
        return fmap

    def fmap(self, key: str, source=None, timeout: float = 600.0, shape=None):
        """``(map, from_cache)``: the map of ``key`` and whether it was held before the call.

        ``source`` is passed to ``fetch`` when the map must be fetched; ``None`` means it may
        not be (the request named a key only): :class:`UnknownMapError` then. ``shape``
        (n_configs, n_points), if given, is the shape a stored map must have.
        """
        timeout = check_timeout(timeout)
        fmap = self._held(key, shape)
        if fmap is not None:
            return fmap, True
        if source is None:
            raise UnknownMapError(f"map {key!r} is no longer cached; send the problem")
        fmap = self._map_flights.run(
            key, lambda: self._held(key, shape) or self._fetch_and_keep(source, key, timeout),
            timeout, lambda: MapTimeout(f"feasibility map not ready within {timeout} s"))
        return fmap, False

    def _fetch_and_keep(self, source, key, timeout):
        deadline = time.monotonic() + timeout
        try:
            for attempt in range(1, self.fetch_attempts + 1):
                with self._lock:
                    self.n_fetches += 1
                try:
                    fmap = self._attempt(source, key, deadline)
                    break
                except FetchRetry as exc:
                    if attempt == self.fetch_attempts:
                        raise MapUnavailable(f"{exc} ({attempt} attempts)") from None
        finally:
            over = getattr(self._fetch, "fetch_over", None)
            if callable(over):
                over(key)
        if fmap is None:
            raise MapFetchError(f"the map source returned no map for {key[:12]}")
        if fmap.key and fmap.key != key:
            raise MapFetchError(f"the map source computed map {fmap.key[:12]}, expected "
                                f"{key[:12]} (different core versions?)")
        fmap.key = key                       # a source may leave it empty (a local computation)
        if self.store is not None and not self.store.contains(key):
            try:
                self.store.save(fmap, key)
            except OSError as exc:
                self._warn(f"cannot store map {key[:12]}: {exc}")
        with self._lock:
            self._maps.put(key, fmap)
        return fmap

    def _attempt(self, source, key, deadline):
        """One fetch attempt; with ``alive``, watched for the source's death (module doc)."""
        if self._alive is None:
            return self._fetch(source, key, max(deadline - time.monotonic(), 0.0))
        self._await_source(deadline)
        abort, finished, box = threading.Event(), threading.Event(), {}

        def run():
            try:
                box["value"] = self._fetch(source, key, max(deadline - time.monotonic(), 0.0),
                                           abort=abort)
            except BaseException as exc:  # noqa: BLE001 -- handed to the waiting caller
                box["error"] = exc
            finally:
                finished.set()

        threading.Thread(target=run, name=f"fetch-{key[:12]}", daemon=True).start()
        while not finished.wait(self.liveness_poll):
            why = self._give_up_reason(deadline)
            if why is not None:
                abort.set()
                finished.wait(1.0)           # let the fetch cancel its goal; do not hang on it
                raise why
        if "error" in box:
            raise box["error"]
        return box["value"]

    def _give_up_reason(self, deadline):
        """The exception that ends a running attempt now, or None to go on waiting."""
        if self._closed.is_set():
            return MapUnavailable("the planning service is shutting down")
        if not self._alive():
            return MapUnavailable("the map source stopped showing signs of life while the "
                                  "map was computed (node died?); the next request sends it "
                                  "again")
        if time.monotonic() > deadline:
            return MapTimeout("feasibility map not ready within the request's timeout")
        return None

    def _await_source(self, deadline):
        """Wait (at most ``source_timeout`` and the time left) until the source is alive."""
        end = min(time.monotonic() + self.source_timeout, deadline)
        while not self._alive():
            if self._closed.is_set():
                raise MapUnavailable("the planning service is shutting down")
            if time.monotonic() >= end:
                raise MapUnavailable(f"the map source is not alive (waited up to "
                                     f"{self.source_timeout:g} s)")
            self._closed.wait(min(self.liveness_poll, max(end - time.monotonic(), 0.0)))

    def close(self) -> None:
        """End every running fetch attempt and source wait now (they raise MapUnavailable)."""
        self._closed.set()

    # ------------------------------------------------------------------ plans
    def plan(self, known: Known, fmap, settings):
        """The plan of ``known`` on its map with ``settings`` (memoized, planned once).

        A :class:`rcdpr.errors.ProblemError` of the planner (a setting it cannot use for this
        map) is raised as :class:`rcdpr.planning.settings.SettingsError` naming the same field.
        """
        return self.plan_checked(known, fmap, settings)[0]

    def plan_checked(self, known: Known, fmap, settings, case=None):
        """``(plan, check)``: :meth:`plan` and its check (``None`` without a ``verify_refine``).

        ``case`` names the problem in the explanation of a :class:`NoPlanError` (default: its
        source file).
        """
        return self._memoized(self._plans, self._plan_flights, (known.key, settings),
                              lambda: self._plan_once(known, fmap, settings, case))

    def selection(self, known: Known, fmap, h1, h2):
        """Step VII of ``known``'s map (memoized per map key, h1, h2)."""
        from rcdpr.planning import selection as step7   # scipy: only when selecting (a stored
        #                                                 plan of rcdpr plan needs none)
        return self._memoized(
            self._selections, self._selection_flights, (known.key, h1, h2),
            lambda: step7.select_configurations(
                fmap, h1, h2, should_cancel=self._deadline("selection", "Step VII selection"),
                progress=self.progress))

    # ------------------------------------------------------------------ stored plans
    def plan_key(self, problem, settings):
        """The key of ``problem``'s plan with ``settings`` in the ``plan_cache`` (None without
        one, or without a ``verify_refine``: only checked plans are stored).
        """
        if self.plan_cache is None or self.verify_refine is None:
            return None
        return plan_key(problem, self.map_settings, settings, self.verify_refine)

    def stored_plan(self, problem, settings):
        """The stored entry of this plan (``plan``, ``text``, ``map_key``, ``written``: see
        :meth:`rcdpr.app.plan_cache.PlanCache.load`), or None. Needs neither the map nor the
        discretized path.
        """
        key = self.plan_key(problem, settings)
        return None if key is None else self.plan_cache.load(key)

    def _plan_held(self, known, settings):
        """``(plan, check)`` of ``known`` with ``settings`` from memory, else from the
        ``plan_cache`` (a :class:`rcdpr.planning.Plan` read back with its check, kept in
        memory from then on), else None.
        """
        with self._lock:
            hit = self._plans.get((known.key, settings))
        if hit is not None:
            return hit
        entry = self.stored_plan(known.problem, settings)
        if entry is None or entry["map_key"] != known.key:
            return None
        from rcdpr.planning.result import Plan

        try:
            plan = Plan.from_dict(entry["plan"])
        except (ProblemError, KeyError, TypeError, ValueError) as exc:  # not a plan: plan again
            self._warn(f"stored plan not used ({exc})")
            return None
        if plan.check is None or not plan.check.ok:
            return None
        plan.settings = settings             # not in the file; part of the plan key
        with self._lock:
            self._plans.put((known.key, settings), (plan, plan.check))
        return plan, plan.check

    def _keep(self, known, settings, plan, check) -> None:
        """Store a checked plan without a violation in the ``plan_cache``."""
        key = self.plan_key(known.problem, settings)
        if key is None or check is None or not check.ok:
            return
        # the plan dictionary rcdpr.io.plan_io.plan_dict writes as plan.json
        self.plan_cache.try_save(key, jsonable(plan.to_dict()), self.describe(plan, check),
                                 known.key, warn=self._warn)

    def _deadline(self, name, stage):
        """The :class:`Deadline` of one computation, started now (also ends on close)."""
        return Deadline(stage, self.timeouts[name], f"{name}_timeout", self._closed.is_set)

    def _plan_once(self, known, fmap, settings, case=None):
        from rcdpr.planning import planner            # scipy, networkx: only when planning
        from rcdpr.planning.coverage import NoPlanError

        try:
            sel = self.selection(known, fmap, settings.h1, settings.h2)
            result = planner.plan(fmap, known.problem.configurations(), settings, selection=sel,
                                  should_cancel=self._deadline("planner",
                                                               f"{settings.planner} planner"),
                                  progress=self.progress)
        except SettingsError:
            raise
        except NoPlanError as exc:              # name the objects and cables responsible
            raise exc.explained(known.problem, fmap,
                                case or str(known.problem.source or "")) from None
        except ProblemError as exc:
            raise SettingsError(exc.field, exc.problem) from None
        check = None
        if self.verify_refine is not None:
            check = check_and_annotate(
                known.problem, result, known.path, self.verify_refine, self.map_settings,
                self._deadline("verify", "verification between path points"), self.progress)
            self._keep(known, settings, result, check)
        return result, check

    # ------------------------------------------------------------------ one request
    def serve(self, settings, *, map_id="", build=None, digest=None, source=None,
              timeout=600.0, allow_violations=False) -> Served:
        """Answer one request: by ``map_id``, or for the problem ``build()`` / ``source``.

        With a ``verify_refine`` (constructor), a plan that violates a constraint between its
        path points raises :class:`rcdpr.planning.verify.PlanViolationError` unless
        ``allow_violations``.
        """
        timeout = check_timeout(timeout)
        if map_id:
            known = self.known(map_id)
            source = None
        else:
            known = self.problem(build, digest)
        held = self._plan_held(known, settings)
        if held is not None:                 # planned before (memory or the plan cache): no map
            (result, check), from_cache = held, True
        else:
            fmap, from_cache = self.fmap(known.key, source, timeout, map_shape(known))
            result, check = self.plan_checked(known, fmap, settings)
        if check is not None and not check.ok and not allow_violations:
            check.raise_for_violations()
        return Served(result, known, from_cache, check)
