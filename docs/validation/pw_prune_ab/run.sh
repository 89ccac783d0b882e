#!/bin/bash
# Observables A/B of the scaled Perram–Wertheim pruning (docs/experiments/pw-prune.patch, env
# ARREST_EXP_PW_PRUNE: "pw" with it, "cl" the centre-line test alone), the demo scene at the
# default skin 0.03 d̄ (set explicitly: the demo preset has 0.2), strain 40, preparation included.
# usage: run.sh BIN OUTDIR   (BIN: a lean build of 1a846b2 with the patch applied)
BIN=$1
mkdir -p "$2"; cd "$2"
one() { # side mu seed core
  local d=$1-mu$2-s$3
  if [ $1 = pw ]; then export ARREST_EXP_PW_PRUNE=1; else unset ARREST_EXP_PW_PRUNE; fi
  [ -f $d/summary.json ] || taskset -c $4 $BIN run demo --no-cache --threads 1 --quiet --set seed=$3 --set particles.friction=$2 --set measure.steady_after=20 --set integrator.skin=0.03 --out $d > $d.log 2>&1
}
for seed in 1 2 3; do
  one cl 0.4 $seed 0 &
  one pw 0.4 $seed 1
  wait
done
one cl 0 1 0 &
one pw 0 1 1
wait
echo finished > done
