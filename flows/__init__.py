"""pcaimit_flows: the product around the pcaimit library (installed from the ``flows/`` folder).

| module | what |
|---|---|
| ``environment`` | environment defaults (analytics off, local stores), the one Prefect server |
| ``config`` | :class:`PipelineConfig`, :class:`RobotSpec` (frozen, validated) |
| ``cache_keys`` | content hashes of task inputs and the code version (cache keys) |
| ``result_codec`` | the serializer of cached results: the project's own types as JSON, no pickle |
| ``signed_results`` | the result store: HMAC-signed records, the key outside the store |
| ``tasks`` | the Prefect tasks, each a call into :mod:`pcaimit.case_study` |
| ``progress`` | the progress observer of a run |
| ``pipeline`` | the Prefect flow ``pipeline`` and :func:`run_pipeline` |
| ``runners`` | the task runners: threads, processes, Dask |
| ``tracking`` | MLflow: one experiment per case, one run per pipeline run |
| ``stale_runs`` | RUNNING MLflow runs of dead processes marked KILLED by the next run |
| ``tracking_context`` | MLflow context tags, the demonstrations as a dataset, timestamps |
| ``served_model`` | the database as an MLflow pyfunc model (served with ``mlflow models serve``) |
| ``recording`` | Rerun: the review recording of a run and of a single generated motion |
| ``deployment`` | the flow of the Prefect deployments (``flows/prefect.yaml``) |
| ``cli`` | the ``pcaimit`` command (``run``, ``generate``, ``compare``) |

Nothing here is imported by :mod:`pcaimit`; importing :mod:`pcaimit_flows` itself imports
neither prefect, mlflow nor rerun (the submodules do), so that
:func:`pcaimit_flows.environment.configure` can set their environment variables first.
Inside this package imports are relative, so the same files work as the ``flows/`` folder
of a checkout and as the installed ``pcaimit_flows``.
"""

__all__: list[str] = []
