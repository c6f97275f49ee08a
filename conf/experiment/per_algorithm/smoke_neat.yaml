# experiment=smoke, algorithm=neat: a few generations of the smaller population the paper tried.
generations: 5
pop_size: 30
