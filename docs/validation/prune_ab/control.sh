#!/bin/bash
# Control for the A/B: the old binary with k_n/P perturbed by 1e-10 relative (a rounding-level
# change of the trajectory) — how far do two runs of the same physics drift apart by chaos alone?
cd /work/runs/prune-ab
for mu in 0.4 0; do
  d=satpert-mu$mu-s1
  [ -f $d/summary.json ] || nice /work/arrest-sat run demo --set seed=1 --set particles.friction=$mu --set measure.steady_after=20 --set contact.stiffness=1000.0000001 --out $d > $d.log 2>&1
done
echo finished > control-done
