#!/bin/bash
# The teaching scene's cost (docs/ACCURACY.md, "The teaching scene"): the demo scene at the
# teaching settings (k_n/P = 300, δt = 0.15 t0) and at its own (10³, 0.1 t0), frictionless and
# frictional, three seeds, strain 30. Usage: ARREST=path/to/arrest run.sh OUTDIR
B=${ARREST:-arrest}
out=${1:-out/accuracy-teach}
mkdir -p "$out"
for seed in 1 2 3; do
  for mu in 0 0.4; do
    for cfg in "teach:300:0.15" "demo:1000:0.1"; do
      IFS=: read -r name k dt <<< "$cfg"
      dir="$out/$name-mu$mu-s$seed"
      [ -f "$dir/summary.json" ] && continue
      "$B" run demo --set seed=$seed --set particles.friction=$mu --set contact.stiffness=$k \
        --set integrator.dt=$dt --set run.strain=30 --set measure.steady_after=20 \
        --threads 1 --quiet --cache "$out/cache" --out "$dir"
    done
  done
done
