#!/bin/bash
# The host's two-core ceiling (docs/BENCHMARKS.md, "Issue 13, sixteenth step"): per round, one
# one-thread `arrest bench` alone on core 0 and on core 1, and two at once, one per core. The sum of
# the two together over the mean of the two alone is what the machine gives two processes that
# share nothing; compare the two-thread scaling of scripts/bench_scaling.py with it.
#   scripts/host_parallel_ceiling.sh BIN CACHE_DIR [ROUNDS] [-- bench options]
# CACHE_DIR holds .arrest-cache-core0 and -core1 (as for scripts/bench_pair.py --cache-dir).
set -euo pipefail
bin=$1 cache=$2 rounds=${3:-6}
shift $(( $# >= 3 ? 3 : $# ))
[[ ${1:-} == -- ]] && shift
opts=("$@")
[[ ${#opts[@]} -eq 0 ]] && opts=(--particles 1000 --aspect-ratio 3 --friction 0.4 --steps 4000 --repeat 5)
tp() { python3 -c "import json,sys; print(round(json.load(sys.stdin)['particle_steps_per_sec']/1e6,3))"; }
run() { taskset -c "$1" "$bin" bench --threads 1 --cache "$cache/.arrest-cache-core$1" "${opts[@]}" 2>/dev/null | tp; }
tmp=$(mktemp -d)
for r in $(seq 1 "$rounds"); do
  a0=$(run 0)
  run 0 >"$tmp/0" & run 1 >"$tmp/1" & wait
  a1=$(run 1)
  python3 -c "a0,a1,t0,t1=$a0,$a1,$(cat "$tmp/0"),$(cat "$tmp/1"); print(f'round $r: alone {a0} {a1}, together {t0} {t1} M/s; ceiling {(t0+t1)/((a0+a1)/2):.3f}')"
done
rm -r "$tmp"
