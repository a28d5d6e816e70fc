#!/usr/bin/env bash
# The error map of docs/fidelity.md: `validate` over reward x base log x policy x budget, 6 seeds a side.
#
#   rewards   the paper's shaping (campaigns/quick.toml), no shaping (campaigns/fidelity_no_shaping.toml),
#             the aim observed (campaigns/fidelity_aim_observed.toml): the quick setup but for the reward (the
#             last two at 1,000 steps: at 3,000 every cell of theirs ends at 1.000, measured)
#   base logs no_oracle, and random at 10 % (a labelled log: its executed branch is sometimes the teacher's;
#             run id <name>-random-s0, its config's query table at budget 10 %, p = 0.1), and always at 10 %
#             (<name>-always-s0: the teacher executes the first 10 % of the steps)
#   cells     random, always, sparq at 5 and 10 %, learner seeds 1-6, the log's cubes, the replay modes of
#             REPLAY (default: logged; REPLAY=logged,chain measures the chain replay beside it on the same runs)
#
# Every step resumes: run it again to continue. Online runs do not depend on the base log (the same config, seeds
# and cubes), so the random base's validation reuses the no_oracle base's runs (hard links), and the paper
# reward's reuses an online frontier's where one is given (ONLINE_RUNS=<its online/ folder>).
#
#   SPARQ=<sparq-replay executable> DATA=<folder> [ONLY="<campaign> ..."] [REPLAY=logged,chain] [JOBS=2] \
#     docs/fidelity/error_map.sh
# then: python docs/fidelity/error_map.py --data <folder> [--replay chain]   (the table and chart of docs/fidelity.md)
set -euo pipefail
here="$(cd "$(dirname "$0")/../.." && pwd)"
SPARQ="${SPARQ:-sparq-replay}"
DATA="${DATA:-fidelity-map}"
mkdir -p "$DATA/runs" "$DATA/results"
cd "$DATA"

link_runs() {  # link_runs <from online/ folder> <validation folder>: complete runs only, never overwriting
  local from="$1" to="$2"
  [ -d "$from" ] || return 0
  for run in "$from"/*/*/*/manifest.json; do
    [ -e "$run" ] || continue
    grep -q '"status": "complete"' "$run" || continue
    local dir rel
    dir="$(dirname "$run")"
    rel="${dir#"$from"/}"
    [ -e "$to/online/$rel" ] && continue
    mkdir -p "$to/online/$(dirname "$rel")"
    cp -al "$dir" "$to/online/$rel"
  done
}

mkdir -p configs
for campaign in ${ONLY:-fidelity_no_shaping fidelity_aim_observed quick}; do
  config="$here/campaigns/$campaign.toml"
  name="$(sed -n 's/^name = "\(.*\)"/\1/p' "$config")"
  # The labelled bases at 10 % through its campaign's own query table, not `--budget 10`: that would rename the
  # campaign (`<name>-b10`), and the online runs made from its config would not be the no_oracle base's.
  sed -e 's/^budget_pct = .*/budget_pct = 10.0/' -e 's/^random_p = .*/random_p = 0.1/' "$config" \
    > "configs/$campaign-random10.toml"
  "$SPARQ" collect --config "$config" --policy no_oracle --seeds 0 --runs runs --resume
  "$SPARQ" collect --config "configs/$campaign-random10.toml" --policy random --seeds 0 --runs runs --resume
  "$SPARQ" collect --config "configs/$campaign-random10.toml" --policy always --seeds 0 --runs runs --resume
  base="results/validate-$name-no_oracle-s0"
  if [ "$campaign" = quick ] && [ -n "${ONLINE_RUNS:-}" ]; then
    link_runs "$ONLINE_RUNS" "$base"
  fi
  for log in "$name-no_oracle-s0" "$name-random-s0" "$name-always-s0"; do
    out="results/validate-$log"
    [ "$out" != "$base" ] && link_runs "$base/online" "$out"
    "$SPARQ" validate --log "runs/$log" --budgets 5,10 --policy random,always,sparq --n-seeds 6 --cubes log \
      --replay "${REPLAY:-logged}" --out "$out" --jobs "${JOBS:-1}"
  done
done
echo "$(date -Is) error map complete"
