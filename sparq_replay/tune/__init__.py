"""The tune wing: a query policy's settings searched on one log at one budget. Optuna proposes candidates
(``space``, ``study``), with ``--screen replay`` the replay screens them (``screen``: an estimate of a replay), online
runs decide with successive halving (``confirm``), and ``measure`` says whether the screen was worth its cost;
``page`` draws the report."""
