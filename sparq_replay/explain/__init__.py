"""`sparq-replay explain`: measurements of why Random does so well on this task, and where it stops."""
