"""How long JAX spends building programs, and how many it compiled or read back from the
persistent compilation cache (:mod:`swarm_jax.compilation_cache`), from JAX's own events
(``jax.monitoring``). What the apps' "compiling ..." / "loading ..." lines and the sweep
engine's timing both count.

    with compile_clock() as clock:
        metrics, traj = simulate(...)
    clock.seconds, clock.programs, clock.cached, clock.names
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import threading
from dataclasses import dataclass


def cores() -> int:
    """The CPU cores this process may run on (its affinity mask where the OS has one): how
    many programs compile at once, and the value of ``${swarm_jax.cores:}`` (the default of
    ``execution.cpu_devices``)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # no affinity mask on this OS (macOS)
        return os.cpu_count() or 1


#: JAX's events (``jax.monitoring``) for the stages of building a program.
_COMPILE_EVENTS = ("/jax/core/compile/jaxpr_trace_duration",
                   "/jax/core/compile/jaxpr_to_mlir_module_duration",
                   "/jax/core/compile/backend_compile_duration")
#: JAX's event for a program read from the persistent compilation cache: the backend-compile
#: event above fires for it too (it times the cache lookup), so a hit is told apart by this one.
_CACHE_HIT = "/jax/compilation_cache/cache_hits"


@dataclass(eq=False)  # listeners are removed by identity, not by equal counts
class CompileClock:
    """Seconds spent building programs (tracing, lowering, then compiling or reading from the
    persistent compilation cache), how many were built (``programs``) and how many of those
    were read from the cache (``cached``) rather than compiled, and the built programs' names
    (``names``: ``jit(run)`` is :func:`swarm_jax.simulate`'s rollout)."""

    seconds: float = 0.0
    programs: int = 0
    cached: int = 0
    names: list[str] = dataclasses.field(default_factory=list)
    #: the thread whose events count: JAX reports them in the thread that builds the
    #: program, and a study builds several at once in threads (swarm_jax.sweep.building)
    thread: int = dataclasses.field(default_factory=threading.get_ident)

    def __call__(self, event: str, duration: float, **kw) -> None:
        if threading.get_ident() != self.thread:
            return
        if event in _COMPILE_EVENTS:
            self.seconds += duration
            if event == _COMPILE_EVENTS[-1]:
                self.programs += 1
                self.names.append(kw.get("fun_name", "?"))

    def hit(self, event: str, **_) -> None:
        if threading.get_ident() != self.thread:
            return
        self.cached += event == _CACHE_HIT

    def building(self, noun: bool = False) -> str:
        """``compiling 5.1 s (1 program)``, ``loading 1.0 s (1 program read from the
        compilation cache)`` or, when some were compiled and some read, ``compiling or
        loading 3.0 s (3 programs, 1 read from the compilation cache)``; the seconds include
        tracing and lowering. ``noun``: ``compile 5.1 s`` and ``compile or load 3.0 s``, as
        ``swarm-sweep`` words its timing line (``loading`` either way)."""
        n, c = self.programs, self.cached
        what = f"{n} program{'' if n == 1 else 's'}"
        compiling, mixed = (("compile", "compile or load") if noun
                            else ("compiling", "compiling or loading"))
        if c == 0:
            return f"{compiling} {self.seconds:.1f} s ({what})"
        if c >= n:
            return f"loading {self.seconds:.1f} s ({what} read from the compilation cache)"
        return (f"{mixed} {self.seconds:.1f} s ({what}, {c} read from the "
                f"compilation cache)")

    def done(self, wall: float) -> str:
        """``done in WALL: <building>, running REST`` for a block of ``wall`` seconds."""
        return (f"done in {wall:.1f} s: {self.building()}, running "
                f"{max(wall - self.seconds, 0.0):.1f} s")


@contextlib.contextmanager
def compile_clock():
    """A :class:`CompileClock` counting while the block runs, the programs this thread builds
    (``jax.monitoring`` listeners, removed on exit)."""
    import jax.monitoring

    clock = CompileClock()
    jax.monitoring.register_event_duration_secs_listener(clock)
    jax.monitoring.register_event_listener(clock.hit)
    try:
        yield clock
    finally:
        jax.monitoring.unregister_event_duration_listener(clock)
        jax.monitoring.unregister_event_listener(clock.hit)
