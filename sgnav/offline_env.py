"""Settings that keep third-party libraries from calling home, made before they are first imported.

MLflow 3 starts a usage-telemetry client on import that sends records to its vendor; sgnav runs offline and
sends no traffic it was not asked to send. The client's start-up also raced in joblib workers (a job failed with
``KeyError: '_MLFLOW_TELEMETRY_SESSION_ID'`` before its first episode). A value the user set wins.
"""

from __future__ import annotations

import os

MLFLOW_ENV = {"MLFLOW_DISABLE_TELEMETRY": "true"}


def keep_mlflow_offline() -> None:
    """Set :data:`MLFLOW_ENV` where the environment leaves it unset (call before ``import mlflow``)."""
    for name, value in MLFLOW_ENV.items():
        os.environ.setdefault(name, value)
