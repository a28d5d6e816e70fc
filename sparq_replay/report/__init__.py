"""The report wing: everything a user reads. ``tables`` (terminal, Markdown, CSV, JSON) and ``charts``
(altair, offline HTML/PNG/SVG) of every command; ``paper`` the paper's Table 1 beside the published numbers;
``writer`` report writing (HTML, Markdown, JSON) for ``validate`` and ``explain``; ``export`` query results to
files, ``minari_export`` a log as a Minari dataset; ``summary`` one run's summary; ``cohorts`` which runs may be
pooled. It reads logs, results and the DuckDB views; it computes no statistic of its own (``stats`` does).
"""
