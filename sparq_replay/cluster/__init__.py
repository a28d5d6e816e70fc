"""Where work runs: ``pool`` is the one small interface (:class:`~sparq_replay.cluster.pool.TaskPool`) and its
local implementation (spawned processes, one torch thread each); ``ray_pool`` the same tasks on a Ray cluster.
The replay's cells, the online runs and the explainer's measures all go through it; it knows nothing of them.
"""
