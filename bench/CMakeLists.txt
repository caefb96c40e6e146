# Benchmarks: Google Benchmark programs for the neighbour search, whole steps and meshing (with
# OpenVDB's meshing beside ours; its headers are compiled in one file only, without warnings).
add_executable(bleedsim_bench step_bench.cpp surface_bench.cpp surface_bench_openvdb.cpp
  ${BLEEDSIM_SOURCE_DIR}/engine/src/neighbors/hash_grid_bench.cpp)
target_include_directories(bleedsim_bench PRIVATE ${BLEEDSIM_SOURCE_DIR}/engine/src)
target_link_libraries(bleedsim_bench PRIVATE bleedsim::engine TBB::tbb OpenVDB::openvdb benchmark::benchmark_main bleedsim_warnings)
set_source_files_properties(surface_bench_openvdb.cpp PROPERTIES COMPILE_OPTIONS "-Wno-conversion;-Wno-shadow;-Wno-pedantic")

# The wire encodings' bytes per triangle (the server's wire code; Beast's deflate, header-only).
if(BLEEDSIM_BUILD_SERVER)
  add_executable(bleedsim_wire_bench wire_bench.cpp)
  target_link_libraries(bleedsim_wire_bench PRIVATE bleedsim_server_core bleedsim_warnings)
endif()
