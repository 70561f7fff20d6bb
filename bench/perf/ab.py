"""Before/after: one ``bench perf`` command run on two versions of the code, in alternation.

    python -m bench.perf.ab --base <git rev> [--rounds 3] -- perf data
    python -m bench.perf.ab --base HEAD~3 -- perf bcnd --quick

The base revision is checked out into a temporary ``git worktree``; each round runs the
command once under the base and once under this working tree (ABBA order: the first round
base first, the next this tree first, and so on), each in a fresh Python process with the
tree's code first on ``PYTHONPATH``.  The machine's speed drifts by up to 1.7x within minutes,
so figures measured at different times cannot be compared; within a round they can.  Every
``bench perf`` command ends with one line of ``name: number`` pairs (``fit: 131.2 s``,
``eval ratio to raw: expert 0.89, ensemble 0.79``; ``perf interaction`` ends with two); those
lines are parsed, and the table gives,
per figure, the median under each version and the median over rounds of the per-round
ratio (this tree / base).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from bench.core.errors import InputError

REPO_ROOT = Path(__file__).resolve().parents[2]
_NUMBER = r"[-+]?\d[\d,]*(?:\.\d+)?(?:[eE][-+]?\d+)?"


def parse_figures(line: str) -> dict[str, float]:
    """``{name: value}`` of a ``bench perf`` last line.

    ``fit: 131.2 s`` gives ``{"fit": 131.2}``; ``eval ratio to raw: expert 0.89, ensemble
    0.79`` gives ``{"eval ratio to raw expert": 0.89, "eval ratio to raw ensemble": 0.79}``.
    """
    item = rf"(?:[A-Za-z]\S*(?:\s+[A-Za-z]\S*)*\s+)?{_NUMBER}(?:\s+s)?"
    if not re.fullmatch(rf"[a-z][\w -]*:\s+{item}(?:,\s+{item})*\s*", line):
        return {}  # not a closing line of figures (a table row, a sentence)
    head, _, rest = line.partition(":")
    head = head.strip()
    out: dict[str, float] = {}
    for part in rest.split(","):
        named = re.match(rf"\s*([A-Za-z]\S*(?:\s+[A-Za-z]\S*)*)\s+({_NUMBER})", part)
        bare = re.match(rf"\s*({_NUMBER})", part)
        if named:
            out[f"{head} {named.group(1)}"] = float(named.group(2).replace(",", ""))
        elif bare:
            out[head] = float(bare.group(1).replace(",", ""))
    return out


def _run_once(tree: Path, command: list[str]) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    proc = subprocess.run([sys.executable, "-m", "bench.cli", *command], cwd=tree, env=env,
                          capture_output=True, text=True)
    lines = [ln for ln in proc.stdout.splitlines() if ln.strip()]
    if proc.returncode != 0 or not lines:
        tail = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        raise InputError(f"`bench {' '.join(command)}` failed under {tree} ({tail})")
    figures: dict[str, float] = {}
    # the closing lines for scripts: one, or two for `perf interaction` (speedup, ratio)
    for line in lines[-2:]:
        if not line.startswith(" "):
            figures.update(parse_figures(line))
    if not figures:
        raise InputError(f"`bench {' '.join(command)}` ended with {lines[-1]!r}, not a line of "
                         "figures; compare a `bench perf` command")
    return figures


def compare(base: str, command: list[str], rounds: int) -> dict[str, dict[str, float]]:
    """Run ``command`` ``rounds`` times under ``base`` and under this tree; print the table."""
    if rounds < 1:
        raise InputError(f"--rounds must be at least 1, got {rounds}")
    if not command or command[0] != "perf":
        raise InputError("give a `bench perf ...` command after --, e.g. -- perf data --quick")
    rev = subprocess.run(["git", "-C", str(REPO_ROOT), "rev-parse", "--verify", "--quiet",
                          f"{base}^{{commit}}"], capture_output=True, text=True)
    if rev.returncode != 0:
        raise InputError(f"--base {base!r} is not a commit of {REPO_ROOT}; pass a revision "
                         "such as HEAD~1 or a commit id")
    sha = rev.stdout.strip()
    holder = Path(tempfile.mkdtemp(prefix="perf-ab-"))
    base_tree = holder / "base"
    runs: dict[str, list[dict[str, float]]] = {"base": [], "this": []}
    try:
        added = subprocess.run(["git", "-C", str(REPO_ROOT), "worktree", "add", "--detach",
                                "-q", str(base_tree), sha], capture_output=True, text=True)
        if added.returncode != 0:
            raise InputError(f"cannot check out {base} into a temporary worktree "
                             f"({added.stderr.strip() or 'git worktree add failed'})")
        for r in range(rounds):
            order = ("base", "this") if r % 2 == 0 else ("this", "base")
            for which in order:
                tree = base_tree if which == "base" else REPO_ROOT
                figures = _run_once(tree, command)
                runs[which].append(figures)
                print(f"round {r + 1} {which}: {figures}", flush=True)
    finally:
        subprocess.run(["git", "-C", str(REPO_ROOT), "worktree", "remove", "--force",
                        str(base_tree)], capture_output=True)
        shutil.rmtree(holder, ignore_errors=True)
        subprocess.run(["git", "-C", str(REPO_ROOT), "worktree", "prune"], capture_output=True)
    table: dict[str, dict[str, float]] = {}
    for name in runs["this"][0]:
        if not all(name in f for f in runs["base"] + runs["this"]):
            continue
        b = np.array([f[name] for f in runs["base"]])
        t = np.array([f[name] for f in runs["this"]])
        ratios = t / b
        table[name] = {"base": float(np.median(b)), "this": float(np.median(t)),
                       "ratio": float(np.median(ratios)), "ratio_min": float(ratios.min()),
                       "ratio_max": float(ratios.max())}
    width = max([len(n) for n in table] + [6])
    print(f"bench {' '.join(command)}: base {sha[:10]} vs this tree, {rounds} rounds "
          "(medians; ratio = this / base, per round: above 1 is better for rates and ratios, "
          "below 1 for times such as fit)")
    for name, row in table.items():
        print(f"  {name:<{width}}  base {row['base']:10.3f}  this {row['this']:10.3f}  "
              f"ratio {row['ratio']:6.3f} ({row['ratio_min']:.3f}-{row['ratio_max']:.3f})")
    return table


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", required=True, help="git revision to compare against")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("command", nargs=argparse.REMAINDER,
                        help="after --: the bench command, e.g. perf data --quick")
    args = parser.parse_args(argv)
    command = [c for c in args.command if c != "--"]
    try:
        compare(args.base, command, args.rounds)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None


if __name__ == "__main__":
    main()
