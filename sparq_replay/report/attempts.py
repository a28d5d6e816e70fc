"""The attempt model's accuracy table (``sparq-replay model``)."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

from sparq_replay.attempts.measure import ModelAccuracy, PhysicsMeasured
from sparq_replay.report.tables import Block, Tables

COLUMNS = ("physics", "campaigns", "success (sampled / majority)", "within 1 cm of the boundary", "Brier",
           "calibration error", "closing point error (mm, mean / p95)", "cube moved agrees", "moved pose error (mm)")


def _row(first: str, second: str, a: ModelAccuracy) -> list[str]:
    return [first, second, f"{a.sampled_accuracy:.3f} / {a.majority_accuracy:.3f}",
            f"{a.boundary_sampled_accuracy:.3f} / {a.boundary_majority_accuracy:.3f} "
            f"({a.boundary_attempts} at {100 * a.boundary_m:.1f} ± 1 cm)",
            f"{a.brier:.3f}", f"{a.calibration_error:.3f}",
            f"{a.tcp_error_mm_mean:.2f} / {a.tcp_error_mm_p95:.2f}", f"{a.moved_agreement:.3f}",
            f"{a.moved_position_error_mm_median:.1f}"]


def model_tables(measured: Sequence[PhysicsMeasured],
                 on_logs: Sequence[tuple[str, str, ModelAccuracy]] = ()) -> Tables:
    """One row per distinct physics: the model's accuracy on held-out physics draws; then, per log and branch
    (``on_logs``: run id, branch, accuracy), on the log's own attempts."""
    cells, records = [], []
    for m in measured:
        a = m.accuracy
        cells.append(_row(f"{m.key} (phase_steps {m.phase_steps})", ", ".join(m.campaigns), a))
        records.append({"physics": m.key, "campaigns": list(m.campaigns), "phase_steps": m.phase_steps,
                        **dataclasses.asdict(a)})
    blocks = [Block("the attempt model against physics", COLUMNS, cells, records)]
    if on_logs:
        blocks.append(Block("on the logs' own attempts", ("log", "branch", *COLUMNS[2:]),
                            [_row(run, branch, a) for run, branch, a in on_logs],
                            [{"log": run, "branch": branch, **dataclasses.asdict(a)} for run, branch, a in on_logs]))
    fitted = {m.accuracy.fitted for m in measured}
    held = {m.accuracy.held_out for m in measured}
    note = (f"The attempt model fitted on {', '.join(map(str, sorted(fitted)))} physics draws and measured on "
            f"{', '.join(map(str, sorted(held)))} others it never saw (draws of another seed). Success: the share "
            "of attempts whose sampled outcome is physics' (sampled: one neighbour drawn, as the chain replay does; "
            "majority: probability > 0.5); the boundary is the closing offset where physics' success share crosses "
            "one half. A failed grasp near the cube knocks it 6-8 cm in a nearly chaotic way: the moved pose is a "
            "sample, its error is not a miss. Campaigns that share a physics share one model (the reward terms "
            "and observations are computed exactly from the outcome).")
    if on_logs:
        note += (" On a log's own attempts: each logged attempt's state, action and physics outcome (the closing "
                 "point and resting pose where the next step continues the episode).")
    return Tables(blocks, note)


def chain_model_note(m: PhysicsMeasured) -> str:
    """What a chain replay's numbers rest on: which attempt model, and its accuracy against held-out physics."""
    a = m.accuracy
    return (f"Chain replay: every attempt of these cells has its outcome from the attempt model of physics {m.key} "
            f"(fitted on {a.fitted:,} physics draws). On {a.held_out:,} held-out physics draws it gets success right "
            f"in {100 * a.sampled_accuracy:.1f} % (sampled, as the chain draws it), "
            f"{100 * a.boundary_sampled_accuracy:.1f} % within 1 cm of the grasp boundary; Brier {a.brier:.3f}. "
            "Its success rates are estimates of a replay under that model, not online runs "
            "(`sparq-replay model` prints the whole table).")

