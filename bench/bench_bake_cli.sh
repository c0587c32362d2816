#!/bin/bash
# `luxel bake` as users run it, before and after a change, alternated: wall seconds of the whole
# command (start-up, reading, baking, writing), numba caches warmed first.
# usage: bench/bench_bake_cli.sh BEFORE_SRC AFTER_SRC FILE "FLAGS" [REPS]
#   e.g. bench/bench_bake_cli.sh /work/base/src $PWD/src block.xyz "--model ao" 3
B=$1; A=$2; F=$3; X=$4; R=${5:-3}
PY=${PY:-python}
OUT=$(mktemp -d)
run() {
  rm -rf "$OUT/out.zarr"; local t0=$(date +%s.%N)
  PYTHONPATH=$1 $PY -c "import sys; from luxel.cli import main; sys.exit(main(sys.argv[1:]))" \
    bake "$F" -o "$OUT/out.zarr" -q $X >/dev/null 2>"$OUT/err" || cat "$OUT/err" >&2
  echo "$(date +%s.%N) - $t0" | bc
}
echo "# $(date -u +%H:%M) luxel bake $F $X; load $(cut -d' ' -f1 /proc/loadavg)"
run "$B" >/dev/null; run "$A" >/dev/null
for i in $(seq "$R"); do
  b=$(run "$B"); a=$(run "$A")
  echo "rep $i: before $b s, after $a s, ratio $(echo "scale=3; $b / $a" | bc); load $(cut -d' ' -f1 /proc/loadavg)"
done
rm -rf "$OUT"
