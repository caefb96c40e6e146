#!/usr/bin/env bash
# Checks docker/Dockerfile and docker/compose.yaml against what the project promises: the
# image is built and tested by the project's own scripts, and the server runs unprivileged.
#   tests/house/dockerfile_test.sh REPO_ROOT
set -euo pipefail

root="${1:?usage: dockerfile_test.sh REPO_ROOT}"
dockerfile="${root}/docker/Dockerfile"
compose="${root}/docker/compose.yaml"
failures=0
fail() {
  echo "FAIL: $*" >&2
  failures=$((failures + 1))
}

[[ -f "${dockerfile}" ]] || { echo "FAIL: ${dockerfile} is missing" >&2; exit 1; }
[[ -f "${compose}" ]] || { echo "FAIL: ${compose} is missing" >&2; exit 1; }

# Join continued lines and drop comments, so each instruction is one line.
instructions="$(sed -e 's/^[[:space:]]*#.*$//' "${dockerfile}" \
  | sed -e ':a' -e '/\\$/N; s/\\\n//; ta' | sed -e '/^[[:space:]]*$/d')"

# The build stage is everything before the last FROM; the runtime stage is after it.
froms="$(grep -ciE '^[[:space:]]*FROM[[:space:]]' <<<"${instructions}" || true)"
if ((froms < 2)); then
  fail "Dockerfile has ${froms} FROM lines; expected a build stage and a runtime stage"
fi
last_from="$(grep -niE '^[[:space:]]*FROM[[:space:]]' <<<"${instructions}" | tail -n1 | cut -d: -f1 || true)"
last_from="${last_from:-1}"
build_stage="$(head -n $((last_from - 1)) <<<"${instructions}")"
runtime_stage="$(tail -n +"${last_from}" <<<"${instructions}")"

# The build stage installs with scripts/deps and builds and tests with scripts/test.
grep -qE '^[[:space:]]*RUN[[:space:]].*scripts/deps' <<<"${build_stage}" \
  || fail "the build stage does not RUN scripts/deps"
grep -qE '^[[:space:]]*RUN[[:space:]].*scripts/test' <<<"${build_stage}" \
  || fail "the build stage does not RUN scripts/test"

# Every COPY from the build context names a path that exists in the repository.
while IFS= read -r line; do
  args="$(sed -E 's/^[[:space:]]*COPY[[:space:]]+//I' <<<"${line}")"
  [[ "${args}" =~ (^|[[:space:]])--from= ]] && continue
  args="$(sed -E 's/--[a-z-]+=[^[:space:]]+//g' <<<"${args}")"
  if [[ "${args}" =~ ^[[:space:]]*\[ ]]; then
    mapfile -t words < <(tr -d '[],' <<<"${args}" | tr -s ' ' '\n' | tr -d '"' | sed '/^$/d')
  else
    read -r -a words <<<"${args}"
  fi
  ((${#words[@]} >= 2)) || { fail "COPY without source and destination: ${line}"; continue; }
  for src in "${words[@]:0:${#words[@]}-1}"; do
    shopt -s nullglob
    # shellcheck disable=SC2206  # the source may be a glob
    matches=("${root}"/${src})
    shopt -u nullglob
    found=0
    for m in "${matches[@]}"; do [[ -e "${m}" ]] && found=1; done
    ((found)) || fail "COPY source '${src}' does not exist in the repository"
  done
done < <(grep -iE '^[[:space:]]*COPY[[:space:]]' <<<"${instructions}")

# The runtime stage runs as a named user that is not root.
user="$(grep -iE '^[[:space:]]*USER[[:space:]]' <<<"${runtime_stage}" | tail -n1 | awk '{print $2}' || true)"
if [[ -z "${user}" ]]; then
  fail "the runtime stage has no USER (it would run as root)"
elif [[ "${user%%:*}" == "root" || "${user%%:*}" == "0" ]]; then
  fail "the runtime stage runs as root (USER ${user})"
fi
grep -qiE '^[[:space:]]*EXPOSE[[:space:]]+(.*[[:space:]])?8080(/tcp)?([[:space:]]|$)' <<<"${runtime_stage}" \
  || fail "the runtime stage does not EXPOSE 8080"
grep -qiE '^[[:space:]]*HEALTHCHECK[[:space:]].*CMD.*/healthz' <<<"${runtime_stage}" \
  || fail "the runtime stage has no HEALTHCHECK on /healthz"
want='ENTRYPOINT ["/opt/bleedsim/bin/bleedsim-server", "--host", "0.0.0.0", "--data-dir", "/data"]'
got="$(grep -iE '^[[:space:]]*ENTRYPOINT' <<<"${runtime_stage}" | tail -n1 | sed -E 's/^[[:space:]]+|[[:space:]]+$//g' || true)"
[[ "${got}" == "${want}" ]] \
  || fail "the runtime ENTRYPOINT is '${got:-none}', expected '${want}'"

# compose.yaml mounts a volume at /data.
grep -qE '^[[:space:]]*-[[:space:]]*"?[^[:space:]"]+:/data(:[a-z]+)?"?[[:space:]]*$|target:[[:space:]]*"?/data"?' "${compose}" \
  || fail "docker/compose.yaml does not mount a volume at /data"

if ((failures > 0)); then
  echo "dockerfile_test: ${failures} problem(s)" >&2
  exit 1
fi
echo "dockerfile_test: ok"
