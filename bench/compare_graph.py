"""The graph's speed in this tree against another tree, side by side (numbers, no assertions).

    .venv/bin/python bench/compare_graph.py --against ../old [--against ../mid] [--pairs 4] [--cycle WLTC] [--rate 10]

Each other tree is a checkout with its own set-up (e.g. `git worktree add ../old <commit>`,
then `make setup` there). Each round runs `bench/bench_graph.py --skip-relay --start-methods
fork` once in each tree, each with its own venv's Python, one after the other, the order
turning from round to round (ABBA for two trees; with three, each tree takes each place in
turn), so that a machine whose speed drifts (a shared host's does, up to 2x in an hour:
bench/README.md) weighs on all alike. Printed: every run's steps/s overall and after
start-up and its CPU per step (all processes), and per figure and other tree the median
over the rounds of this tree's value / the other's.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent


def _clean_env(trees: list[Path]) -> dict[str, str]:
    """os.environ without what a tree's venv put there (the ROS wheels' library path, and the
    bootstrapper's mark that it has set it): each tree's Python sets its own, and a tree must
    never load the other's message libraries."""
    marks = [str(t) for t in trees]
    return {k: v for k, v in os.environ.items()
            if k != "_ROS_WHEELS_BOOTSTRAP_COMPLETE" and not any(m in v for m in marks)}


def run_once(tree: Path, cycle: str, rate: float, env: dict[str, str]) -> dict:
    python = tree / ".venv" / "bin" / "python"
    if not python.is_file():
        raise SystemExit(f"{tree}: no .venv/bin/python (run `make setup` in that tree)")
    out = subprocess.run([str(python), str(tree / "bench" / "bench_graph.py"), "--skip-relay", "--start-methods",
                          "fork", "--cycle", cycle, "--rate", str(rate)],
                         cwd=tree, env=env, capture_output=True, text=True, timeout=1800)
    text = out.stdout
    start = text.find("\n{")
    if out.returncode != 0 or start < 0:
        raise SystemExit(f"{tree}: bench_graph.py failed (exit {out.returncode}):\n{out.stderr[-3000:]}")
    graph = json.loads(text[start + 1:])["graph"]
    return {"steps_per_s": graph["steps_per_s"], "steps_per_s_after_startup": graph["steps_per_s_after_startup"],
            "cpu_ms_per_step": sum(graph["cpu_ms_per_step"].values()),
            "cpu_ms_per_step_by_process": graph["cpu_ms_per_step"]}


def _cpu_by_process(this_runs: list[dict], other_runs: list[dict]) -> dict[str, tuple[float, float]]:
    """Each process's median CPU per step in both trees (processes both trees have): where a
    gap lies, in the physics nodes or in the machinery (player, recorder)."""
    other_names = other_runs[0]["cpu_ms_per_step_by_process"]
    names = [p for p in this_runs[0]["cpu_ms_per_step_by_process"] if p in other_names]
    return {p: (statistics.median(r["cpu_ms_per_step_by_process"][p] for r in this_runs),
                statistics.median(r["cpu_ms_per_step_by_process"][p] for r in other_runs)) for p in names}


def round_order(trees: list[tuple[str, Path]], i: int) -> list[tuple[str, Path]]:
    """The order of round i: two trees alternate (ABBA); more turn, so each takes each place."""
    if len(trees) == 2:
        return trees if i % 2 == 0 else trees[::-1]
    k = i % len(trees)
    return trees[k:] + trees[:k]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--against", required=True, type=Path, action="append",
                    help="another tree (a checkout with its .venv); repeat for more")
    ap.add_argument("--pairs", type=int, default=4, help="rounds: each runs every tree once")
    ap.add_argument("--cycle", default="WLTC")
    ap.add_argument("--rate", type=float, default=10.0)
    args = ap.parse_args()
    others = [t.resolve() for t in args.against]
    trees = [("this", HERE)] + [(str(t), t) for t in others]
    env = _clean_env([t for _, t in trees])
    runs: dict[str, list[dict]] = {name: [] for name, _ in trees}
    for i in range(args.pairs):
        for name, tree in round_order(trees, i):
            r = run_once(tree, args.cycle, args.rate, env)
            runs[name].append(r)
            print(f"round {i + 1} {'this' if name == 'this' else 'other'} ({tree}): {r['steps_per_s']:.0f} steps/s "
                  f"overall, {r['steps_per_s_after_startup']:.0f} after start-up, {r['cpu_ms_per_step']:.3f} ms CPU "
                  "per step", flush=True)
    figures = ("steps_per_s", "steps_per_s_after_startup", "cpu_ms_per_step")
    result = {"this": str(HERE), "cycle": args.cycle, "rate_hz": args.rate, "runs": runs, "against": {}}
    for name, _ in trees[1:]:
        ratios = {f: [a[f] / b[f] for a, b in zip(runs["this"], runs[name])] for f in figures}
        median = {f: statistics.median(v) for f, v in ratios.items()}
        by_process = _cpu_by_process(runs["this"], runs[name])
        result["against"][name] = {"ratio_per_round": ratios, "median_ratio": median,
                                   "cpu_ms_per_step_by_process_median": by_process}
        print(f"median ratio this / {name} over the rounds: "
              + ", ".join(f"{f} {median[f]:.3f} ({' / '.join(f'{x:.2f}' for x in ratios[f])})" for f in figures))
        print("  CPU per step by process, median over the rounds (this / other, ms): "
              + ", ".join(f"{p} {a:.3f}/{b:.3f}" for p, (a, b) in by_process.items()))
    result["load_avg_end"] = os.getloadavg()
    print(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
