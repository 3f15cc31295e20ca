"""`shadebench suite SUITE.toml --out DIR`: many models (and their scenes) at every size, sampling and level of a
suite file (bench.suite.file), their cases run as tasks on Dask distributed.

Embedded by default: a LocalCluster whose scheduler runs in this process, with one worker process per GPU (one
here; --workers N), so a suite needs no set-up. `--scheduler tcp://HOST:PORT` sends the same tasks to an existing
cluster, whose GPU workers were started with `dask worker tcp://HOST:PORT --resources GPU=1 --nthreads 1`, and
which share DIR's disk.

The tasks (bench.suite.tasks): one per model builds its LOD ladder into the cache the workers share; then one per
slice (model, size, sampling), submitted with resources={"GPU": 1} so that a worker times one slice at a time,
runs bench.sweep.run_sweep with the worker's one GL context (made once per worker process) into
DIR/<model>/tasks/<W>x<H>-<sampling>/<machine>/. A worker that dies mid-slice loses the case it was timing:
the scheduler reruns the task, which resumes from the rows written. The client then merges each model's slices
of one machine into DIR/<model>/ as `run` writes it (bench.suite.merge; other machines' rows go to
DIR/<model>@<machine>/), writes each one's answer and report, and the suite's DIR/report.html and
DIR/summary.md (reports.suite). `--resume` submits only the slices that are not complete.

The modules: file (the suite file), cluster (the Dask cluster and its GPU workers), slices (a task's share), tasks (what a
worker runs), progress (following the tasks), merge (slices into the run layout), folder (the suite's claim on
DIR), report (the table per worker, DIR/suite.json and the reports), run (run_suite). The command is bench.cli's.
"""
from .file import Suite, SuiteModel, load_suite
from .run import run_suite

__all__ = ["Suite", "SuiteModel", "load_suite", "run_suite"]
