# experiment=paper, algorithm=neat: the paper's 100,000 generations of 150 (Sec. 4.1).
generations: 100000
pop_size: 150
