# bleedsim_proto: the C++ classes generated from bleedsim.proto (the wire format).
# Generated code is built without the project's warning flags.
add_library(bleedsim_proto STATIC bleedsim.proto)
protobuf_generate(TARGET bleedsim_proto LANGUAGE cpp
  IMPORT_DIRS "${CMAKE_CURRENT_SOURCE_DIR}"
  PROTOC_OUT_DIR "${CMAKE_CURRENT_BINARY_DIR}")
target_include_directories(bleedsim_proto PUBLIC "${CMAKE_CURRENT_BINARY_DIR}")
target_link_libraries(bleedsim_proto PUBLIC protobuf::libprotobuf)
set_target_properties(bleedsim_proto PROPERTIES POSITION_INDEPENDENT_CODE ON)

# bleedsim_wire: encoding and decoding of the messages (meshes in both encodings, frames, control
# messages), shared by bleedsim-server and the `bleedsim` client commands.
add_library(bleedsim_wire STATIC wire.cpp)
target_include_directories(bleedsim_wire PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}")
target_link_libraries(bleedsim_wire PUBLIC bleedsim_proto bleedsim::engine meshoptimizer::meshoptimizer
  PRIVATE bleedsim_warnings)
