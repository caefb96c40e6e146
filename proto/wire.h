// The wire format of proto/bleedsim.proto, for the server and its C++ clients: meshes in the RAW and MESHOPT encodings, frames, and
// the other encodings of a mesh a client may ask for (binary glTF, JSON).
#pragma once

#include <bleedsim/simulation.h>
#include <bleedsim/surface.h>

#include <nlohmann/json.hpp>

#include <optional>
#include <string>

namespace bleedsim::server {

/// @brief How a mesh travels: plain arrays, or meshoptimizer's codecs (see bleedsim.proto).
enum class MeshEncoding { kRaw, kMeshopt };

/// @brief Parses "raw" or "meshopt" (any case). @return false for anything else.
bool ParseMeshEncoding(const std::string& name, MeshEncoding& out);
const char* MeshEncodingName(MeshEncoding encoding);

/// @brief What a stream carries: the mesh encoding, and whether frames carry the particles.
struct StreamFormat {
  MeshEncoding encoding = MeshEncoding::kMeshopt;
  bool particles = false;
  auto operator<=>(const StreamFormat&) const = default;
};

/// @brief Position precision of MESHOPT meshes by default, m.
constexpr float kMeshPrecision = 2e-5f;

/// @brief A serialized `bleedsim.wire.Mesh`. MESHOPT positions keep `precision` (m) where the
/// mesh's extent allows (16 bits an axis); a blood surface needs no finer than a sixth of its voxel.
std::string EncodeMeshMessage(const SurfaceMesh& mesh, MeshEncoding encoding, float precision = kMeshPrecision);

/// @brief Decodes a serialized `bleedsim.wire.Mesh` (either encoding). @throw InputError.
SurfaceMesh DecodeMeshMessage(const std::string& bytes);

/// @brief A serialized `ServerMessage` holding one frame: sequence number, sim time, the mesh,
/// stats, and the wall-clock time it was finished (for latency).
/// @param particles when not null, the frame carries them (position, velocity, timer, layer, μ).
std::string EncodeFrameMessage(std::uint64_t seq, const FrameStats& stats, const SurfaceMesh& mesh,
                               MeshEncoding encoding, float precision = kMeshPrecision,
                               const ParticleStore* particles = nullptr);

/// @brief A serialized `ServerMessage` holding a problem.
std::string EncodeProblemMessage(int status, const std::string& title, const std::string& detail);

/// @brief A serialized `ServerMessage` holding the session state as JSON text.
std::string EncodeStateMessage(const nlohmann::json& state);

/// @brief The mesh as JSON: {"positions": [...], "normals": [...], "indices": [...], "hardening": [...]}.
nlohmann::json MeshJson(const SurfaceMesh& mesh);

/// @brief The skin as a SurfaceMesh (area-weighted vertex normals, hardening 0), for sending.
SurfaceMesh SkinSurface(const TriangleMesh& skin);

/// @brief A ServerMessage as a client sees it.
struct ServerEvent {
  enum class Kind { kFrame, kProblem, kState } kind = Kind::kState;
  // kFrame
  std::uint64_t seq = 0;
  double sim_time = 0.0;
  double finished_unix = 0.0;
  SurfaceMesh mesh;
  nlohmann::json stats;                    ///< the names of stats.jsonl (FrameStats::ToJson)
  std::optional<ParticleStore> particles;  ///< x, v, timer, layer, mu; when the stream asked
  std::size_t bytes = 0;                   ///< size of the message
  // kProblem
  int status = 0;
  std::string title, detail;
  // kState
  nlohmann::json state;
};

/// @brief Decodes a serialized ServerMessage (either mesh encoding).
/// @throw InputError for bytes that are not one, or a mesh whose streams do not decode.
ServerEvent DecodeServerMessage(const std::string& bytes);

/// @brief A control message a client sent over the socket.
struct ClientCommand {
  enum class Kind { kRun, kPause, kWound, kPatch } kind = Kind::kPause;
  nlohmann::json body;  ///< run: {"until"} or {"steps"}; wound: the wound; patch: the merge patch
};

/// @brief Parses a serialized `ClientMessage`.
/// @throw InputError naming what is wrong (not protobuf, no command, JSON that does not parse).
ClientCommand DecodeClientMessage(const std::string& bytes);

/// @brief A serialized ClientMessage for the command (the inverse of DecodeClientMessage).
std::string EncodeClientMessage(const ClientCommand& command);

}  // namespace bleedsim::server
