"""The motion database as an MLflow pyfunc model: targets in, reaching motions out.

``predict`` takes a DataFrame of targets, columns ``x, y, z`` in [m] (the arm's base frame)
and optionally ``q_E`` in [rad] (NaN or missing: chosen from the cluster), and returns one
row per target: the region, the flags ``feasible`` and ``outside_workspace`` (the nearest
region was used), the number of unreachable frames, the torque cost (Eq. 3.4, [N^2 m^2 s];
NaN when infeasible), and the trajectories ``t`` ``(n_steps,)`` [s], ``p`` ``(n_steps, 4)``
(``[x, y, z, q_E]``) and ``q`` ``(n_steps, 7)`` [rad] as lists. Unreachable frames of ``q``
are NaN in Python and ``null`` over HTTP (JSON has no NaN).

The run of a pipeline logs it (:func:`log_database_model`) with a signature and registers
it under the case's name (``pcaimit-<case>``); serve it with::

    mlflow models serve -m models:/pcaimit-table/latest --env-manager local -p 5001
    curl -X POST http://127.0.0.1:5001/invocations -H 'Content-Type: application/json' \\
         -d '{"dataframe_split": {"columns": ["x", "y", "z"], "data": [[0.35, -0.15, -0.25]]}}'
"""

from __future__ import annotations

import contextlib
import io
import logging
import tempfile
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from mlflow.pyfunc import PythonModel, PythonModelContext

from pcaimit.database import MotionDatabase
from pcaimit.errors import InvalidValueError
from pcaimit.robot import Arm

from .result_codec import decode, encode

__all__ = ["COLUMNS", "DatabaseModel", "log_database_model", "predict_motions"]

#: Columns of the output DataFrame, in order.
COLUMNS = (
    "region",
    "feasible",
    "outside_workspace",
    "n_unreachable",
    "torque_cost",
    "t",
    "p",
    "q",
)


def _nan_to_none(rows: np.ndarray) -> list[Any]:
    return [[None if v != v else float(v) for v in row] for row in rows.tolist()]


def predict_motions(db: MotionDatabase, targets: pd.DataFrame) -> pd.DataFrame:
    """One generated motion per row of ``targets`` (see the module docstring).

    Raises:
        InvalidValueError: a column ``x``, ``y`` or ``z`` is missing.
    """
    missing = [c for c in ("x", "y", "z") if c not in targets.columns]
    if missing:
        raise InvalidValueError(
            f"targets: missing columns {missing}; expected x, y, z [m] and optionally q_E [rad]"
        )
    rows = []
    for _, target in targets.iterrows():
        q_E = target.get("q_E")
        q_E = None if q_E is None or q_E != q_E else float(q_E)
        m = db.generate(
            np.array([target["x"], target["y"], target["z"]], dtype=np.float64),
            q_E=q_E,
            nearest=True,
        )
        rows.append(
            {
                "region": int(m.region),
                "feasible": bool(m.feasible),
                "outside_workspace": bool(m.outside_workspace),
                "n_unreachable": len(m.unreachable_frames),
                "torque_cost": float(m.torque_cost),
                "t": [float(v) for v in m.t],
                "p": _nan_to_none(m.p),
                "q": _nan_to_none(m.q),
            }
        )
    return pd.DataFrame(rows, columns=list(COLUMNS))


class DatabaseModel(PythonModel):
    """The pyfunc model: the database file is the artifact ``database`` (with its manifest
    ``manifest`` beside it), the arm the artifact ``arm`` (a
    :mod:`pcaimit_flows.result_codec` document: its Pinocchio model, frames and rest
    posture). Logged as code (:mod:`pcaimit_flows.served_model_code`), so that nothing is
    unpickled when the model is loaded.

    Args:
        arm: the arm the database was made for; ``None``: the artifact ``arm``.
    """

    def __init__(self, arm: Arm | None = None) -> None:
        self.arm = arm
        self.db: MotionDatabase | None = None

    def load_context(self, context: PythonModelContext) -> None:
        """Load the arm and the database from the model's artifacts."""
        arm = self.arm
        if arm is None and "arm" in context.artifacts:
            arm = decode(Path(context.artifacts["arm"]).read_bytes())
            if not isinstance(arm, Arm):
                raise InvalidValueError(f"{context.artifacts['arm']}: not an arm document")
        self.db = MotionDatabase.load(Path(context.artifacts["database"]), arm)

    def predict(
        self,
        context: PythonModelContext,
        model_input: pd.DataFrame,
        params: dict[str, Any] | None = None,
    ) -> pd.DataFrame:
        """Motions to the targets of ``model_input`` (see the module docstring)."""
        assert self.db is not None, "load_context was not called"
        return predict_motions(self.db, pd.DataFrame(model_input))


#: The served model's pip requirements (MLflow adds its own pinned version).
REQUIREMENTS = ("pcaimit[pipeline]",)

#: Top-level module of each distribution the model requires (its own name).
REQUIREMENT_MODULES = {"pcaimit": ["pcaimit"], "mlflow": ["mlflow"]}


@contextlib.contextmanager
def _requirement_modules(modules: dict[str, list[str]]) -> Iterator[None]:
    """While a model is logged, MLflow's map of modules to distributions is ``modules``.

    Logging a model checks its pip requirements against the installed versions, and to
    find a requirement's module MLflow first maps every installed distribution to its
    modules (``importlib_metadata.packages_distributions()``, a read of every RECORD
    file: 1.8 s on a quiet machine, 6 s of the interpreter lock under load, measured
    with py-spy in ``pcaimit run``). The model's requirements are pcaimit and MLflow,
    whose modules have their names, so that map is all the check needs. The check then
    gives the same result. An existing map is left alone, and the map is unset again
    afterwards, so that anything else in the process builds the full one as before. If
    MLflow no longer has that map, nothing is changed.
    """
    from mlflow.utils import requirements_utils as ru

    names = ("_MODULES_TO_PACKAGES", "_PACKAGES_TO_MODULES")
    if not all(hasattr(ru, n) for n in names) or ru._MODULES_TO_PACKAGES is not None:
        yield
        return
    setattr(ru, names[0], {k: list(v) for k, v in modules.items()})
    try:
        yield
    finally:
        for name in names:
            setattr(ru, name, None)


def example_targets(db: MotionDatabase) -> pd.DataFrame:
    """The model's input example: one target at the centre of ``db``'s regions (columns
    ``x``, ``y``, ``z`` [m])."""
    x, y, z = db.workspace.region_bounds.mean(axis=(0, 1))
    return pd.DataFrame({"x": [x], "y": [y], "z": [z]})


def warm_up(db: MotionDatabase) -> None:
    """Generate the input example's motion once (:func:`predict_motions`), so that the
    compiled online kernels are loaded before :func:`log_database_model` needs them (1.5 s
    in a new process on the 2-core reference machine)."""
    predict_motions(db, example_targets(db))


def log_database_model(
    run_id: str,
    tracking_uri: str,
    database: Path,
    db: MotionDatabase,
    *,
    case: str,
) -> Any:
    """Log the database of a run as a pyfunc model ``database-model`` with its signature and
    register it as ``pcaimit-<case>`` (a new version per run).

    Args:
        run_id: the MLflow run.
        tracking_uri: its store.
        database: the published ``database.npz`` (its ``.json`` manifest beside it).
        db: the database itself (for the signature's example).
        case: the case's name.

    Returns:
        the :class:`mlflow.models.model.ModelInfo` (``model_uri``, ``registered_model_version``).
    """
    import mlflow
    from mlflow.models import ModelSignature, infer_signature
    from mlflow.types import ColSpec, Schema

    inputs = Schema(
        [
            ColSpec("double", "x"),
            ColSpec("double", "y"),
            ColSpec("double", "z"),
            ColSpec("double", "q_E", required=False),
        ]
    )
    example = example_targets(db)
    previous = mlflow.get_tracking_uri()
    mlflow.set_tracking_uri(tracking_uri)
    pyfunc_log = logging.getLogger("mlflow.pyfunc")
    level = pyfunc_log.level
    try:
        with (
            mlflow.start_run(run_id=run_id),
            warnings.catch_warnings(),
            _requirement_modules(REQUIREMENT_MODULES),
        ):
            # the integer columns (region, counts) never miss values
            warnings.filterwarnings("ignore", message="Hint: Inferred schema contains integer")
            outputs = infer_signature(example, predict_motions(db, example)).outputs
            signature = ModelSignature(inputs=inputs, outputs=outputs)
            pyfunc_log.setLevel(logging.ERROR)
            # the registry prints "Successfully registered ..." on stderr, into the progress
            # display; the caller reports the version
            with (
                contextlib.redirect_stderr(io.StringIO()),
                tempfile.TemporaryDirectory(prefix="pcaimit-model-") as tmp,
            ):
                arm_file = Path(tmp) / "arm.json"
                arm_file.write_bytes(encode(db.arm))
                return mlflow.pyfunc.log_model(
                    name="database-model",
                    # models from code: loading runs that file, nothing is unpickled
                    python_model=str(Path(__file__).with_name("served_model_code.py")),
                    artifacts={
                        "database": str(database),
                        "manifest": str(database.with_suffix(".json")),
                        "arm": str(arm_file),
                    },
                    signature=signature,
                    input_example=example,
                    registered_model_name=f"pcaimit-{case}",
                    pip_requirements=list(REQUIREMENTS),
                )
    finally:
        pyfunc_log.setLevel(level)
        mlflow.set_tracking_uri(previous)
