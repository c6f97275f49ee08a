# Where an algorithm's jobs run (eant2.executors.ExecutionParams); never what they compute: every
# executor gives the same results, so these settings are no part of a run's identity or its
# checkpoint. serial (the default): one after the other, in the run's own process.
executor: serial
