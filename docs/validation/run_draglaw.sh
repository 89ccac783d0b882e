#!/usr/bin/env bash
# The drag-law test of docs/MODEL-NOTES.md ("The J scale"): steady shear with
# model.drag = "chwang-wu" at J = 0.1/(2√3) = 0.028868, where a pure J-shift by the mean
# particle's factor 2√α = 3.46 would put it on the as-printed runs at J = 0.1
# (docs/validation/curves/*_J0.1). N = 300, k_n/P = 10³, random preparation (seed 1), one
# thread per run, both frictions at once. Interrupted runs continue from their checkpoints.
# The same with LAW=chwang-wu-minor-axis J=0.026667 (J = 0.1/3.75, the middle of the held-out
# diagnostic's s = 3.5–4): lengths in units of the mean minor semi-axis.
# Usage: docs/validation/run_draglaw.sh OUTDIR   (ARREST=path/to/arrest, STRAIN=16, LAW, J)
set -euo pipefail
out=${1:-out/draglaw}
bin=${ARREST:-target/release/arrest}
strain=${STRAIN:-16}
j=${J:-0.028868}
law=${LAW:-chwang-wu}
mkdir -p "$out"
for mu in 0.4 0.0; do
  tag=$([ "$mu" = "0.4" ] && echo frictional || echo frictionless)
  dir="$out/${tag}_J${j}_${law}"
  (
    [ -f "$dir/summary.json" ] && exit 0
    if [ -f "$dir/checkpoint.bin" ]; then
      "$bin" run --resume "$dir" --threads 1 --quiet --cache "${CACHE:-.arrest-cache}"
    else
      rm -rf "$dir"
      "$bin" run steady-frictional-J0.1 --set particles.friction=$mu --set drive.viscous_number=$j \
        --set model.drag=$law --set run.strain=$strain \
        --set measure.steady_after=$(echo "$strain/2" | bc -l) --set particles.count=300 \
        --set contact.stiffness=1e3 --set run.max_gap_ratio=4 --set run.checkpoint_secs=120 \
        --out "$dir" --threads 1 --quiet --cache "${CACHE:-.arrest-cache}"
    fi && echo "done: $dir"
  ) &
done
wait
