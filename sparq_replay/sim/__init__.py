"""The simulator wing: the tasks and their physics. ``tasks`` is the seam every command builds its env through
(the registry of tasks, ``module:Class`` for a user's); the cube-picking task is the built-in one: ``bullet`` owns
the physics client, ``robot`` the UR5
and its gripper, ``task`` the cube, the pick attempt and the reward, ``env`` the gymnasium env that joins them,
``branches`` the counterfactual branch simulated from a saved state (in a second process or inline),
``oracle`` the scripted teacher, ``evaluate`` held-out success on fixed cubes.
"""
