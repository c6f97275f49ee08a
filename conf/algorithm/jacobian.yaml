name: jacobian
generations: 1
damping: 1.0
