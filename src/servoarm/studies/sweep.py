"""Parameter sweeps: one base job, the fields to vary (grids, zipped lists, seeded random
samples), every run on Dask's distributed scheduler, each finished run written at once::

    format: servoarm-sweep/1
    job: lin-job.yaml                       # a job file (relative to this file), or the job inline
    vary:                                   # the runs are the product of the blocks
      - grid: {controller.axes.0.K_v: [10, 20, 40], task.limits.path_speed: [250, 500]}
      - zip: {payload.mass: [0, 50], payload.com: [[0, 0, 0.1], [0, 0, 0.2]]}
      - random: {seed: 1, samples: 5, fields: {controller.axes.1.K_v: {uniform: [10, 40]}}}

A field is a dotted path into the job (`controller.axes.0.K_v`, `task.start.pose`,
`task.start.pose.2`); its values are in the job field's own units (the task's `units` block for
task fields, SI elsewhere). The output folder holds `runs/RUN_ID.parquet` (one row per finished
run: its parameters, its summary values and its error, if any), `summary.csv`, `sweep.json` and
PNG plots of the summary values against the varied fields. See docs/sweep-files.md.

The parts, one module each: the file's schema, field paths and variations (sweep_spec), the
loaded sweep and its runs (sweep_build), the dataset (sweep_store), running on Dask
(sweep_runner), summary.csv, plots and the text table (sweep_plots). The command line is
servoarm.cli.sweep.
"""

from __future__ import annotations

# The entry points, from the modules that define them (documented there).
from .sweep_build import Run, Sweep, parse_sweep, read_sweep  # noqa: F401
from .sweep_plots import summary_text, write_summary  # noqa: F401
from .sweep_runner import Outcome, run_sweep  # noqa: F401
from .sweep_spec import FORMAT, SweepSpec  # noqa: F401
from .sweep_store import RunStore  # noqa: F401
