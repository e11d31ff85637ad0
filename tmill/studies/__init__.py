"""Parameter studies: a study file expands into runs of one base scene, executed on Dask
distributed (a local cluster of spawned worker processes, or any existing cluster), analysed,
classified into drum regimes and plotted. See docs/studies.md.

>>> from tmill.studies import run_study
>>> results = run_study("scenes/studies/speed.toml", out="sweeps/speed", workers=2)
>>> results.rows[0]["regime"], results.csv

Importing this package imports neither Taichi nor Dask (both load when a study runs).
"""

from tmill.studies.dask_runner import StudyInterrupted, run_study
from tmill.studies.results import StudyResults
from tmill.studies.study import RunSpec, Study, load_study

__all__ = ["RunSpec", "Study", "StudyInterrupted", "StudyResults", "load_study", "run_study"]
