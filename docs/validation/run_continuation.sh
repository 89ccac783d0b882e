#!/usr/bin/env bash
# Steady shear at high J started close to its steady state (docs/VALIDATION.md §2, issue 11):
# from a random packing at rest, J ≥ 0.5 has to dilate the whole column against the drag, which
# takes a strain ∝ J·N (docs/MODEL-NOTES.md). Here each J starts from the final state of the
# run at the J below it (0.2 → 0.5 → 1), so only the small difference in φ is left to dilate.
# Needs the run_curves.sh runs at J = 0.2 in OUTDIR. Usage: run_continuation.sh OUTDIR
# (ARREST=path/to/arrest, CACHE=dir). Interrupted runs continue from their checkpoints.
set -euo pipefail
# The drag law is $DRAG (default "as-printed", the law of the committed results; the project's
# default since 2026-12-20 is "chwang-wu-minor-axis").
drag=${DRAG:-as-printed}
out=${1:-out/curves}
bin=${ARREST:-target/release/arrest}
strain=${STRAIN:-20}
for mu in 0.4 0.0; do
  tag=$([ "$mu" = "0.4" ] && echo frictional || echo frictionless)
  prev="$out/${tag}_J0.2"
  prevj=0.2
  for j in 0.5 1.0; do
    dir="$out/${tag}_J${j}_from${prevj}"
    if [ ! -f "$dir/summary.json" ]; then
      if [ -f "$dir/checkpoint.bin" ]; then
        "$bin" run --resume "$dir" --threads 1 --quiet
      else
        rm -rf "$dir"
        "$bin" run steady-frictional-J0.1 --set particles.friction=$mu \
          --set drive.viscous_number=$j --set run.strain=$strain \
          --set measure.steady_after=$(echo "$strain/2" | bc -l) --set particles.count=300 \
          --set contact.stiffness=1e3 --set run.max_overlap=0.5 --set run.max_gap_ratio=4 \
          --set run.checkpoint_secs=120 --set preparation.kind=load --set model.drag=$drag \
          --set "preparation.path=\"$prev/state.bin\"" --out "$dir" --threads 1 --quiet
      fi
      echo "done: $dir"
    fi
    prev="$dir"
    prevj=$j
  done
done
