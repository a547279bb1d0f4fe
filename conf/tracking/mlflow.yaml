name: mlflow
uri: sqlite:///runs/mlflow.db  # any MLflow tracking URI, e.g. http://127.0.0.1:5000
experiment: ${name}  # MLflow experiment = the config's name (default, baseline, ...)
artifact_location: ""  # empty: runs/mlartifacts beside a sqlite store; the server's default otherwise
log_episode_metrics: true
