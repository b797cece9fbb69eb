"""The code of the served database model: MLflow "models from code", so that loading the
model runs this file instead of unpickling an object (the arm and the database are
artifacts in the project's own formats, read by :class:`DatabaseModel.load_context`).

MLflow copies this file into the logged model and executes it when the model is loaded;
it imports the installed ``pcaimit_flows`` (absolute import: it runs as a script).
"""

from mlflow.models import set_model
from pcaimit_flows.served_model import DatabaseModel

set_model(DatabaseModel())
