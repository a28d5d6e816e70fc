"""The learner wing: SAC with the gate (``gated_sac``, stable-baselines3's SAC whose executed action may be
the oracle's) and the replay's learners behind one protocol (``base``): ``sb3`` one SB3 SAC per cell, the
reference, and ``batched`` every cell's SAC trained at once in stacked tensors, proven equal to SB3's step by step
(``tests/test_batched.py``).
"""
