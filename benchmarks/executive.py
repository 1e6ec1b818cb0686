"""Executive benchmark: a tree of 10,000 leaf commands run to completion, against py_trees.

Two shapes, each built and run to completion, in the same process and run:

- chain: one goal with 10,000 leaf commands, each ``serial=PREVIOUS``;
  py_trees: one Sequence (with memory) of 10,000 Success leaves.
- groups: one goal with 100 group goals (``sequential_execution=PREVIOUS``)
  of 100 leaves each (``sequential_execution=PREVIOUS``); py_trees: a
  Sequence of 100 Sequences of 100 leaves.

The figure is leaves per second (tree built and run), best of N rounds,
rounds interleaved. The last line of output is a JSON object.
Run: ``python benchmarks/executive.py`` (needs ``pip install -e '.[bench]'``).
"""

from __future__ import annotations

import argparse
import gc
import importlib.metadata
import json
import os
import sys
import time

import py_trees

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from tdl import PREVIOUS, Executive, command, goal


@command
def leaf(ctx):
    return None


@goal
def chain(ctx, n: int):
    for _ in range(n):
        ctx.spawn(leaf(), serial=PREVIOUS)


@goal
def group(ctx, n: int):
    with ctx.constraints(sequential_execution=PREVIOUS):
        for _ in range(n):
            ctx.spawn(leaf())


@goal
def groups(ctx, groups_: int, per: int):
    with ctx.constraints(sequential_execution=PREVIOUS):
        for _ in range(groups_):
            ctx.spawn(group(per))


def ours(shape: str, n: int) -> float:
    t0 = time.perf_counter()
    ex = Executive()
    root = ex.run(chain(n) if shape == "chain" else groups(n // 100, 100))
    dt = time.perf_counter() - t0
    assert root.achieved
    leaves = sum(1 for x in root.walk() if x.short_name == "leaf")
    assert leaves == n and all(x.achieved for x in root.walk())
    return n / dt


def pytrees(shape: str, n: int) -> float:
    t0 = time.perf_counter()
    if shape == "chain":
        root = py_trees.composites.Sequence("chain", memory=True)
        root.add_children([py_trees.behaviours.Success(f"l{i}") for i in range(n)])
    else:
        root = py_trees.composites.Sequence("groups", memory=True)
        for g in range(n // 100):
            s = py_trees.composites.Sequence(f"g{g}", memory=True)
            s.add_children([py_trees.behaviours.Success(f"l{g}.{i}") for i in range(100)])
            root.add_child(s)
    tree = py_trees.trees.BehaviourTree(root)
    tree.setup()
    while root.status != py_trees.common.Status.SUCCESS:
        tree.tick()
    dt = time.perf_counter() - t0
    return n / dt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--leaves", type=int, default=10_000)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    best: dict[str, float] = {}
    for r in range(args.rounds):
        for shape in ("chain", "groups"):
            for name, fn in (("tdl", ours), ("pytrees", pytrees)):
                gc.collect()  # each side starts from a clean heap: earlier trees are garbage
                rate = fn(shape, args.leaves)
                key = f"{name}_{shape}"
                best[key] = max(best.get(key, 0.0), rate)
        print(
            f"round {r + 1}: " + ", ".join(f"{k} {v:,.0f}/s" for k, v in best.items()), flush=True
        )
    # The headline figures: both shapes together (total leaves over total time).
    tdl_rate = 2 / (1 / best["tdl_chain"] + 1 / best["tdl_groups"])
    pt_rate = 2 / (1 / best["pytrees_chain"] + 1 / best["pytrees_groups"])
    result = {
        "leaves": args.leaves,
        "tdl_tasks_per_s": round(tdl_rate),
        "pytrees_leaves_per_s": round(pt_rate),
        "ratio": round(tdl_rate / pt_rate, 3),
        "tdl_chain_per_s": round(best["tdl_chain"]),
        "pytrees_chain_per_s": round(best["pytrees_chain"]),
        "tdl_groups_per_s": round(best["tdl_groups"]),
        "pytrees_groups_per_s": round(best["pytrees_groups"]),
        "py_trees_version": importlib.metadata.version("py_trees"),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
