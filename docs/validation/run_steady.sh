#!/usr/bin/env bash
# Steady-shear validation runs (docs/VALIDATION.md): N = 300, k_n/P = 10³ unless stated, random
# preparation, two runs at a time, one thread each. Usage: docs/validation/run_steady.sh OUTDIR
set -euo pipefail
# The drag law is $DRAG (default "as-printed", the law of the committed results; the project's
# default since 2026-12-20 is "chwang-wu-minor-axis").
export DRAG=${DRAG:-as-printed}
out=${1:-out/validation}
mkdir -p "$out"
bin=${ARREST:-target/release/arrest}
jobs=()
for mu in 0.4 0.0; do
  tag=$([ "$mu" = "0.4" ] && echo frictional || echo frictionless)
  for spec in "0.1 60 30" "0.03 30 15" "0.01 15 7"; do
    set -- $spec
    jobs+=("$tag J$1 N300 k1e3|steady-$tag-J0.1 --set drive.viscous_number=$1 --set run.strain=$2 --set measure.steady_after=$3 --set particles.count=300 --set contact.stiffness=1e3 --set model.drag=$DRAG")
  done
done
# Convergence checks at J = 0.1, μp = 0.4: stiffer contacts, and twice the particles.
jobs+=("frictional J0.1 N300 k3e3|steady-frictional-J0.1 --set run.strain=60 --set measure.steady_after=30 --set particles.count=300 --set contact.stiffness=3e3 --set model.drag=$DRAG")
jobs+=("frictional J0.1 N600 k1e3|steady-frictional-J0.1 --set run.strain=60 --set measure.steady_after=30 --set particles.count=600 --set contact.stiffness=1e3 --set model.drag=$DRAG")
printf '%s\n' "${jobs[@]}" | xargs -P 2 -I{} bash -c '
  label="${1%%|*}"; args="${1#*|}"; dir="'"$out"'/$(echo "$label" | tr " " "_")"
  [ -f "$dir/summary.json" ] && exit 0
  rm -rf "$dir"
  '"$bin"' run $args --out "$dir" --threads 1 --quiet --cache .arrest-cache && echo "done: $label"
' _ {}
