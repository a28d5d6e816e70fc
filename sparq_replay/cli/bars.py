"""Progress columns shared by the commands' rich bars: steps per second of a run, items per minute of a grid."""

from __future__ import annotations

from rich.progress import ProgressColumn, Task
from rich.text import Text


class RateColumn(ProgressColumn):
    """Steps per second, from rich's own speed estimate."""

    def render(self, task: Task) -> Text:
        return Text(f"{task.speed or 0.0:6.1f} steps/s")


class PerMinuteColumn(ProgressColumn):
    """Items (cells, runs) finished per minute in this session: those already done when it began (a resumed
    grid) are not counted, so the rate is what this machine or cluster delivers."""

    def render(self, task: Task) -> Text:
        elapsed = task.elapsed or 0.0
        done = task.completed - task.fields.get("start", 0)
        return Text(f"{60 * done / elapsed:6.1f}/min" if elapsed > 0 and done > 0 else "     -/min")
