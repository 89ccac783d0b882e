#!/bin/bash
# The pre-shear (docs/MODEL-NOTES.md, "The pre-shear"): how long the steady-orientation rule
# shears, and whether the pre-shear's stiffness changes the prepared state. N = 300, seed 1,
# J = 0.1, target k_n/P = 3×10³; pre-shear at 10³ (the default, then a ramp to the target) or
# at the target itself, until S2 and θ stop drifting; and the first plan's fixed strain 5 at
# 10³ for comparison. The prepared state is the first row of each run's timeseries.csv, the
# strain taken is in summary.json's preparation stages.
# Seeds other than 1 (SEEDS="2 3") run the two steady variants only, into *_seed<N>.
# Usage: OUT=dir ARREST=path [SEEDS="1"] [MUS="0.0 0.4"] docs/validation/run_preshear.sh
# The drag law is $DRAG (default "as-printed", the law of the committed results; the project's
# default since 2026-12-20 is "chwang-wu-minor-axis").
out=${OUT:-out/preshear}
mkdir -p "$out"
B=${ARREST:-target/release/arrest}
for seed in ${SEEDS:-1}; do
for mu in ${MUS:-0.0 0.4}; do
  variants="1e3:steady 3e3:steady 1e3:5"
  [ "$seed" != 1 ] && variants="1e3:steady 3e3:steady"
  for v in $variants; do
    set -- $(echo $v | tr ':' ' '); k=$1; g=$2
    d=$out/mu${mu}_k${k}_${g}$([ "$seed" != 1 ] && echo "_seed$seed")
    [ -f $d/summary.json ] && continue
    rm -rf $d
    extra=""
    [ "$g" != "steady" ] && extra="--set preparation.presheared_strain=$g"
    /usr/bin/time -f "%e s" $B run fig1-frictional-presheared --set particles.count=300 \
      --set particles.friction=$mu --set contact.stiffness=3e3 \
      --set preparation.preshear_stiffness=$k $extra \
      --set run.strain=0.01 --set measure.steady_after=0 --set seed=$seed --set model.drag=${DRAG:-as-printed} --out $d --threads 1 --quiet --no-cache > $d.log 2>&1
    echo "$seed $mu $k $g rc=$? $(tail -1 $d.log)" >> "$out/results.txt"
  done
done
done
