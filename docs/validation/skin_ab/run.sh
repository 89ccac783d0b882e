#!/bin/bash
# Observables A/B of the default Verlet skin (0.1 d̄ before, 0.03 d̄ after; docs/BENCHMARKS.md,
# "Issue 13, fifteenth step"): the demo scene (N = 200, k_n/P = 10³, γ0 = 0.1, J' = 0.1), strain 40,
# preparation included (--no-cache: each run prepares its packing at its own skin), one binary,
# the skin set explicitly. Two runs at a time, one per core.
# usage: docs/validation/skin_ab/run.sh BIN OUTDIR
BIN=$1; OUT=$2
mkdir -p "$OUT"; cd "$OUT"
one() {
  local d=skin$1-mu$2-s$3
  [ -f $d/summary.json ] || taskset -c $4 "$BIN" run demo --no-cache --threads 1 --quiet \
    --set seed=$3 --set particles.friction=$2 --set measure.steady_after=20 \
    --set integrator.skin=$1 --out $d > $d.log 2>&1
}
# The committed results (results.md) stopped after seed 2: frictionless seeds 2 and 3 not run.
for seed in 1 2 3; do for mu in 0.4 0; do
  one 0.1 $mu $seed 0 &
  one 0.03 $mu $seed 1
  wait
done; done
echo finished > done
