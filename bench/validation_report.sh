#!/usr/bin/env bash
# Regenerates the validation report: runs `bleedsim validate` (every accuracy case at the
# report's resolutions, or the small ones with --quick; the stability study at its short runs),
# writes the CSVs under docs/data/, draws error
# against wall time with gnuplot (docs/images/validation_error_vs_time.png, one line per case),
# and puts the tables into docs/VALIDATION.md between its generated-table markers.
#   bench/validation_report.sh [--quick] [BLEEDSIM]
# BLEEDSIM defaults to build/client_cli/bleedsim.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
quick=()
if [[ "${1:-}" == "--quick" ]]; then
  quick=(--quick)
  shift
fi
bleedsim="${1:-${root}/build/client_cli/bleedsim}"
data="${root}/docs/data"
mkdir -p "${data}" "${root}/docs/images"
csv="${data}/validation.csv"
table="$(mktemp)"
stability="$(mktemp)"
trap 'rm -f "${table}" "${stability}"' EXIT
"${bleedsim}" validate hydrostatic poiseuille couette spreading adsorption hardening "${quick[@]}" \
  --csv "${csv}" >"${table}"
# The stability study at its short runs (its long ones take an hour).
"${bleedsim}" validate stability --quick --csv "${data}/stability_quick.csv" >"${stability}"

# Error against wall time, log-log, one line per case (the CSV is grouped by case).
gnuplot <<GNUPLOT
set terminal pngcairo noenhanced size 1100,700 font 'sans,12'
set output '${root}/docs/images/validation_error_vs_time.png'
set datafile separator ','
set logscale xy
set grid xtics ytics mxtics mytics
set key outside right
set xlabel 'wall time of the run (s), 2 threads'
set ylabel 'error (relative)'
set title 'bleedsim validate: error against run time (points: resolutions, coarse to fine)'
cases = system("tail -n +2 '${csv}' | cut -d, -f1 | uniq | tr '\n' ' '")
plot for [c in cases] '${csv}' using (strcol(1) eq c && \$6 > 0 ? \$5 : 1/0):6 with linespoints lw 2 pt 7 title c
GNUPLOT

# The tables into VALIDATION.md, between the markers.
doc="${root}/docs/VALIDATION.md"
awk -v table="${table}" -v stability="${stability}" '
  /<!-- validate:begin -->/ { print; while ((getline line < table) > 0) print line; skip = 1; next }
  /<!-- stability:begin -->/ { print; while ((getline line < stability) > 0) print line; skip = 1; next }
  /<!-- (validate|stability):end -->/ { skip = 0 }
  !skip { print }
' "${doc}" >"${doc}.new"
mv "${doc}.new" "${doc}"
echo "wrote ${csv}, docs/images/validation_error_vs_time.png and the tables of docs/VALIDATION.md" >&2
