"""The product around the pcaimit library: Prefect pipeline, MLflow tracking, Rerun recordings.

| module | what |
|---|---|
| ``environment`` | environment defaults (analytics off, local stores), the one Prefect server |
| ``fingerprint`` | content hashes of task inputs and the code version (cache keys) |
| ``runners`` | the task runners: threads, processes, Dask |
| ``pipeline`` | the Prefect flow ``pipeline``: ingestion, retargeting, generations, export |
| ``tracking`` | MLflow: one experiment per case, one run per pipeline run |
| ``recording`` | Rerun: the review recording of a run and of a single generated motion |
| ``cli`` | the ``pcaimit`` command (``run``, ``generate``, ``compare``) |

Nothing here is imported by :mod:`pcaimit`; importing :mod:`flows` itself imports neither
prefect, mlflow nor rerun (the submodules do), so that :func:`flows.environment.configure`
can set their environment variables first.
"""

__all__: list[str] = []
