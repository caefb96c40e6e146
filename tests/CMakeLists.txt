# Tests beyond the unit tests that sit beside their sources: the house checks and validation.
add_test(NAME house.engine_purity COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/house/engine_purity_test.sh ${BLEEDSIM_SOURCE_DIR})
add_test(NAME house.dockerfile COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/house/dockerfile_test.sh ${BLEEDSIM_SOURCE_DIR})
add_test(NAME house.scripts COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/house/scripts_test.sh ${BLEEDSIM_SOURCE_DIR})
set_tests_properties(house.engine_purity house.dockerfile house.scripts PROPERTIES LABELS unit)

# Whole-run validation against the behaviour the method promises.
add_executable(bleedsim_validation_tests validation/validation_test.cpp validation/wound_validation_test.cpp)
target_link_libraries(bleedsim_validation_tests PRIVATE bleedsim::engine GTest::gtest_main bleedsim_warnings)
target_compile_options(bleedsim_validation_tests PRIVATE -Wno-restrict)
target_compile_definitions(bleedsim_validation_tests PRIVATE BLEEDSIM_SOURCE_DIR="${BLEEDSIM_SOURCE_DIR}")
gtest_discover_tests(bleedsim_validation_tests PROPERTIES LABELS validation TIMEOUT 900 DISCOVERY_TIMEOUT 60)

# The accuracy cases of `bleedsim validate` at their --quick resolutions, with their bounds.
add_executable(bleedsim_accuracy_tests validation/accuracy_test.cpp)
target_link_libraries(bleedsim_accuracy_tests PRIVATE bleedsim_validation GTest::gtest_main bleedsim_warnings)
gtest_discover_tests(bleedsim_accuracy_tests PROPERTIES LABELS validation TIMEOUT 900 DISCOVERY_TIMEOUT 60)

# The command line: exit codes, messages and output files.
add_test(NAME cli.commands COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/cli_test.sh $<TARGET_FILE:bleedsim> ${BLEEDSIM_SOURCE_DIR})
set_tests_properties(cli.commands PROPERTIES LABELS unit TIMEOUT 300)

# The server's HTTP API, against the real binary on a free port.
if(BLEEDSIM_BUILD_SERVER)
  add_test(NAME api.server_http COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/api/server_test.sh $<TARGET_FILE:bleedsim-server>)
  set_tests_properties(api.server_http PROPERTIES LABELS api TIMEOUT 60)
  # Sessions, streams, limits and durability, with node's test runner and npm's ws client.
  find_program(NODE_PROGRAM node REQUIRED)
  foreach(name http stream durability client)
    add_test(NAME api.${name} COMMAND ${NODE_PROGRAM} --test --test-reporter=spec
      ${CMAKE_CURRENT_SOURCE_DIR}/api/${name}_test.mjs)
    set_tests_properties(api.${name} PROPERTIES LABELS api TIMEOUT 600
      ENVIRONMENT "BLEEDSIM_SERVER=$<TARGET_FILE:bleedsim-server>;BLEEDSIM_CLI=$<TARGET_FILE:bleedsim>")
  endforeach()
  # The viewer in Debian's Chromium against the real server, and its wire decoder under node.
  add_test(NAME browser.viewer COMMAND ${NODE_PROGRAM} --test --test-reporter=spec
    ${CMAKE_CURRENT_SOURCE_DIR}/browser/viewer_test.mjs)
  set_tests_properties(browser.viewer PROPERTIES LABELS browser TIMEOUT 900
    ENVIRONMENT "BLEEDSIM_SERVER=$<TARGET_FILE:bleedsim-server>")
  add_test(NAME viewer.wire COMMAND ${NODE_PROGRAM} --test ${BLEEDSIM_SOURCE_DIR}/web_viewer/test/wire.test.mjs)
  set_tests_properties(viewer.wire PROPERTIES LABELS unit TIMEOUT 120)
  # A short libFuzzer run over the JSON and protobuf entry points (clang, ASan, UBSan).
  add_test(NAME api.fuzz COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/run_fuzzers.sh ${BLEEDSIM_SOURCE_DIR}
    ${CMAKE_BINARY_DIR} 20)
  set_tests_properties(api.fuzz PROPERTIES LABELS api TIMEOUT 600)
endif()
