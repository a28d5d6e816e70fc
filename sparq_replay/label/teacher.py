"""What the person was like, measured against the scripted oracle on the same states, as a teacher model.

From a relabelled log (``sparq-replay relabel``) and the answers it names: per answer, its offset from the
scripted oracle's answer (the cube's true centre, ``oracle.ScriptedOracle``) in metres and in normalised units,
and whether the answer's simulated attempt (the log's teacher branch) succeeded. Then:

* offset: the mean (a bias), its spread (standard deviation per axis), the share of answers that fail;
* abstentions: their share of the answers that count; seconds per answer (median and mean);
* drift: the mean |offset| and the failing share in the first and the last third of the session (answer order);
* a teacher config for the simulated noisy teacher (the campaign's ``[oracle]``: ``noise_std`` = the spread per
  axis of the answers that are not mistakes, about their mean, in normalised units (the mean offset itself, a
  bias, is reported but the teacher model has no term for it); ``mistake_rate`` = the share farther than
  :data:`MISTAKE_M` from the cube's centre, which the noise model cannot produce; ``abstain_rate``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sparq_replay.config import OracleConfig, from_dict
from sparq_replay.label.answers import Answer, read_answers
from sparq_replay.log.atomic import write_text
from sparq_replay.log.reader import LogError
from sparq_replay.replay.stream import load_replay_log
from sparq_replay.rows import JsonObject
from sparq_replay.sim.task import CUBE_SIZE, X_MAX, X_MIN, to_world

MISTAKE_M = CUBE_SIZE
"""An answer this far (m) or farther from the cube's centre is a mistake (a click off the 5 cm cube's reach),
not noise around it."""


@dataclass(frozen=True)
class DriftPart:
    """One third of the session (answer order): its answers, mean |offset| (m) and failing share."""

    part: int
    answers: int
    offset_mean_abs_m: float
    fail_share: float


@dataclass(frozen=True)
class TeacherMeasures:
    """The measures of the module docstring, and the teacher model they give (``oracle``). NaN where there were
    too few answers for a measure."""

    answers: int
    given: int
    abstained: int
    abstain_share: float
    offset_mean_m: tuple[float, float]
    offset_sd_m: tuple[float, float]
    offset_median_m: float
    fail_share: float
    mistake_share: float
    seconds_median: float
    seconds_mean: float
    drift: tuple[DriftPart, ...]
    oracle: OracleConfig

    def to_dict(self) -> JsonObject:
        """As ``sparq-replay teacher`` prints it (JSON)."""
        out = dataclasses.asdict(self)
        out["offset_mean_m"], out["offset_sd_m"] = list(self.offset_mean_m), list(self.offset_sd_m)
        return out


def measure_teacher(relabelled: Path) -> TeacherMeasures:
    """The measures of the module docstring over a relabelled log's answers."""
    log = load_replay_log(relabelled)
    source = log.run.manifest.source
    if source.get("teacher") != "human":
        raise LogError(f"{relabelled} is not a relabelled log (sparq-replay relabel writes one)")
    answers = read_answers(Path(source["answers"]))
    if not answers:
        raise LogError(f"{source['answers']} holds no answers")
    return teacher_measures(answers, log.cube_pose, log.oracle.success)


#: A spread of answers below this (normalised units, 0.2 µm) is the float32 rounding of a stored action, not a
#: teacher's noise: the model gets none.
NOISE_FLOOR = 1e-6


def _noise(offsets: np.ndarray) -> float:
    sd = float(np.sqrt(offsets.var(axis=0, ddof=1).mean())) if len(offsets) > 1 else 0.0
    return sd if sd >= NOISE_FLOOR else 0.0


def _metres(a: Answer) -> tuple[float, float]:
    """An answer on the table in metres: as the page recorded it, or (an answer table written without them, such as
    a script's) from its normalised action."""
    if a.x_m is None or a.y_m is None or math.isnan(a.x_m) or math.isnan(a.y_m):
        return to_world(np.array([a.ax, a.ay]))
    return a.x_m, a.y_m


def teacher_measures(answers: dict[int, Answer], cube_pose: np.ndarray, success_at: np.ndarray) -> TeacherMeasures:
    """The measures over ``answers`` (by step), the log's pre-attempt cube poses and the teacher branch's success
    at every step under those answers (``relabel`` has them before it writes the log)."""
    live = sorted(answers.values(), key=lambda a: a.seq)  # the session's order
    given = [a for a in live if not a.abstained]
    cube = cube_pose[[a.step for a in given], :2]
    off = np.array([_metres(a) for a in given]) - cube if given else np.zeros((0, 2))
    dist = np.hypot(off[:, 0], off[:, 1])
    success = np.asarray(success_at, dtype=bool)[[a.step for a in given]]
    mistakes = dist >= MISTAKE_M
    scale = (X_MAX - X_MIN) / 2  # metres per normalised unit (both axes span 0.4 m)
    noise = off[~mistakes] / scale
    thirds = np.array_split(np.arange(len(given)), 3) if len(given) >= 3 else [np.arange(len(given))]
    seconds = np.array([a.seconds for a in live if not math.isnan(a.seconds)])
    mistake_share = float(np.mean(mistakes)) if len(mistakes) else math.nan
    abstain_share = (len(live) - len(given)) / len(live)
    oracle = from_dict(OracleConfig, {  # the config the simulated teacher loads
        "noise_std": _noise(noise),
        "mistake_rate": mistake_share if not math.isnan(mistake_share) else 0.0,
        "abstain_rate": abstain_share}, "teacher")
    return TeacherMeasures(
        answers=len(live), given=len(given), abstained=len(live) - len(given), abstain_share=abstain_share,
        offset_mean_m=tuple(off.mean(axis=0).tolist()) if len(off) else (math.nan, math.nan),
        offset_sd_m=tuple(off.std(axis=0, ddof=1).tolist()) if len(off) > 1 else (math.nan, math.nan),
        offset_median_m=float(np.median(dist)) if len(dist) else math.nan,
        fail_share=float(np.mean(~success)) if len(success) else math.nan, mistake_share=mistake_share,
        seconds_median=float(np.median(seconds)) if len(seconds) else math.nan,
        seconds_mean=float(np.mean(seconds)) if len(seconds) else math.nan,
        drift=tuple(DriftPart(k, len(ix), float(dist[ix].mean()) if len(ix) else math.nan,
                              float(np.mean(~success[ix])) if len(ix) else math.nan) for k, ix in enumerate(thirds)),
        oracle=oracle)


def write_teacher_config(measures: TeacherMeasures, path: Path, relabelled: Path) -> None:
    """The ``[oracle]`` section of a campaign (TOML), with where it came from as comments."""
    o = measures.oracle
    text = (f"# A teacher model measured from a person's answers: sparq-replay teacher {relabelled}\n"
            f"# {measures.given} answers, {measures.abstained} abstentions; median offset "
            f"{1000 * measures.offset_median_m:.1f} mm; {100 * measures.fail_share:.1f} % of answers fail\n"
            "[oracle]\n"
            f"noise_std = {o.noise_std:.6g}\nmistake_rate = {o.mistake_rate:.6g}\n"
            f"abstain_rate = {o.abstain_rate:.6g}\n")
    write_text(Path(path), text)
