// libFuzzer target: any bytes as a WebSocket control message (a protobuf ClientMessage).
#include "wire.h"

#include <bleedsim/errors.h>

#include <cstddef>
#include <cstdint>
#include <string>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const bleedsim::server::ClientCommand c =
        bleedsim::server::DecodeClientMessage(std::string(reinterpret_cast<const char*>(data), size));
    (void)c.body.dump();
  } catch (const bleedsim::InputError&) {
  }
  return 0;
}
