"""The PyBullet cube-picking task: simulator owner, robot, task and the gymnasium env that joins them."""
