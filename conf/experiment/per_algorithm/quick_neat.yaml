# experiment=quick, algorithm=neat: 10,000 generations of the smaller population the paper tried
# (30; the paper: 100,000 generations of 150); about 8 ms a generation, 80 s a seed.
generations: 10000
pop_size: 30
