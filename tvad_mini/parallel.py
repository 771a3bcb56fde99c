"""Many independent jobs (one model trained and measured each) here or in worker processes."""
from __future__ import annotations

import multiprocessing
from concurrent.futures import ProcessPoolExecutor

from tqdm.auto import tqdm


def run_jobs(job, todo: list, jobs: int, desc: str, progress: bool) -> list:
    """[job(*args) for args in todo], here (with `progress` passed on) or in `jobs` worker
    processes (spawned: one torch thread each), with a progress bar over the jobs."""
    bar = {"desc": desc, "total": len(todo), "disable": not progress}
    if jobs == 1:
        return [job(*args, progress=progress) for args in tqdm(todo, **bar)]
    with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        return list(tqdm(pool.map(job, *zip(*todo)), **bar))
