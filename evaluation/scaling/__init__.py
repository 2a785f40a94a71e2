"""How the cost grows with the work: the scaling benchmark (issue 23).

Planning time against obstacle count, SH erosion / fit time and success against lidar
rays and SH order, the smallest passable gap against SH order, solve time against
horizon knots, env step time against obstacle count and rays; each curve with a fitted
power-law exponent and its uncertainty.

    grid.py      the axes, levels, planner variants; `cells(grid)` -> sweep cells
    run.py       `run_grid`: every cell as a resumable sweep, then env-step timings
    envstep.py   env step timing per level
    fit.py       power-law fit with the exponent's standard error and 95 % interval
    analysis.py  per-level statistics and fits from a run directory
    report.py    `write_report`: CSV and markdown tables, plots
    plots.py     the log-log figures

The command line is `benchmarks/scaling.py`.
"""
