#!/usr/bin/env bash
# Checks the project's entry points: README's quick start is the two scripts, CI runs the
# same tests a developer runs, and scripts/deps is idempotent and quick when all is present.
#   tests/house/scripts_test.sh REPO_ROOT
set -euo pipefail

root="${1:?usage: scripts_test.sh REPO_ROOT}"
failures=0
fail() {
  echo "FAIL: $*" >&2
  failures=$((failures + 1))
}

# README's "Quick start" section holds a code block with exactly ./scripts/run and ./scripts/test.
readme="${root}/README.md"
if [[ ! -f "${readme}" ]]; then
  fail "README.md is missing"
else
  commands="$(awk '
    /^#+[[:space:]]+[Qq]uick[[:space:]]+[Ss]tart[[:space:]]*$/ { in_section = 1; next }
    in_section && /^#+[[:space:]]/ && !in_code { exit }
    in_section && /^[[:space:]]*(```|~~~)/ { in_code = !in_code; next }
    in_section && in_code {
      line = $0
      sub(/^[[:space:]]*(\$[[:space:]]+)?/, "", line)
      sub(/[[:space:]]+$/, "", line)
      if (line != "" && line !~ /^#/) print line
    }' "${readme}")"
  want=$'./scripts/run\n./scripts/test'
  if [[ "${commands}" != "${want}" ]]; then
    fail "README.md's Quick start code block should hold exactly './scripts/run' and" \
      "'./scripts/test'; found: $(tr '\n' ' ' <<<"${commands:-nothing}")"
  fi
fi

# CI runs scripts/test.
ci="${root}/.ci/run"
if [[ ! -x "${ci}" ]]; then
  fail ".ci/run is missing or not executable"
elif ! grep -vE '^[[:space:]]*#' "${ci}" | grep -qE '(^|[[:space:]/.])scripts/test([[:space:]]|$)'; then
  fail ".ci/run does not call scripts/test"
fi

# scripts/deps runs twice in a row; the second run has nothing to do and is quick.
deps="${root}/scripts/deps"
if [[ ! -x "${deps}" ]]; then
  fail "scripts/deps is missing or not executable"
else
  if ! first="$("${deps}" 2>&1)"; then
    fail "scripts/deps failed on its first run: ${first}"
  fi
  start_ns="$(date +%s%N)"
  if ! second="$("${deps}" 2>&1)"; then
    fail "scripts/deps failed on its second run: ${second}"
  fi
  elapsed_ms=$((($(date +%s%N) - start_ns) / 1000000))
  if ! grep -qE '^deps: all [0-9]+ packages present$' <<<"${second}"; then
    fail "scripts/deps's second run did work or said something unexpected: ${second}"
  fi
  if ((elapsed_ms >= 2000)); then
    fail "scripts/deps's second run took ${elapsed_ms} ms; it should take under 2 s"
  fi
fi

if ((failures > 0)); then
  echo "scripts_test: ${failures} problem(s)" >&2
  exit 1
fi
echo "scripts_test: ok"
