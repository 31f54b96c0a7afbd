#!/usr/bin/env bash
# Side-by-side speed of `dibble bench box` and LIGGGHTS' in.bench_box on the same packing,
# 1 thread vs 1 rank and 2 threads vs 2 ranks, alternating the two codes, with a check that
# both end states agree physically (settled bed height within 2 %, mean coordination within
# 10 %), so that speed is not bought by doing less.
#
#   benches/vs-liggghts.sh                 # full run: 8000 + 4000 steps, epsd2 rolling
#   NFALL=2000 NBED=1000 REPEATS=2 ROLLING=off benches/vs-liggghts.sh
#
# Ratios are LIGGGHTS wall time / dibble wall time per phase (> 1: dibble is faster).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
peer=${PEER:-$root/../shared/peers/liggghts}
nfall=${NFALL:-8000}
nbed=${NBED:-4000}
rolling=${ROLLING:-epsd2}
repeats=${REPEATS:-1}
threads_list=${THREADS:-"1 2"}

if ! command -v liggghts >/dev/null 2>&1; then
  echo "installing LIGGGHTS from the Debian package" >&2
  apt-get update -qq && apt-get install -y -qq liggghts openmpi-bin python3 >/dev/null
fi
(cd "$root" && cargo build --release --quiet)
dibble="$root/target/release/dibble"

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cp "$peer/in.bench_box" "$peer/gen_spheres.py" "$work/"
(cd "$work" && python3 gen_spheres.py 25 spheres.data >/dev/null)

results="$work/results.txt"
: > "$results"
for rep in $(seq 1 "$repeats"); do
  for n in $threads_list; do
    log="$work/log.$n.$rep"
    if [ "$n" = 1 ]; then
      (cd "$work" && liggghts -in in.bench_box -var nfall "$nfall" -var nbed "$nbed" -var rfm "$rolling" -log "$log" >/dev/null)
    else
      (cd "$work" && mpirun --allow-run-as-root --oversubscribe -np "$n" liggghts -in in.bench_box -var px "$n" \
        -var nfall "$nfall" -var nbed "$nbed" -var rfm "$rolling" -log "$log" >/dev/null)
    fi
    "$dibble" bench box --xyz "$work/spheres.xyz" --rolling "$rolling" --nfall "$nfall" --nbed "$nbed" \
      --threads "$n" --json > "$work/dibble.$n.$rep.json"
    echo "$n $rep $log $work/dibble.$n.$rep.json" >> "$results"
  done
done

python3 - "$results" <<'PY'
import json, re, sys
rows = [l.split() for l in open(sys.argv[1]) if l.strip()]
def liggghts_phases(path):
    """(wall seconds, atoms, zmax, cnave) of each run in a LIGGGHTS log."""
    phases, last = [], None
    for line in open(path):
        f = line.split()
        if len(f) >= 9 and f[0].isdigit() and f[1].isdigit():
            last = f
        m = re.match(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms", line)
        if m:
            phases.append((float(m.group(1)), int(m.group(4)), float(last[4]), float(last[5])))
    return phases
bad = False
print(f"{'threads':>7} {'phase':>5} {'LIGGGHTS s':>10} {'dibble s':>9} {'speed ratio':>11} "
      f"{'M p-steps/s (L / d)':>20} {'bed height m (L / d)':>22} {'coordination (L / d)':>21}")
for n, rep, log, js in rows:
    lig = liggghts_phases(log)
    dib = [json.loads(l) for l in open(js) if l.strip()]
    for (lt, atoms, zmax, cn), d in zip(lig, dib):
        steps = d["steps"]
        ratio = lt / d["wall_s"]
        dh = abs(d["bed_height_m"] / zmax - 1)
        dc = abs(d["mean_coordination"] / cn - 1) if cn > 0 else 0.0
        flag = ""
        if dh > 0.02 or dc > 0.10:
            flag = "  <-- end states disagree"
            bad = True
        print(f"{n:>7} {d['phase']:>5} {lt:>10.2f} {d['wall_s']:>9.2f} {ratio:>10.2f}x "
              f"{atoms*steps/lt/1e6:>9.2f} / {d['particle_steps_per_s']/1e6:<8.2f} "
              f"{zmax:>10.4f} / {d['bed_height_m']:<9.4f} {cn:>9.3f} / {d['mean_coordination']:<9.3f}{flag}")
if bad:
    print("FAIL: the two codes did not reach the same end state (height within 2 %, coordination within 10 %)")
    sys.exit(1)
print("end states agree: bed height within 2 %, mean coordination within 10 %")
PY
