# The simulated eye-in-hand visual-servoing benchmark (DESIGN.md). path null = the frozen data set
# shipped in eant2/tasks/data/ (checksum verified by load_task); a path names another data file.
_target_: eant2.tasks.visual_servoing.load_task
path: null
