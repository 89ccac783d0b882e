#!/bin/bash
# Observables A/B of the scaled Perram–Wertheim pruning (ea9cd41's second pruning test): "cl" the
# centre-line test alone, "pw" with the second test; the demo scene at the default skin 0.03 d̄
# (set explicitly: the demo preset has 0.2), strain 40, preparation included.
# usage: run.sh CL_BIN PW_BIN OUTDIR   (e.g. builds of 1a846b2 and ea9cd41)
# The session-31 runs (results.md) used one experiment build of 1a846b2 for both sides, in which
# the environment variable ARREST_EXP_PW_PRUNE switched the second test on; it is still set for
# the "pw" side, and ignored by real builds.
CL_BIN=$1; PW_BIN=$2
mkdir -p "$3"; cd "$3"
one() { # side mu seed core
  local d=$1-mu$2-s$3
  if [ $1 = pw ]; then export ARREST_EXP_PW_PRUNE=1; BIN=$PW_BIN; else unset ARREST_EXP_PW_PRUNE; BIN=$CL_BIN; fi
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
