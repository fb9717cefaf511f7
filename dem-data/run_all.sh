#!/usr/bin/env bash
# Regenerate the grainsph DEM calibration set: write the decks, run every deck serially
# (one engine process at a time, niced), gzip the dumps and record wall times.
#
#   dem-data/run_all.sh                 all runs, in dependency order
#   dem-data/run_all.sh iso uni55 ...   only these runs (their restart parents must exist)
#   TEST=1 dem-data/run_all.sh          a few hundred grains, short runs, into runs-test/
#   RUNS_DIR=runs-extra dem-data/run_all.sh flow58_r20 ...   runs not shipped (README), elsewhere
#
# Restart files (binary, not shipped) go to dem-data/work/ (work-test/ for TEST=1); timings to
# timings.tsv. Every run after iso / lmp_iso continues one of their restarts.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$HERE"
NICE="${NICE:-5}"
if [ "${TEST:-0}" = 1 ]; then
  python3 gen_decks.py --test >/dev/null; DECKS=decks-test; RUNS=runs-test; TIMES=timings-test.tsv; WORK=work-test
else
  python3 gen_decks.py >/dev/null; DECKS=decks; RUNS="${RUNS_DIR:-runs}"; TIMES=timings.tsv; WORK=work
  [ "$RUNS" = runs ] || TIMES="timings-$RUNS.tsv"
fi
mkdir -p "$WORK" "$RUNS"
ALL="iso uni55 uni58 uni60 ps60_r2 ps60_r20 ps60_r200 ps60_r2000 ps62_r2 ps62_r20 ps62_r200 ps62_r2000 lmp_iso lmp_ss60_r5 lmp_ss60_r50 lmp_ss60_r500 lmp_ss60_r5000 lmp_tp60_r5 lmp_tp60_r500"
# states a heap passes through (README): steady shear below/near jamming, cycles, reversal
ALL="$ALL flow55_r20 flow55_r200 flow56_r200 flow565_r200 flow57_r20 flow57_r200 flow59_r10"
ALL="$ALL cyc_uni60 cyc_ps60_r20 rev_ps60_r20"
# the Lode dependence: axisymmetric compression and extension at constant volume
ALL="$ALL axc60_r20 axe60_r20"
# decks written but not shipped (size budget; figures in the README), run with
#   RUNS_DIR=runs-extra dem-data/run_all.sh flow55_r2000 flow56_r20 flow565_r20 flow575_r20 \
#     flow58_r20 flow58_r200 flow585_r20
LIST="${*:-$ALL}"
TRIM_LAST="ps60_r2 ps60_r20 ps62_r2 ps62_r20 lmp_ss60_r5 lmp_tp60_r5 axc60_r20 axe60_r20"
[ -f "$TIMES" ] || printf 'run\tengine\twall_s\tsteps\tatoms\tdate_utc\n' > "$TIMES"
# a rerun replaces its earlier line
for run in $LIST; do sed -i "/^$run\t/d" "$TIMES"; done

for run in $LIST; do
  deck="$DECKS/in.$run"
  [ -f "$deck" ] || { echo "no deck $deck" >&2; exit 1; }
  case "$run" in
    lmp_*) engine=lammps; cmd=(lmp -in "in.$run" -log log.lammps -screen none) ;;
    *)     engine=liggghts; cmd=(liggghts -in "in.$run" -log log.liggghts) ;;
  esac
  dir="$RUNS/$run"
  rm -rf "$dir"; mkdir -p "$dir"; cp "$deck" "$dir/"
  echo "[$(date -u +%H:%M:%S)] $run ($engine) ..."
  t0=$(date +%s.%N)
  if ! (cd "$dir" && nice -n "$NICE" "${cmd[@]}" > engine.stdout 2>&1); then
    echo "FAILED: $run (see $dir/log.$engine, $dir/engine.stdout)" >&2
    tail -5 "$dir/engine.stdout" >&2 || true
    exit 1
  fi
  t1=$(date +%s.%N)
  rm -f "$dir/engine.stdout"
  gzip -9 -f "$dir/atoms.dump" "$dir/contacts.dump"
  # size budget (~20 MB for the folder): these long runs ship only their full-strain frame
  case " $TRIM_LAST " in *" $run "*) python3 trim_frames.py "$dir" ;; esac
  wall=$(python3 -c "print(f'{$t1-$t0:.1f}')")
  # steps integrated in this run (sum of the engine's "Loop time ... for N steps")
  nsteps=$(grep -o 'for [0-9]* steps' "$dir/log.$engine" | awk '{s += $2} END {print s}')
  natoms=$(tail -1 "$dir/cell.txt" | awk '{print $17}')
  gzip -9 -f "$dir/log.$engine"
  printf '%s\t%s\t%s\t%s\t%s\t%s\n' "$run" "$engine" "$wall" "$nsteps" "$natoms" "$(date -u +%FT%TZ)" >> "$TIMES"
  echo "[$(date -u +%H:%M:%S)] $run done in ${wall} s"
done
