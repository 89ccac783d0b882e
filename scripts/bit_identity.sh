#!/usr/bin/env bash
# Bit-identity check of a change to the core (docs/BENCHMARKS.md, "Issue 13"): runs the `quick`
# preset with a reference binary and a new one — frictional ellipses at one and two threads,
# discs, and frictionless ellipses — and compares the files a run writes that carry the
# trajectory (timeseries.csv, cycles.csv, state.bin, checkpoint.bin) byte for byte. The new
# binary's two-thread run is compared with the reference's one-thread run, so the check also
# covers thread-count independence. Exits 1 if any file differs.
#
#   scripts/bit_identity.sh /tmp/arrest-before target/release/arrest [WORKDIR]
#
# Each binary takes about 15 s per case on a 2-core machine; WORKDIR (default: a fresh
# temporary directory) keeps the runs.
set -euo pipefail
if [ $# -lt 2 ]; then
  echo "usage: $0 REFERENCE_BINARY NEW_BINARY [WORKDIR]" >&2
  exit 2
fi
ref=$1
new=$2
work=${3:-$(mktemp -d)}
mkdir -p "$work"
for bin in "$ref" "$new"; do
  [ -x "$bin" ] || { echo "$0: $bin is not an executable" >&2; exit 2; }
done

# name, threads, extra options
cases=(
  "ellipses 1"
  "ellipses 2"
  "discs 2 --set particles.aspect_ratio=1"
  "frictionless 1 --set particles.friction=0"
)
run() {
  local bin=$1 out=$2 threads=$3
  shift 3
  rm -rf "$out"
  "$bin" run quick --out "$out" --quiet --no-cache --threads "$threads" "$@" > "$out.log" 2>&1 \
    || { echo "$0: $bin failed on $out (see $out.log)" >&2; exit 1; }
}
status=0
declare -A reference_done
for c in "${cases[@]}"; do
  read -r name threads extra <<< "$c"
  if [ -z "${reference_done[$name]:-}" ]; then
    # shellcheck disable=SC2086 # the extra options are words
    run "$ref" "$work/ref-$name" 1 $extra
    reference_done[$name]=1
  fi
  # shellcheck disable=SC2086
  run "$new" "$work/new-$name-t$threads" "$threads" $extra
  for f in timeseries.csv cycles.csv state.bin checkpoint.bin; do
    if cmp -s "$work/ref-$name/$f" "$work/new-$name-t$threads/$f"; then
      echo "same $name (threads $threads) $f"
    else
      echo "DIFFERENT $name (threads $threads) $f"
      status=1
    fi
  done
done
echo "runs in $work"
exit $status
