"""The ``bench`` command line: tasks, experts, datasets, suites, reports and perf.

Every expected failure (unknown name, out-of-range value, missing expert, damaged file)
ends with one ``error: ...`` line naming the problem and the fix, and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence


def _cmd_list(args: argparse.Namespace) -> None:
    from bench import catalog

    for line in catalog.listing(args.what):
        print(line)


def _cmd_experts(args: argparse.Namespace) -> None:
    from bench import experts
    from bench.tasks import get_task

    task = get_task(args.task)
    if args.action == "train":
        out = experts.train_expert(task, seed=args.seed, timesteps=args.timesteps,
                                   resume=args.resume)
        print(f"trained {task.name} -> {out}; now run `bench experts eval {task.name} "
              "--write-card`")
        if args.write_card:
            experts.write_card(task, n_episodes=args.episodes)
        return
    if args.write_card:
        card = experts.write_card(task, n_episodes=args.episodes)
    else:
        card = task.card()
    print(json.dumps({k: card[k] for k in ("task", "timesteps", "returns", "references")},
                     indent=2))


def _cmd_data(args: argparse.Namespace) -> None:
    from bench import datasets

    if args.action == "list":
        rows = datasets.list_datasets()
        if not rows:
            print(f"no datasets in {datasets.store_path()}")
        for m in rows:
            spec = m.get("spec", {})
            print(f"{m['dataset_id']}  pairs={m.get('n_pairs')}  eps={spec.get('eps')}"
                  f"  noise={spec.get('noise')}  flagged={m.get('nonoptimal_fraction', 0):.3f}")
        return
    if args.action == "info":
        meta = datasets.read_meta(args.dataset_id)
        datasets.load(args.dataset_id)  # verifies the checksum
        print(json.dumps(meta, indent=2))
        return
    if args.table1:
        spec = datasets.table1_spec(args.task, seed=args.seed)
    else:
        spec = datasets.DatasetSpec(task=args.task, noise=args.noise, eps=args.eps,
                                    n_pairs=args.pairs, seed=args.seed)
    ds = datasets.build(spec, n_envs=args.envs, force=args.force)
    m = ds.meta
    print(f"{ds.dataset_id}: {ds.n_pairs} pairs in {m['n_episodes']} episodes, "
          f"non-optimal fraction {m['nonoptimal_fraction']:.3f}, "
          f"built at {m['pairs_per_second']:.0f} pairs/s, checksum {ds.checksum[:12]}")


def _cmd_perf(args: argparse.Namespace) -> None:
    if args.what == "bcnd":
        from bench import perf_bcnd

        perf_bcnd.run(quick=args.quick)
    elif args.what == "data":
        from bench import perf_data

        perf_data.run(task=args.task, pairs=args.pairs)
    elif args.what == "eval":
        from bench import perf_data

        perf_data.run_eval(task=args.task, episodes=args.episodes)


def _cmd_run(args: argparse.Namespace) -> None:
    from bench import runner

    runner.main(args)


def _cmd_report(args: argparse.Namespace) -> None:
    from reports import cli as report_cli

    report_cli.main(args)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``bench`` (exposed for tests and docs)."""
    p = argparse.ArgumentParser(prog="bench", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)

    ls = sub.add_parser("list", help="print what is registered")
    ls.add_argument("what", choices=["methods", "suites", "tasks", "noise", "profiles"])
    ls.set_defaults(func=_cmd_list)

    ex = sub.add_parser("experts", help="train or evaluate PPO experts")
    ex.add_argument("action", choices=["train", "eval"])
    ex.add_argument("task")
    ex.add_argument("--seed", type=int, default=0)
    ex.add_argument("--timesteps", type=int, default=None)
    ex.add_argument("--resume", action="store_true", help="continue from the last checkpoint")
    ex.add_argument("--episodes", type=int, default=100)
    ex.add_argument("--write-card", action="store_true",
                    help="measure expert/random reference returns and write card.json")
    ex.set_defaults(func=_cmd_experts)

    da = sub.add_parser("data", help="build, list and inspect noisy datasets")
    da.add_argument("action", choices=["build", "list", "info"])
    da.add_argument("target", nargs="?", help="TASK for build, DATASET_ID for info")
    da.add_argument("--noise", default="uniform")
    da.add_argument("--eps", type=float, default=0.0)
    da.add_argument("--pairs", type=int, default=50_000)
    da.add_argument("--seed", type=int, default=0)
    da.add_argument("--envs", type=int, default=16, help="environments stepped side by side")
    da.add_argument("--table1", action="store_true",
                    help="the paper's pooled Table 1 data (10,000 pairs per eps level)")
    da.add_argument("--force", action="store_true", help="rebuild even if cached")
    da.set_defaults(func=_cmd_data)

    pf = sub.add_parser("perf", help="throughput benchmarks against peers / raw rates")
    pf.add_argument("what", choices=["bcnd", "data", "eval"])
    pf.add_argument("--quick", action="store_true")
    pf.add_argument("--task", default="Hopper-v4")
    pf.add_argument("--pairs", type=int, default=50_000)
    pf.add_argument("--episodes", type=int, default=64)
    pf.set_defaults(func=_cmd_perf)

    run = sub.add_parser("run", help="run a suite of cells")
    run.add_argument("--suite", required=True)
    run.add_argument("--profile", default=None, help="paper | quick | smoke")
    run.add_argument("--executor", default="local", choices=["local", "ray"])
    run.add_argument("--jobs", type=int, default=1)
    run.add_argument("--ray-address", default=None, help="existing Ray cluster address")
    run.add_argument("--filter", default=None,
                     help="keep cells matching, e.g. 'method=bcnd,eps=0.3' or 'task~Hop'")
    run.add_argument("--results", default=None, help="results folder (default results/SUITE)")
    run.add_argument("--dry-run", action="store_true", help="print the cells and a cost estimate")
    run.add_argument("--no-report", action="store_true")
    run.set_defaults(func=_cmd_run)

    rp = sub.add_parser("report", help="tables and figures from stored result records")
    rp.add_argument("results", nargs="?", default=None)
    rp.add_argument("--format", default="md", choices=["md", "latex", "csv"])
    rp.add_argument("--out", default=None)
    rp.add_argument("--no-figures", action="store_true")
    rp.set_defaults(func=_cmd_report)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``bench`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command == "data":
        if args.action == "build" and not args.target:
            parser.error("data build needs a TASK, e.g. `bench data build Hopper-v4`")
        if args.action == "info" and not args.target:
            parser.error("data info needs a DATASET_ID (see `bench data list`)")
        args.task = args.dataset_id = args.target
    from bench.errors import EXPECTED_ERRORS

    try:
        args.func(args)
    except EXPECTED_ERRORS as exc:
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        print(f"error: {msg}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print("interrupted; finished cells are kept, rerun the same command to resume",
              file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
