// libFuzzer target: any bytes as a scene document, a wound and a merge patch, through the same
// validation the server runs on client JSON. Every input must end in a value or an InputError.
#include <bleedsim/errors.h>
#include <bleedsim/params.h>
#include <bleedsim/scene.h>

#include <nlohmann/json.hpp>

#include <cstddef>
#include <cstdint>
#include <string>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception&) {
    return 0;
  }
  try {
    const bleedsim::Scene scene = bleedsim::LoadScene(doc, "/nonexistent");
    nlohmann::json patched = scene.resolved;
    patched.merge_patch(doc);
    const bleedsim::Scene again = bleedsim::LoadScene(patched, "/nonexistent");
    (void)bleedsim::NonLiveChanges(scene.resolved, again.resolved);
  } catch (const bleedsim::InputError&) {
  }
  try {
    (void)bleedsim::LoadWound(doc, "/wounds/0");
  } catch (const bleedsim::InputError&) {
  }
  return 0;
}
