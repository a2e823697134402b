"""The swarm as a dynamical system: its state, ``init`` and ``step`` (the functional core).

    import swarm_jax as sj
    state = sj.init(scenario)                      # positions from the scenario, at rest
    for _ in range(100):
        state = sj.step(state, params, scenario)   # eq. (1) under the control law of eq. (8)

``step`` is pure: ``jax.jit``, ``jax.vmap`` (over a batch of swarms) and ``jax.grad`` apply to
it, and the rollout (:mod:`swarm_jax.rollout`) scans the same function. Static options (the
reading of the paper, the integrator, the control law) are closed over by :func:`make_step`;
``sj.step`` is the step of the default reading with semi-implicit Euler. ``init`` and ``step``
are born together, as jax-md's ``(init_fn, apply_fn)``: one factory makes both from the same
options, with one argument order (params, then the scenario), and both build the pair path
with one function, so a state from the pair's ``init`` fits its ``step``
(:func:`make_step` and :func:`init` are the halves of that pair):

    init, step = sj.make_swarm(model, sim, controller)   # controller default: the paper's law
    state = init(params, scenario)
    state = step(state, params, scenario)

The neighbour path. ``make_step(model, sim=sim)`` with ``sim.neighbours`` ``cells`` (or
``auto`` on a large scene: :func:`swarm_jax.neighbours.mode`) sums the obstacle and link terms
over each robot's neighbour lists (:mod:`swarm_jax.neighbours`), which the state then carries
(``State.near``, made by ``init(scn, params, sim)``) and the step refreshes as the robots move,
with the code the rollout runs (the pair path, :class:`swarm_jax.paths.Lists`; the dense
path is :class:`swarm_jax.paths.Dense`). The capacities are static:
``sim = swarm_jax.neighbours.resolve(sim, scn, params)`` sizes them. A variant whose lists
outgrew them is flagged in ``state.near.overflow`` (bits of
:data:`swarm_jax.neighbours.OVERFLOW`): its states are not to be used; rerun it with
:func:`swarm_jax.neighbours.grow` capacities.

    sim = sj.neighbours.resolve(sj.SimOptions(neighbours="cells"), scn, params)
    state, step = sj.init(scn, params, sim), sj.make_step(sim=sim)

Layouts. A user holds arrays *batch-major*, as :class:`~swarm_jax.scenarios.Scenario` does:
robot positions ``(*B, n)``. The control law is written robots-first, ``(n, *B)``, so that the
batch lies on the minor axis where XLA vectorises it (:mod:`swarm_jax.controller`). ``step``
converts between the two (nothing to do for one swarm); the rollout converts once, before its
scan, and its steps call the same pair path on the robots-first arrays.
"""

# (no postponed annotations here: the NamedTuple's field types must be real objects for the
# API reference, which reads them from its generated __new__)
import dataclasses
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from swarm_jax import neighbours as N
from swarm_jax.controller import PAPER, Controller, Kinematics, World
from swarm_jax.dynamics import INTEGRATORS
from swarm_jax.errors import SwarmJaxError, check_type
from swarm_jax.neighbours import Near
from swarm_jax.params import (
    DEFAULT_MODEL,
    Integrator,
    ModelOptions,
    Params,
    SimOptions,
    as_arrays,
    validate_params,
)
from swarm_jax.paths import Dense, Lists, advance, world_at  # noqa: F401  (re-exported)
from swarm_jax.scenarios import Scenario


class State(NamedTuple):
    """Robot positions ``p`` and velocities ``v`` (complex ``x + iy``, each ``(*B, n)``
    batch-major), the number of steps taken ``i`` (int32, shared by a batch) and, on the
    neighbour path, the lists (:class:`swarm_jax.neighbours.Near`, robots-first; ``None`` on
    the dense path)."""

    p: jax.Array
    v: jax.Array
    i: jax.Array
    near: Near | None = None

    @property
    def px(self) -> jax.Array:
        return self.p.real

    @property
    def py(self) -> jax.Array:
        return self.p.imag

    @property
    def vx(self) -> jax.Array:
        return self.v.real

    @property
    def vy(self) -> jax.Array:
        return self.v.imag

    def time(self, params: Params) -> jax.Array:
        """Simulated time ``i * dt`` (per variant when ``dt`` is)."""
        return self.i * jnp.asarray(params.sim.dt)


def init(scn: Scenario, params: Params | None = None, sim: SimOptions | None = None) -> State:
    """The swarm at ``t = 0``: at the scenario's start positions, at rest (``State`` leaves
    ``(*B, n)`` as the scenario's). The ``init`` of :func:`make_swarm`'s pair for ``sim``, in
    the argument order of before (the pair's is ``init(params, scn)``). With ``sim`` on the
    neighbour path (:func:`near_path`), also the lists at ``t = 0`` for ``params``
    (default ``Params()``), sized by ``sim.capacities``."""
    check_type("scenario", scn, Scenario)
    if params is not None:
        check_type("params", params, Params)
    if sim is not None:
        check_type("sim", sim, SimOptions)
    return make_swarm(sim=sim)[0](params, scn)


def near_path(sim: SimOptions | None, scn: Scenario) -> bool:
    """Does ``sim`` take the neighbour path for ``scn`` (``cells``, or ``auto`` on a scene of
    ``N (M + N) >= neighbours.AUTO_PAIRS`` pairs)? Decided from the shapes; ``ValueError`` when
    the path needs capacities that ``sim`` does not give."""
    if sim is None or N.mode(sim, scn.n_robots, scn.n_obstacles) == "dense":
        return False
    if sim.capacities is None:
        raise ValueError(f"sim.capacities is None but sim.neighbours={sim.neighbours!r} takes "
                         "the neighbour path here: size them with "
                         "sim = swarm_jax.neighbours.resolve(sim, scenario, params)")
    return True


def minor(x: jax.Array) -> jax.Array:
    """Batch-major ``(*B, k)`` -> robots-first ``(k, *B)``."""
    return jnp.moveaxis(x, -1, 0)


def major(x: jax.Array) -> jax.Array:
    """Robots-first ``(k, *B)`` -> batch-major ``(*B, k)``."""
    return jnp.moveaxis(x, 0, -1)


def world(scn: Scenario) -> World:
    """The scenario at ``t = 0`` in the robots-first layout of the control law."""
    return World(
        ox=minor(scn.obstacle_x), oy=minor(scn.obstacle_y),
        ovx=minor(scn.obstacle_vx), ovy=minor(scn.obstacle_vy),
        omask=minor(scn.obstacle_mask), c_or=minor(scn.rotation_dir),
        tx=scn.target_x, ty=scn.target_y, tvx=scn.target_vx, tvy=scn.target_vy,
        rmask=minor(scn.robot_mask),
    )


def make_swarm(model: ModelOptions = DEFAULT_MODEL, sim: SimOptions | None = None,
               controller: Controller = PAPER,
               integrator: Integrator | None = None) -> tuple[Callable, Callable]:
    """``(init, step)``, born together from one set of options (jax-md's ``(init_fn,
    apply_fn)``): a reading, the static simulation options (integrator, neighbour path) and a
    control law.

    * ``init(params, scn) -> State``: the swarm at ``t = 0`` (leaves ``(*B, n)``), with what
      the step's pair path carries (on the neighbour path, the lists; ``params`` ``None``:
      ``Params()``);
    * ``step(state, params, scn, own=None) -> State``: one step of eq. (1) under
      ``controller`` (default the paper's law; ``own``: its own params pytree).

    Both pure (jit, vmap and grad apply); ``scn`` batch-major, ``params`` leaves scalars or
    ``(*B)``. Both build their pair path (:mod:`swarm_jax.paths`) with one function from the
    same options, so a state from this ``init`` always fits this ``step``; the step still
    refuses a state made for another path or other capacities (from :func:`init` with another
    ``sim``, or another pair), which can reach it. ``integrator``: default ``sim.integrator``,
    else semi-implicit Euler. On the neighbour path, size ``sim`` first with
    ``swarm_jax.neighbours.resolve(sim, scn, params)``. :func:`make_step` and :func:`init`
    are this pair's halves.
    """
    check_type("model", model, ModelOptions)
    if sim is not None:
        check_type("sim", sim, SimOptions)
    if integrator is not None and integrator not in INTEGRATORS:
        raise SwarmJaxError(f"integrator must be one of {list(INTEGRATORS)}, got {integrator!r}")
    if sim is not None and integrator is not None and integrator != sim.integrator:
        raise SwarmJaxError(f"make_step got integrator={integrator!r} and sim.integrator="
                            f"{sim.integrator!r}: give one of them")
    integrator = integrator or (sim.integrator if sim is not None else "semi_implicit_euler")
    # the options the pair paths read (swarm_jax.paths): sim's, or the dense defaults
    opts = (SimOptions(integrator=integrator, neighbours="dense") if sim is None
            else dataclasses.replace(sim, integrator=integrator))

    def pair_path(params: Params, scn: Scenario, own=None) -> Dense | Lists:
        """The pair path of ``scn``, chosen by its shapes (:func:`near_path`): the one
        choice ``init`` and ``step`` share."""
        path = Lists if near_path(sim, scn) else Dense
        return path(model, opts, params, world(scn), controller, own)

    def init(params: Params | None, scn: Scenario) -> State:
        """The swarm at ``t = 0``: ``State`` with leaves ``(*B, n)``."""
        check_type("scenario", scn, Scenario)
        if params is not None:
            check_type("params", params, Params)
        p = lax.complex(scn.robot_x, scn.robot_y)
        state = State(p, jnp.zeros_like(p), jnp.zeros((), jnp.int32))
        params = as_arrays(Params() if params is None else params, scn.robot_x.dtype)
        k0 = Kinematics(minor(p), minor(state.v))
        return state._replace(near=pair_path(params, scn).init(k0))  # dense: None

    def step(state: State, params: Params, scn: Scenario, own=None) -> State:
        """One step of eq. (1): ``state`` (leaves ``(*B, n)``, batch-major) -> the next
        ``State``; ``params`` leaves scalars or ``(*B)``; ``own``: the controller's params."""
        check_type("state", state, State, " (from swarm_jax.init)")
        check_type("params", params, Params)
        check_type("scenario", scn, Scenario)
        if not any(isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves(params)):
            validate_params(params, dtype=scn.robot_x.dtype)  # concrete: c1 < c2 and the rest
        params = as_arrays(params, scn.robot_x.dtype)
        k = Kinematics(minor(state.p), minor(state.v))
        # the pair path the rollout's scan runs too (swarm_jax.paths), chosen by the shapes
        path = pair_path(params, scn, own)
        if isinstance(path, Lists):
            _check_near(state, sim)
        t = state.i.astype(k.p.real.dtype) * params.sim.dt  # dense: unused, dropped by jit
        near = path.refresh(state.near, k, t)
        k, near = path.advance(k, state.i, t, near)
        return State(major(k.p), major(k.v), state.i + 1, near)

    return init, step


def _check_near(state: State, sim: SimOptions) -> None:
    """Refuse a state whose lists are missing or sized for other capacities than ``sim``'s
    (one not made by the ``init`` of this step's pair)."""
    if state.near is None:
        raise ValueError("the state has no neighbour lists (state.near is None) but "
                         "sim.neighbours takes the neighbour path: make it with "
                         "swarm_jax.init(scenario, params, sim)")
    have = (state.near.lists.obstacle.shape[0], state.near.lists.robot.shape[0])
    if have != (sim.capacities.obstacle_slots, sim.capacities.robot_slots):
        raise ValueError(f"state.near holds {have} (obstacle, robot) slots but "
                         f"sim.capacities has ({sim.capacities.obstacle_slots}, "
                         f"{sim.capacities.robot_slots}): init the state with this sim")


def make_step(model: ModelOptions = DEFAULT_MODEL, integrator: Integrator | None = None,
              sim: SimOptions | None = None, controller: Controller = PAPER) -> Callable:
    """Factory of ``step(state, params, scn, own=None) -> State`` for a reading, an
    integrator and a control law: the ``step`` of :func:`make_swarm`'s pair.

    ``state`` and ``scn`` batch-major (one swarm: ``(n,)`` leaves); ``params`` leaves scalars
    or of the batch shape. Pure: jit, vmap and grad apply. ``integrator``: default
    ``sim.integrator``, else semi-implicit Euler. ``sim``: its ``neighbours`` choose the path
    (:func:`near_path`; ``None``: dense), its ``capacities`` and ``neighbour_skin`` size the
    lists; the state must then come from ``init(scn, params, sim)``. ``controller``
    (:class:`swarm_jax.controller.Controller`, default the paper's law) and ``own``, its own
    params pytree, decide the control input.
    """
    return make_swarm(model, sim, controller, integrator)[1]


#: ``step(state, params, scn, own=None) -> State``: one step of eq. (1) of the default reading
#: under the paper's law, semi-implicit Euler, on the dense path. ``state``, ``scn`` batch-major
#: (leaves ``(*B, n)``), ``params`` leaves scalars or ``(*B)``. See :func:`make_step`.
step = make_step()
