"""The sweep engine: parameter points x scenarios x readings, run in chunks through one
compiled function per program reading (readings that differ in parameters or value switches
alone share one: :func:`~swarm_jax.sweep.program.program_reading`), sharded over the local
devices (one per lane block a chunk fills: :func:`~swarm_jax.sweep.engine.chunk_devices`),
resumable, checked.

Layout of a study directory (one per run, or one per shard of a multirun):

    manifest.json          the study, its id, shard and chunk size, the chunks done (rows,
                           sha256, seconds), ``complete``, the runs (overrides) and timing
    chunks/r000_c00000.parquet ...  one file per chunk, written atomically (temp file + rename)
    sweep.lock             while a writer holds the directory (see :func:`study_lock`)
    results.parquet        every variant (written once all chunks are verified)
    summary.json, heatmap.png

Variant ``v = point * n_scenarios + scenario`` within a reading; chunk ``k`` of reading ``r``
holds variants ``[k C, (k + 1) C)`` (:class:`Layout`). Each variant's numbers depend only on
its own inputs (everything is element-wise in the batch), so neither the chunk size nor an
interruption changes any result. A table is only ever built from chunks that exist, match
their checksums and hold exactly their variant ids; an incomplete one is refused, or
returned marked as partial when asked for.

Modules, one idea each: :mod:`~swarm_jax.sweep.study` (the study, its readings, execution
options and errors), :mod:`~swarm_jax.sweep.program` (the compiled chunk function),
:mod:`~swarm_jax.sweep.files` and :mod:`~swarm_jax.sweep.manifest` (the directory's files),
:mod:`~swarm_jax.sweep.layout` (chunks, shards, verification, the table),
:mod:`~swarm_jax.sweep.lock` (the writer's lock), :mod:`~swarm_jax.sweep.engine` (running a
study), :mod:`~swarm_jax.sweep.building` (its programs compiled ahead, in threads) and
:mod:`~swarm_jax.sweep.reruns` (the neighbour-list overflow reruns). Every public
name is importable from ``swarm_jax.sweep``.
"""

from swarm_jax.sweep.engine import run_study
from swarm_jax.sweep.files import (
    LOCK,
    MANIFEST,
    OUTPUTS,
    RESULTS,
    atomic_write_bytes,
    check_writable,
    parquet_bytes,
    read_parquet_bytes,
    sha256,
)
from swarm_jax.sweep.layout import (
    Layout,
    chunk_name,
    collect,
    describe_missing,
    id_ranges,
    mark_partial,
    read_chunk,
    verify_shard,
)
from swarm_jax.sweep.lock import study_lock
from swarm_jax.sweep.manifest import read_manifest, write_manifest
from swarm_jax.sweep.program import make_chunk_fn
from swarm_jax.sweep.study import (
    MAX_STUDY_ROWS,
    ROW_BYTES,
    Execution,
    PartialStudyWarning,
    Reading,
    ScenarioSet,
    Study,
    StudyError,
    scenario_set,
    study_size_problem,
)

# The modules first: pdoc lists as submodules of a package only the names in its __all__.
__all__ = [
    "building", "engine", "files", "layout", "lock", "manifest", "program", "reruns", "study",
    "Execution", "LOCK", "Layout", "MANIFEST", "MAX_STUDY_ROWS", "OUTPUTS",
    "PartialStudyWarning", "RESULTS", "ROW_BYTES", "Reading", "ScenarioSet", "Study",
    "StudyError", "atomic_write_bytes", "check_writable", "chunk_name", "collect",
    "describe_missing", "id_ranges", "make_chunk_fn", "mark_partial", "parquet_bytes",
    "read_chunk", "read_manifest", "read_parquet_bytes", "run_study", "scenario_set", "sha256",
    "study_lock", "study_size_problem", "verify_shard", "write_manifest",
]
