#!/usr/bin/env bash
# Steady-shear curves (docs/VALIDATION.md §2, issue 11): μp = 0.4 and 0, J from 0.01 to 1,
# N = 300, k_n/P = 10³, random preparation (seed 1, or $SEED), one thread per run, $JOBS runs at
# a time.
# Each run writes timeseries.csv with both off-diagonal contact stresses and the wall shear
# forces, so every stress reading of docs/MODEL-NOTES.md is computed from the same runs.
# Interrupted runs continue from their checkpoints (rerun the same command).
# Usage: docs/validation/run_curves.sh OUTDIR   (ARREST=path/to/arrest, JOBS=2, N=300,
#        SPECS="J:strain J:strain ..." to run a subset, FRICTIONS="0.4 0.0" to run one friction,
#        SEED=1; directories of N != 300 end in _N<count>, of SEED != 1 in _s<seed>)
set -euo pipefail
# The drag law is $DRAG (default "as-printed", the law of the committed results; the project's
# default since 2026-12-20 is "chwang-wu-minor-axis").
export DRAG=${DRAG:-as-printed}
out=${1:-out/curves}
mkdir -p "$out"
bin=${ARREST:-target/release/arrest}
jobs=${JOBS:-2}
# J, strain: high J first (cheap, and where the column's drag-limited dilation is slow).
n=${N:-300}
seed=${SEED:-1}
suffix=$([ "$n" = "300" ] && echo "" || echo "_N$n")$([ "$seed" = "1" ] && echo "" || echo "_s$seed")
if [ -n "${SPECS:-}" ]; then
  read -r -a specs <<<"$(echo "$SPECS" | tr ':' '_')"
  specs=("${specs[@]//_/ }")
else
  specs=("1.0 50" "0.5 40" "0.2 30" "0.1 24" "0.05 20" "0.02 15" "0.01 12")
fi
list=()
for spec in "${specs[@]}"; do
  for mu in ${FRICTIONS:-0.4 0.0}; do
    set -- $spec
    list+=("$mu $1 $2")
  done
done
printf '%s\n' "${list[@]}" | xargs -P "$jobs" -I{} bash -c '
  set -- {}; mu=$1; j=$2; strain=$3
  tag=$([ "$mu" = "0.4" ] && echo frictional || echo frictionless)
  dir="'"$out"'/${tag}_J${j}'"$suffix"'"
  [ -f "$dir/summary.json" ] && exit 0
  args="steady-frictional-J0.1 --set particles.friction=$mu --set drive.viscous_number=$j
    --set run.strain=$strain --set measure.steady_after=$(echo "$strain/2" | bc -l)
    --set particles.count='"$n"' --set contact.stiffness=1e3 --set run.max_overlap=0.5
    --set run.max_gap_ratio=4 --set run.checkpoint_secs=120 --set seed='"$seed"' --set model.drag=$DRAG"
  if [ -f "$dir/checkpoint.bin" ] || [ -f "$dir/checkpoint.json" ]; then
    '"$bin"' run --resume "$dir" --threads 1 --quiet --cache "${CACHE:-.arrest-cache}" && echo "done: $dir"
  else
    rm -rf "$dir"
    '"$bin"' run $args --out "$dir" --threads 1 --quiet --cache "${CACHE:-.arrest-cache}" && echo "done: $dir"
  fi
' 
