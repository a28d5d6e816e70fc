"""The replay wing: a dense log replayed under any query policy and budget. ``stream`` the log as the
counterfactual stream a cell walks, ``cell`` one cell (retrain SAC on the replayed stream, evaluate it),
``runner`` cells walked in lockstep on a pool, ``frontier`` the grid of cells, its folder and its summary,
``schema`` the results' tables. Every number it gives is a replay estimate, not an online one.
"""
