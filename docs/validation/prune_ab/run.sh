#!/bin/bash
# A/B of the pruned ellipse pair list: the demo scene (N = 200, k_n/P = 10³, γ0 = 0.1, J' = 0.1),
# strain 40, old binary (a7f279a + root-free test, "sat") against the pruned list ("pr").
cd /work/runs/prune-ab
for seed in 1 2; do for mu in 0.4 0; do for b in sat pr; do
  d=$b-mu$mu-s$seed
  [ -f $d/summary.json ] || nice /work/arrest-$b run demo --set seed=$seed --set particles.friction=$mu --set measure.steady_after=20 --out $d > $d.log 2>&1
done; done; done
echo finished > done
