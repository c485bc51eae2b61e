"""Stage 6, reports: executing the notebooks into HTML, a study's jobs, summary and paper outputs.

- :mod:`~gaitwatch_lib.reports.runner`: papermill execution, self-contained HTML, the index
- :mod:`~gaitwatch_lib.reports.jobs`: which reports a study gets
- :mod:`~gaitwatch_lib.reports.pipeline`: a study run as jobs (validate, tune, series, report) on workers
- :mod:`~gaitwatch_lib.reports.executors`: local lanes of compute and report workers, or a Dask cluster
- :mod:`~gaitwatch_lib.reports.kernels`: warm notebook kernels, reset between notebooks
- :mod:`~gaitwatch_lib.reports.trial_results`: each trial's validation, stored once with its key
- :mod:`~gaitwatch_lib.reports.summary`: ``summary.csv`` and ``paper/`` (figures and tables)
- :mod:`~gaitwatch_lib.reports.summary_plan`: whether a study's summary outputs are current, the tuning folds
- :mod:`~gaitwatch_lib.reports.provenance`: library version, git commit, inputs with SHA-256
- :mod:`~gaitwatch_lib.reports.reference`: the reviewed reference outputs, compared with a fresh build
- :mod:`~gaitwatch_lib.reports.notebook`, :mod:`~gaitwatch_lib.reports.overview`: helpers the notebooks call
"""
