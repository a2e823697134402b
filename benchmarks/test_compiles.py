"""Where the test suite's time goes: XLA compiles per test file and per test.

    SWARM_JAX_TEST_COMPILES=/tmp/compiles.jsonl python -m pytest -q
    python -m benchmarks.test_compiles /tmp/compiles.jsonl* [--tests 25]

``tests/conftest.py`` writes one JSON line per test when ``SWARM_JAX_TEST_COMPILES`` names a
file (each xdist worker its own ``FILE.<worker>``): the test's wall seconds (setup and teardown
included, so a module fixture counts for the first test that uses it), the seconds spent in XLA
compiles (reads from the persistent compilation cache included), the programs compiled with
their function names, and the programs read back from the cache. This prints the totals per
file and the tests that compile most. Compiles inside CLI subprocesses are not seen (their
time shows as wall time without compile time).
"""

from __future__ import annotations

import argparse
import collections
import json


def load(paths: list[str]) -> list[dict]:
    rows = []
    for p in paths:
        with open(p) as f:
            rows.extend(json.loads(line) for line in f if line.strip())
    return rows


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="+", help="the JSON-lines files the suite wrote")
    ap.add_argument("--tests", type=int, default=25, help="how many of the costliest tests")
    a = ap.parse_args(argv)
    rows = load(a.files)
    by_file = collections.defaultdict(lambda: [0, 0.0, 0.0, 0, 0])
    for r in rows:
        f = by_file[r["test"].split("::")[0]]
        f[0] += 1
        f[1] += r["wall_s"]
        f[2] += r["compile_s"]
        f[3] += len(r["programs"])
        f[4] += r["hits"]
    wall = sum(r["wall_s"] for r in rows)
    comp = sum(r["compile_s"] for r in rows)
    print(f"{len(rows)} tests: {wall:.0f} s in tests, {comp:.0f} s compiling "
          f"({100 * comp / max(wall, 1e-9):.0f} %), "
          f"{sum(len(r['programs']) for r in rows)} programs built, "
          f"{sum(r['hits'] for r in rows)} read from the cache\n")
    print(f"{'file':40s} {'tests':>5s} {'wall s':>8s} {'compile s':>9s} {'programs':>8s} "
          f"{'cached':>6s}")
    for name, (n, w, c, p, h) in sorted(by_file.items(), key=lambda kv: -kv[1][1]):
        print(f"{name:40s} {n:5d} {w:8.1f} {c:9.1f} {p:8d} {h:6d}")
    print(f"\nthe {a.tests} costliest tests (wall s, compile s, programs, largest compiles):")
    for r in sorted(rows, key=lambda r: -r["wall_s"])[: a.tests]:
        big = sorted(r["programs"], key=lambda p: -p[1])[:3]
        names = ", ".join(f"{n} {s:.1f}" for n, s in big)
        print(f"{r['wall_s']:7.1f} {r['compile_s']:7.1f} {len(r['programs']):4d}  {r['test']}"
              f"{'  [' + names + ']' if names else ''}")


if __name__ == "__main__":
    main()
