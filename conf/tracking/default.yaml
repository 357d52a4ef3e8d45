# MLflow store: sqlite:///<home>/mlruns/mlflow.db with artifacts under <home>/mlruns/artifacts.
# MLFLOW_TRACKING_URI overrides `uri`; set `uri` to share a server across workers.
uri: null
root: mlruns
pipeline_experiment: bigrasp-pipeline
ablation_experiment: bigrasp-ablation
study_experiment: bigrasp-studies
