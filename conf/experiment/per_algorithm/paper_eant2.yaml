# experiment=paper, algorithm=eant2: the paper's 15 exploration generations (Fig. 3); every other
# value is the paper's default in conf/algorithm/eant2.yaml.
generations: 15
