#!/usr/bin/env bash
# Checks the engine's boundaries: engine/ knows nothing of networking or the wire format,
# and code outside engine/ includes only the public headers in engine/include/bleedsim/.
#   tests/house/engine_purity_test.sh REPO_ROOT
set -euo pipefail

root="${1:?usage: engine_purity_test.sh REPO_ROOT}"
cd "${root}"
[[ -d engine ]] || { echo "FAIL: ${root}/engine is missing" >&2; exit 1; }

sources=(--include='*.h' --include='*.hpp' --include='*.hh' --include='*.ipp' --include='*.inl'
  --include='*.c' --include='*.cc' --include='*.cpp' --include='*.cxx')
skip=(--exclude-dir=build --exclude-dir=node_modules --exclude-dir=.git --exclude-dir=out
  --exclude-dir=.cache)
include='^[[:space:]]*#[[:space:]]*include[[:space:]]*[<"]'
status=0

# The engine includes no networking and no protobuf.
bad="$(grep -rnE "${sources[@]}" "${skip[@]}" \
  "${include}([^\">]*/)?(boost/asio|boost/beast|google/protobuf)|${include}[^\">]*\\.pb\\.h[\">]" \
  engine || true)"
if [[ -n "${bad}" ]]; then
  echo "FAIL: engine/ includes networking or protobuf headers:" >&2
  echo "${bad}" >&2
  status=1
fi

# Outside engine/, nothing reaches into the engine's private sources.
bad="$(grep -rnE "${sources[@]}" "${skip[@]}" \
  "${include}([^\">]*/)?(engine/src/|\\.\\./src/)" . | grep -v '^\./engine/' || true)"
if [[ -n "${bad}" ]]; then
  echo "FAIL: files outside engine/ include private engine headers (use <bleedsim/...>):" >&2
  echo "${bad}" >&2
  status=1
fi

((status == 0)) && echo "engine_purity_test: ok"
exit "${status}"
