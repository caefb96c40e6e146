#!/usr/bin/env bash
# bleedsim-server on a free port, talked to with curl: health, schema, default scene, problems.
#   server_test.sh SERVER_BINARY
set -u
bin="$1"
log="$(mktemp)"
"${bin}" --port 0 --body-limit 1024 >"${log}" 2>&1 &
pid=$!
trap 'kill ${pid} 2>/dev/null; rm -f "${log}"' EXIT
for _ in $(seq 100); do
  grep -q "listening on" "${log}" && break
  sleep 0.05
done
url="$(grep -o 'http://[^ ]*' "${log}" | head -n1)"
[[ -n "${url}" ]] || { echo "FAIL: server did not start"; cat "${log}"; exit 1; }
fail=0
expect() {  # expect DESCRIPTION STATUS CONTENT_TYPE PATTERN curl-args...
  local what="$1" status="$2" type="$3" pattern="$4"
  shift 4
  local out
  out="$(curl -s -o /dev/stdout -w '\n%{http_code} %{content_type}' "$@")"
  local tail_line="${out##*$'\n'}" body="${out%$'\n'*}"
  [[ "${tail_line}" == "${status} ${type}"* ]] || { echo "FAIL: ${what}: got '${tail_line}', want '${status} ${type}'"; fail=1; }
  grep -q -- "${pattern}" <<<"${body}" || { echo "FAIL: ${what}: body lacks '${pattern}'"; echo "${body}" | head -5; fail=1; }
}
expect "healthz" 200 application/json '"ok"' "${url}healthz"
expect "readyz" 200 application/json '"ready"' "${url}readyz"
expect "schema lists spacing with its range" 200 application/json '"/fluid/spacing"' "${url}api/v1/schema"
expect "default scene" 200 application/json '"forearm"' "${url}api/v1/scenes/default"
expect "blade catalogue" 200 application/json '"scalpel"' "${url}api/v1/blades"
expect "a scene with a wound checks" 200 application/json '"path"' \
  -X POST -H 'Content-Type: application/json' \
  --data '{"skin":{"shape":"plane"},"wounds":[{"stroke":[[0,0.001,0],[0.02,0,0]]}]}' "${url}api/v1/scenes/check"
expect "a stroke off the skin is a 422 naming the point" 422 application/problem+json '"/wounds/0/stroke/1"' \
  -X POST --data '{"skin":{"shape":"plane"},"wounds":[{"stroke":[[0,0,0],[0.02,0.03,0]]}]}' "${url}api/v1/scenes/check"
expect "its distance is given" 422 application/problem+json '30 mm' \
  -X POST --data '{"skin":{"shape":"plane"},"wounds":[{"stroke":[[0,0,0],[0.02,0.03,0]]}]}' "${url}api/v1/scenes/check"
expect "a mesh outside the assets is refused" 422 application/problem+json '"/skin/mesh"' \
  -X POST --data '{"skin":{"mesh":"/etc/passwd"}}' "${url}api/v1/scenes/check"
expect "broken JSON is a 400" 400 application/problem+json 'not valid JSON' \
  -X POST --data '{"skin":' "${url}api/v1/scenes/check"
expect "unknown route is a problem" 404 application/problem+json '"detail"' "${url}api/v1/nothing"
expect "oversized body is refused" 413 application/problem+json 'exceeds 1024 bytes' \
  -X POST --data-binary "@/dev/fd/3" "${url}healthz" 3< <(head -c 4096 /dev/zero | tr '\0' 'x')
expect "still serving after that" 200 application/json '"ok"' "${url}healthz"
kill -0 "${pid}" || { echo "FAIL: server died"; fail=1; }
((fail)) && exit 1
echo "api: all checks passed"
