"""Rates over many seeds, drawn in parallel: `over_seeds(fn, seeds)` is [fn(seed) for seed in seeds], each seed in
one of up to os.cpu_count() worker processes (spawned: they share no GL context, thread or file with the test), in
the seeds' order. `fn` is a module-level function of the test module (workers import it by name); each seed's
result is what it is alone, so the rate is the same as a loop's."""
from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor


def over_seeds(fn, seeds) -> list:
    """fn(seed) for each seed, in order; in this process where one core is all there is."""
    seeds = list(seeds)
    workers = min(os.cpu_count() or 1, len(seeds))
    if workers <= 1:
        return [fn(seed) for seed in seeds]
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        return list(pool.map(fn, seeds, chunksize=max(1, len(seeds) // (4 * workers))))
