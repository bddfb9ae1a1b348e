"""pybullet, imported quietly (its C module prints its build time on import, which would
break a clean console and the one-line error contract of the CLI), and a client wrapper."""

from __future__ import annotations

import os
import sys
import threading
from collections.abc import Callable, Hashable
from functools import partial
from typing import Any, ClassVar


def _import_quietly():  # noqa: ANN202 - returns the module
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        import pybullet as module
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)
    return module


pybullet = _import_quietly()
POOL_SIZE = 8  # idle clients kept for reuse: more than a process holds open at once
RESET_EVERY = 64  # releases between full resets: removeBody keeps about 2 kB per body


class BulletClient:
    """pybullet's functions bound to one DIRECT client (`physicsClientId` filled in).

    pybullet_utils' BulletClient does the same but connects with an options string, which
    makes pybullet print "argv[0]=" to stdout on every connection. Bound functions are
    kept on the instance after first use: the hot loops (stepping, velocities) call them
    thousands of times an episode.

    Connecting takes about 10 ms and emptying a client with `resetSimulation` about 1.5 ms,
    while removing its few bodies takes under 0.1 ms: so `lease` hands out a client from a
    pool, and `release` removes its bodies and constraints (newest first, so the next
    scene gets the same body ids as in a fresh client) and returns it. Shapes and
    textures survive that, so `cached` makes each once per client. pybullet keeps a
    little memory of every removed body, and pair filters outlive their bodies, so every
    RESET_EVERY-th release, and any after a pair filter was set, resets the client fully
    (and forgets what it made); a test checks that no scene can tell a reused client
    from a fresh one. A client is only ever
    held by one lease; the pool belongs to the process that filled it (a forked child
    starts with an empty one).
    """

    _pool: ClassVar[list[BulletClient]] = []
    _lock: ClassVar[threading.Lock] = threading.Lock()

    def __init__(self) -> None:
        self.id = pybullet.connect(pybullet.DIRECT)
        self._made: dict[Hashable, int] = {}
        self._releases = 0
        self._pair_filters = False

    def __getattr__(self, name: str) -> Any:
        attribute = getattr(pybullet, name)
        if callable(attribute):
            attribute = partial(attribute, physicsClientId=self.id)
            setattr(self, name, attribute)
        return attribute

    @classmethod
    def lease(cls) -> BulletClient:
        """An empty client, from the pool (emptied on release) when it has one."""
        with cls._lock:
            client = cls._pool.pop() if cls._pool else None
        return client if client is not None else cls()

    def cached(self, key: Hashable, make: Callable[[], int]) -> int:
        """The id of a shape or texture made by `make` once per client, under `key`."""
        if key not in self._made:
            self._made[key] = make()
        return self._made[key]

    def setCollisionFilterPair(self, *args: Any, **kwargs: Any) -> None:
        """pybullet's, noting that this client needs a full reset on release: a pair filter
        names two body ids and would outlive its bodies, to act on whatever gets those ids."""
        self._pair_filters = True
        pybullet.setCollisionFilterPair(*args, physicsClientId=self.id, **kwargs)

    def release(self) -> None:
        """Empty the client and give it back to the pool (or disconnect it when full)."""
        self._releases += 1
        if self._pair_filters or self._releases % RESET_EVERY == 0:
            self.resetSimulation()
            self._made.clear()
            self._pair_filters = False
        else:
            for index in reversed(range(self.getNumConstraints())):
                self.removeConstraint(self.getConstraintUniqueId(index))
            for body in sorted((self.getBodyUniqueId(index) for index in range(self.getNumBodies())), reverse=True):
                self.removeBody(body)
        with self._lock:
            if len(self._pool) < POOL_SIZE:
                self._pool.append(self)
                return
        self.disconnect()

    @classmethod
    def _forget_pool(cls) -> None:
        """In a forked child: the parent's clients are not this process's to use."""
        cls._pool = []
        cls._lock = threading.Lock()


os.register_at_fork(after_in_child=BulletClient._forget_pool)
