# bleedsim: the command-line program: offline runs on the embedded engine, and the client of
# bleedsim-server (submit, cut, sessions; Beast in server_client.cpp only).
find_package(Boost 1.81 REQUIRED)
# The validation cases, shared by `bleedsim validate` and the validation tests.
add_library(bleedsim_validation STATIC validation/flows.cpp validation/surfaces.cpp validation/report.cpp)
target_include_directories(bleedsim_validation PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(bleedsim_validation PUBLIC bleedsim::engine PRIVATE bleedsim_warnings)
add_executable(bleedsim main.cpp run_command.cpp bench_command.cpp render_command.cpp validate_command.cpp
  stability_study.cpp
  progress.cpp outputs.cpp remote_commands.cpp server_client.cpp)
target_link_libraries(bleedsim PRIVATE bleedsim::engine bleedsim_validation bleedsim_wire Boost::headers CLI11::CLI11 bleedsim_warnings)
install(TARGETS bleedsim RUNTIME DESTINATION bin)
