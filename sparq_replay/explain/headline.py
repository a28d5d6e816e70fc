"""The explainer's headline, "why Random does well here", from online runs only: the interventions' verdicts.

Each link of the causal chain is stated only where an online comparison supports it by the verdict rule (its 95 %
interval excludes zero); the links that these seeds do not decide are listed as such, and a comparison the replay
decides but the online runs do not is listed as holding in the replay only. Where the online counterparts ran,
the replay numbers that disagree with their online measurement are named too. Nothing here is a replay estimate
presented as a finding.
"""

from __future__ import annotations

from typing import Any

from sparq_replay.report.writer import Finding
from sparq_replay.stats.intervals import BASELINE, judge

LINKS: tuple[tuple[str, str, str, str], ...] = (
    ("first-attempts", "any-attempt", "labels on first attempts are worth more than the same labels spread over "
                                      "attempts", ""),
    ("first-attempts", "late-attempts", "labels on first attempts are worth more than labels on the fourth attempt "
                                        "and later", "and more than labels on the fourth attempt and later"),
    ("front-loaded", "any-attempt", "labels in the first fifth of training are worth more than the same labels "
                                    "spread over it", ""),
    ("front-loaded", "back-loaded", "labels in the first fifth of training are worth more than labels in the last "
                                    "fifth", "and more than labels in the last fifth"),
    ("sparq-first", "sparq", "SPARQ with its labels moved to first attempts beats SPARQ", ""),
)
"""(arm, against, what a decided difference says, the same after a decided link of the same arm): the chain's
links, in the order the headline tells them."""


def _by(findings: list[Finding], key: str) -> Finding | None:
    return next((f for f in findings if f.key == key), None)


def _links(numbers: dict[str, Any]) -> tuple[list[str], list[str], list[str]]:
    comps = {(c["arm"], c["against"]): c for c in numbers["comparisons"]}
    replay = {(c["arm"], c["against"]): c for c in numbers.get("replay", {}).get("comparisons", [])}
    supported, open_, replay_only = [], [], []
    last_decided = ""
    for arm, against, words, after in LINKS:
        c = comps.get((arm, against))
        if c is None:
            continue
        f = c["final"]
        v = judge(f["diff"], f["low"], f["high"])
        if v.significant:
            text = after if after and last_decided == arm else words
            supported.append(f"{text} ({v.numbers}, {f['seeds']} seeds, {v.kind})")
            last_decided = arm
        else:
            last_decided = ""
            open_.append(f"{arm} − {against} {v.numbers} ({v.kind}, {f['seeds']} seeds)")
        r = replay.get((arm, against))
        if r is not None and judge(r["diff"], r["low"], r["high"]).significant and not v.significant:
            replay_only.append(f"{arm} − {against} {judge(r['diff'], r['low'], r['high']).numbers} ({r['verdict']})")
    return supported, open_, replay_only


def _counterpart_gaps(numbers: dict[str, Any]) -> list[str]:
    """The replay numbers of the online counterparts that their online measurement does not bear out."""
    out = [f"success after {g['labels']} random labels {g['diff']:+.2f} ({g['verdict']})"
           for g in numbers["grid"] if g["verdict"] in ("optimistic", "pessimistic")]
    out += [f"{h['policy']} − {BASELINE} at {h['budget_pct']:g} %: {h['replay']['verdict']} in the replay, "
            f"{h['online']['verdict']} online" for h in numbers["headroom"]
            if h["replay"]["verdict"] != h["online"]["verdict"]]
    return out


def _placements(arms: dict[str, Any], supported: list[str]) -> list[str]:
    """Where SPARQ and random put their labels (attempt and position in training), and always beside them."""
    parts: list[str] = []
    if "sparq" in arms and BASELINE in arms:
        where = (": later in the episode, where the interventions say labels count least"
                 if any(w.startswith("labels on first") for w in supported) else "")
        parts.append(f"SPARQ puts its labels at attempt {arms['sparq']['label_attempt']:.2f} on average (0 = the "
                     f"first), {BASELINE} at {arms[BASELINE]['label_attempt']:.2f}{where}; both spread them over "
                     f"training ({100 * arms['sparq']['label_position']:.0f} % and "
                     f"{100 * arms[BASELINE]['label_position']:.0f} % in on average), so neither puts them where they "
                     "count most.")
    if "always" in arms:
        a = arms["always"]
        parts.append(f"always, the policy that does (first attempts only, {100 * a['label_position']:.0f} % into "
                     f"training on average), ends at {a['final'][0]:.2f} against {BASELINE}'s "
                     f"{arms[BASELINE]['final'][0]:.2f} and SPARQ's {arms['sparq']['final'][0]:.2f}." if
                     "sparq" in arms and BASELINE in arms else "")
    return parts


def headline(findings: list[Finding]) -> Finding | None:
    """The headline from the interventions (and the online counterparts, if they ran); None without them."""
    iv = _by(findings, "interventions")
    if iv is None:
        return None
    supported, open_, replay_only = _links(iv.numbers)
    arms = iv.numbers["arms"]
    parts = ["The held-out test starts every episode with a first attempt."]
    if supported:
        parts.append("Online, " + "; ".join(supported) + ".")
    else:
        parts.append("Online, no intervention decided where labels are worth most at these seeds.")
    parts += _placements(arms, supported)
    control = next((c for c in iv.numbers["comparisons"] if (c["arm"], c["against"]) == ("any-attempt", BASELINE)),
                   None)
    if control is not None:
        v = judge(control["final"]["diff"], control["final"]["low"], control["final"]["high"])
        parts.append(f"The control, spread labels at the arms' rate against {BASELINE}: {v.kind} ({v.numbers}).")
    if open_:
        parts.append("Not decided by these seeds: " + "; ".join(open_) + ".")
    if replay_only:
        parts.append("Decided in the replay only (estimates, not online runs): " + "; ".join(replay_only) + ".")
    cp = _by(findings, "online_counterparts")
    if cp is not None:
        gaps = _counterpart_gaps(cp.numbers)
        parts.append("The replay findings measured again online" + (": the replay's number is not borne out for "
                     + "; ".join(gaps) + "." if gaps else ": every replay number agrees with its online one."))
    numbers = {"supported": supported, "not_decided": open_, "replay_only": replay_only}
    return Finding("headline", "Why Random does well here (online runs)", " ".join(parts), None, numbers)
