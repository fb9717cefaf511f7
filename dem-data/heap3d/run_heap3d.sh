#!/usr/bin/env bash
# 3D angle-of-repose DEM runs (dem-data/heap3d): write the decks, run each serially (one
# LIGGGHTS process at a time, niced, no MPI), keep the frames gzipped, record wall times.
#
#   dem-data/heap3d/run_heap3d.sh              all runs: s1 s2 s3 (disc 60 d), d40_s1 d40_s2 d40_s3 (disc 40 d)
#   dem-data/heap3d/run_heap3d.sh s1 s2 s3     only these (the 60 d series)
#   dem-data/heap3d/run_heap3d.sh d40_s1 d40_s2 d40_s3   the 40 d series
#   TEST=1 dem-data/heap3d/run_heap3d.sh       small smoke test into test/ (not shipped)
# then: python3 dem-data/heap3d/reduce_heap3d.py   (profiles, angles, results/heap3d_summary.json)
#
# LIGGGHTS 3.8.0 segfaults with -screen none when fix insert/pack runs: the screen output goes
# to engine.stdout (errors are printed only there), deleted after a successful run.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$HERE"
NICE="${NICE:-10}"
if [ "${TEST:-0}" = 1 ]; then
  python3 gen_heap3d.py --test >/dev/null; DECKS=test; RES=test/results; LIST="${*:-test}"
else
  python3 gen_heap3d.py >/dev/null; DECKS=.; RES=results; LIST="${*:-s1 s2 s3 d40_s1 d40_s2 d40_s3}"
fi
mkdir -p "$RES"
TIMES="$RES/timings.tsv"
[ -f "$TIMES" ] || printf 'run\twall_s\tsteps\tatoms_inserted\tatoms_final\tatoms_on_disc\tdate_utc\n' > "$TIMES"
for run in $LIST; do sed -i "/^$run\t/d" "$TIMES"; done
for run in $LIST; do
  deck="$DECKS/in.heap3d_$run"
  [ -f "$deck" ] || { echo "no deck $deck" >&2; exit 1; }
  stl=$(awk '/mesh\/surface/ {print $6}' "$deck")
  dir="$RES/heap3d_$run"
  rm -rf "$dir"; mkdir -p "$dir"; cp "$deck" "$DECKS/$stl" "$dir/"
  echo "[$(date -u +%H:%M:%S)] heap3d_$run ..."
  t0=$(date +%s.%N)
  if ! (cd "$dir" && nice -n "$NICE" liggghts -in "in.heap3d_$run" -log log.liggghts > engine.stdout 2>&1); then
    echo "FAILED: heap3d_$run (see $dir/engine.stdout, $dir/log.liggghts)" >&2
    grep -a -m3 ERROR "$dir/engine.stdout" >&2 || tail -5 "$dir/engine.stdout" >&2 || true; exit 1
  fi
  t1=$(date +%s.%N)
  rm -f "$dir/engine.stdout"   # the screen output duplicates the log
  rm -f "$dir/in.heap3d_$run" "$dir/$stl"   # the deck and STL stay one level up
  wall=$(python3 -c "print(f'{$t1-$t0:.1f}')")
  nsteps=$(grep -o 'for [0-9]* steps' "$dir/log.liggghts" | awk '{s += $2} END {print s}')
  nins=$(grep -o 'inserted [0-9]* particle templates' "$dir/log.liggghts" | head -1 | awk '{print $2}')
  nfin=$(sed -n 4p "$dir/final.dump")
  non=$(awk 'NR > 9 && $7 > 0 {n++} END {print n + 0}' "$dir/final.dump")
  gzip -9 -f "$dir/final.dump" "$dir/column.dump" "$dir/log.liggghts" "$dir/timeseries.txt"
  [ -f "$dir/heap_t1.dump" ] && gzip -9 -f "$dir/heap_t1.dump"
  printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$run" "$wall" "$nsteps" "$nins" "$nfin" "$non" "$(date -u +%FT%TZ)" >> "$TIMES"
  echo "[$(date -u +%H:%M:%S)] heap3d_$run done in ${wall} s ($nsteps steps, $nins inserted, $nfin left, $non on the disc)"
done
