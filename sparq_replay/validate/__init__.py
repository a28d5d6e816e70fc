"""``sparq-replay validate``: replay cells measured against online runs of the same policy, budget and seeds."""
