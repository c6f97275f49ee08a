# Embedded SQLite store in the working directory; created once before a sweep's jobs start.
uri: sqlite:///mlflow.db
experiment_name: default
artifact_location: null
retries: 8
retry_seconds: 0.2
writer: auto
