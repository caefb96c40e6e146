#!/usr/bin/env bash
# The dam break side by side with SPlisHSPlasH: runs `bleedsim bench dambreak|dambreak_fine`
# with each pressure solver several times, writes docs/data/dambreak.csv (one row a run) and
# draws the median wall times beside SPlisHSPlasH 2.16's and the targets
# (docs/images/dambreak_vs_splishsplash.png).
#   bench/dambreak_report.sh [RUNS] [BLEEDSIM]
# RUNS defaults to 3 (0: only redraw the plot from the CSV there is), BLEEDSIM to
# build/client_cli/bleedsim. About 3 minutes a run here.
# The runs at max_dt 0.005 take SPlisHSPlasH's own step rule for this scene (its
# data/Scenes/DamBreakModel.json: cflFactor 1, i.e. dt = 0.4·d/v_max as bleedsim's time.cfl 0.4 on
# the spacing, and steps of at most 5 ms); the others bleedsim's default max_dt of 2 ms.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
runs="${1:-3}"
bleedsim="${2:-${root}/build/client_cli/bleedsim}"
data="${root}/docs/data"
mkdir -p "${data}" "${root}/docs/images"
csv="${data}/dambreak.csv"
if ((runs > 0)); then
  echo "case,solver,max_dt,run,particles,steps,wall_s,dt_mean,density_error_mean,density_error_max" >"${csv}"
fi

# case label, bench case, max_dt (empty: the scene's default), then --set overrides.
configs=(
  "coarse|dambreak|tait||"
  "coarse|dambreak|dfsph||fluid.pressure=\"dfsph\""
  "coarse|dambreak|dfsph|0.005|fluid.pressure=\"dfsph\" time.max_dt=0.005"
  "fine|dambreak_fine|dfsph||fluid.pressure=\"dfsph\""
  "fine|dambreak_fine|dfsph|0.005|fluid.pressure=\"dfsph\" time.max_dt=0.005"
)
for ((run = 1; run <= runs; ++run)); do
  for cfg in "${configs[@]}"; do
    IFS='|' read -r label bench_case solver max_dt sets <<<"${cfg}"
    args=()
    for kv in ${sets}; do args+=(--set "${kv}"); done
    echo "run ${run}/${runs}: ${bench_case} ${solver} ${max_dt:-default max_dt}" >&2
    "${bleedsim}" bench "${bench_case}" "${args[@]}" --json |
      python3 -c '
import json, sys
d = json.load(sys.stdin)
label, solver, max_dt, run = sys.argv[1:5]
print(",".join(str(x) for x in [label, solver, max_dt or "0.002", run, d["particles"], d["steps"],
      round(d["wall_s"], 3), d["dt_mean"], d["density_error_mean"], d["density_error_max"]]))
' "${label}" "${solver}" "${max_dt}" "${run}" >>"${csv}"
  done
done

# Medians per configuration, beside SPlisHSPlasH 2.16 (2 threads, this machine kind) and the
# targets (1.5 times faster than it).
medians="$(mktemp)"
trap 'rm -f "${medians}"' EXIT
python3 - "${csv}" >"${medians}" <<'PY'
import csv, statistics, sys
rows = list(csv.DictReader(open(sys.argv[1])))
reference = {("coarse", "tait"): (26.2, 17.0), ("coarse", "dfsph"): (4.40, 2.9), ("fine", "dfsph"): (78.0, 52.0)}
groups = {}
for r in rows:
    groups.setdefault((r["case"], r["solver"], r["max_dt"]), []).append(float(r["wall_s"]))
for (case, solver, max_dt), walls in groups.items():
    ref, target = reference[(case, solver)]
    rule = " (its rule)" if max_dt == "0.005" else ""
    steps = "" if solver == "tait" else f", dt ≤ {float(max_dt) * 1e3:g} ms{rule}"  # (tait: the sound's CFL)
    name = {"coarse": "r 0.025", "fine": "r 0.0125"}[case] + f" {solver}{steps}"
    print(f'"{name}" {statistics.median(walls):.3f} {ref} {target}')
PY
gnuplot <<GNUPLOT
set terminal pngcairo noenhanced size 1100,650 font 'sans,12'
set output '${root}/docs/images/dambreak_vs_splishsplash.png'
set style data histograms
set style histogram clustered gap 1
set style fill solid 0.8 border -1
set logscale y
set yrange [1:*]
set grid ytics
set key top left
set ylabel 'wall time for 2 s simulated (s), 2 threads'
set title 'Dam break: bleedsim (medians of the runs in data/dambreak.csv) beside SPlisHSPlasH 2.16 and the target'
set xtics rotate by -20
set bmargin 7
plot '${medians}' using 2:xtic(1) title 'bleedsim', '' using 3 title 'SPlisHSPlasH 2.16', '' using 4 title 'target (1.5x faster)'
GNUPLOT
cat "${medians}"
