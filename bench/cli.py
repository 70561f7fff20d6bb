"""The ``bench`` command line: tasks, experts, datasets, suites, reports and perf.

Every expected failure (unknown name, out-of-range value, missing expert, damaged file, busy
results folder) ends with one ``error: ...`` line naming the problem and the fix, and exit
status 2; arguments are checked before anything is written.  Any other exception is a bug: it
keeps its traceback, followed by one line asking to report it (exit status 1).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import traceback
from collections.abc import Sequence

ISSUES_HINT = "this is a bug in noisy-il-bench, not a problem with your input; please report it"


class Parser(argparse.ArgumentParser):
    """argparse with one-line ``error:`` messages (exit status 2) instead of a usage block."""

    def error(self, message: str):  # type: ignore[override]
        print(f"error: {message} (see `{self.prog} --help`)", file=sys.stderr)
        raise SystemExit(2)


def _int_at_least(minimum: int):
    """An argparse type: an integer >= ``minimum`` (one-line error otherwise)."""
    what = "a positive integer" if minimum == 1 else f"an integer >= {minimum}"

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < minimum:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return value

    return parse


_positive_int = _int_at_least(1)
_nonneg_int = _int_at_least(0)


def _unit_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {text!r}") from None
    if math.isnan(value) or not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"eps must lie in [0, 1], got {text}")
    return value


class _VersionAction(argparse.Action):
    """``--version``: built only when asked (it runs git)."""

    def __call__(self, parser, namespace, values, option_string=None):
        print(_version())
        raise SystemExit(0)


def _version() -> str:
    from bench.core.provenance import git_commit, project_version

    return f"noisy-il-bench {project_version()} (git {git_commit() or 'unknown'})"


def _cmd_list(args: argparse.Namespace) -> None:
    from bench import catalog

    for line in catalog.listing(args.what):
        print(line)


def _cmd_experts(args: argparse.Namespace) -> None:
    from bench.data import experts
    from bench.data.tasks import get_task

    task = get_task(args.task)
    if args.action == "train":
        run = args.run or f"seed{args.seed}"
        out = experts.train_expert(task, seed=args.seed, timesteps=args.timesteps, run=run,
                                   resume=args.resume)
        print(f"trained candidate {run!r} of {task.name} -> {out}; the shipped expert is "
              f"unchanged; make it the expert with `bench experts promote {task.name} {run}`")
        return
    if args.action == "promote":
        if not args.run:
            raise _usage("experts promote needs a RUN: `bench experts promote TASK RUN` "
                         f"(candidates: {', '.join(experts.list_candidates(task)) or 'none'})")
        card = experts.promote(task, args.run, n_episodes=args.episodes)
        print(f"promoted {args.run!r} to the {task.name} expert (stochastic return "
              f"{card['returns']['stochastic']['mean']:.1f}); datasets and records made with "
              "the previous expert are now stale")
        return
    if args.action == "candidates":
        for name in experts.list_candidates(task):
            print(name)
        return
    if args.write_card:
        card = experts.write_card(task, n_episodes=args.episodes)
    else:
        card = experts.verify_expert(task)
    print(json.dumps({k: card[k] for k in ("task", "timesteps", "returns", "references")},
                     indent=2))


def _usage(message: str) -> Exception:
    from bench.core.errors import InputError

    return InputError(message)


def _cmd_data(args: argparse.Namespace) -> None:
    from bench.data import datasets

    if args.action == "list":
        rows = datasets.list_datasets()
        if not rows:
            print(f"no datasets in {datasets.store_path()}")
        for m in rows:
            spec = m.get("spec", {})
            print(f"{m['dataset_id']}  pairs={m.get('n_pairs')}  eps={spec.get('eps')}"
                  f"  noise={_noise_label(spec)}  flagged={m.get('nonoptimal_fraction', 0):.3f}")
        return
    if args.action == "info":
        meta = datasets.read_meta(args.dataset_id)
        ds = datasets.load(args.dataset_id)  # verifies the checksum
        # "measured": from the stored pairs (noisy steps, and the region of state noise)
        print(json.dumps({**meta, "measured": datasets.noise_statistics(ds)}, indent=2))
        return
    if args.table1:
        spec = datasets.table1_spec(args.task, seed=args.seed)
    else:
        spec = datasets.DatasetSpec(task=args.task, noise=args.noise, eps=args.eps,
                                    n_pairs=args.pairs, seed=args.seed)
    ds = datasets.build(spec, n_envs=args.envs, force=args.force)
    m = ds.meta
    print(f"{ds.dataset_id}: {ds.n_pairs} pairs in {m['n_episodes']} episodes, "
          f"noise {ds.spec.noise_label}, non-optimal fraction {m['nonoptimal_fraction']:.3f}, "
          f"built at {m['pairs_per_second']:.0f} pairs/s, checksum {ds.checksum[:12]}")


def _noise_label(spec: dict) -> str:
    """A sidecar spec's noise as ``name:key=value,...`` (its bare name if unreadable)."""
    from bench.core.errors import EXPECTED_ERRORS
    from bench.data.noise import NoiseSpec

    name = spec.get("noise")
    try:
        return str(NoiseSpec(name, tuple(tuple(p) for p in spec.get("noise_params", []))))
    except (*EXPECTED_ERRORS, TypeError):
        return str(name)


def _cmd_perf(args: argparse.Namespace) -> None:
    from bench.data.tasks import get_task

    get_task(args.task)  # unknown task: one line, before any work
    if args.what == "bcnd":
        from bench.perf import bcnd as perf_bcnd

        perf_bcnd.run(quick=args.quick)
    elif args.what == "data":
        from bench.perf import rates

        rates.run(task=args.task, pairs=args.pairs)
    elif args.what == "eval":
        from bench.perf import rates

        rates.run_eval(task=args.task, episodes=args.episodes)
    elif args.what == "batching":
        from bench.perf import batching

        batching.run(quick=args.quick)
    elif args.what == "interaction":
        from bench.perf import interaction

        interaction.run(task=args.task, quick=args.quick, n_envs=args.envs)


def _cmd_run(args: argparse.Namespace) -> None:
    from bench.harness import runner

    results = runner.main(args)
    if results is not None and not args.no_report:
        write_suite_report(results)


def write_suite_report(results) -> None:
    """The Markdown report of a results folder, stale records left out (after a run)."""
    import reports
    from bench.harness.definition import stale_in_folder
    from bench.harness.suites import report_acting

    path = reports.write_report(results, formats=("md",), stale=stale_in_folder(results),
                                acting_of=report_acting)
    print(f"report: {path}")


def _cmd_report(args: argparse.Namespace) -> None:
    from bench.harness.definition import stale_in_folder
    from bench.harness.suites import report_acting
    from reports import cli as report_cli

    args.stale = stale_in_folder(report_cli.resolve_results(args.results))
    args.acting_of = report_acting
    report_cli.main(args)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``bench`` (exposed for tests and docs)."""
    p = Parser(prog="bench", description=__doc__.splitlines()[0])
    p.add_argument("--version", action=_VersionAction, nargs=0,
                   help="print the package version and git commit, then exit")
    sub = p.add_subparsers(dest="command", required=True)

    ls = sub.add_parser("list", help="print what is registered")
    ls.add_argument("what", choices=["methods", "suites", "tasks", "noise", "profiles"])
    ls.set_defaults(func=_cmd_list)

    ex = sub.add_parser("experts", help="train candidates, promote one, evaluate the expert")
    ex.add_argument("action", choices=["train", "promote", "candidates", "eval"])
    ex.add_argument("task")
    ex.add_argument("run", nargs="?", default=None,
                    help="candidate name (train: default seed<SEED>; promote: required)")
    ex.add_argument("--run", dest="run_opt", default=None, help="same as the RUN argument")
    ex.add_argument("--seed", type=_nonneg_int, default=0)
    ex.add_argument("--timesteps", type=_positive_int, default=None)
    ex.add_argument("--resume", action="store_true", help="continue from the last checkpoint")
    ex.add_argument("--episodes", type=_positive_int, default=100)
    ex.add_argument("--write-card", action="store_true",
                    help="eval: re-measure the shipped expert's references and rewrite its "
                         "card (every score is normalised by them)")
    ex.set_defaults(func=_cmd_experts)

    da = sub.add_parser("data", help="build, list and inspect noisy datasets")
    da.add_argument("action", choices=["build", "list", "info"])
    da.add_argument("target", nargs="?", help="TASK for build, DATASET_ID for info")
    da.add_argument("--noise", default="uniform", metavar="NAME[:KEY=VALUE,...]",
                    help="noise model and its parameters (`bench list noise`), e.g. "
                         "region-uniform:dim=4,threshold=0.34 (default: uniform)")
    da.add_argument("--eps", type=_unit_float, default=0.0)
    da.add_argument("--pairs", type=_positive_int, default=50_000)
    da.add_argument("--seed", type=_nonneg_int, default=0)
    da.add_argument("--envs", type=_positive_int, default=16,
                    help="environments stepped side by side")
    da.add_argument("--table1", action="store_true",
                    help="the paper's pooled Table 1 data (10,000 pairs per eps level)")
    da.add_argument("--force", action="store_true", help="rebuild even if cached")
    da.set_defaults(func=_cmd_data)

    pf = sub.add_parser("perf", help="throughput benchmarks against peers / raw rates")
    pf.add_argument("what", choices=["bcnd", "batching", "data", "eval", "interaction"])
    pf.add_argument("--quick", action="store_true")
    pf.add_argument("--task", default="Hopper-v4")
    pf.add_argument("--pairs", type=_positive_int, default=50_000)
    pf.add_argument("--episodes", type=_positive_int, default=64)
    pf.add_argument("--envs", type=_positive_int, default=8,
                    help="interaction: environments the rollout is split across")
    pf.set_defaults(func=_cmd_perf)

    run = sub.add_parser("run", help="run a suite of cells")
    run.add_argument("--suite", required=True,
                     help="a registered suite (`bench list suites`) or a TOML suite file")
    run.add_argument("--set", action="append", default=[], metavar="METHOD.FIELD=VALUE",
                     help="override a config field of every variant of METHOD, e.g. "
                          "--set bcnd.epochs=50 (repeatable; VALUE in TOML syntax)")
    run.add_argument("--profile", default=None, help="paper | quick | smoke")
    run.add_argument("--executor", default="local", choices=["local", "ray"])
    run.add_argument("--jobs", type=_positive_int, default=1)
    run.add_argument("--ray-address", default=None, help="existing Ray cluster address")
    run.add_argument("--filter", default=None,
                     help="keep cells matching, e.g. 'method=bcnd,eps=0.3' or 'task~Hop'")
    run.add_argument("--results", default=None, help="results folder (default results/SUITE)")
    run.add_argument("--dry-run", action="store_true", help="print the cells and a cost estimate")
    run.add_argument("--rerun-stale", action="store_true",
                     help="recompute cells whose records were made under another definition "
                          "(config, budget, dataset, evaluation protocol) and replace them")
    run.add_argument("--no-report", action="store_true")
    run.set_defaults(func=_cmd_run)

    rp = sub.add_parser("report", help="tables and figures from stored result records")
    rp.add_argument("results", nargs="?", default=None)
    rp.add_argument("--format", default="md", choices=["md", "latex", "csv"])
    rp.add_argument("--out", default=None)
    rp.add_argument("--no-figures", action="store_true")
    rp.add_argument("--include-stale", action="store_true",
                    help="keep stale records in the tables (labelled [stale])")
    rp.add_argument("--acting", default="profile",
                    choices=["profile", "deterministic", "stochastic"],
                    help="which score to tabulate: mean actions, actions sampled from the "
                         "learned policy on the same episodes, or (default) each record's "
                         "profile's choice (paper: sampled; quick, smoke: mean actions on "
                         "continuous tasks, sampled on discrete ones)")
    rp.set_defaults(func=_cmd_report)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``bench`` console script."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or an argument error already printed
        return int(exc.code or 0)
    if args.command == "data":
        if args.action == "build" and not args.target:
            return _fail("data build needs a TASK, e.g. `bench data build Hopper-v4`")
        if args.action == "info" and not args.target:
            return _fail("data info needs a DATASET_ID (see `bench data list`)")
        if args.action == "list" and args.target:
            return _fail("data list takes no argument; use `bench data info ID` for one")
        args.task = args.dataset_id = args.target
    if args.command == "experts":
        if args.run and args.run_opt and args.run != args.run_opt:
            return _fail(f"two run names given ({args.run!r} and --run {args.run_opt!r})")
        args.run = args.run or args.run_opt
    from bench.core.errors import EXPECTED_ERRORS

    try:
        args.func(args)
    except EXPECTED_ERRORS as exc:
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        return _fail(msg)
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print("interrupted; finished cells are kept, rerun the same command to resume",
              file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - a bug: keep the traceback, ask for a report
        traceback.print_exc()
        print(f"internal error ({type(exc).__name__}): {ISSUES_HINT}, with the traceback "
              f"above and `{_version()}`", file=sys.stderr)
        return 1
    return 0


def _fail(message: str) -> int:
    print(f"error: {message}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
