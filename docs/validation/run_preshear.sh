#!/bin/bash
# Usage: OUT=dir ARREST=path docs/validation/run_preshear.sh; the table of prepared states is
# the first row of each run's timeseries.csv (docs/MODEL-NOTES.md, "The pre-shear").
mkdir -p "${OUT:-out/preshear}"
# Pre-shear convergence: N = 100, target k_n/P = 3e4, pre-shear at J = 0.1.
B=${ARREST:-target/release/arrest}
for mu in 0.0 0.4; do
  for v in "1e3:5" "1e3:15" "3e3:5"; do
    set -- $(echo $v | tr ':' ' '); k=$1; g=$2
    d=${OUT:-out/preshear}/mu${mu}_k${k}_g${g}
    [ -f $d/summary.json ] && continue
    rm -rf $d
    /usr/bin/time -f "%e s" $B run fig1-frictionless-presheared --set particles.count=100 --set particles.friction=$mu \
      --set preparation.preshear_stiffness=$k --set preparation.presheared_strain=$g \
      --set run.strain=0.01 --set measure.steady_after=0 --out $d --threads 1 --quiet --no-cache > $d.log 2>&1
    echo "$mu $k $g rc=$? $(tail -1 $d.log)" >> "${OUT:-out/preshear}/results.txt"
  done
done
