#!/usr/bin/env bash
# Continue a finished steady-shear run of run_curves.sh / run_continuation.sh for more strain
# (docs/VALIDATION.md §2): a new run in DST loaded from SRC/state.bin with SRC's friction and J,
# so that a run still dilating at its end can reach its steady state.
# SRC's particle count is kept (300 for run_curves.sh, 100 for the J = 10⁻³ runs).
# Usage: run_extend.sh SRC DST STRAIN   (ARREST=path/to/arrest; EXTRA="--set key=value ..." is
#        applied last, e.g. to continue SRC's state under another model or J)
set -euo pipefail
src=$1; dst=$2; strain=$3
bin=${ARREST:-target/release/arrest}
[ -f "$dst/summary.json" ] && exit 0
mu=$(grep -m1 '^friction = ' "$src/preset.toml" | awk '{print $3}')
j=$(awk '/^\[drive\]/{d=1} d && /^viscous_number = /{print $3; exit}' "$src/preset.toml")
n=$(awk '/^\[particles\]/{d=1} d && /^count = /{print $3; exit}' "$src/preset.toml")
# The model's choices (drag law, fluid rotation) carry over.
model=$(awk '/^\[model\]/{d=1; next} /^\[/{d=0} d && / = /{printf "--set model.%s=%s ", $1, $3}' "$src/preset.toml")
# A record without [model] predates the choice: it ran under the printed drag.
case "$model" in *model.drag=*) ;; *) model="$model--set model.drag=as-printed" ;; esac
if [ -f "$dst/checkpoint.bin" ]; then
  exec "$bin" run --resume "$dst" --threads 1 --quiet
fi
rm -rf "$dst"
"$bin" run steady-frictional-J0.1 --set particles.friction="$mu" --set drive.viscous_number="$j" \
  --set run.strain="$strain" --set measure.steady_after=$(echo "$strain/2" | bc -l) \
  --set particles.count="$n" --set contact.stiffness=1e3 --set run.max_overlap=0.5 \
  --set run.max_gap_ratio=4 --set run.checkpoint_secs=120 --set preparation.kind=load \
  --set "preparation.path=\"$src/state.bin\"" $model ${EXTRA:-} --out "$dst" --threads 1 --quiet
echo "done: $dst"
