"""The worker pool on Ray: what :func:`~.pool.map_frames` does with ``--backend ray``.

``workers`` actors (one CPU each) each start the frame plan once, as a local worker process
does, and do one item at a time; the results come back in the items' order, the same values
(results, or the :class:`~fusion_core.errors.FusionReviewError` a frame raised) as from the local
pool. Each actor holds at most :data:`QUEUED_PER_ACTOR` items, and no item is sent further than
:data:`AHEAD_PER_ACTOR` per actor past the oldest unfinished one, so the driver's memory stays
flat however many items there are.

An item whose actor dies (its process killed, out of memory, its node lost) is sent again to a
fresh actor; after :data:`MAX_ATTEMPTS` deaths it comes back as a :class:`WorkerLostError`, so
the frame is recorded as failed and tried again by the next run. When the driver stops (an
error, ``fail_fast``, Ctrl-C) the actors are killed; the frames they had begun have no complete
files, and a rerun does them.

Without an address, a Ray instance is started for the call and stopped after it; where this
process is already connected to Ray (``ray.init`` done), that instance is used.
"""

from __future__ import annotations

import logging
import os
from collections import Counter, deque
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from fusion_core.errors import ConfigError, FusionReviewError, WorkerLostError
from fusion_core.runs.backend import ray_not_installed

#: deaths of its actor after which an item is given up (a frame failure)
MAX_ATTEMPTS = 3
#: items sent to an actor before it finished the one it is doing: it never waits for the next
QUEUED_PER_ACTOR = 2
#: how far, in items per actor, the sent items may run ahead of the oldest unfinished one
AHEAD_PER_ACTOR = 4
#: Ray's switch between a node reachable from other machines (its default on Linux) and one on
#: the loopback interface only; read when ``ray`` is first imported
_RAY_CLUSTER_SWITCH = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
#: no dashboard log lines or worker output on the driver's terminal, under the progress bar
_QUIET = {"logging_level": logging.WARNING, "log_to_driver": False}


class FrameActor:
    """A Ray actor's state: the plan, and the task it started at the actor's first item."""

    def __init__(self, plan: Any):
        self.plan = plan
        self.task: Callable | None = None

    def attempt(self, item):
        """The task's result for ``item``, or the bad-input error it raised, returned as a local
        worker returns it; also the error of a start that failed on this actor's node (a model
        file the node lacks), for each of its items."""
        try:
            if self.task is None:
                self.task = self.plan.start()
            return self.task(item)
        except FusionReviewError as error:
            return error


def ray_outcomes(plan: Any, items: Sequence, workers: int, address: str | None) -> Iterator:
    """Each item's outcome, in order (its result, or the error it returned), of the frame plan
    ``plan`` (a :class:`~.pool.FramePlan`) on
    ``min(workers, len(items))`` actors of the Ray cluster at ``address``, or of a Ray
    instance started here when ``address`` is None."""
    ray = _import_ray(local=address is None)
    started_here = not ray.is_initialized()
    if started_here and address is None:
        start_local_ray(workers)
    elif started_here:
        _connect(ray, address)
    actors = _Actors(ray, plan, min(workers, len(items)))
    try:
        yield from _outcomes(ray, actors, items)
    finally:
        actors.kill()
        if started_here:
            ray.shutdown()


def start_local_ray(cpus: int):
    """Start a Ray instance of ``cpus`` CPUs on this machine, listening on the loopback interface
    only, and connect this process to it; the ``ray`` module. (Ray reads that switch when it is
    first imported: in a process that imported it before, Ray's own default applies.)"""
    ray = _import_ray(local=True)
    ray.init(num_cpus=cpus, include_dashboard=False, **_QUIET)
    return ray


def _import_ray(local: bool):
    """The ``ray`` module, or a :class:`ConfigError` saying how to install it. ``local``: a Ray
    instance this process starts listens on the loopback interface only."""
    if local:
        os.environ.setdefault(_RAY_CLUSTER_SWITCH, "0")
    try:
        import ray
    except ImportError:
        raise ray_not_installed() from None
    return ray


def _connect(ray, address: str) -> None:
    try:
        ray.init(address=address, **_QUIET)
    except ConnectionError as error:
        raise ConfigError(f"address {address}: cannot connect to Ray ({error})") from None


class _Actors:
    """The pool's actors, by slot; a dead one is replaced by a fresh one in its slot."""

    def __init__(self, ray, plan: Any, count: int):
        self._ray = ray
        self._plan = plan
        self._remote = ray.remote(num_cpus=1, max_restarts=0)(FrameActor)
        self.slots = [self._remote.remote(plan) for _ in range(count)]

    def send(self, slot: int, item):
        return self.slots[slot].attempt.remote(item)

    def replace(self, slot: int, dead) -> None:
        """A fresh actor in ``slot`` if ``dead`` is still there (its other items fail too)."""
        if self.slots[slot] is dead:
            self._ray.kill(dead)
            self.slots[slot] = self._remote.remote(self._plan)

    def kill(self) -> None:
        for actor in self.slots:
            self._ray.kill(actor)


def _outcomes(ray, actors: _Actors, items: Sequence) -> Iterator:
    """Each item's outcome, in order: its result, the error it returned, or a
    :class:`WorkerLostError` after :data:`MAX_ATTEMPTS` deaths of its actor."""
    count = len(actors.slots)
    ahead = AHEAD_PER_ACTOR * count
    queued = [0] * count  # items sent to each slot and not finished
    deaths: Counter[int] = Counter()  # item index -> deaths of its actors
    pending: dict = {}  # object ref -> (item index, slot, actor)
    finished: dict[int, object] = {}
    retry: deque[int] = deque()
    next_new = next_out = 0
    while next_out < len(items):
        while retry or (next_new < len(items) and next_new < next_out + ahead):
            slot = min(range(count), key=queued.__getitem__)
            if queued[slot] >= QUEUED_PER_ACTOR:
                break
            if retry:
                index = retry.popleft()
            else:
                index, next_new = next_new, next_new + 1
            pending[actors.send(slot, items[index])] = (index, slot, actors.slots[slot])
            queued[slot] += 1
        [ref], _ = ray.wait(list(pending), num_returns=1)
        index, slot, actor = pending.pop(ref)
        queued[slot] -= 1
        try:
            finished[index] = ray.get(ref)
        except ray.exceptions.RayActorError:
            deaths[index] += 1
            actors.replace(slot, actor)
            if deaths[index] < MAX_ATTEMPTS:
                retry.append(index)
            else:
                finished[index] = WorkerLostError(deaths[index])
        while next_out in finished:
            yield finished.pop(next_out)
            next_out += 1
