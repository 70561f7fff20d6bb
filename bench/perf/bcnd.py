"""Throughput of the batched BCND trainer against imitation 1.0.1's ``bc.BC``, side by side.

Both train the same network (2x100 tanh, Gaussian with state-independent log-std, Adam, batch
128) on the same synthetic Hopper-shaped data (obs dim 11, act dim 3, N = 50,000), in one
process with one torch thread. Reported:

* imitation ``bc.BC`` samples/s, BCND member-samples/s in total and per member (K = 5, one
  iteration), the same with ``program="eager"`` (every step from Python instead of one
  TorchScript call per epoch), and 4 fits batched with ``fit_many``: measured in alternation,
  round after round, and each ratio taken within a round (see :func:`paired_rounds`), since
  this machine's speed drifts by up to 1.7x within minutes,
* the wall time of a paper-scale fit (K = 5, M = 5, 500 epochs: 125M member-samples); with
  ``quick=True`` it is extrapolated from a short fit, and says so,
* peak memory (``ru_maxrss``; ``torch.cuda.max_memory_allocated`` on CUDA),
* next to every wall-clock rate, the same rate over this process's CPU time
  (``time.process_time``): on a machine whose cores are shared with other jobs, wall-clock
  rates fall with the share of a core this process gets, CPU-time rates much less so,
* achieved training FLOP/s against this machine's single-thread fp32 matmul peak, measured in
  the same run (1024x1024 matmuls), and the FLOP/s of a training step's matrix products alone
  at the trainer's shapes, at the start and at the end of the run.

Reading of the issue's "20x imitation's per-member throughput": imitation trains one network,
so its per-member throughput is its samples/s; ours is member-samples/s (one sample through one
member). That is the "ratio total" row. The "per member" row divides ours by K as well.

Usage: ``python -m bench.perf.bcnd [--quick] [--device cpu|cuda]``. Ratios matter more than
absolute numbers on a shared machine.
"""

from __future__ import annotations

import argparse
import logging
import resource
import tempfile
import time
from typing import Any

import numpy as np
import torch
from gymnasium import spaces

from bcnd import BCND, BCNDConfig
from bcnd.networks import train_flops_per_sample

OBS_DIM, ACT_DIM, N_PAIRS = 11, 3, 50_000
HIDDEN = (100, 100)
BATCH = 128
PAPER_EPOCHS, PAPER_ITERS, K = 500, 5, 5


def synthetic_hopper(n: int = N_PAIRS, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Hopper-shaped pairs: Gaussian observations; actions in [-1, 1], 30% uniform noise."""
    rng = np.random.default_rng(seed)
    obs = rng.normal(size=(n, OBS_DIM))
    proj = rng.normal(size=(OBS_DIM, ACT_DIM)) / np.sqrt(OBS_DIM)
    acts = np.tanh(obs @ proj + 0.1 * rng.normal(size=(n, ACT_DIM)))
    noisy = rng.random(n) < 0.3
    acts[noisy] = rng.uniform(-1, 1, size=(int(noisy.sum()), ACT_DIM))
    return obs, acts


def flops_per_sample(sizes: tuple[int, ...] = (OBS_DIM, *HIDDEN, ACT_DIM)) -> int:
    """Matmul FLOPs of one training sample: forward, weight gradients, input gradients."""
    return train_flops_per_sample(sizes)


def matmul_peak(device: torch.device, size: int = 1024, reps: int = 10) -> float:
    """Best-of fp32 matmul FLOP/s at the current thread count."""
    a = torch.randn(size, size, device=device)
    b = torch.randn(size, size, device=device)
    return 2 * size**3 / _best_seconds(lambda: a @ b, device, reps)


def _best_seconds(fn: Any, device: torch.device, reps: int) -> float:
    """Best of 3 timings of ``reps`` calls of ``fn``: seconds per call."""
    best = float("inf")
    for _ in range(3):
        _sync(device)
        start = time.perf_counter()
        for _ in range(reps):
            fn()
        _sync(device)
        best = min(best, (time.perf_counter() - start) / reps)
    return best


def step_matmul_flops(
    device: torch.device, sizes: tuple[int, ...] = (OBS_DIM, *HIDDEN, ACT_DIM), reps: int = 200
) -> float:
    """FLOP/s of one training step's matrix products alone, at the trainer's shapes.

    The K members' forward products, weight gradients and input gradients as the batched
    trainer issues them (``bmm`` over K stacked (BATCH, in) x (in, out) blocks): the ceiling
    the trainer could reach if every other operation were free.
    """
    xs = [torch.randn(K, BATCH, i, device=device) for i in sizes[:-1]]
    ws = [torch.randn(K, i, o, device=device) for i, o in zip(sizes[:-1], sizes[1:])]
    gs = [torch.randn(K, BATCH, o, device=device) for o in sizes[1:]]

    def step() -> None:
        for x, w, g in zip(xs, ws, gs):
            torch.bmm(x, w)
            torch.bmm(x.transpose(1, 2), g)
        for w, g in zip(ws[1:], gs[1:]):
            torch.bmm(g, w.transpose(1, 2))

    return flops_per_sample(sizes) * K * BATCH / _best_seconds(step, device, reps)


def imitation_bc_trainer(
    obs: np.ndarray, acts: np.ndarray, device: torch.device, log_folder: str
) -> Any:
    """imitation 1.0.1 ``bc.BC`` on an SB3 2x100 tanh ActorCriticPolicy, warmed up.

    Returns ``train(n_batches)``, which trains that many minibatches. ``log_folder`` is for
    imitation's logger, which writes nothing here.
    """
    from imitation.algorithms import bc
    from imitation.data import types
    from imitation.util import logger as imit_logger
    from stable_baselines3.common.policies import ActorCriticPolicy

    obs_space = spaces.Box(-np.inf, np.inf, (obs.shape[1],), dtype=np.float32)
    act_space = spaces.Box(-1.0, 1.0, (acts.shape[1],), dtype=np.float32)
    policy = ActorCriticPolicy(
        observation_space=obs_space,
        action_space=act_space,
        lr_schedule=lambda _: 1e-4,
        # No value layers: BC never trains them, so this is the fastest fair setting for it.
        net_arch={"pi": list(HIDDEN), "vf": []},
        activation_fn=torch.nn.Tanh,
    )
    transitions = types.Transitions(
        obs=obs.astype(np.float32),
        acts=acts.astype(np.float32),
        infos=np.array([{}] * len(obs)),
        next_obs=obs.astype(np.float32),
        dones=np.zeros(len(obs), dtype=bool),
    )
    trainer = bc.BC(
        observation_space=obs_space,
        action_space=act_space,
        rng=np.random.default_rng(0),
        policy=policy,
        demonstrations=transitions,
        batch_size=BATCH,
        optimizer_kwargs={"lr": 1e-4},
        device=device,
        custom_logger=imit_logger.configure(folder=log_folder, format_strs=[]),
    )

    def train(n_batches: int) -> None:
        trainer.train(n_batches=n_batches, log_interval=10**9, progress_bar=False)

    train(20)
    return train


def _bcnd_fit(
    obs: np.ndarray,
    acts: np.ndarray,
    epochs: int,
    device: torch.device,
    n_fits: int = 1,
    program: str = "script",
) -> None:
    """One unweighted iteration of K=5 members, ``n_fits`` batched (set-up included)."""
    space = spaces.Box(-1.0, 1.0, (acts.shape[1],), dtype=np.float32)
    cfg = BCNDConfig(n_iterations=1, epochs=epochs, device=str(device), program=program)
    BCND(cfg, space).fit_many([(obs, acts)] * n_fits)


def paired_rounds(
    obs: np.ndarray,
    acts: np.ndarray,
    device: torch.device,
    rounds: int,
    imitation_batches: int,
    bcnd_epochs: int,
) -> dict[str, Any]:
    """Throughputs of imitation ``bc.BC`` and of BCND, measured in alternation.

    On a machine whose speed drifts (shared cores, a VM), rates measured one after another
    differ by whatever the machine did in between; measured here in ``rounds`` rounds, each
    running imitation, BCND (``program="script"``), BCND (``"eager"``) and 4 batched fits back to
    back, each ratio is taken within a round and the median over rounds is reported (with
    the smallest and largest), as are the median rates. A first round is a discarded warm-up.

    Rates: imitation in samples/s; BCND in member-samples/s (disjoint splits: an epoch is N
    member-samples per fit), both over wall time and over this process's CPU time.
    """
    with tempfile.TemporaryDirectory(prefix="perf-bcnd-") as folder:
        imitation = imitation_bc_trainer(obs, acts, device, folder)
        n = len(obs)
        contenders = {
            "imitation": (lambda: imitation(imitation_batches), imitation_batches * BATCH),
            "script": (lambda: _bcnd_fit(obs, acts, bcnd_epochs, device), n * bcnd_epochs),
            "eager": (
                lambda: _bcnd_fit(obs, acts, bcnd_epochs, device, program="eager"),
                n * bcnd_epochs,
            ),
            "fit_many4": (
                lambda: _bcnd_fit(obs, acts, max(1, bcnd_epochs // 4), device, n_fits=4),
                4 * n * max(1, bcnd_epochs // 4),
            ),
        }
        wall: dict[str, list[float]] = {k: [] for k in contenders}
        cpu: dict[str, list[float]] = {k: [] for k in contenders}
        for r in range(rounds + 1):
            for name, (fn, samples) in contenders.items():
                _sync(device)
                start, cpu_start = time.perf_counter(), time.process_time()
                fn()
                _sync(device)
                if r > 0:
                    wall[name].append(samples / (time.perf_counter() - start))
                    cpu[name].append(samples / (time.process_time() - cpu_start))

    def ratio(a: str, b: str, rates: dict[str, list[float]]) -> dict[str, float]:
        per_round = np.asarray(rates[a]) / np.asarray(rates[b])
        return {
            "median": float(np.median(per_round)),
            "min": float(per_round.min()),
            "max": float(per_round.max()),
        }

    return {
        "rounds": rounds,
        "rate": {k: float(np.median(v)) for k, v in wall.items()},
        "cpu_rate": {k: float(np.median(v)) for k, v in cpu.items()},
        "ratio_vs_imitation": ratio("script", "imitation", wall),
        "ratio_vs_imitation_cpu": ratio("script", "imitation", cpu),
        "ratio_fit_many4_vs_imitation": ratio("fit_many4", "imitation", wall),
        "ratio_script_vs_eager": ratio("script", "eager", wall),
    }


def paper_fit_time(
    obs: np.ndarray, acts: np.ndarray, device: torch.device, quick: bool
) -> dict[str, Any]:
    """Wall time of a K=5, M=5, 500-epoch fit; extrapolated from 2 short iterations if quick."""
    space = spaces.Box(-1.0, 1.0, (ACT_DIM,), dtype=np.float32)
    if not quick:
        cfg = BCNDConfig(device=str(device))
        start, cpu_start = time.perf_counter(), time.process_time()
        policy = BCND(cfg, space).fit(obs, acts)
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
        return {
            "wall_s": wall,
            "cpu_s": cpu,
            "extrapolated": False,
            "grad_steps": policy.total_grad_steps,
            # Shows whether late iterations run slower than early ones (they should not).
            "iteration_wall_s": [round(st.wall_s, 1) for st in policy.training_stats],
        }
    epochs = 4
    cfg = BCNDConfig(n_iterations=2, epochs=epochs, device=str(device))
    start, cpu_start = time.perf_counter(), time.process_time()
    policy = BCND(cfg, space).fit(obs, acts)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    first, second = policy.training_stats
    # Iteration 2 = reweighting + the same epochs as iteration 1; set-up is the remainder.
    per_epoch = first.wall_s / epochs
    reweight = max(0.0, second.wall_s - first.wall_s)
    setup = max(0.0, wall - first.wall_s - second.wall_s)
    estimate = PAPER_ITERS * PAPER_EPOCHS * per_epoch + (PAPER_ITERS - 1) * reweight + setup
    return {
        "wall_s": estimate,
        # The same extrapolation, scaled by this short fit's CPU-time share of its wall time.
        "cpu_s": estimate * cpu / wall,
        "extrapolated": True,
        "from_epochs": epochs,
        "per_epoch_s": per_epoch,
        "reweight_s": reweight,
        "grad_steps": PAPER_ITERS * PAPER_EPOCHS * first.grad_steps // epochs,
    }


def run(quick: bool = False, device: str = "cpu", n_pairs: int = N_PAIRS) -> dict[str, Any]:
    """Measure everything in one process and print a table; returns the numbers.

    ``n_pairs`` other than 50,000 is for tests: the paper-scale rows then describe that size.
    """
    torch.set_num_threads(1)
    logging.getLogger("imitation").setLevel(logging.WARNING)
    dev = torch.device(device)
    obs, acts = synthetic_hopper(n_pairs)
    fps = flops_per_sample()
    member_samples = n_pairs * PAPER_EPOCHS * PAPER_ITERS

    peak = matmul_peak(dev)
    shape_flops = step_matmul_flops(dev)
    rounds = paired_rounds(
        obs,
        acts,
        dev,
        rounds=3 if quick else 9,
        imitation_batches=50 if quick else 150,
        bcnd_epochs=1 if quick else 8,
    )
    paper = paper_fit_time(obs, acts, dev, quick)
    peak_after = matmul_peak(dev)
    shape_flops_after = step_matmul_flops(dev)
    best_peak = max(peak, peak_after)

    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    cuda_mb = torch.cuda.max_memory_allocated() / 2**20 if dev.type == "cuda" else None
    rate, cpu_rate = rounds["rate"], rounds["cpu_rate"]
    imitation_sps = rate["imitation"]
    result = {
        "quick": quick,
        "device": str(dev),
        "threads": torch.get_num_threads(),
        "n_pairs": n_pairs,
        "rounds": rounds["rounds"],
        "matmul_peak_flops": best_peak,
        "matmul_peak_flops_start_end": (peak, peak_after),
        "flops_per_member_sample": fps,
        "imitation_bc_samples_per_s": imitation_sps,
        "imitation_bc_cpu_samples_per_s": cpu_rate["imitation"],
        "bcnd_member_samples_per_s": rate["script"],
        "bcnd_cpu_member_samples_per_s": cpu_rate["script"],
        "bcnd_per_member_samples_per_s": rate["script"] / K,
        "bcnd_eager_member_samples_per_s": rate["eager"],
        "bcnd_eager_cpu_member_samples_per_s": cpu_rate["eager"],
        "bcnd_fit_many4_member_samples_per_s": rate["fit_many4"],
        "bcnd_fit_many4_cpu_member_samples_per_s": cpu_rate["fit_many4"],
        "ratio_total_vs_imitation": rounds["ratio_vs_imitation"],
        "ratio_total_vs_imitation_cpu_time": rounds["ratio_vs_imitation_cpu"],
        "ratio_per_member_vs_imitation": rounds["ratio_vs_imitation"]["median"] / K,
        "ratio_fit_many4_vs_imitation": rounds["ratio_fit_many4_vs_imitation"],
        "ratio_script_vs_eager": rounds["ratio_script_vs_eager"],
        "imitation_flops": imitation_sps * fps,
        "bcnd_flops": rate["script"] * fps,
        "bcnd_fit_many4_flops": rate["fit_many4"] * fps,
        # Compute ceilings: what 100% of the measured peak would allow, for the targets.
        "ceiling_ratio_per_member_vs_imitation": best_peak / (fps * K) / imitation_sps,
        "paper_fit_floor_s": member_samples * fps / best_peak,
        "step_matmul_flops": shape_flops,
        "step_matmul_flops_start_end": (shape_flops, shape_flops_after),
        "paper_fit_matmul_floor_s": member_samples * fps / max(shape_flops, shape_flops_after),
        "paper_fit": paper,
        "peak_rss_mb": rss_mb,
        "peak_cuda_mb": cuda_mb,
    }
    _print_table(result)
    return result


def _print_table(r: dict[str, Any]) -> None:
    peak = r["matmul_peak_flops"]

    def pct(flops: float) -> str:
        return f"{flops / 1e9:7.1f} GFLOP/s ({100 * flops / peak:4.1f}% of peak)"

    def ratio(key: str) -> str:
        q = r[key]
        return f"{q['median']:7.2f}x (rounds: {q['min']:.2f}-{q['max']:.2f})"

    paper = r["paper_fit"]
    how = (
        f"extrapolated from a {paper['from_epochs']}-epoch, 2-iteration fit"
        if paper["extrapolated"]
        else "measured"
    )

    def rate(wall_key: str, cpu_key: str, unit: str) -> str:
        return f"{r[wall_key]:12,.0f} {unit}  (CPU time: {r[cpu_key]:12,.0f})"

    shape_start, shape_end = r["step_matmul_flops_start_end"]
    rows = [
        ("device / threads", f"{r['device']} / {r['threads']}"),
        ("fp32 matmul peak (1024^3)", f"{peak / 1e9:7.1f} GFLOP/s"),
        ("rates: median of rounds", f"{r['rounds']} rounds, each contender once per round"),
        (
            "imitation bc.BC",
            rate("imitation_bc_samples_per_s", "imitation_bc_cpu_samples_per_s", "samples/s"),
        ),
        (
            "BCND K=5, total",
            rate("bcnd_member_samples_per_s", "bcnd_cpu_member_samples_per_s", "member-samples/s"),
        ),
        ("BCND K=5, per member", f"{r['bcnd_per_member_samples_per_s']:12,.0f} samples/s"),
        (
            "BCND K=5, program=eager",
            rate(
                "bcnd_eager_member_samples_per_s",
                "bcnd_eager_cpu_member_samples_per_s",
                "member-samples/s",
            ),
        ),
        (
            "BCND 4 fits x K=5 batched",
            rate(
                "bcnd_fit_many4_member_samples_per_s",
                "bcnd_fit_many4_cpu_member_samples_per_s",
                "member-samples/s",
            ),
        ),
        ("ratio total / imitation", ratio("ratio_total_vs_imitation")),
        ("  same, over CPU time", ratio("ratio_total_vs_imitation_cpu_time")),
        ("ratio per member / imitation", f"{r['ratio_per_member_vs_imitation']:7.2f}x"),
        ("ratio 4 fits / imitation", ratio("ratio_fit_many4_vs_imitation")),
        ("ratio script / eager", ratio("ratio_script_vs_eager")),
        (
            "  per-member ratio at 100% peak",
            f"{r['ceiling_ratio_per_member_vs_imitation']:7.1f}x (compute ceiling)",
        ),
        ("imitation FLOP/s", pct(r["imitation_flops"])),
        ("BCND FLOP/s", pct(r["bcnd_flops"])),
        ("BCND 4 fits FLOP/s", pct(r["bcnd_fit_many4_flops"])),
        (f"paper-scale fit (N={r['n_pairs']:,})", f"{paper['wall_s']:7.1f} s wall ({how})"),
        ("  same, CPU time", f"{paper['cpu_s']:7.1f} s"),
        *(
            [("  per iteration", ", ".join(f"{w:.1f}" for w in paper["iteration_wall_s"]) + " s")]
            if "iteration_wall_s" in paper
            else []
        ),
        ("  same at 100% peak", f"{r['paper_fit_floor_s']:7.1f} s (compute floor)"),
        (
            "trainer-shape bmm alone",
            f"{shape_start / 1e9:.1f} GFLOP/s at start, {shape_end / 1e9:.1f} at end",
        ),
        ("  paper-scale fit, bmm alone", f"{r['paper_fit_matmul_floor_s']:7.1f} s (faster one)"),
        ("peak RSS", f"{r['peak_rss_mb']:7.0f} MB"),
    ]
    if r["peak_cuda_mb"] is not None:
        rows.append(("peak CUDA allocated", f"{r['peak_cuda_mb']:7.0f} MB"))
    width = max(len(k) for k, _ in rows)
    print(f"BCND throughput ({'quick' if r['quick'] else 'full'} run)")
    for key, value in rows:
        print(f"  {key:<{width}}  {value}")
    # the last line, for scripts: the paper-scale fit's wall time
    print(f"fit: {paper['wall_s']:.1f} s")


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def main() -> None:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short runs, extrapolated fit")
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args()
    run(quick=args.quick, device=args.device)


if __name__ == "__main__":
    main()
