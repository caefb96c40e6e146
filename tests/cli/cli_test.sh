#!/usr/bin/env bash
# The bleedsim command line as a user meets it: exit codes, error messages, output files.
#   cli_test.sh BLEEDSIM_BINARY REPO_ROOT
set -u
bin="$1"
root="$2"
tmp="$(mktemp -d)"
trap 'rm -rf "${tmp}"' EXIT
fail=0
check() {  # check DESCRIPTION EXPECTED_EXIT COMMAND... ; stdout+stderr in ${tmp}/out
  local what="$1" want="$2"
  shift 2
  "$@" >"${tmp}/out" 2>&1
  local got=$?
  if [[ "${got}" != "${want}" ]]; then
    echo "FAIL: ${what}: exit ${got}, expected ${want}"
    sed 's/^/    /' "${tmp}/out" | head -20
    fail=1
  fi
}
expect_text() {  # expect_text DESCRIPTION PATTERN
  if ! grep -q -- "$2" "${tmp}/out"; then
    echo "FAIL: $1: output lacks '$2'"
    sed 's/^/    /' "${tmp}/out" | head -20
    fail=1
  fi
}

check "print-default" 0 "${bin}" scene --print-default
cp "${tmp}/out" "${tmp}/default.json"
expect_text "print-default has the skin" '"shape": "forearm"'
expect_text "print-default has every section" '"hardening"'
check "the printed default checks" 0 "${bin}" scene --check "${tmp}/default.json"

echo '{"fluid": {"spacing": 0.001, "visocsity": 1}}' >"${tmp}/typo.json"
check "unknown key exits 2" 2 "${bin}" scene --check "${tmp}/typo.json"
expect_text "unknown key names its pointer" "/fluid/visocsity: unknown key"
echo '{"fluid": {"spacing": -1}}' >"${tmp}/range.json"
check "out of range exits 2" 2 "${bin}" scene --check "${tmp}/range.json"
expect_text "out of range names the range" "/fluid/spacing: -1 is out of range \[2e-05, 0.05\]"
echo '{"fluid": ' >"${tmp}/broken.json"
check "broken JSON exits 2" 2 "${bin}" scene --check "${tmp}/broken.json"
echo '{"time": {"duration": 1e999}}' >"${tmp}/overflow.json"
check "a number too large for a double exits 2" 2 "${bin}" scene --check "${tmp}/overflow.json"
expect_text "broken JSON says so" "not valid JSON"
echo '{"skin": {"mesh": "missing.obj"}, "blocks": [{"min": [0,0,0], "max": [0.002,0.002,0.002]}]}' >"${tmp}/mesh.json"
check "missing mesh exits 2" 2 "${bin}" run "${tmp}/mesh.json" --out "${tmp}/m"
expect_text "missing mesh is named" "missing.obj' cannot be read"
check "bad --set exits 2" 2 "${bin}" run --out "${tmp}/s" --set 'fluid.pressure=tait'
expect_text "bad --set explains quoting" "is not JSON"
check "unknown --set key exits 2" 2 "${bin}" run --out "${tmp}/s" --set 'fluid.colour=1'
expect_text "unknown --set key is named" "/fluid/colour: unknown key"
check "no subcommand is bad usage" 2 "${bin}"

# A short run writes stats.jsonl with DESIGN's names and one particle PLY per frame.
check "run" 0 "${bin}" run "${root}/scenes/drop_on_plane.json" --out "${tmp}/run" --duration 0.1 --particles --threads 2
lines=$(wc -l <"${tmp}/run/stats.jsonl")
[[ "${lines}" == 3 ]] || { echo "FAIL: stats.jsonl has ${lines} lines, expected 3"; fail=1; }
for key in frame sim_time wall_time steps dt_min dt_mean particles emitted removed bled_volume inside_skin \
  density_error_mean density_error_max triangles stages neighbors density pressure integrate; do
  grep -q "\"${key}\"" "${tmp}/run/stats.jsonl" || { echo "FAIL: stats.jsonl lacks ${key}"; fail=1; }
done
for f in 0 1 2 3; do
  ply="${tmp}/run/particles_000${f}.ply"
  [[ -f "${ply}" ]] || { echo "FAIL: ${ply} missing"; fail=1; continue; }
  head -c 400 "${ply}" | grep -aq "property float hardening" || { echo "FAIL: ${ply} lacks hardening"; fail=1; }
  head -c 400 "${ply}" | grep -aq "property uchar layer" || { echo "FAIL: ${ply} lacks layer"; fail=1; }
done

check "bench" 0 "${bin}" bench "${root}/scenes/drop_on_plane.json" --duration 0.02 --json
for key in particles steps wall_s particle_steps_per_s realtime_factor bytes_per_particle stages; do
  expect_text "bench reports ${key}" "\"${key}\""
done

# The blade catalogue, and wounds: a stroke off the skin is bad input naming its point.
check "blades" 0 "${bin}" blades
for name in scalpel razor knife glass serrated; do expect_text "blades lists ${name}" "\"${name}\""; done
expect_text "blades gives widths" '"width"'
expect_text "blades gives depths" '"depth"'
cat >"${tmp}/offskin.json" <<'JSON'
{"skin": {"shape": "plane"}, "wounds": [{"stroke": [[0, 0.001, 0], [0.01, 0, 0], [0.02, 0.03, 0]]}]}
JSON
check "stroke off the skin exits 2 on check" 2 "${bin}" scene --check "${tmp}/offskin.json"
expect_text "the bad stroke point is named" "/wounds/0/stroke/2"
expect_text "its distance is given" "30 mm"
check "stroke off the skin exits 2 on run" 2 "${bin}" run "${tmp}/offskin.json" --out "${tmp}/w"
# A wound's run writes its projected path and per-frame rates.
check "wound run" 0 "${bin}" run --out "${tmp}/wound" --duration 0.3
grep -q '"path"' "${tmp}/wound/wounds.json" || { echo "FAIL: wounds.json lacks the path"; fail=1; }
grep -q '"model_rate"' "${tmp}/wound/stats.jsonl" || { echo "FAIL: stats.jsonl lacks wound rates"; fail=1; }
[[ "$(tail -n1 "${tmp}/wound/stats.jsonl" | grep -o '"emitted":[0-9]*' | head -n1 | cut -d: -f2)" -gt 0 ]] ||
  { echo "FAIL: the default cut bled nothing in 0.3 s"; fail=1; }

# Blood meshes per frame in every format, and a POV-Ray render of them.
for fmt in ply obj glb pov; do
  check "run --format ${fmt}" 0 "${bin}" run "${root}/scenes/drop_on_plane.json" --out "${tmp}/mesh_${fmt}" --duration 0.0667 --format "${fmt}"
  [[ -s "${tmp}/mesh_${fmt}/frame_0002.${fmt}" ]] || { echo "FAIL: frame_0002.${fmt} missing or empty"; fail=1; }
done
grep -q '"triangles":[1-9]' "${tmp}/mesh_ply/stats.jsonl" || { echo "FAIL: stats.jsonl counts no triangles"; fail=1; }
[[ -s "${tmp}/mesh_pov/skin.inc" ]] || { echo "FAIL: the POV-Ray skin include is missing"; fail=1; }
check "bad --format is bad usage" 2 "${bin}" run --out "${tmp}/f" --format fbx
check "render" 0 "${bin}" render "${tmp}/mesh_pov" --out "${tmp}/png" --width 64 --height 48 --palette hardening
[[ -s "${tmp}/png/frame_0001.png" && -s "${tmp}/png/frame_0002.png" ]] || { echo "FAIL: render wrote no PNGs"; fail=1; }
check "render of a folder without frames exits 2" 2 "${bin}" render "${tmp}/run" --out "${tmp}/png2"
expect_text "it says what is missing" "frame_NNNN.pov"

check "an unknown study is bad usage" 2 "${bin}" validate nothing
check "bench neighbors" 0 "${bin}" bench neighbors --size 12 --duration 0.005 --json
expect_text "bench neighbors reports pairs per second" '"neighbor_pairs_per_s"'
expect_text "bench neighbors is a 12³ cube" '"particles": 1728'
check "bench dambreak" 0 "${bin}" bench dambreak --duration 0.05 --json
expect_text "dambreak is the 19³ lattice" '"particles": 6859'
expect_text "bench reports the density error" '"density_error_max"'

if ((fail)); then exit 1; fi
echo "cli: all checks passed"
