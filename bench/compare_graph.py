"""The graph's speed in this tree against another tree, side by side (numbers, no assertions).

    .venv/bin/python bench/compare_graph.py --against ../old [--pairs 4] [--cycle WLTC] [--rate 10]

The other tree is a checkout with its own set-up (e.g. `git worktree add ../old <commit>`,
then `make setup` there). Each pair runs `bench/bench_graph.py --skip-relay --start-methods
fork` once in each tree, each with its own venv's Python, one after the other, the order
alternating from pair to pair (ABBA), so that a machine whose speed drifts (a shared host's
does, up to 2x in an hour: bench/README.md) weighs on both alike. Printed: every run's
steps/s overall and after start-up and its CPU per step (all processes), and per figure the
median over the pairs of this tree's value / the other's.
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
            "cpu_ms_per_step": sum(graph["cpu_ms_per_step"].values())}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--against", required=True, type=Path, help="the other tree (a checkout with its .venv)")
    ap.add_argument("--pairs", type=int, default=4)
    ap.add_argument("--cycle", default="WLTC")
    ap.add_argument("--rate", type=float, default=10.0)
    args = ap.parse_args()
    this, other = HERE, args.against.resolve()
    env = _clean_env([this, other])
    runs: dict[str, list[dict]] = {"this": [], "other": []}
    for i in range(args.pairs):
        order = [("this", this), ("other", other)] if i % 2 == 0 else [("other", other), ("this", this)]
        for name, tree in order:
            r = run_once(tree, args.cycle, args.rate, env)
            runs[name].append(r)
            print(f"pair {i + 1} {name:5s} ({tree}): {r['steps_per_s']:.0f} steps/s overall, "
                  f"{r['steps_per_s_after_startup']:.0f} after start-up, {r['cpu_ms_per_step']:.3f} ms CPU per step",
                  flush=True)
    figures = ("steps_per_s", "steps_per_s_after_startup", "cpu_ms_per_step")
    ratios = {f: [a[f] / b[f] for a, b in zip(runs["this"], runs["other"])] for f in figures}
    result = {"this": str(this), "other": str(other), "cycle": args.cycle, "rate_hz": args.rate, "runs": runs,
              "ratio_per_pair": ratios, "median_ratio": {f: statistics.median(v) for f, v in ratios.items()},
              "load_avg_end": os.getloadavg()}
    print("median ratio this / other over the pairs: "
          + ", ".join(f"{f} {result['median_ratio'][f]:.3f} ({' / '.join(f'{x:.2f}' for x in ratios[f])})"
                      for f in figures))
    print(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
