"""The prior halving on both logs' complete curves, as docs/results/chain.md shows it, from the studies' summaries.

    python docs/chain/prior_table.py docs/chain/tune-chain-quick-no_oracle-s0.json docs/chain/tune-chain-quick-no_oracle-s1.json

(each a ``tune-summary.json`` of a ``tune --screen replay --pruner none --online-top 0`` study: every candidate to
the end, so that every schedule can be replayed on the same curves).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def rows(summary: dict) -> list[tuple[str, str, str, str, str]]:
    ph, only = summary["prior_halving"], summary["online_only_halving"]
    out = [("the synchronous halving, side by side (the pruner)", f"c{only['pick']}", "0.000",
            f"{only['steps']:,}", f"{only['steps']:,}")]
    for key, name in (("no_prior", "one at a time, no prior"),
                      ("replay", f"one at a time, the chain's prior ({ph['level']:.0%} stand-ins: `--pruner prior`)"),
                      ("replay_point", "one at a time, the chain's prior (the line's own values as stand-ins)")):
        r = ph[key]
        out.append((name, f"c{r['pick']}", f"{r['regret']:.3f}", f"{r['steps']:,}", f"{r['steps_to_pick']:,}"))
    for key, name in (("shuffled", "200 shuffled priors, 95 % stand-ins (mean; max)"),
                      ("shuffled_point", "200 shuffled priors, the line's values (mean; max)")):
        r = ph[key]
        out.append((name, f"regret 0 in {r['regret_zero_share']:.0%}", f"max {r['regret_max']:.3f}",
                     f"{r['steps_mean']:,.0f}; {r['steps_max']:,}", f"{r['steps_to_pick_mean']:,.0f}"))
    return out


def main() -> None:
    for path in sys.argv[1:]:
        summary = json.loads(Path(path).read_text())
        print(f"\n{summary['plan']['log_run_id']}\n")
        print("| search | pick | regret | online steps | steps when the pick was known |")
        print("|---|---|---|---|---|")
        for r in rows(summary):
            print("| " + " | ".join(r) + " |")


if __name__ == "__main__":
    main()
