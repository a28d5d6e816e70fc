"""The statistics wing: every interval, verdict and group-by the tool reports.

``intervals`` holds the one interval format, the bootstrap and the verdict rule against a margin; ``sequential``
the anytime-valid confidence sequences; ``group_sequential`` planned looks, alpha spending and repeated intervals
(the online frontier's default design); ``aggregate`` rliable's aggregate measures (IQM,
probability of improvement, performance profiles); ``metrics`` the columns of the paper's Table 1. Nothing here
knows about logs, runs or files: numbers in, numbers out. Every other wing may use it; it uses only ``config``.
"""
