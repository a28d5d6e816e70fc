"""The explain wing, ``sparq-replay explain``: measurements of why Random does so well on this task,
and where it stops. ``measures`` and ``findings`` the replay's measures and their sentences, ``verdicts`` the
rule from interval to verdict, ``headline`` the online verdicts that open the report, ``interventions`` and
``online_counterparts`` the online runs, ``scenarios`` and ``sweep`` the task variants, ``stability``
forgetting, ``ceiling`` the best placement search, ``run`` the whole report.
"""
