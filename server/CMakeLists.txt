# bleedsim-server: Boost.Beast HTTP and WebSocket over the engine. The Beast-heavy code is in
# few translation units (http_session, websocket_session, listener, routes); sessions, wire
# and metrics include no Beast.
find_package(Boost 1.81 REQUIRED)

# docs/openapi.yaml, built into the binary and served at /api/v1/openapi.yaml.
set(BLEEDSIM_OPENAPI "${BLEEDSIM_SOURCE_DIR}/docs/openapi.yaml")
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${BLEEDSIM_OPENAPI}")
file(READ "${BLEEDSIM_OPENAPI}" BLEEDSIM_OPENAPI_TEXT)
# proto/bleedsim.proto too, served at /api/v1/wire.proto for the viewer's decoder.
set(BLEEDSIM_PROTO "${BLEEDSIM_SOURCE_DIR}/proto/bleedsim.proto")
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${BLEEDSIM_PROTO}")
file(READ "${BLEEDSIM_PROTO}" BLEEDSIM_PROTO_TEXT)
configure_file(openapi_text.cpp.in "${CMAKE_CURRENT_BINARY_DIR}/openapi_text.cpp" @ONLY)

add_library(bleedsim_server_core STATIC session.cpp registry.cpp checkpoint.cpp client_scene.cpp log.cpp metrics.cpp)
target_include_directories(bleedsim_server_core PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}")
target_link_libraries(bleedsim_server_core PUBLIC bleedsim_wire
  Boost::headers PRIVATE bleedsim_warnings)

add_executable(bleedsim-server main.cpp server.cpp listener.cpp http_session.cpp websocket_session.cpp routes.cpp
  "${CMAKE_CURRENT_BINARY_DIR}/openapi_text.cpp")
target_compile_definitions(bleedsim-server PRIVATE BLEEDSIM_VIEWER_DIR="${BLEEDSIM_SOURCE_DIR}/web_viewer")
target_link_libraries(bleedsim-server PRIVATE bleedsim_server_core CLI11::CLI11 TBB::tbb bleedsim_warnings)
install(TARGETS bleedsim-server RUNTIME DESTINATION bin)
# The viewer's files (with its npm packages when installed), served at / by an installed server.
install(DIRECTORY "${BLEEDSIM_SOURCE_DIR}/web_viewer/" DESTINATION share/bleedsim/web_viewer
  PATTERN "test" EXCLUDE PATTERN "playwright-core" EXCLUDE PATTERN "ws" EXCLUDE)
