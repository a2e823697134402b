"""What the apps show on the terminal: their log lines, the time JAX spends compiling, metrics
rounded for people (the files keep every digit).

    with compile_clock() as clock:
        metrics, traj = simulate(...)
    clock.seconds, clock.programs          # tracing + lowering + compiling, programs built
    clock.cached                           # of which read from the persistent cache
    clock.done(wall)                       # "done in 12.3 s: compiling 5.1 s (1 program), ..."
    with stage(log.info, "robustness"):    # "robustness ...", "robustness: done in 4 min 03 s"
        ...
    format_metric("max_speed", 2.000000238418579)   # '2.00'
"""

from __future__ import annotations

import contextlib
import logging
import math
import time
from collections.abc import Callable

from swarm_jax.compiling import CompileClock, compile_clock  # noqa: F401 (the apps' import)


class ConsoleFormatter(logging.Formatter):
    """The terminal's log lines (``hydra/job_logging: swarm_jax``): swarm_jax's own messages
    as they are; warnings and errors as ``warning: ...``, with the logger's name when it is not
    swarm_jax's."""

    def format(self, record: logging.LogRecord) -> str:
        msg = record.getMessage()
        if record.exc_info:
            msg += "\n" + self.formatException(record.exc_info)
        if record.levelno < logging.WARNING:
            return msg
        who = "" if record.name.split(".")[0] == "swarm_jax" else f" ({record.name})"
        return f"{record.levelname.lower()}: {msg}{who}"


def duration(seconds: float) -> str:
    """``12.3 s``, ``4 min 03 s``, ``1 h 02 min``."""
    if seconds < 60:
        return f"{seconds:.1f} s"
    minutes, secs = divmod(round(seconds), 60)
    if minutes < 60:
        return f"{minutes} min {secs:02d} s"
    return f"{minutes // 60} h {minutes % 60:02d} min"


@contextlib.contextmanager
def stage(log: Callable[[str], None], what: str, done: str = "{what}: done in {took}"):
    """``what ...`` when the block starts, ``done`` (``what: done in DURATION``) when it ends."""
    log(f"{what} ...")
    t0 = time.perf_counter()
    yield
    log(done.format(what=what, took=duration(time.perf_counter() - t0)))


def significant(v: float, digits: int = 3) -> str:
    """``v`` to ``digits`` significant digits, trailing zeros kept, no exponent for the
    magnitudes of a run (``2.00``, ``0.00478``, ``244``, ``12300``)."""
    if not math.isfinite(v):
        return str(v)
    if v == 0:
        return "0"
    places = digits - 1 - math.floor(math.log10(abs(v)))
    return f"{v:.{places}f}" if places > 0 else f"{round(v, places):.0f}"


#: How each metric of :mod:`swarm_jax.metrics` reads: times in seconds to the sampling's
#: 0.1 s, lengths and speeds to 3 significant digits, sides and turns as words. A metric not
#: named here prints to 3 significant digits (booleans as yes / no).
_TIMES = {"time_to_target", "links_time", "formed_time", "first_turn_time", "overspeed_time"}
_SIDES = {"passed_side": ("left", "right"), "first_turn_direction": ("left", "right")}
_NEVER = {"time_to_target": "never", "links_time": "never", "formed_time": "never",
          "first_turn_time": "never", "passed_side": "never", "first_turn_direction": "none",
          "escaped": "n/a (not a trap)", "formation_error": "n/a (never formed)",
          "formation_error_max": "n/a (never formed)",
          "shape_distortion": "n/a (never formed)"}


def format_metric(name: str, value) -> str:
    """One metric as a person reads it (the files keep full precision)."""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    v = float(value)
    if math.isnan(v):
        return _NEVER.get(name, "nan")
    if name == "escaped":
        return "yes" if v else "no"
    if name in _SIDES:
        return _SIDES[name][0] if v > 0 else _SIDES[name][1]
    if name in _TIMES:
        return f"{v:.1f} s"
    if name == "swept_angle":
        return f"{v:.0f} degrees"
    if name == "collisions":
        return f"{v:.0f}"
    return significant(v)


def metric_lines(metrics: dict) -> list[str]:
    """``  name  value`` for every metric, aligned, rounded by :func:`format_metric`."""
    width = max(map(len, metrics), default=0)
    return [f"  {k:<{width}}  {format_metric(k, v)}" for k, v in metrics.items()]


#: ``progress: auto`` draws the bar over the simulated time for a run of at least this many
#: robot-steps (``n_steps`` x robots, summed over the runs). A bar costs a compile: its program
#: carries a host callback, and JAX's persistent compilation cache stores no program that
#: does, so every run with a bar compiles its program again. Shorter runs go without one and
#: read their program back: the paper's U-trap (4 robots, 12 000 steps: 48 000) runs in about
#: half a second; a million robot-steps is 250 000 steps of it, or 256 robots for 3 900 steps.
LONG_RUN_ROBOT_STEPS = 1_000_000

def check_progress(value):
    """``value`` if it is a setting of ``progress`` (``swarm-sim``): ``"auto"`` or a boolean;
    else a ``ValueError`` naming the key."""
    if not (value == "auto" or isinstance(value, bool)):
        raise ValueError(f"progress must be auto, true or false, got {value!r}")
    return value


def wants_bar(setting, robot_steps: int, terminal: bool) -> bool:
    """Whether a run draws :class:`SimulatedTime`: never off a ``terminal``; there, always for
    ``setting`` true, never for false, and for ``auto`` when the run holds at least
    :data:`LONG_RUN_ROBOT_STEPS` robot-steps (``robot_steps``)."""
    check_progress(setting)
    if not terminal or setting is False:
        return False
    return setting is True or robot_steps >= LONG_RUN_ROBOT_STEPS


class SimulatedTime:
    """A bar over the simulated time of long runs (``swarm-sim``, ``swarm-replay`` on a
    terminal), drawn by tqdm on stderr: ``bar(steps)`` moves it to ``steps * dt`` seconds, the
    rollout's progress callback (:func:`swarm_jax.simulate`'s ``progress``); ``bar.close()``
    ends it. ``runs``: that many runs of ``n_steps`` reported one after another (variants run
    one at a time, :func:`swarm_jax.rollout.layout`): a count of steps below the last one is
    the next run's, and the bar covers them all."""

    def __init__(self, n_steps: int, dt: float, desc: str = "simulated", runs: int = 1):
        from tqdm.auto import tqdm

        self.n_steps, self.dt, self.first = n_steps, dt, True
        self.before, self.last = 0, 0  # the steps of the runs done, the last count heard
        self.bar = tqdm(total=runs * n_steps * dt, desc=desc, unit="s", smoothing=0.1,
                        bar_format="{desc} {n:.4g} of {total:.4g} s |{bar}| "
                                   "{percentage:3.0f}% [{elapsed}<{remaining}]")

    def __call__(self, steps: int) -> None:
        if self.first:  # the clock from the first block on: the compile time is not the run's
            self.first = False
            self.bar.reset(total=self.bar.total)
        if steps < self.last:  # the next run has begun
            self.before += self.n_steps
        self.last = steps
        self.bar.update((self.before + steps) * self.dt - self.bar.n)

    def close(self) -> None:
        self.bar.close()
