#!/usr/bin/env bash
# Angle-of-repose DEM runs (dem-data/heap): write the decks, run each serially (one LIGGGHTS
# process at a time, niced, no MPI), keep the final frame gzipped, record wall times.
#
#   dem-data/heap/run_heap.sh                  all runs: s1 s2 s3 s4 (d = 2 mm) and d1_s1 d1_s2 (d = 1 mm)
#   dem-data/heap/run_heap.sh s2 d1_s1         only these
#   TEST=1 dem-data/heap/run_heap.sh           small smoke test into test/ (not shipped)
# then: python3 dem-data/heap/reduce_heap.py   (profiles, angles, results/heap_summary.json)
#
# LIGGGHTS 3.8.0 segfaults with -screen none when fix insert/pack runs: the screen output goes
# to engine.stdout (errors are printed only there), deleted after a successful run.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$HERE"
NICE="${NICE:-10}"
if [ "${TEST:-0}" = 1 ]; then
  python3 gen_heap.py --test >/dev/null; DECKS=test; RES=test/results; LIST="${*:-test}"
else
  python3 gen_heap.py >/dev/null; DECKS=.; RES=results; LIST="${*:-s1 s2 s3 s4 d1_s1 d1_s2}"
fi
mkdir -p "$RES"
TIMES="$RES/timings.tsv"
[ -f "$TIMES" ] || printf 'run\twall_s\tsteps\tatoms_inserted\tatoms_final\tdate_utc\n' > "$TIMES"
for run in $LIST; do sed -i "/^$run\t/d" "$TIMES"; done
for run in $LIST; do
  deck="$DECKS/in.heap_$run"
  [ -f "$deck" ] || { echo "no deck $deck" >&2; exit 1; }
  stl=$(awk '/mesh\/surface/ {print $6}' "$deck")
  dir="$RES/heap_$run"
  rm -rf "$dir"; mkdir -p "$dir"; cp "$deck" "$DECKS/$stl" "$dir/"
  echo "[$(date -u +%H:%M:%S)] heap_$run ..."
  t0=$(date +%s.%N)
  if ! (cd "$dir" && nice -n "$NICE" liggghts -in "in.heap_$run" -log log.liggghts > engine.stdout 2>&1); then
    echo "FAILED: heap_$run (see $dir/engine.stdout, $dir/log.liggghts)" >&2
    grep -a -m3 ERROR "$dir/engine.stdout" >&2 || tail -5 "$dir/engine.stdout" >&2 || true; exit 1
  fi
  t1=$(date +%s.%N)
  rm -f "$dir/engine.stdout"   # the screen output duplicates the log
  rm -f "$dir/in.heap_$run" "$dir/$stl"   # the deck and STL stay one level up
  wall=$(python3 -c "print(f'{$t1-$t0:.1f}')")
  nsteps=$(grep -o 'for [0-9]* steps' "$dir/log.liggghts" | awk '{s += $2} END {print s}')
  nins=$(grep -o 'inserted [0-9]* particle templates' "$dir/log.liggghts" | head -1 | awk '{print $2}')
  nfin=$(sed -n 4p "$dir/final.dump")
  gzip -9 -f "$dir/final.dump" "$dir/block.dump" "$dir/log.liggghts" "$dir/timeseries.txt"
  [ -f "$dir/heap_t1.dump" ] && gzip -9 -f "$dir/heap_t1.dump"
  printf '%s\t%s\t%s\t%s\t%s\t%s\n' "$run" "$wall" "$nsteps" "$nins" "$nfin" "$(date -u +%FT%TZ)" >> "$TIMES"
  echo "[$(date -u +%H:%M:%S)] heap_$run done in ${wall} s ($nsteps steps)"
done
