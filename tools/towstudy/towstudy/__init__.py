"""towstudy: Monte-Carlo sea-state studies of TowedSystem.fmu on Dask.

`python -m towstudy run STUDY.toml [--workers N | --scheduler tcp://HOST:PORT]`
(see README.md, section "A sea-state study"). Modules: study (the study file and
its checks), worker (one coupled run in a worker process), stats (statistics and
the extreme-value fit), plots (figures and summary), runner (the Dask driver,
results.csv and resume), bench (the benchmark)."""

__version__ = "0.1.0"
