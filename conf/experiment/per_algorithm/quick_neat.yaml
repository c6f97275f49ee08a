# experiment=quick, algorithm=neat: 3000 generations of the smaller population the paper tried
# (30; the paper: 100,000 generations of 150); about 25 ms a generation, 75 s a seed.
generations: 3000
pop_size: 30
