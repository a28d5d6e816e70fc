"""The log wing: a run as files. ``schema`` the Parquet schemas (steps, episodes, evals) and their version,
``writer`` the atomic chunk writer and compaction, ``manifest`` the run's manifest (config, versions, status,
checksums), ``reader`` the validated reader (``open_run``), ``integrity`` checksums of every file, ``check`` the
``sparq-replay check`` walk, ``lock`` one writer per folder, ``record`` a results folder's settings claimed once.
Every other wing reads and writes runs through it; it knows nothing of SAC or policies.
"""
