"""``python -m pipelines.report tracking.experiment_name=quick`` -> reports/quick.{pdf,csv,json}."""

from pipelines.report.app import main

if __name__ == "__main__":
    main()
