"""Swappable executors: where jobs run.  The driver always writes the records.

- ``LocalExecutor``: in this process (``jobs=1``) or a spawn-based process pool.
- ``RayExecutor``: Ray tasks on ``ray.init(address=...)`` (an existing cluster) or a local
  one; each dataset is put in the object store once and shared by every task that needs it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

from bench.core.errors import InputError
from bench.harness.cells import dataset_id
from bench.harness.jobs import Job, run_job
from bench.harness.records import ResultRecord


class LocalExecutor:
    """Run jobs here, or in ``jobs`` worker processes."""

    def __init__(self, jobs: int = 1) -> None:
        if jobs < 1:
            raise InputError(f"--jobs must be at least 1, got {jobs}")
        self.jobs = jobs

    def run(self, jobs: list[Job]) -> Iterator[list[ResultRecord]]:
        """Yield each job's records as soon as it finishes."""
        if self.jobs == 1:
            for job in jobs:
                yield run_job(job)
            return
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        # spawn: torch and MuJoCo do not survive fork reliably
        with ProcessPoolExecutor(self.jobs, mp_context=mp.get_context("spawn")) as pool:
            futures = [pool.submit(run_job, job) for job in jobs]
            try:
                for fut in as_completed(futures):
                    yield fut.result()
            except BaseException:
                for fut in futures:
                    fut.cancel()
                raise


class RayExecutor:
    """Run jobs as Ray tasks (``num_cpus=1`` each)."""

    def __init__(self, jobs: int = 2, address: str | None = None,
                 init: Callable[..., object] | None = None) -> None:
        import ray

        self.ray = ray
        if not ray.is_initialized():
            if address:
                ray.init(address=address, log_to_driver=False)
            else:
                ray.init(num_cpus=jobs, include_dashboard=False, log_to_driver=False)

    def run(self, jobs: list[Job]) -> Iterator[list[ResultRecord]]:
        from bench.data.datasets import load

        ray = self.ray
        refs: dict[str, object] = {}
        for job in jobs:
            for cell in job.cells:
                ds_id = dataset_id(cell)
                if ds_id not in refs:
                    refs[ds_id] = ray.put(load(ds_id))
        remote = ray.remote(num_cpus=1)(_ray_run_job)
        pending = [remote.remote(job, {dataset_id(c): refs[dataset_id(c)] for c in job.cells})
                   for job in jobs]
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                yield ray.get(done[0])
        except BaseException:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise

    def shutdown(self) -> None:
        self.ray.shutdown()


def _ray_run_job(job: Job, datasets: dict) -> list[ResultRecord]:
    # Ray resolves top-level ObjectRefs only; the dict's values arrive as refs
    import ray

    resolved = {k: (ray.get(v) if isinstance(v, ray.ObjectRef) else v)
                for k, v in datasets.items()}
    return run_job(job, resolved)
