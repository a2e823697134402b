"""A study's programs compiled ahead of their readings, in threads.

XLA compiles a program in the calling thread with Python's lock released, and one compile
does not keep every core busy (about 1.5 of the project's 2, ``python -m
benchmarks.parallel_compiles``). A study of several programs (the interpretation study's 13, the
calibration's 12) therefore compiles its next programs while the current one compiles or
runs, up to :data:`COMPILES_AHEAD` at a time. Compiling is deterministic, so a program built
in a thread is the program built in the main thread: the same executable, the same bits.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Hashable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass

from swarm_jax.compiling import compile_clock, cores

#: Programs compiled at once: one per core this process may use, at most 4. Each compile
#: holds its own memory: two at once raised the interpretation study's peak resident memory
#: from 1.1 to 1.5-1.6 GiB (``python -m benchmarks.study_programs --run interpretations``).
COMPILES_AHEAD = max(1, min(4, cores()))


@dataclass
class Built:
    """A compiled program and how it was built: ``seconds`` of building (tracing, lowering,
    compiling or reading from the persistent compilation cache) in its own thread,
    ``cached``: read from the cache rather than compiled."""

    compiled: object
    seconds: float
    cached: bool


def _build(lower_and_compile: Callable[[], object]) -> Built:
    t0 = time.perf_counter()
    with compile_clock() as clock:  # this thread's events only
        compiled = lower_and_compile()
    return Built(compiled, time.perf_counter() - t0, clock.cached > 0)


class Programs:
    """The programs of a study in the order its readings need them, built ahead.

    ``order``: the programs' keys, in the order they are needed; ``build(key)``: a function
    that lowers and compiles that program (``fn.lower(...).compile()``); ``held``: the most
    programs kept at once (:data:`swarm_jax.sweep.engine.PROGRAMS_HELD`) and ``release()``
    what drops the others, called only while no compile runs.

    ``get(key)`` returns the :class:`Built` program, waiting for it if it is still being
    compiled, and starts compiling the ones after it while fewer than ``held`` are kept.
    Use it as a context manager: leaving waits for compiles still running.
    """

    def __init__(self, order: list[Hashable], build: Callable[[Hashable], Callable[[], object]],
                 held: int, release: Callable[[], None], ahead: int = COMPILES_AHEAD):
        self.order, self._build, self.held, self._release = list(order), build, held, release
        self.ahead = max(1, ahead)
        self._pool = ThreadPoolExecutor(self.ahead, thread_name_prefix="swarm_jax-compile")
        self._futures: dict[Hashable, Future] = {}
        self.waited = 0.0  # seconds the caller waited for programs
        self.seconds = 0.0  # seconds the programs took to build, each in its thread
        self.built = self.cached = self.releases = 0
        self._counted: set = set()

    def __enter__(self) -> Programs:
        return self

    def __exit__(self, *exc) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)

    def ready(self, key: Hashable) -> bool:
        """Whether ``key``'s program is built (``get`` returns without waiting)."""
        f = self._futures.get(key)
        return f is not None and f.done()

    def _submit(self, key: Hashable) -> None:
        self._futures[key] = self._pool.submit(_build, self._build(key))

    def get(self, key: Hashable) -> Built:
        i = self.order.index(key)
        if key not in self._futures:
            # not built ahead: nothing is compiling now (programs are started in order), so
            # this is where those done are released once ``held`` are kept
            if len(self._futures) >= self.held:
                self._futures, self._counted = {}, set()  # one asked for again is rebuilt
                self._release()
                self.releases += 1
            self._submit(key)
        for nxt in self.order[i + 1: i + self.ahead]:  # the next ones, while there is room
            if nxt not in self._futures and len(self._futures) < self.held:
                self._submit(nxt)
        t0 = time.perf_counter()
        built = self._futures[key].result()
        self.waited += time.perf_counter() - t0
        if key not in self._counted:
            self._counted.add(key)
            self.built += 1
            self.seconds += built.seconds
            self.cached += built.cached
        return built
