// The blood surface (paper §2.5): a triangle mesh of the zero level set of a particle-based
// distance field, with normals and a per-vertex hardening value, and its export formats.
#pragma once

#include <bleedsim/scene.h>

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace bleedsim {

class Skin;
struct TriangleMesh;

/// @brief An indexed triangle mesh with per-vertex normals and hardening (0 fresh … 1 scab).
/// Triangles are counter-clockwise seen from outside the blood.
struct SurfaceMesh {
  std::vector<Eigen::Vector3f> vertices;          ///< m
  std::vector<Eigen::Vector3f> normals;           ///< unit, outward
  std::vector<float> hardening;                   ///< 0 … 1
  std::vector<std::array<std::uint32_t, 3>> triangles;

  double Area() const;    ///< m²
  double Volume() const;  ///< m³, signed: positive for a closed, outward-oriented mesh
};

/// @brief How the surface is built from the particles (the scene's `surface` section, resolved).
struct SurfaceOptions {
  double voxel = 0.0005;       ///< m, marching-cubes grid step
  double radius = 0.00075;     ///< m, the radius each particle contributes (Zhu & Bridson 2005)
  double support = 0.002;      ///< m, radius of the particles that shape φ at a point
  int smoothing = 0;           ///< Taubin λ|μ smoothing passes over the mesh
  double skin_overlap = 0.0;   ///< m: blood continues this far into the skin, then stops
};

/// @brief φ and hardening of the bricks of one extraction, kept for the next: a brick whose
/// particles within reach are the same, bit for bit (scab that has stopped), is not evaluated
/// again; where moving blood reaches still particles (blood running over scab), the still ones'
/// share of the brick's sums is kept and only the moving blood is added anew. A brick whose field
/// and whose neighbours' above are unchanged keeps its vertices and triangles too (the marching's
/// work). On a skin it also keeps the skin's clip of each point, asked once, and the marching's
/// buffers (about 14 KB a brick), so that each frame does not allocate them afresh. Holds about
/// 20 KB a brick (23 KB on a skin), and 15 KB more for a brick that both still and moving
/// particles reach now; one per stream of frames, used by one extraction at a time.
class SurfaceFieldCache {
 public:
  SurfaceFieldCache();
  ~SurfaceFieldCache();
  SurfaceFieldCache(const SurfaceFieldCache&) = delete;
  SurfaceFieldCache& operator=(const SurfaceFieldCache&) = delete;
  /// @brief Bricks of the last extraction that were taken from the one before (not evaluated).
  std::size_t Reused() const;
  /// @brief Bricks of the last extraction that took their still particles' share from the one
  /// before and splatted only their moving ones.
  std::size_t ReusedStill() const;
  /// @brief Bricks of the last extraction whose vertices and triangles were taken from the one
  /// before (their field and their neighbours' unchanged).
  std::size_t MeshKept() const;
  std::size_t Bricks() const;  ///< bricks of the last extraction
  void Clear();
  /// @brief Hands back a mesh no longer needed (the last frame's): the next extraction builds its
  /// mesh in that one's buffers. A fresh buffer costs a page fault a 4 KiB when first written,
  /// 10 µs each on a virtual machine: about 2 ms a frame at 30,000 vertices.
  void Recycle(SurfaceMesh&& old);

  struct State;
  std::unique_ptr<State> state;
};

/// @brief Meshes the blood of particles at x: φ(p) = |p − x̄(p)| − r̄(p), x̄ and r̄ the kernel-
/// weighted mean of nearby particle positions and radii [Zhu & Bridson 2005], evaluated only
/// in 8³-voxel bricks within the support of some particle, marched at φ = 0. With a skin, φ is
/// clipped `skin_overlap` inside it, so blood lying on the skin meets it without a gap.
/// @param hardening per-particle value 0 … 1 to interpolate to the vertices (may be empty).
/// @param cache the previous extraction's bricks (same options and skin), or nullptr; the mesh is
/// the same with or without it.
/// @param still per particle, nonzero for one expected to stay where it is (scab), or nullptr:
/// with a cache their share of the field is kept apart. It changes only the order of the sums:
/// the mesh differs from the one without `still` by float rounding, and is the same with or
/// without the cache for the same `still`.
SurfaceMesh ExtractSurface(const std::vector<Eigen::Vector3d>& x, const std::vector<float>& hardening,
                           const SurfaceOptions& options, const Skin* skin = nullptr,
                           SurfaceFieldCache* cache = nullptr,
                           const std::vector<std::uint8_t>* still = nullptr);

/// @brief The output formats of `bleedsim run --format`.
enum class MeshFormat { kPly, kObj, kGlb, kPov };

/// @brief Parses "ply", "obj", "glb" or "pov". @throw InputError otherwise.
MeshFormat ParseMeshFormat(const std::string& name);
const char* MeshFormatExtension(MeshFormat format);

/// @brief What a POV-Ray frame's camera looks at: a box the picture frames.
struct CameraFocus {
  Eigen::Vector3d lo = Eigen::Vector3d::Zero();
  Eigen::Vector3d hi = Eigen::Vector3d::Zero();  ///< lo == hi: frame the skin (or the blood)
};

/// @brief Writes the blood mesh in the format; POV-Ray files also get the skin and a camera.
/// PLY: binary, `hardening` vertex property; OBJ: vertex colours (the realistic palette) and
/// normals; glTF binary: POSITION, NORMAL, COLOR_0 and `_HARDENING`; POV-Ray: both palettes.
/// @throw Error when the file cannot be written.
void WriteSurface(const std::string& path, MeshFormat format, const SurfaceMesh& blood,
                  const TriangleMesh* skin, const CameraFocus& focus = {});

/// @brief The mesh as glTF 2.0 binary (.glb) bytes, as WriteSurface writes it.
std::string EncodeGlb(const SurfaceMesh& mesh);

/// @brief The realistic palette: fresh bright red (h = 0) drying to dark brown-red (h = 1), sRGB.
Eigen::Vector3f RealisticColour(float hardening);

}  // namespace bleedsim
