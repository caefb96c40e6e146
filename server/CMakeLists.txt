# bleedsim-server: Boost.Beast HTTP (and later WebSocket) over the engine.
find_package(Boost 1.81 REQUIRED)
add_executable(bleedsim-server main.cpp listener.cpp http_session.cpp routes.cpp)
target_link_libraries(bleedsim-server PRIVATE bleedsim::engine Boost::headers CLI11::CLI11 bleedsim_warnings)
install(TARGETS bleedsim-server RUNTIME DESTINATION bin)
