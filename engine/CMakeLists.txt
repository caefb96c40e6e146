# The simulation library: no networking, no protobuf, no globals.
add_library(bleedsim_engine
  src/adsorption/adsorption_ueda.cpp
  src/core/particle_store.cpp
  src/hardening/hardening_ueda.cpp
  src/io/mesh_writer.cpp
  src/io/ply_writer.cpp
  src/neighbors/hash_grid.cpp
  src/neighbors/hash_grid_dense.cpp
  src/scene/default_scene.cpp
  src/scene/param_table.cpp
  src/scene/scene_loader.cpp
  src/sim/integrate.cpp
  src/sim/simulation.cpp
  src/sim/simulation_state.cpp
  src/sim/simulation_surface.cpp
  src/sim/stage_registry.cpp
  src/skin/skin_distance_openvdb.cpp
  src/skin/skin_mesh.cpp
  src/sph/density.cpp
  src/sph/pressure.cpp
  src/sph/pressure_dfsph.cpp
  src/sph/surface_tension.cpp
  src/sph/viscosity.cpp
  src/sph/viscosity_implicit.cpp
  src/sph/wall_tables.cpp
  src/surface/marching_cubes.cpp
  src/surface/smooth.cpp
  src/surface/splat.cpp
  src/surface/surface.cpp
  src/wounds/blades.cpp
  src/wounds/wound_path.cpp
  src/wounds/wound_stage.cpp
  src/wounds/wound_emission.cpp
)
add_library(bleedsim::engine ALIAS bleedsim_engine)
target_include_directories(bleedsim_engine
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(bleedsim_engine
  PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE TBB::tbb assimp::assimp OpenVDB::openvdb bleedsim_warnings)
# OpenVDB's headers are heavy: only the skin's distance field includes them, without warnings.
set_source_files_properties(src/skin/skin_distance_openvdb.cpp PROPERTIES COMPILE_OPTIONS "-Wno-conversion;-Wno-shadow;-Wno-pedantic")

if(BLEEDSIM_BUILD_TESTS)
  add_executable(bleedsim_engine_tests
    src/neighbors/hash_grid_test.cpp
    src/sph/kernels_test.cpp
    src/scene/param_table_test.cpp
    src/scene/scene_loader_test.cpp
    src/sim/simulation_test.cpp
    src/skin/skin_test.cpp
    src/sph/physics_test.cpp
    src/sph/pressure_dfsph_test.cpp
    src/surface/surface_test.cpp
    src/wounds/wound_test.cpp
  )
  target_include_directories(bleedsim_engine_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_link_libraries(bleedsim_engine_tests PRIVATE bleedsim_engine TBB::tbb assimp::assimp GTest::gtest_main bleedsim_warnings)
  # GCC 12 reports a false -Wrestrict inside std::string concatenation at -O3 (GCC bug 105329).
  target_compile_options(bleedsim_engine_tests PRIVATE -Wno-restrict)
  target_compile_definitions(bleedsim_engine_tests PRIVATE BLEEDSIM_SOURCE_DIR="${BLEEDSIM_SOURCE_DIR}")
  include(GoogleTest)
  gtest_discover_tests(bleedsim_engine_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
endif()
