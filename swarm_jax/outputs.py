"""What a complete study leaves in its directory: ``results.parquet`` (the table),
``summary.json`` (one record per parameter point and reading, and the best points) and
``heatmap.png`` (:func:`swarm_jax.plots.plot_sweep_heatmap`).

Written by ``swarm-sweep`` and ``swarm-sweep-merge``. Here, not in :mod:`swarm_jax.results`,
so that the tables stay apart from the pictures: results and plots import neither each other.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from swarm_jax import files, plots
from swarm_jax import results as R
from swarm_jax.sweep import RESULTS, atomic_write_bytes, parquet_bytes


def write_outputs(out_dir: Path, df: pd.DataFrame, title: str = "") -> dict:
    """``results.parquet``, ``summary.json`` and ``heatmap.png`` for a complete study."""
    out_dir = Path(out_dir)
    files.write_sealed(out_dir / RESULTS, parquet_bytes(df))  # checked when read alone
    summary = R.summarize(df)
    records = json.loads(summary.to_json(orient="records"))
    payload = {"title": title, "n_variants": len(df), "points": records,
               "best": json.loads(R.best_points(summary).to_json(orient="records"))}
    atomic_write_bytes(out_dir / "summary.json", (json.dumps(payload, indent=2) + "\n").encode())
    fig = plots.plot_sweep_heatmap(R.with_success(df), summary, R.swept_columns(df), title=title)
    files.write_figure(fig, out_dir / "heatmap.png", bbox_inches="tight")
    return payload
