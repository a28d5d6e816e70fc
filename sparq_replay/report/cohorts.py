"""Which online runs may be pooled over seeds: a cohort is the complete runs of one campaign whose settings agree
in everything but policy and seed (:func:`~sparq_replay.config.settings_digest`). ``table`` and ``plots`` average
over one cohort and refuse, in one line, to pool runs of different settings as if they were seeds.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from sparq_replay.config import CampaignConfig, from_dict, settings_diff, settings_digest, to_dict
from sparq_replay.errors import SparqError
from sparq_replay.log.reader import LogError, list_runs


class CohortError(SparqError):
    """The runs asked for are not one cohort (or there are none); the message says how to choose."""


@dataclass(frozen=True)
class Cohort:
    """Complete runs that differ only in policy and seed."""

    campaign: str
    steps: int
    digest: str
    run_ids: tuple[str, ...]
    config: dict[str, object]

    @property
    def label(self) -> str:
        return f"{self.campaign} ({self.steps} steps, settings {self.digest}, {len(self.run_ids)} runs)"


def cohorts(runs_root: Path) -> list[Cohort]:
    """The cohorts of the complete runs under ``runs_root``, largest first."""
    groups: dict[tuple[str, int, str], list[str]] = {}
    configs: dict[tuple[str, int, str], dict[str, object]] = {}
    for run in list_runs(runs_root):
        m = run.manifest
        if m.status != "complete":
            continue
        try:
            config = to_dict(from_dict(CampaignConfig, m.config, f"{run.path}/manifest.json"))
        except (ValueError, TypeError) as err:
            raise CohortError(f"{run.path}: its manifest's config does not read ({err})") from err
        key = (str(config["name"]), int(config["steps"]), settings_digest(config))
        groups.setdefault(key, []).append(m.run_id)
        configs[key] = config
    found = [Cohort(c, n, d, tuple(sorted(ids)), configs[(c, n, d)]) for (c, n, d), ids in groups.items()]
    return sorted(found, key=lambda g: (-len(g.run_ids), g.campaign, g.steps))


def choose(runs_root: Path, campaign: str | None = None) -> Cohort:
    """The one cohort under ``runs_root`` (of ``campaign`` if given); :class:`CohortError` when there is none,
    or more than one and the name does not decide."""
    try:
        found = cohorts(runs_root)
    except LogError as err:
        raise CohortError(str(err)) from err
    if not found:
        raise CohortError(f"no complete online runs in {runs_root} (sparq-replay collect `policy` ...)")
    if campaign is not None:
        named = [g for g in found if g.campaign == campaign]
        if not named:
            raise CohortError(f"no complete runs of campaign {campaign!r} in {runs_root} (there: "
                              f"{', '.join(sorted({g.campaign for g in found}))})")
        found = named
    if len(found) == 1:
        return found[0]
    if len({g.campaign for g in found}) > 1:
        raise CohortError(f"{runs_root} holds runs of {len(found)} different settings, not to be pooled: "
                          f"{'; '.join(g.label for g in found)}; choose one with `campaign` NAME")
    a, b = found[0], found[1]
    raise CohortError(f"{runs_root} holds runs of campaign {a.campaign!r} with {len(found)} different settings "
                      f"({'; '.join(settings_diff(a.config, b.config)[:3])}); collect them into separate `runs` folders")


choose_cohort = choose
"""The public name of :func:`choose` (``from sparq_replay import choose_cohort``)."""
