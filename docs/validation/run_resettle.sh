#!/bin/bash
# The settling after the pre-shear at the paper's stiffness (docs/MODEL-NOTES.md, "The settling
# after the pre-shear"): is settling at k_n/P = 10³ and then ramping to the target 3×10⁴
# (`preparation.resettle_stiffness=1e3`) harmless against settling at the target itself?
# The paper's presets (fig1-*, osc-*: N = 1000, k_n/P = 3×10⁴) cannot afford the latter (≈ 5×10⁸
# steps), so it is measured on a smaller packing of the same scene: N = $N (default 100),
# pre-shear at J = 0.1 at the target stiffness until S2 and θ stop drifting (identical in both
# variants: the same deterministic trajectory), then
#   target:  settle at 3×10⁴ (caps raised so that it ends settled, not at a cap; the preset's
#            own setting since 2026-12-20 is the soft1e3 variant, so it is overridden here);
#   soft1e3: settle at 10³ (δt = 0.2 t0), ramp 10⁴, settle at 3×10⁴.
# The prepared state is the first row of each run's timeseries.csv, the stages' steps and
# whether each settled are in summary.json. Default drag law (chwang-wu-minor-axis). At N = 100 the
# preset's wall exclusion (5 d̄) leaves a window 1–3 d̄ thick, so each prepared.bin is measured
# again by a short run loaded from it with measure.wall_exclusion = 1, into <dir>_w1
# (docs/MODEL-NOTES.md); resettle_table.py reads that one.
# Usage: OUT=dir ARREST=path [N=100] [SEEDS="1 2"] [MUS="0.4 0.0"] [VARIANTS="soft1e3 target"]
#        docs/validation/run_resettle.sh
out=${OUT:-out/resettle}
mkdir -p "$out"
B=${ARREST:-target/release/arrest}
n=${N:-100}
for seed in ${SEEDS:-1 2}; do
for mu in ${MUS:-0.4 0.0}; do
  for v in ${VARIANTS:-soft1e3 target}; do
    d=$out/mu${mu}_${v}_n${n}_seed${seed}
    [ -f ${d}_w1/timeseries.csv ] && continue
    rm -rf $d
    case $v in
      target) extra="--set preparation.resettle_stiffness=3e4 --set preparation.stage_max_time=1e8 --set preparation.settle_max_time=1e8" ;;
      soft*) extra="--set preparation.resettle_stiffness=${v#soft} --set preparation.compression_max_time=1e7 --set preparation.stage_max_time=1e7 --set preparation.settle_max_time=1e7" ;;
    esac
    /usr/bin/time -f "%e s" $B run fig1-frictional-presheared --set particles.count=$n \
      --set particles.friction=$mu $extra \
      --set run.strain=0.01 --set measure.steady_after=0 --set seed=$seed --out $d \
      --threads 1 --quiet --no-cache > $d.log 2>&1
    echo "$seed $mu $v n=$n rc=$? $(tail -1 $d.log)" >> "$out/results.txt"
    # The prepared state measured in a window that holds the column (see the header).
    $B run fig1-frictional-presheared --set particles.count=$n --set particles.friction=$mu \
      --set preparation.kind=load --set "preparation.path=\"$d/prepared.bin\"" \
      --set run.strain=0.002 --set measure.wall_exclusion=1 --set measure.steady_after=0 \
      --threads 1 --quiet --out ${d}_w1 > /dev/null 2>&1
  done
done
done
