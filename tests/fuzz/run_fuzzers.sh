#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (AddressSanitizer and UBSan) and runs each for a while:
# the scene JSON the server validates, and the protobuf control messages of its WebSocket.
#   run_fuzzers.sh SOURCE_DIR BUILD_DIR SECONDS_PER_TARGET
# The instrumented code is compiled here from the sources that parse client input; the rest of
# the engine is linked from the normal build (not instrumented, not what the fuzzers aim at).
set -euo pipefail
src="$1"
build="$2"
seconds="${3:-20}"
out="${build}/fuzz"
mkdir -p "${out}"
cxx="$(command -v clang++-14 || command -v clang++)"
flags=(-std=c++20 -O1 -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined
  -I"${src}/engine/include" -I"${src}/engine/src" -I"${src}/proto" -I"${build}/proto" -isystem /usr/include/eigen3)
engine="${build}/engine/libbleedsim_engine.a"
libs=(-ltbb -lassimp -lopenvdb -lprotobuf -lmeshoptimizer -lpthread)

compile() {  # compile NAME SOURCES...
  local name="$1"
  shift
  if [[ ! -x "${out}/${name}" ]] || [[ -n "$(find "$@" -newer "${out}/${name}" 2>/dev/null)" ]]; then
    echo "fuzz: building ${name}"
    "${cxx}" "${flags[@]}" "$@" "${engine}" "${libs[@]}" -o "${out}/${name}"
  fi
}
compile fuzz_scene "${src}/tests/fuzz/fuzz_scene.cpp" "${src}/engine/src/scene/scene_loader.cpp" \
  "${src}/engine/src/scene/param_table.cpp"
compile fuzz_client_message "${src}/tests/fuzz/fuzz_client_message.cpp" "${src}/proto/wire.cpp" \
  "${build}/proto/bleedsim.pb.cc"

# Seeds: the project's scenes, and a few control messages.
corpus="${out}/corpus_scene"
mkdir -p "${corpus}" "${out}/corpus_client"
cp "${src}"/scenes/*.json "${corpus}/"
printf '\x0a\x09\x09\x00\x00\x00\x00\x00\x00\xf0\x3f' >"${out}/corpus_client/run"
printf '\x12\x00' >"${out}/corpus_client/pause"
printf '\x1a\x1a\x0a\x18{"stroke":[[0,0,0],[1,0,0]]}' >"${out}/corpus_client/wound"
printf '\x22\x18\x0a\x16{"fluid":{"spacing":1}}' >"${out}/corpus_client/patch"

status=0
for target in fuzz_scene:corpus_scene fuzz_client_message:corpus_client; do
  name="${target%%:*}"
  dir="${out}/${target##*:}"
  echo "fuzz: running ${name} for ${seconds} s"
  if ! (cd "${out}" && "./${name}" -max_total_time="${seconds}" -max_len=4096 -timeout=10 -rss_limit_mb=2048 \
    -print_final_stats=1 "${dir}" 2>"${out}/${name}.log"); then
    echo "FAIL: ${name} found a problem:"
    tail -40 "${out}/${name}.log"
    status=1
  else
    grep -E "stat::number_of_executed_units|cov:" "${out}/${name}.log" | tail -2
  fi
done
exit "${status}"
