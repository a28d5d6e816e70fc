"""The replay's learners: one protocol, the SB3 reference and the batched SAC that equals it."""
