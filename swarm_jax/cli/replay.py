"""``swarm-replay DIR``: the figures of a stored run, or a re-run of chosen sweep variants.

    swarm-replay outputs/sim/paper_u_trap/RUN                 # redraw from RUN/trajectory.nc
    swarm-replay outputs/sim/paper_u_trap/RUN --animate       # ... and animation.gif
    swarm-replay outputs/sweep/ci_smoke/RUN --variant 5 --variant 17
    swarm-replay outputs/sweep/ci_smoke/RUN --where 'escaped == 0 and gains.c2 > 2'

A run directory of swarm-sim (it holds trajectory.nc) is redrawn from that file alone, without
simulating: trajectory.png and distances.png (animation.gif with --animate) are written next
to it, or into --out DIR.

A study directory of swarm-sweep (or the multirun directory of its shards) is rebuilt from the
definition its manifest records; the chosen variants (--variant K, repeatable, the table's
variant ids; or --where, a condition over the columns of the results table, in the small
expression language of the constraints: names, numbers, quoted strings, arithmetic,
comparisons, and/or/not; dotted names such as gains.c2 written bare or in backticks; never
run as code) are simulated again from their rows, with their trajectory
recorded, through the same program layout as the sweep (parameters gathered inside the
compiled program, the batch padded to 64 lanes). Their metrics equal their rows bit for bit,
which each replay checks and prints. Each variant's figures and trajectory.nc go to
DIR/replay/variant_K/ (variant_K_rR for reading R of a study with several readings), or under
--out DIR. A variant id not in the study, or a --where that is malformed or matches nothing,
is refused before anything compiles: one line on stderr, exit status 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

from swarm_jax import files
from swarm_jax.cli import add_version_flag, command, help_text, quiet_jax
from swarm_jax.errors import SwarmJaxError

#: Trajectory sample interval of a replayed sweep variant, in steps (swarm-sim's default);
#: rounded to a multiple of the study's ``sim.metric_every``.
RECORD_EVERY = 20


def _silent(_: str) -> None:
    pass


class ReplayError(SwarmJaxError):
    """A replay that cannot be done: nothing to replay in the directory, a variant id not in
    the study, a ``--where`` that is malformed or matches nothing."""


# ------------------------------------------------------------------------------------------
# A stored run


def replay_run(path: Path, out_dir: Path | None, animate: bool, snapshots: int | None,
               say: Callable[[str], None] = _silent) -> list[Path]:
    """Redraw the figures of the stored run ``path`` (a run directory or its
    ``trajectory.nc``) into ``out_dir`` (default: beside the file). Simulates nothing.
    ``say(line)`` hears what runs, the stored metrics (rounded) and the drawing's time."""
    from omegaconf import OmegaConf

    from swarm_jax import store
    from swarm_jax.cli.sim import write_figures

    ds = store.read(path)
    src = path / store.TRAJECTORY if path.is_dir() else path
    stored = store.params_of(ds)
    lacking = [k for k in ("gains.r_beta", "gains.r_alpha", "gains.r0") if k not in stored]
    if lacking:
        raise ReplayError(f"{src} records no parameters {lacking}: its figures cannot be drawn")
    params = store.run_params(ds)
    if snapshots is None:
        # the stored config's value as written: unresolved (an interpolation is not a count)
        try:
            cfg = OmegaConf.to_container(OmegaConf.create(ds.attrs.get("config") or "{}"))
        except Exception as e:  # noqa: BLE001 - any YAML or OmegaConf error: a damaged file
            raise ReplayError(f"{src}: its config attribute is not a readable YAML mapping "
                              f"({type(e).__name__})") from None
        snapshots = cfg.get("snapshots", 5) if isinstance(cfg, dict) else 5
        if isinstance(snapshots, bool) or not isinstance(snapshots, int) or snapshots < 0:
            raise ReplayError(f"{src}: its config's snapshots must be an integer >= 0, got "
                              f"{snapshots!r}")
    stored = store.metrics_of(ds)
    metrics = {k: float(v) for k, v in stored.items()}
    model = store.model_of(ds)
    scn = store.scenario_of(ds)
    title = ds.attrs.get("title", "")
    say(f"swarm-replay: redrawing {src} ({title.splitlines()[0] if title else 'untitled'}; "
        f"{int(np.sum(scn.robot_mask))} robots, {int(np.sum(scn.obstacle_mask))} obstacle "
        f"points, {ds.sizes.get('time', 0)} samples); nothing is simulated")
    _say_metrics(say, stored, src.name)
    with _drawing(say, animate):
        return write_figures(out_dir or src.parent, scn, store.trajectory_of(ds), params,
                             metrics, title, snapshots, animate,
                             rotation=True if model is None else bool(model.rotation))


def _say_metrics(say: Callable[[str], None], metrics: dict, where: str) -> None:
    """The metrics, rounded for people (``where``, the file, keeps every digit)."""
    from swarm_jax.cli.terminal import metric_lines

    say(f"metrics (rounded; {where} has every digit):")
    for line in metric_lines(metrics):
        say(line)


def _drawing(say: Callable[[str], None], animate: bool):
    """``drawing the figures ...`` before the block, ``drew them in X s`` after it."""
    from swarm_jax.cli.terminal import stage

    return stage(say, f"drawing the figures{' and the animation' if animate else ''}",
                 done="drew them in {took}")


# ------------------------------------------------------------------------------------------
# Sweep variants


def load_table(directory: Path, allow_partial: bool = False):
    """``(manifest, table)`` of a study directory or a multirun directory of its shards (the
    first shard's manifest: every shard of a merged table records the same study)."""
    from swarm_jax import results as R
    from swarm_jax.sweep import MANIFEST, read_manifest

    dirs = [directory] if (directory / MANIFEST).exists() else R.shard_dirs(directory)
    if not dirs:
        raise ReplayError(f"{directory} holds neither a stored run (trajectory.nc) nor a study "
                          f"({MANIFEST}, or shard directories holding one)")
    manifest = read_manifest(dirs[0])
    manifest["_path"] = str(dirs[0] / MANIFEST)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", R.PartialStudyWarning)
        df = R.load(directory, allow_partial=allow_partial)
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    return manifest, df


def rebuild_study(manifest: dict):
    """The study of ``manifest`` (from :func:`load_table`), rebuilt with
    :func:`swarm_jax.config.study` from the definition it records; refused
    (:class:`~swarm_jax.sweep.StudyError`) if its id is not the recorded one (another version
    of the package, which would not give the same numbers)."""
    from omegaconf import OmegaConf

    from swarm_jax import config as C
    from swarm_jax.sweep import StudyError

    where = manifest.get("_path", "manifest.json")
    if "definition" not in manifest:
        raise StudyError(f"{where} records no study definition: the study cannot be rebuilt")
    study = C.study(OmegaConf.create(manifest["definition"]))
    if study.study_id != manifest["study_id"]:
        raise StudyError(f"{where}: the study rebuilt from its definition has id "
                         f"{study.study_id}, the manifest records {manifest['study_id']} (run "
                         "by another version of swarm_jax?): its variants cannot be replayed")
    return study


def where_mask(df, where: str) -> np.ndarray:
    """``(len(df),)`` bool: the rows of the table ``df`` where the condition ``where`` holds,
    in the expression language of :mod:`swarm_jax.expressions` over the table's columns
    (strings allowed in comparisons). Parsed and checked before anything is evaluated, never
    run as Python (nor handed to ``DataFrame.query``, whose ``@`` names reach the caller's
    variables); refused with a :class:`ReplayError` naming the construct."""
    from swarm_jax import expressions as X

    try:
        expr = X.parse(where, (str(c) for c in df.columns), "--where", strings=True)
        return expr.holds({c: df[c].to_numpy() for c in expr.names}, len(df))
    except X.ExpressionError as e:
        raise ReplayError(str(e)) from None


def select(df, manifest: dict, variants: list[int] | None, where: str | None,
           readings: list[str] | None):
    """The rows of ``df`` to replay: variant ids ``variants`` (in every reading, or those of
    ``readings``), or the rows where the condition ``where`` holds (:func:`where_mask`).
    Raises :class:`ReplayError` for an id not in the study, an unknown reading, a condition
    outside the language or one that matches nothing."""
    if readings:
        unknown = sorted(set(readings) - set(manifest["readings"]))
        if unknown:
            raise ReplayError(f"--reading {unknown}: not readings of the study "
                              f"(it has {manifest['readings']})")
        df = df[df["reading"].isin(readings)]
    if variants:
        n = manifest["n_points"] * manifest["n_scenarios"]
        bad = sorted({k for k in variants if not 0 <= k < n})
        if bad:
            raise ReplayError(f"--variant {bad}: not in the study, whose variant ids are "
                              f"0..{n - 1}")
        rows = df[df["variant"].isin(variants)]
        absent = sorted(set(variants) - set(rows["variant"]))
        if absent:  # in the study, not in a partial table
            raise ReplayError(f"--variant {absent}: not in the table (the study is partial)")
        return rows
    rows = df[where_mask(df, where)]
    if rows.empty:
        raise ReplayError(f"--where {where!r} matches no variant of the study")
    return rows


def _same_bits(a, b) -> bool:
    """``a`` and ``b`` are the same value of the same dtype (NaN equal to NaN)."""
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and np.array_equal(
        a, b, equal_nan=bool(np.issubdtype(a.dtype, np.floating)))


@functools.lru_cache(maxsize=4)
def _replay_program(model, sim, swept: tuple[str, ...], progress: bool = False):
    """The sweep's chunk function (:func:`swarm_jax.sweep.make_chunk_fn`) with the trajectory
    kept: parameters gathered inside the program, the batch padded to the rollout's lanes.
    ``model``: the program's reading, whose value switches come in as data as in the sweep
    (``values``, :func:`swarm_jax.sweep.program.program_reading`). ``progress``: the program
    reports the steps done after every block (:func:`swarm_jax.rollout.reporting`; the same
    bits)."""
    import jax

    from swarm_jax.params import replace_flat
    from swarm_jax.rollout import jit, make_rollout

    def replay(base, points: dict, scn, p_idx, s_idx, values):
        over = {k: points[k][p_idx] for k in swept}
        params = replace_flat(base, **over) if over else base
        reading = model if values is None else model.traced(values)
        rollout = (make_rollout(reading, sim, progress=True) if progress
                   else make_rollout(reading, sim))
        return rollout(params, jax.tree_util.tree_map(lambda x: x[s_idx], scn))

    return jit(replay)


def _swarm_sim_config(manifest: dict, row, reading_name: str, model, record_every: int,
                      snapshots: int) -> str:
    """The variant as a resolved ``swarm-sim`` config (YAML): its reading, parameters from its
    row, the scenario family of the study with the row's index."""
    from omegaconf import OmegaConf

    from swarm_jax import names
    from swarm_jax.params import PARAM_NAMES

    d = manifest["definition"]
    groups = {"gains": {"name": "replay"}, "metric": {"name": "replay"}, "sim": dict(d["sim"])}
    for k in PARAM_NAMES:
        g, leaf = names.split(k)
        groups[g][leaf] = float(row[k])
    groups["sim"]["record_every"] = record_every
    scenario = next(sc for sc in d["sweep"]["scenarios"] if sc["name"] == row["scenario.name"])
    cfg = {"model": {**dataclasses.asdict(model), "name": reading_name}, **groups,
           "scenario": {**scenario, "index": int(row["scenario.index"])},
           "animate": False, "snapshots": snapshots}
    return OmegaConf.to_yaml(OmegaConf.create(cfg))


def replay_variants(directory: Path, manifest: dict, study, rows, out_root: Path,
                    animate: bool = False, snapshots: int = 5,
                    record_every: int | None = None, figures: bool = True,
                    say: Callable[[str], None] = _silent,
                    progress: bool | str = False) -> list[dict]:
    """Simulate ``rows`` (rows of the study's table) again with their trajectory recorded and
    write each one's ``trajectory.nc`` and (unless not ``figures``) figures under
    ``out_root``. ``say(line)`` hears what runs, each reading's compile and run times, each
    variant's check and metrics (rounded) before its figures are drawn, and the drawing's time.
    ``progress``: a bar over the simulated time of each reading's run on stderr
    (:class:`swarm_jax.cli.terminal.SimulatedTime`): ``True`` for every reading, ``"auto"``
    for the long ones (:func:`swarm_jax.cli.terminal.wants_bar`: a program with a bar is
    compiled at every run), ``False`` for none.

    Returns one record per row: ``{"reading", "variant", "dir", "paths", "metrics",
    "differs"}``, ``differs`` naming the metrics whose bits are not the row's (empty when the
    replay reproduces the sweep)."""
    import jax
    import jax.numpy as jnp

    from swarm_jax import store
    from swarm_jax.cli.sim import write_figures
    from swarm_jax.cli.terminal import SimulatedTime, compile_clock, wants_bar
    from swarm_jax.metrics import METRIC_NAMES
    from swarm_jax.names import leaf
    from swarm_jax.params import PARAM_NAMES, Params, as_arrays, flat_params, replace_flat
    from swarm_jax.rollout import reporting
    from swarm_jax.sweep.program import program_reading

    every = study.sim.metric_every
    rec = record_every or max(every, round(RECORD_EVERY / every) * every)
    sim = dataclasses.replace(study.sim, record_every=rec)
    points, _ = study.space.points(study.base)
    swept = tuple(points)
    sc = study.scenarios
    n_s = sc.size
    dtype = sc.batch.robot_x.dtype
    names = [r.name for r in study.readings]
    say(_what_replays(study, rows, sim))
    out = []
    for ri, rd in enumerate(study.readings):
        part = rows[rows["reading"] == rd.name]
        if part.empty:
            continue
        base = study.reading_params[ri]
        for k, v in flat_params(base).items():  # what the definition fixes, the row must hold
            if k not in swept and not np.array_equal(part[k].to_numpy(float), np.full(
                    len(part), float(v)), equal_nan=True):
                raise ReplayError(f"{directory}: the table's {k} of reading {rd.name!r} is not "
                                  "the value its recorded definition sets")
        s_idx = part["variant"].to_numpy() % n_s
        if not (np.array_equal(sc.name[s_idx], part["scenario.name"].to_numpy()) and
                np.array_equal(sc.index[s_idx], part["scenario.index"].to_numpy())):
            raise ReplayError(f"{directory}: the table's scenario labels do not match the "
                              "scenarios of its recorded definition")
        # the parameter point of each variant from its row, gathered inside the program as the
        # sweep gathers it from the study's points
        # whole lane blocks, padded with a repeat as the sweep pads its chunks: any choice of
        # up to LANES variants of a reading is one compiled program (a large scene, one
        # variant at a time, pads nothing: swarm_jax.rollout.layout)
        v = len(part)
        L = sc.lanes
        rows_p = np.r_[np.arange(v), np.full(-(-v // L) * L - v, v - 1)]
        pts = {k: jnp.asarray(part[k].to_numpy()[rows_p], dtype) for k in swept}
        key, values = program_reading(rd.model)  # the sweep's program and switch values
        # the runs in turn: the variants one at a time (L = 1), or the lane blocks
        runs = len(rows_p) // L
        # (off a terminal the caller passes False: swarm-replay's _run)
        bar_on = wants_bar(progress, sim.n_steps * runs * sc.batch.robot_x.shape[-1], True)
        fn = _replay_program(key, sim, swept, bar_on)
        say(f"reading {rd.name}: compiling and running {v} variant{'' if v == 1 else 's'} "
            f"({len(rows_p)} lanes) ...")
        args = (as_arrays(base, dtype), pts, sc.batch, jnp.arange(len(rows_p), dtype=jnp.int32),
                jnp.asarray(s_idx[rows_p], jnp.int32),
                None if values is None else as_arrays(values, dtype))
        # one variant at a time (L = 1) reports each variant's steps in turn
        bar = (SimulatedTime(sim.n_steps, float(base.sim.dt), f"reading {rd.name}",
                             runs=len(rows_p) if L == 1 else 1) if bar_on else None)
        t0 = time.perf_counter()
        try:
            with compile_clock() as clock, reporting(bar):
                metrics, traj, _ = fn(*args)
                metrics, traj = jax.tree_util.tree_map(lambda x, v=v: np.asarray(x)[:v],
                                                       (metrics, traj))
        finally:
            if bar is not None:
                bar.close()
        say(f"reading {rd.name}: {clock.done(time.perf_counter() - t0)}")
        table = {c: part[c].to_numpy() for c in METRIC_NAMES}  # in the table's own dtypes
        for j, (_, row) in enumerate(part.iterrows()):
            k = int(row["variant"])
            vdir = out_root / (f"variant_{k}" if len(names) == 1 else f"variant_{k}_r{ri}")
            m = {f: getattr(metrics, f)[j] for f in METRIC_NAMES}
            differs = [f for f in METRIC_NAMES if not _same_bits(m[f], table[f][j])]
            scn = jax.tree_util.tree_map(lambda x, i=int(s_idx[j]): np.asarray(x[i]), sc.batch)
            tj = jax.tree_util.tree_map(lambda x, j=j: x[j], traj)
            params = replace_flat(Params(), **{p: float(row[p]) for p in PARAM_NAMES})
            axes = ", ".join(f"{leaf(a)}={row[a]:g}" for a in swept)
            title = (f"{study.name} variant {k} ({rd.name}), {row['scenario.name']}"
                     f"[{int(row['scenario.index'])}]" + (f", {axes}" if axes else ""))
            paths = [store.write_run(
                vdir / store.TRAJECTORY, scn, tj, metrics=m, params=params, model=rd.model,
                config=_swarm_sim_config(manifest, row, rd.name, rd.model, rec, snapshots),
                title=title, record_every=rec,
                source=f"swarm-replay of study {study.name} ({study.study_id}), reading "
                       f"{rd.name}, variant {k}",
                attrs={"study": study.name, "study_id": study.study_id,
                       "study_dir": str(directory), "variant": k,
                       "matches_sweep": int(not differs)})]
            say(f"variant {k} ({rd.name}): " + (
                "metrics equal the sweep's row bit for bit" if not differs else
                f"METRICS DIFFER from the sweep's row: {', '.join(differs)}"))
            _say_metrics(say, {f: store.from_json_value(store.json_value(x))
                               for f, x in m.items()}, store.TRAJECTORY)
            if figures:
                with _drawing(say, animate):
                    paths += write_figures(vdir, scn, tj, params,
                                           {f: float(v) for f, v in m.items()}, title,
                                           snapshots, animate, rotation=bool(rd.model.rotation))
            out.append({"reading": rd.name, "variant": k, "dir": vdir, "paths": paths,
                        "metrics": m, "differs": differs})
    return out


def _what_replays(study, rows, sim) -> str:
    """The first line of ``swarm-replay`` for sweep variants: the study, the variants and
    their readings, scenes and steps, the programs to compile (one per program reading, as in
    the sweep: :func:`swarm_jax.sweep.program.program_reading`)."""
    from swarm_jax.sweep.program import program_reading

    sc = study.scenarios
    readings = list(dict.fromkeys(rows["reading"]))
    scenes = []
    for name in dict.fromkeys(rows["scenario.name"]):
        i = int(np.flatnonzero(sc.name == name)[0])
        n, m = (int(np.sum(np.asarray(x[i]))) for x in (sc.batch.robot_mask,
                                                         sc.batch.obstacle_mask))
        scenes.append(f"{name} ({n} robots, {m} obstacle points)")
    ids = sorted(set(int(k) for k in rows["variant"]))
    dt = float(study.base.sim.dt)
    models = {rd.name: rd.model for rd in study.readings}
    p = len({program_reading(models[r])[0] for r in readings})
    return (f"swarm-replay: {len(rows)} variant{'' if len(rows) == 1 else 's'} of study "
            f"{study.name} ({study.study_id}): ids {', '.join(map(str, ids))}; "
            f"reading{'' if p == 1 else 's'} {', '.join(readings)}; {', '.join(scenes)}; "
            f"{sim.n_steps} steps of {dt:g} s ({sim.n_steps * dt:g} s simulated); "
            f"{p} program{'' if p == 1 else 's'} to compile")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="swarm-replay", description=help_text(__doc__),
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("directory", type=Path,
                    help="a run directory of swarm-sim (or its trajectory.nc), a study "
                         "directory of swarm-sweep, or the multirun directory of its shards")
    pick = ap.add_mutually_exclusive_group()
    pick.add_argument("--variant", type=int, action="append", metavar="K",
                      help="a variant id of the study's table (repeatable)")
    pick.add_argument("--where", metavar="QUERY",
                      help="a condition over the results table's columns, e.g. "
                           "'escaped == 0 and gains.c2 > 2' (names, numbers, quoted "
                           "strings, arithmetic, comparisons, and/or/not; docs/replay.md)")
    ap.add_argument("--reading", action="append", metavar="NAME",
                    help="only this reading of the study (repeatable; default: every one)")
    ap.add_argument("--out", type=Path, metavar="DIR",
                    help="where to write (default: beside trajectory.nc, or DIR/replay)")
    ap.add_argument("--animate", action="store_true", help="also write animation.gif")
    ap.add_argument("--snapshots", type=int, default=None,
                    help="formation snapshots on the trajectory figure (default: the run's, 5)")
    ap.add_argument("--record-every", type=int, default=None, metavar="STEPS",
                    help=f"trajectory sample interval of a replayed variant (default "
                         f"{RECORD_EVERY}, rounded to a multiple of sim.metric_every)")
    ap.add_argument("--max-variants", type=int, default=32, metavar="N",
                    help="refuse to replay more variants than this (default 32)")
    ap.add_argument("--allow-partial", action="store_true",
                    help="replay variants of an incomplete study's chunks")
    add_version_flag(ap, "swarm-replay")
    args = ap.parse_args(argv)
    quiet_jax()
    from swarm_jax.compilation_cache import use_default

    use_default()
    try:
        return _run(args)
    except SwarmJaxError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


def _run(args) -> int:
    from swarm_jax import store

    d: Path = args.directory
    if args.snapshots is not None and args.snapshots < 1:
        raise ReplayError(f"--snapshots must be >= 1, got {args.snapshots}")
    if args.max_variants < 1:
        raise ReplayError(f"--max-variants must be >= 1, got {args.max_variants}")
    if not d.exists():
        raise ReplayError(f"{d} does not exist")
    chosen = bool(args.variant) or args.where is not None
    stored = d.is_file() or (d / store.TRAJECTORY).is_file()
    say = functools.partial(print, flush=True)
    if stored and not chosen:
        for p in replay_run(d, args.out, args.animate, args.snapshots, say):
            print(p)
        return 0
    if not chosen:
        from swarm_jax.sweep import MANIFEST

        if (d / MANIFEST).exists():
            raise ReplayError(f"{d} is a study: choose its variants with --variant K or "
                              "--where QUERY")
    manifest, df = load_table(d, args.allow_partial)
    rows = select(df, manifest, args.variant, args.where, args.reading)
    if len(rows) > args.max_variants:
        raise ReplayError(f"{len(rows)} variants chosen, more than --max-variants "
                          f"{args.max_variants}: narrow the choice or raise the limit")
    every = manifest.get("definition", {}).get("sim", {}).get("metric_every", 1)
    if args.record_every is not None and (args.record_every < 1 or args.record_every % every):
        raise ReplayError(f"--record-every must be a positive multiple of the study's "
                          f"sim.metric_every ({every}), got {args.record_every}")
    study = rebuild_study(manifest)  # once the choice is accepted: it builds the scenarios
    snapshots = 5 if args.snapshots is None else args.snapshots
    done = replay_variants(d, manifest, study, rows, args.out or d / "replay", args.animate,
                           snapshots, args.record_every, say=say,
                           # a bar on a terminal only, for the long readings
                           progress="auto" if sys.stderr.isatty() else False)
    status = 0
    for r in done:
        print(f"variant {r['variant']} ({r['reading']}): wrote")
        for p in r["paths"]:
            print(f"  {p}")
        status = status or (1 if r["differs"] else 0)
    if status:
        print("error: a replay did not reproduce its row (a variant's metrics should not "
              "depend on its batch): please report it", file=sys.stderr)
    summary = [{"reading": r["reading"], "variant": r["variant"], "dir": str(r["dir"]),
                "matches_sweep": not r["differs"]} for r in done]
    (args.out or d / "replay").mkdir(parents=True, exist_ok=True)
    files.write_text((args.out or d / "replay") / "replay.json",
                     json.dumps(summary, indent=2) + "\n")
    return status


#: The ``swarm-replay`` console script: ``main``, then the process ends (cli.end_process).
script = command(main)

if __name__ == "__main__":
    script()
