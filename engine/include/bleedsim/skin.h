// The skin: a triangle mesh and its distance field, giving every particle d_i and n (eq. 3).
#pragma once

#include <bleedsim/scene.h>

#include <Eigen/Core>

#include <array>

#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

namespace bleedsim {

/// @brief An indexed triangle mesh in metres.
struct TriangleMesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<Eigen::Vector3i> triangles;  ///< counter-clockwise seen from outside
  /// @brief Axis-aligned bounds; both zero for an empty mesh.
  void Bounds(Eigen::Vector3d& lo, Eigen::Vector3d& hi) const;
};

/// @brief The skin mesh a scene's `skin` section describes (a built-in shape or a file),
/// with its transform applied.
/// @throw MeshError when the file cannot be read, is empty or degenerate.
TriangleMesh MakeSkinMesh(const SkinParams& params, const std::string& base_dir);

/// @brief Closest-point answer of Skin::Query().
struct SkinSample {
  double distance = 0.0;   ///< signed: > 0 on the outside (the side the normal points to), m
  Eigen::Vector3d normal = Eigen::Vector3d::UnitY();  ///< unit outward normal at the closest point
  bool near = false;       ///< false: farther than the band; distance and normal are not set
  bool on_rim = false;     ///< closest point on an open mesh's boundary edge (no inside there)
};

/// @brief What Skin::Query() looked up in the field for the voxel around a point: the closest
/// triangles its eight corners store where they are in the band. A caller that keeps one per
/// particle lets the next query in the same voxel skip the field; the answer is the same.
struct SkinVoxelMemo {
  std::array<int, 3> voxel{std::numeric_limits<int>::min(), 0, 0};  ///< none yet
  std::uint8_t in_band = 0;              ///< bit c: corner c is in the band
  std::array<int, 8> corner_triangle{};  ///< where it is, its closest triangle
};

/// @brief A skin's narrow-band distance field. Immutable after construction, so one Skin may be
/// queried from many threads and shared by many simulations.
class Skin {
 public:
  /// @param mesh the skin, at least one non-degenerate triangle.
  /// @param voxel distance-field voxel size, m (> 0).
  /// @param band half-width of the band where queries answer, m (> voxel).
  /// @throw MeshError for an empty or degenerate mesh or one needing more than 2 GiB of field.
  Skin(TriangleMesh mesh, double voxel, double band);
  ~Skin();
  Skin(const Skin&) = delete;
  Skin& operator=(const Skin&) = delete;

  /// @brief Signed distance and outward normal of the closest skin point to `p`.
  SkinSample Query(const Eigen::Vector3d& p) const;
  /// @brief As Query(p), taking the field's corner values from `memo` where it holds p's voxel,
  /// and leaving p's voxel's there.
  SkinSample Query(const Eigen::Vector3d& p, SkinVoxelMemo& memo) const;

  const TriangleMesh& Mesh() const { return mesh_; }
  /// @brief Whether every edge has two triangles (a closed surface with an inside).
  bool IsClosed() const { return closed_; }
  double Band() const { return band_; }
  /// @brief The most that sliding along the skin at speed v changes the distance to it, over v:
  /// the largest sine of the angle between two faces across an edge (1 where an open sheet's
  /// edge or a non-manifold edge is). With `closing_only`, only where sliding closes on the skin:
  /// into a valley (on an open sheet, whose other side sees its ridges as valleys, any edge).
  /// A plane gives 1 and 0, a convex closed skin its sharpest ridge and 0.
  double SlideTurn(bool closing_only) const { return closing_only ? slide_valley_turn_ : slide_turn_; }
  std::size_t FieldBytes() const;

 private:
  struct Field;
  TriangleMesh mesh_;
  std::vector<Eigen::Vector3d> face_normals_;
  std::vector<std::uint8_t> rim_edges_;  ///< per triangle, bit e set: edge e is a boundary edge
  bool closed_ = true;
  double slide_turn_ = 0.0, slide_valley_turn_ = 0.0;
  double band_;
  std::unique_ptr<Field> field_;
};

}  // namespace bleedsim
