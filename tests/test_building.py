"""A study's programs built ahead in threads (swarm_jax.sweep.building), and compile clocks
that count their own thread's programs."""

import threading
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarm_jax.compiling import compile_clock
from swarm_jax.sweep.building import Programs


class _Builds:
    """Fake builds that record when each starts and ends and how many run at once."""

    def __init__(self, seconds=0.2):
        self.seconds, self.lock = seconds, threading.Lock()
        self.started, self.ended, self.running, self.most = {}, {}, 0, 0
        self.released_while_running = []

    def __call__(self, key):
        def build():
            with self.lock:
                self.started[key] = time.perf_counter()
                self.running += 1
                self.most = max(self.most, self.running)
            time.sleep(self.seconds)
            with self.lock:
                self.running -= 1
                self.ended[key] = time.perf_counter()
            return f"program {key}"
        return build

    def release(self):
        self.released_while_running.append(self.running)


def test_the_next_programs_build_while_the_first_is_waited_for():
    b = _Builds()
    with Programs(list("abc"), b, held=32, release=b.release, ahead=2) as p:
        assert p.get("a").compiled == "program a"
        # b started beside a, before anyone asked for it; c waits for a free thread
        assert "b" in b.started and b.started["b"] < b.ended["a"]
        assert p.get("b").compiled == "program b" and p.get("c").compiled == "program c"
    assert b.most == 2 and p.built == 3 and p.releases == 0 and b.released_while_running == []
    assert p.seconds >= 3 * b.seconds and p.waited < p.seconds


def test_one_at_a_time_builds_only_what_is_asked():
    b = _Builds(seconds=0.01)
    with Programs(list("abc"), b, held=32, release=b.release, ahead=1) as p:
        p.get("a")
        assert set(b.started) == {"a"}
        p.get("b"), p.get("c")
    assert b.most == 1 and p.built == 3


@pytest.mark.parametrize("held", [1, 2, 3])
def test_past_held_programs_those_done_are_released_and_never_during_a_build(held):
    b = _Builds(seconds=0.02)
    order = list("abcdef")
    with Programs(order, b, held=held, release=b.release, ahead=2) as p:
        for k in order:
            assert p.get(k).compiled == f"program {k}"
            p.get(k)  # a program's second reading: already built, nothing more happens
    assert p.built == len(order)
    assert b.released_while_running == [0] * p.releases  # never while a build runs
    assert p.releases == -(-len(order) // held) - 1  # after every `held` programs


def test_a_failed_build_is_raised_where_the_program_is_asked_for():
    def build(key):
        def f():
            if key == "b":
                raise ValueError("no program b")
            return key
        return f
    with Programs(list("abc"), build, held=32, release=lambda: None, ahead=2) as p:
        assert p.get("a").compiled == "a"
        with pytest.raises(ValueError, match="no program b"):
            p.get("b")


def test_a_compile_clock_counts_the_programs_of_its_own_thread():
    def compile_in_thread(n, out):
        with compile_clock() as mine:
            jax.jit(lambda x: jnp.sin(x) * n).lower(np.float32(n)).compile()
        out.append(mine.programs)

    counted = []
    with compile_clock() as main:
        t = threading.Thread(target=compile_in_thread, args=(3.0, counted))
        t.start()
        t.join()
    assert counted == [1] and main.programs == 0
    with compile_clock() as main:
        jax.jit(lambda x: jnp.cos(x) * 5).lower(np.float32(5)).compile()
    assert main.programs == 1


def test_a_program_asked_for_after_its_release_is_built_again_and_counted():
    b = _Builds(seconds=0.01)
    with Programs(list("ab"), b, held=1, release=b.release, ahead=2) as p:
        p.get("a"), p.get("b"), p.get("a")
    assert p.built == 3 and p.releases == 2 and b.released_while_running == [0, 0]
