"""A model of one pick attempt: physics draws cached on disk, the model fitted on them, its accuracy measured
against physics attempts it never saw. The chain replay (``replay/chain.py``) lives its own episodes on it."""
