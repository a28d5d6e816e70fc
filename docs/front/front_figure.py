"""The front page's picture: a replay frontier's estimates beside an online frontier's runs of the same log.

    python docs/front/front_figure.py results/frontier-quick-no_oracle-s0 results/online-frontier-quick-no_oracle-s0
"""

from __future__ import annotations

import sys
from pathlib import Path

import pyarrow.parquet as pq

from sparq_replay.report.charts import replay_and_online_chart


def main(replay: str, online: str) -> None:
    verdicts = pq.read_table(Path(online) / "verdicts.parquet").to_pylist()
    chart = replay_and_online_chart(pq.read_table(Path(replay) / "summary.parquet"),
                                    pq.read_table(Path(online) / "summary.parquet"), verdicts)
    chart.save(str(Path(__file__).parent / "frontier-replay-online.png"), format="png", scale_factor=1.5)


if __name__ == "__main__":
    main(*sys.argv[1:3])
