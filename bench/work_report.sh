#!/usr/bin/env bash
# The work a step takes, counted in instructions rather than timed: this shared machine's pace
# swings by 1.3–1.5× within an hour, more than most changes to the engine, while the count of
# instructions a build executes for the same steps does not move. Runs the coarse DFSPH dam break
# on one thread under valgrind's cachegrind for a short and a longer stretch and prints the
# instructions per step between them (the set-up cancels), for each build given.
#   bench/work_report.sh BLEEDSIM [BLEEDSIM...]
# About a minute a build here. Needs valgrind (Debian's package: scripts/deps installs it).
set -euo pipefail
if [ "$#" -lt 1 ]; then
  echo "usage: bench/work_report.sh BLEEDSIM [BLEEDSIM...]" >&2
  exit 2
fi
command -v valgrind >/dev/null || { echo "valgrind is not installed (apt-get install valgrind)" >&2; exit 1; }
short=0.05
long=0.25
count() {  # instructions and steps of one run: BLEEDSIM DURATION
  local out
  out="$(mktemp)"
  valgrind --tool=cachegrind --cache-sim=no --cachegrind-out-file=/dev/null --log-file="${out}.vg" \
    "$1" bench dambreak --threads 1 --duration "$2" --set 'fluid.pressure="dfsph"' --json >"${out}"
  local refs steps
  refs="$(sed -n 's/.*I *refs: *//p' "${out}.vg" | tr -d ,)"
  steps="$(python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["steps"])' "${out}")"
  rm -f "${out}" "${out}.vg"
  echo "${refs} ${steps}"
}
echo "build,instructions_per_step,steps"
for bleedsim in "$@"; do
  echo "counting ${bleedsim}" >&2
  read -r refs_short steps_short <<<"$(count "${bleedsim}" "${short}")"
  read -r refs_long steps_long <<<"$(count "${bleedsim}" "${long}")"
  python3 -c 'import sys; a, b, s, t, name = sys.argv[1:]; n = int(t) - int(s)
print(f"{name},{(int(b) - int(a)) / n:.0f},{n}")' "${refs_short}" "${refs_long}" "${steps_short}" "${steps_long}" "${bleedsim}"
done
