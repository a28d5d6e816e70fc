"""The validate wing, ``sparq-replay validate``: replay cells measured against online runs of the same
policy, budget and seeds. ``plan`` what is compared, ``run`` the cells and runs, ``analysis`` the paired
differences and ranks, ``bias`` the measured replay bias a frontier carries, ``trust`` the action-gap diagnostic,
``report`` the offline report.
"""
