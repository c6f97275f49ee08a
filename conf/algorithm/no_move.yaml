name: no_move
generations: 1
