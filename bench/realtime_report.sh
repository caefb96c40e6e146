#!/usr/bin/env bash
# The default scene against real time: runs the built-in knife cut (DFSPH, implicit viscosity,
# the blood surface meshed at 30 fps, nothing written but the stats) for DURATION simulated
# seconds and writes, per simulated second, the particles on the skin, how many of them are scab,
# the wall time of its frames (stepping, meshing and the frame's figures: frame_wall_time) and the
# real-time factor to docs/data/realtime.csv, drawn against the particle count in
# docs/images/realtime.png.
#   bench/realtime_report.sh [DURATION] [BLEEDSIM] [THREADS] [RUNS]
# DURATION defaults to 90 s, BLEEDSIM to build/client_cli/bleedsim, THREADS to 2, RUNS to 1.
# About 90 s simulated take about 2 minutes here. The course is chaotic and the machine's pace
# swings, so one run is one sample: with RUNS > 1 the course is run that many times,
# docs/data/realtime_runs.csv gets each run's figures, and realtime.csv and the plot are those
# of the run whose frame wall time is the median.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
duration="${1:-90}"
bleedsim="${2:-${root}/build/client_cli/bleedsim}"
threads="${3:-2}"
runs="${4:-1}"
data="${root}/docs/data"
mkdir -p "${data}" "${root}/docs/images"
csv="${data}/realtime.csv"
out="$(mktemp -d)"
trap 'rm -rf "${out}"' EXIT

for ((run = 1; run <= runs; ++run)); do
  echo "run ${run}/${runs}" >&2
  "${bleedsim}" run --out "${out}/run${run}" --duration "${duration}" --threads "${threads}" >&2
  python3 - "${out}/run${run}/stats.jsonl" >"${out}/run${run}.csv" <<'PY'
import json, sys
rows = [json.loads(line) for line in open(sys.argv[1])]
print("second,particles,congealed,moving,steps,wall_s,realtime_factor,dt_mean_ms,triangles,"
      "density_error_mean,surface_s,neighbors_s,viscosity_s,pressure_s")
fps = 30
for second in range(1, len(rows) // fps + 1):
    frames = rows[(second - 1) * fps:second * fps]
    wall = sum(f["frame_wall_time"] for f in frames)  # stepping, meshing and the frame's figures
    steps = sum(f["steps"] for f in frames)
    stage = lambda name: sum(f["stages"].get(name, 0.0) for f in frames)
    last = frames[-1]
    print(",".join(str(x) for x in [
        second, last["particles"], last["congealed"], last["particles"] - last["congealed"], steps,
        round(wall, 3), round(1.0 / wall, 3), round(1000.0 / steps, 3), last["triangles"],
        f'{sum(f["density_error_mean"] for f in frames) / len(frames):.2e}',
        round(stage("surface"), 3), round(stage("neighbors"), 3), round(stage("viscosity"), 3),
        round(stage("pressure"), 3)]))
PY
done

# Each run's figures; the median run's seconds go to realtime.csv.
python3 - "${out}" "${runs}" "${data}/realtime_runs.csv" "${csv}" <<'PY'
import csv, shutil, statistics, sys
out, runs, summary, median_csv = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
figures = []
for run in range(1, runs + 1):
    rows = list(csv.DictReader(open(f"{out}/run{run}.csv")))
    real = [r for r in rows if float(r["realtime_factor"]) >= 1.0]
    best = max(real, key=lambda r: int(r["particles"])) if real else None
    held = None  # the last second of the unbroken run of seconds at real time from the start
    for r in rows:
        if float(r["realtime_factor"]) < 1.0:
            break
        held = r
    figures.append({"run": run, "wall_s": round(sum(float(r["wall_s"]) for r in rows), 3),
                    "most_particles_at_realtime": best["particles"] if best else 0,
                    "most_second": best["second"] if best else 0,
                    "most_factor": best["realtime_factor"] if best else 0,
                    "every_second_to_particles": held["particles"] if held else 0,
                    "every_second_to_second": held["second"] if held else 0,
                    "final_particles": rows[-1]["particles"]})
if runs > 1:
    with open(summary, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(figures[0]))
        w.writeheader()
        w.writerows(figures)
median_run = sorted(figures, key=lambda x: x["wall_s"])[(runs - 1) // 2]["run"]
shutil.copyfile(f"{out}/run{median_run}.csv", median_csv)
for x in figures:
    print(f"run {x['run']}: {x['wall_s']} s of frame wall time; most particles in a second at real time "
          f"{x['most_particles_at_realtime']} (second {x['most_second']}, factor {x['most_factor']}); "
          f"every second at real time to {x['every_second_to_particles']} particles "
          f"(second {x['every_second_to_second']})", file=sys.stderr)
median = next(x for x in figures if x["run"] == median_run)
rows = list(csv.DictReader(open(median_csv)))
last = rows[-1]
print(f"{len(rows)} s simulated; {last['particles']} particles at the end ({last['congealed']} scab), "
      f"real-time factor {last['realtime_factor']} in the last second")
if median["most_second"]:
    print(f"most particles in a second kept at real time: {median['most_particles_at_realtime']} "
          f"(second {median['most_second']}, factor {median['most_factor']})")
if runs > 1:
    most = statistics.median(int(x["most_particles_at_realtime"]) for x in figures)
    every = statistics.median(int(x["every_second_to_particles"]) for x in figures)
    print(f"median of {runs} runs: most particles in a second at real time {most:g}, every second at "
          f"real time to {every:g} particles; the table and plot are run {median_run}'s", file=sys.stderr)
PY

label=""
if ((runs > 1)); then label=", run ${runs} times: the median run"; fi
gnuplot <<GNUPLOT
set terminal pngcairo noenhanced size 1000,600 font 'sans,12'
set output '${root}/docs/images/realtime.png'
set datafile separator ','
set key top right
set grid
set xlabel 'particles of blood on the skin at the end of the simulated second'
set ylabel 'real-time factor (simulated s per wall s), ${threads} threads'
set y2label 'of them congealed (scab), %'
set y2tics
set ytics nomirror
set yrange [0:*]
set y2range [0:100]
set title 'Default scene (knife cut, DFSPH + implicit viscosity, meshed at 30 fps), ${duration} s simulated${label}'
plot 1 with lines dashtype 2 lc rgb '#888888' title 'real time', \
     '${csv}' every ::1 using 2:7 with linespoints pt 7 ps 0.6 lc rgb '#b00000' title 'real-time factor', \
     '' every ::1 using 2:(100.0 * \$3 / \$2) axes x1y2 with lines lc rgb '#5a3a1a' title 'congealed %'
GNUPLOT
