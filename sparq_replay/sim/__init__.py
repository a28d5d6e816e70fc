"""The simulator wing: the PyBullet cube-picking task. ``bullet`` owns the physics client, ``robot`` the UR5
and its gripper, ``task`` the cube, the pick attempt and the reward, ``env`` the gymnasium env that joins them,
``branches`` the counterfactual branch simulated from a saved state (in a second process or inline),
``oracle`` the scripted teacher, ``evaluate`` held-out success on fixed cubes.
"""
