"""PNG figures from the results JSON (no numerics here)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import NullFormatter  # noqa: E402


def _rate(rows, key):
    rows = sorted(rows, key=lambda r: r[key])
    return [r[key] for r in rows], [r["swarm_steps_per_s"] for r in rows]


def scaling(results: dict, out: Path) -> Path:
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    for ax, (sweep, key, label) in zip(axes, [("batch", "batch", "batch size (variants)"),
                                              ("robots", "n_robots", "robots N"),
                                              ("obstacles", "n_obstacles", "obstacles M")],
                                       strict=True):
        for dtype, res in results.items():
            if res and sweep in res:
                x, y = _rate(res[sweep], key)
                ax.plot(x, y, "o-", label=dtype)
        ax.set_xscale("symlog" if key == "n_obstacles" else "log")
        ax.set_yscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(label)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("swarm-steps / s (1 CPU device)")
    axes[0].legend()
    fig.suptitle("Throughput, metrics on (others at N=4, M=10; N, M sweeps at batch 1024)")
    fig.tight_layout()
    path = out / "scaling.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def growth(res: dict, out: Path) -> Path:
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    rows = res["grid"]
    work = [r["n_robots"] * r["n_obstacles"] + r["n_robots"] ** 2 for r in rows]
    ns = [r["ns_per_swarm_step"] for r in rows]
    ax = axes[0]
    sc = ax.scatter(work, ns, c=[r["n_robots"] for r in rows], cmap="viridis", norm="log")
    lo = min(w for w in work if w > 0)
    ref = min(n / w for n, w in zip(ns, work, strict=True) if w >= 1000)
    ax.plot([lo, max(work)], [ref * lo, ref * max(work)], "k--", lw=1,
            label="linear in N*M + N^2")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("N*M + N^2")
    ax.set_ylabel("ns per swarm-step")
    ax.legend()
    fig.colorbar(sc, ax=ax, label="robots N")
    ax = axes[1]
    large = res.get("large", [])
    if large:
        names = [k for k in large[0]["breakdown"] if k != "whole step"]
        bottom = [0.0] * len(large)
        for name in names:
            v = [r["breakdown"][name]["share"] for r in large]
            ax.bar([str(r["n_robots"]) for r in large], v, bottom=bottom, label=name)
            bottom = [b + x for b, x in zip(bottom, v, strict=True)]
        ax.set_xlabel("robots N (M = 256)")
        ax.set_ylabel("share of step time")
        ax.legend(fontsize=7)
    fig.tight_layout()
    path = out / "growth.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def baselines(res: dict, out: Path) -> Path:
    fig, ax = plt.subplots(figsize=(7, 4))
    names = ["jax", "torch_batched", "numpy_batched", "numpy_loop"]
    width = 0.38
    for i, dtype in enumerate(("float32", "float64")):
        rates = res["results"][dtype]["swarm_steps_per_s"]
        xs = [j + (i - 0.5) * width for j in range(len(names))]
        ax.bar(xs, [rates[n] for n in names], width, label=dtype)
    ax.set_xticks(range(len(names)), names)
    ax.set_yscale("log")
    ax.set_ylabel("swarm-steps / s")
    ax.set_title(f"Same equations, N={res['n_robots']}, M={res['n_obstacles']}, "
                 f"{res['batch']} scenarios x {res['n_steps']} steps")
    ax.legend()
    fig.tight_layout()
    path = out / "baselines.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
