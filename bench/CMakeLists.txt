# Benchmarks: Google Benchmark programs for the neighbour search and whole steps.
add_executable(bleedsim_bench step_bench.cpp ${BLEEDSIM_SOURCE_DIR}/engine/src/neighbors/hash_grid_bench.cpp)
target_include_directories(bleedsim_bench PRIVATE ${BLEEDSIM_SOURCE_DIR}/engine/src)
target_link_libraries(bleedsim_bench PRIVATE bleedsim::engine TBB::tbb benchmark::benchmark_main bleedsim_warnings)
