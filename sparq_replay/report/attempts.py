"""The attempt model's accuracy table (``sparq-replay model``)."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

from sparq_replay.attempts.measure import PhysicsMeasured
from sparq_replay.report.tables import Block, Tables

COLUMNS = ("physics", "campaigns", "success (sampled / majority)", "within 1 cm of the boundary", "Brier",
           "calibration error", "closing point error (mm, mean / p95)", "cube moved agrees", "moved pose error (mm)")


def model_tables(measured: Sequence[PhysicsMeasured]) -> Tables:
    """One row per distinct physics: the model's accuracy on held-out physics draws."""
    cells, records = [], []
    for m in measured:
        a = m.accuracy
        cells.append([f"{m.key} (phase_steps {m.phase_steps})", ", ".join(m.campaigns),
                      f"{a.sampled_accuracy:.3f} / {a.majority_accuracy:.3f}",
                      f"{a.boundary_sampled_accuracy:.3f} / {a.boundary_majority_accuracy:.3f} "
                      f"({a.boundary_attempts} at {100 * a.boundary_m:.1f} ± 1 cm)",
                      f"{a.brier:.3f}", f"{a.calibration_error:.3f}",
                      f"{a.tcp_error_mm_mean:.2f} / {a.tcp_error_mm_p95:.2f}", f"{a.moved_agreement:.3f}",
                      f"{a.moved_position_error_mm_median:.1f}"])
        records.append({"physics": m.key, "campaigns": list(m.campaigns), "phase_steps": m.phase_steps,
                        **dataclasses.asdict(a)})
    fitted = {m.accuracy.fitted for m in measured}
    held = {m.accuracy.held_out for m in measured}
    note = (f"The attempt model fitted on {', '.join(map(str, sorted(fitted)))} physics draws and measured on "
            f"{', '.join(map(str, sorted(held)))} others it never saw (draws of another seed). Success: the share "
            "of attempts whose sampled outcome is physics' (sampled: one neighbour drawn, as the chain replay does; "
            "majority: probability > 0.5); the boundary is the closing offset where physics' success share crosses "
            "one half. A failed grasp near the cube knocks it 6-8 cm in a nearly chaotic way: the moved pose is a "
            "sample, its error is not a miss. Campaigns that share a physics share one model (the reward terms "
            "and observations are computed exactly from the outcome).")
    return Tables([Block("the attempt model against physics", COLUMNS, cells, records)], note)
