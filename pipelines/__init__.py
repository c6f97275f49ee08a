"""Thin entry points: run (one run -> MLflow), report (MLflow -> PDF), bench (speed figures)."""
