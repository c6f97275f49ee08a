# A Ray cluster (eant2.executors.ray; pip install -e '.[ray]'); the results equal serial's.
# ray_address: "auto" for a cluster started with `ray start`, host:port for another; null = a
# local Ray with n_workers CPUs
executor: ray
ray_address: null
n_workers: 2
# a job whose worker (or node) dies is retried this many times by Ray, then the run fails
max_job_retries: 2
