"""The online wing: SAC training with the oracle consulted at every step, and online runs as the ground truth.

``collect`` is the collector loop (one run, crash-safe and resumable), ``step_log`` what one step writes (both
branches), ``checkpoint`` its resumable state, ``campaign`` a campaign's runs, ``runs`` online runs as ground
truth (the same config as a replay cell, for ``validate`` and the explainer), ``frontier`` the online frontier
(online cells under a group-sequential, fixed or anytime design), ``planner`` its forecast of runs and
core-hours. The gated SAC itself is a learner (``learners.gated_sac``): the replay trains it too, and the online
frontier reads the replay's tables, so this wing sits above ``replay``.
"""
