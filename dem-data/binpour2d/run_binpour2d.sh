#!/usr/bin/env bash
# Bin-heap DEM runs (dem-data/binpour2d): write the decks, run each serially (one LIGGGHTS
# process at a time, niced, no MPI), keep the frames gzipped, record wall times.
#
#   dem-data/binpour2d/run_binpour2d.sh                 production: s1 (then s2 if time allows)
#   dem-data/binpour2d/run_binpour2d.sh s2              only these
#   TEST=1 dem-data/binpour2d/run_binpour2d.sh          short smoke test into test/ (not shipped)
# then: python3 dem-data/binpour2d/reduce_binpour2d.py  (profiles, angles, results/binpour2d_summary.json)
#
# LIGGGHTS 3.8.0 segfaults with -screen none when insertion fixes run (dem-data/heap/README.md):
# the screen output goes to engine.stdout (errors are printed only there), deleted after a
# successful run.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$HERE"
NICE="${NICE:-10}"
if [ "${TEST:-0}" = 1 ]; then
  python3 gen_binpour2d.py --test >/dev/null; DECKS=test; RES=test/results; LIST="${*:-test}"
else
  python3 gen_binpour2d.py >/dev/null; DECKS=.; RES=results; LIST="${*:-s1}"
fi
mkdir -p "$RES"
TIMES="$RES/timings.tsv"
[ -f "$TIMES" ] || printf 'run\twall_s\tsteps\tatoms_inserted\tatoms_final\tdate_utc\n' > "$TIMES"
for run in $LIST; do sed -i "/^$run\t/d" "$TIMES"; done
for run in $LIST; do
  deck="$DECKS/in.binpour2d_$run"
  [ -f "$deck" ] || { echo "no deck $deck" >&2; exit 1; }
  stls=$(awk '/mesh\/surface/ {print $6}' "$deck")
  dir="$RES/binpour2d_$run"
  rm -rf "$dir"; mkdir -p "$dir"; cp "$deck" "$dir/"
  for s in $stls; do cp "$DECKS/$s" "$dir/"; done
  echo "[$(date -u +%H:%M:%S)] binpour2d_$run ..."
  t0=$(date +%s.%N)
  if ! (cd "$dir" && nice -n "$NICE" liggghts -in "in.binpour2d_$run" -log log.liggghts > engine.stdout 2>&1); then
    echo "FAILED: binpour2d_$run (see $dir/engine.stdout, $dir/log.liggghts)" >&2
    grep -a -m3 ERROR "$dir/engine.stdout" >&2 || tail -5 "$dir/engine.stdout" >&2 || true; exit 1
  fi
  t1=$(date +%s.%N)
  rm -f "$dir/engine.stdout"   # the screen output duplicates the log
  rm -f "$dir/in.binpour2d_$run"; for s in $stls; do rm -f "$dir/$s"; done   # decks and STLs stay one level up
  wall=$(python3 -c "print(f'{$t1-$t0:.1f}')")
  nsteps=$(grep -o 'for [0-9]* steps' "$dir/log.liggghts" | awk '{s += $2} END {print s}')
  nins=$(grep -o 'a total of [0-9]* particle templates' "$dir/log.liggghts" | tail -1 | awk '{print $4}')
  nfin=$(sed -n 4p "$dir/final.dump")
  gzip -9 -f "$dir/final.dump" "$dir/feed_end.dump" "$dir/log.liggghts" "$dir/timeseries.txt" "$dir/stream.txt"
  printf '%s\t%s\t%s\t%s\t%s\t%s\n' "$run" "$wall" "$nsteps" "$nins" "$nfin" "$(date -u +%FT%TZ)" >> "$TIMES"
  echo "[$(date -u +%H:%M:%S)] binpour2d_$run done in ${wall} s ($nsteps steps)"
done
