# A local pool of n_workers processes (eant2.executors.processes); the results equal serial's.
executor: processes
n_workers: 2
# a job whose worker process dies is retried this many times, then the run fails
max_job_retries: 2
# a job still running after this many seconds (worker start-up included) is taken for hung, its
# workers killed and the job retried as above; null = no limit
job_timeout_seconds: null
