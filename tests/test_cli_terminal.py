"""``swarm_jax.cli.terminal``: metrics rounded for people, the compile clock, the log lines."""

import logging
import math
import uuid

import jax
import jax.numpy as jnp
import pytest

from swarm_jax.cli.terminal import (
    LONG_RUN_ROBOT_STEPS,
    CompileClock,
    ConsoleFormatter,
    compile_clock,
    format_metric,
    metric_lines,
    significant,
    wants_bar,
)


@pytest.mark.parametrize("v, text", [
    (2.000000238418579, "2.00"), (0.2500014901161194, "0.250"), (19.106901168823242, "19.1"),
    (519.433349609375, "519"), (0.0047767567448318005, "0.00478"), (12345.0, "12300"),
    (-331.56402587890625, "-332"), (0.0, "0"), (math.inf, "inf"), (999.6, "1000"),
])
def test_three_significant_digits(v, text):
    assert significant(v) == text


@pytest.mark.parametrize("name, v, text", [
    ("max_speed", 2.000000238418579, "2.00"), ("time_to_target", 270.5, "270.5 s"),
    ("time_to_target", math.nan, "never"), ("reached", True, "yes"), ("collisions", 3, "3"),
    ("escaped", 1.0, "yes"), ("escaped", math.nan, "n/a (not a trap)"),
    ("passed_side", -1.0, "right"), ("first_turn_direction", 1.0, "left"),
    ("swept_angle", -331.56402587890625, "-332 degrees"),
    ("formation_error", math.nan, "n/a (never formed)"),
    ("a_metric_added_later", 0.123456, "0.123"),
])
def test_metrics_read_as_people_read_them(name, v, text):
    assert format_metric(name, v) == text


def test_metric_lines_are_aligned():
    lines = metric_lines({"reached": True, "min_pair_distance": 19.106901168823242})
    assert lines == ["  reached            yes", "  min_pair_distance  19.1"]


def test_compile_clock_counts_the_programs_built_inside_it():
    f = jax.jit(lambda x: jnp.sin(x) * 3.0 + 1.0)
    with compile_clock() as clock:
        f(jnp.arange(7.0)).block_until_ready()
    assert clock.programs >= 1 and clock.seconds > 0
    before = (clock.seconds, clock.programs)
    f(jnp.arange(7.0)).block_until_ready()  # outside: not counted (and cached anyway)
    with compile_clock() as again:
        f(jnp.arange(7.0)).block_until_ready()
    assert (clock.seconds, clock.programs) == before and again.programs == 0


def test_a_program_read_from_the_compilation_cache_is_not_called_compiled():
    # the test run's persistent cache (conftest); a constant of its own makes a program no
    # earlier run has cached, and a second function of the same body is a new trace whose
    # program the persistent cache then holds
    if jax.config.jax_compilation_cache_dir is None:
        pytest.skip("the persistent compilation cache is off (SWARM_JAX_COMPILATION_CACHE='')")
    c = float(uuid.uuid4().int % 10**6)

    def fresh():  # a new function object each call: nothing of it in JAX's in-memory caches
        def f(x):
            return jnp.cos(x) * c
        return jax.jit(f)

    x = jnp.arange(5.0)
    with compile_clock() as first:
        fresh()(x).block_until_ready()
    with compile_clock() as second:
        fresh()(x).block_until_ready()
    assert (first.programs, first.cached) == (1, 0) and (second.programs, second.cached) == (1, 1)
    assert first.building().startswith("compiling ") and first.building().endswith("(1 program)")
    assert second.building().startswith("loading ") and second.building().endswith(
        "(1 program read from the compilation cache)")


@pytest.mark.parametrize("programs, cached, text", [
    (1, 0, "compiling 2.5 s (1 program)"), (3, 0, "compiling 2.5 s (3 programs)"),
    (2, 2, "loading 2.5 s (2 programs read from the compilation cache)"),
    (3, 1, "compiling or loading 2.5 s (3 programs, 1 read from the compilation cache)"),
])
def test_build_times_say_compiled_or_read_from_the_cache(programs, cached, text):
    clock = CompileClock(seconds=2.5, programs=programs, cached=cached)
    assert clock.building() == text and clock.done(4.0) == f"done in 4.0 s: {text}, running 1.5 s"


def test_console_lines_plain_for_swarm_jax_named_for_others():
    fmt = ConsoleFormatter()

    def line(name, level, msg):
        return fmt.format(logging.LogRecord(name, level, __file__, 1, msg, (), None))

    assert line("swarm_jax", logging.INFO, "study x: 4 points") == "study x: 4 points"
    assert line("swarm_jax.sweep", logging.WARNING, "incomplete") == "warning: incomplete"
    assert line("jax._src.xla_bridge", logging.WARNING, "no GPU") == (
        "warning: no GPU (jax._src.xla_bridge)")


_END = """
import atexit, sys, threading, time
from swarm_jax.cli import end_process
atexit.register(lambda: print("atexit ran", flush=False))
print("line", end=" ")
sys.stderr.write("err")
if sys.argv[1] == "thread":  # a thread still at work: the exit waits for it, as a normal one
    threading.Thread(target=lambda: (time.sleep(0.3), print("thread done"))).start()
end_process(int(sys.argv[2]))
print("not reached")
"""


@pytest.mark.parametrize("case, status", [("plain", 0), ("plain", 3), ("thread", 4)])
def test_end_process_runs_atexit_flushes_and_keeps_the_status(case, status):
    """A command ends at once when done (``cli.end_process``, the console scripts' end): the
    atexit functions run, what was printed is written, the status is the command's; with a
    thread still running the exit is the normal one, which waits for it."""
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-c", _END, case, str(status)], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == status
    assert r.stderr == "err"
    expect = {"plain": "line atexit ran\n", "thread": "line thread done\natexit ran\n"}[case]
    assert r.stdout == expect


@pytest.mark.parametrize("setting, robot_steps, terminal, bar", [
    ("auto", 12000 * 4, True, False),  # the paper's U-trap: its program is read back
    ("auto", LONG_RUN_ROBOT_STEPS - 1, True, False),
    ("auto", LONG_RUN_ROBOT_STEPS, True, True),
    ("auto", 10 * LONG_RUN_ROBOT_STEPS, False, False),  # never off a terminal
    (True, 1, True, True), (True, 1, False, False),
    (False, 10 * LONG_RUN_ROBOT_STEPS, True, False),
])
def test_a_bar_is_drawn_on_a_terminal_for_long_runs_or_when_asked(setting, robot_steps,
                                                                  terminal, bar):
    assert wants_bar(setting, robot_steps, terminal) is bar


def test_a_bad_progress_setting_is_refused():
    with pytest.raises(ValueError, match="^progress must be auto, true or false, got 'yes'$"):
        wants_bar("yes", 1, True)


class _Stop(Exception):
    pass


@pytest.mark.parametrize("overrides, bar", [([], False), (["progress=true"], True),
                                            (["sim.n_steps=250000"], True),
                                            (["sim.n_steps=250000", "progress=false"], False)])
def test_swarm_sim_on_a_terminal_draws_a_bar_for_long_runs_only(monkeypatch, tmp_path,
                                                                overrides, bar):
    """What ``swarm-sim`` hands ``simulate`` on a terminal: the bar (a program with a host
    callback, compiled at every run) for a run of a million robot-steps or more, or when asked;
    none for the paper's U-trap of 12 000 steps, whose program the compilation cache keeps."""
    import sys

    from swarm_jax import config as C
    from swarm_jax.cli import sim

    seen = []

    def simulate(*args, progress=None):
        seen.append(progress)
        raise _Stop  # what was handed is all this test reads

    monkeypatch.setattr(sim, "simulate", simulate)
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    with pytest.raises(_Stop):
        sim.run(C.compose("sim", *overrides), tmp_path)
    assert (seen[0] is not None) is bar
