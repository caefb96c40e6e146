// Skin distance field against closed forms and brute force, and mesh errors.
#include <bleedsim/errors.h>
#include <bleedsim/skin.h>

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <filesystem>
#include <fstream>
#include <random>

namespace bleedsim {
namespace {

SkinParams Shape(const std::string& shape, std::vector<double> size = {}) {
  SkinParams p;
  p.enabled = true;
  p.shape = shape;
  p.size = std::move(size);
  return p;
}

// Exact unsigned distance from p to the mesh, over every triangle.
double BruteForceDistance(const TriangleMesh& m, const Eigen::Vector3d& p) {
  double best = 1e30;
  for (const auto& t : m.triangles) {
    const Eigen::Vector3d a = m.vertices[t[0]].cast<double>(), b = m.vertices[t[1]].cast<double>(),
                          c = m.vertices[t[2]].cast<double>();
    // Sample-free closest point: project on the plane, clamp to edges when outside.
    const Eigen::Vector3d n = (b - a).cross(c - a).normalized();
    const Eigen::Vector3d q = p - n.dot(p - a) * n;
    auto inside = [&](const Eigen::Vector3d& u, const Eigen::Vector3d& v) {
      return (v - u).cross(q - u).dot(n) >= 0;
    };
    double d;
    if (inside(a, b) && inside(b, c) && inside(c, a)) {
      d = std::abs(n.dot(p - a));
    } else {
      d = 1e30;
      for (auto [u, v] : {std::pair{a, b}, std::pair{b, c}, std::pair{c, a}}) {
        const double s = std::clamp((p - u).dot(v - u) / (v - u).squaredNorm(), 0.0, 1.0);
        d = std::min(d, (p - (u + s * (v - u))).norm());
      }
    }
    best = std::min(best, d);
  }
  return best;
}

TEST(Skin, PlaneDistanceIsHeightAndNormalIsUp) {
  Skin skin(MakeSkinMesh(Shape("plane", {0.1, 0.1}), "."), 0.002, 0.008);
  EXPECT_FALSE(skin.IsClosed());
  for (double y : {-0.005, -0.001, 0.0005, 0.003, 0.006}) {
    const SkinSample q = skin.Query({0.01, y, -0.02});
    ASSERT_TRUE(q.near) << y;
    EXPECT_NEAR(q.distance, y, 1e-9);
    EXPECT_NEAR(q.normal.y(), 1.0, 1e-9);
    EXPECT_FALSE(q.on_rim);
  }
  EXPECT_FALSE(skin.Query({0.0, 0.05, 0.0}).near);
  // Beyond the sheet's edge the closest point is on its rim.
  const SkinSample rim = skin.Query({0.053, 0.001, 0.0});
  ASSERT_TRUE(rim.near);
  EXPECT_TRUE(rim.on_rim);
  EXPECT_NEAR(std::abs(rim.distance), std::hypot(0.003, 0.001), 1e-9);
}

TEST(Skin, SphereDistanceMatchesRadiusWithinFaceting) {
  const double r = 0.03;
  Skin skin(MakeSkinMesh(Shape("sphere", {r}), "."), 0.002, 0.008);
  EXPECT_TRUE(skin.IsClosed());
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-1, 1), d(-0.005, 0.005);
  for (int k = 0; k < 500; ++k) {
    const Eigen::Vector3d dir = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    const double want = d(rng);
    const SkinSample q = skin.Query((r + want) * dir);
    ASSERT_TRUE(q.near);
    EXPECT_NEAR(q.distance, want, 2e-5);  // icosphere faceting at r = 3 cm is 10 µm
    EXPECT_GT(q.normal.dot(dir), 0.999);
  }
  // Deep inside, outside the band, the sign is still known.
  EXPECT_LT(skin.Query(Eigen::Vector3d::Zero()).distance, 0.0);
}

TEST(Skin, ForearmMatchesBruteForce) {
  const TriangleMesh mesh = MakeSkinMesh(Shape("forearm"), ".");
  Skin skin(mesh, 0.002, 0.008);
  EXPECT_TRUE(skin.IsClosed());
  std::mt19937 rng(2);
  // The cylinder part runs from x0 to x1; domes close it.
  const double x0 = -0.13 + 0.021, x1 = 0.13 - 0.038;
  std::uniform_real_distribution<double> ux(x0, x1), uphi(0, 6.283), ud(-0.005, 0.006);
  int checked = 0;
  for (int k = 0; k < 300; ++k) {
    const double x = ux(rng), phi = uphi(rng);
    const double s = (x - x0) / (x1 - x0);
    const double ay = 0.021 + s * 0.017, az = 0.030 + s * 0.015;
    const Eigen::Vector3d surface(x, ay * std::sin(phi), az * std::cos(phi));
    const Eigen::Vector3d outward = Eigen::Vector3d(0, std::sin(phi) / ay, std::cos(phi) / az).normalized();
    const Eigen::Vector3d p = surface + ud(rng) * outward;
    const SkinSample q = skin.Query(p);
    if (!q.near) continue;
    ++checked;
    // Exact near the skin, where particles are; within 1 % deeper inside.
    const double want = BruteForceDistance(mesh, p);
    EXPECT_NEAR(std::abs(q.distance), want, want < 0.002 ? 1e-6 : 0.01 * want) << p.transpose();
  }
  EXPECT_GT(checked, 250);
}

TEST(Skin, AQueryWithAMemoAnswersAsOneWithout) {
  // A particle creeping in small steps (most in the voxel of the last query, some across into the
  // next), jumping now and then, and leaving the band: with its memo the same answer to the bit.
  const TriangleMesh mesh = MakeSkinMesh(Shape("forearm"), ".");
  Skin skin(mesh, 0.002, 0.008);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> step(-0.0004, 0.0004), jump(-0.03, 0.03);
  Eigen::Vector3d p(0.0, 0.026, 0.0);
  SkinVoxelMemo memo;
  int near = 0, far = 0;
  for (int k = 0; k < 3000; ++k) {
    if (k % 100 == 99) p = Eigen::Vector3d(jump(rng), jump(rng), jump(rng));
    else p += Eigen::Vector3d(step(rng), step(rng), step(rng));
    const SkinSample with = skin.Query(p, memo), without = skin.Query(p);
    ASSERT_EQ(with.near, without.near) << p.transpose();
    ASSERT_EQ(with.distance, without.distance) << p.transpose();
    ASSERT_EQ(with.on_rim, without.on_rim);
    if (with.near) {
      ASSERT_EQ(with.normal, without.normal);
      ++near;
    } else {
      ++far;
    }
  }
  EXPECT_GT(near, 1000);
  EXPECT_GT(far, 100);
  // A memo another voxel's query left is taken for that voxel only.
  SkinVoxelMemo stale;
  skin.Query(Eigen::Vector3d(0.0, 0.026, 0.0), stale);
  const Eigen::Vector3d elsewhere(0.05, -0.03, 0.01);
  EXPECT_EQ(skin.Query(elsewhere, stale).distance, skin.Query(elsewhere).distance);
}

TEST(Skin, SlidingTurnsByTheSharpestEdgeAndOnlyValleysClose) {
  // A plane: flat inside, but sliding off its edge turns the closest point round it; blood on
  // either side never closes on it by sliding.
  const Skin plane(MakeSkinMesh(Shape("plane", {0.1, 0.1}), "."), 0.002, 0.008);
  EXPECT_DOUBLE_EQ(plane.SlideTurn(false), 1.0);
  EXPECT_NEAR(plane.SlideTurn(true), 0.0, 1e-6);
  // Convex closed skins: their sharpest ridge, and no valley. The box's edges are right angles.
  const Skin box(MakeSkinMesh(Shape("box", {0.05, 0.05, 0.05}), "."), 0.002, 0.008);
  EXPECT_NEAR(box.SlideTurn(false), 1.0, 1e-6);
  EXPECT_NEAR(box.SlideTurn(true), 0.0, 1e-6);
  const Skin arm(MakeSkinMesh(Shape("forearm"), "."), 0.002, 0.008);
  EXPECT_GT(arm.SlideTurn(false), 0.05);  // 96 faces around, 12 rings over each dome
  EXPECT_LT(arm.SlideTurn(false), 0.2);
  EXPECT_LT(arm.SlideTurn(true), 0.03);   // the tapering quads' diagonals, creased by about 1°
  // An L-shaped prism, one closed mesh, with a re-entrant (valley) edge along z.
  TriangleMesh l;
  const float xs[6] = {0, 0.02f, 0.02f, 0.01f, 0.01f, 0}, ys[6] = {0, 0, 0.01f, 0.01f, 0.02f, 0.02f};
  for (int k = 0; k < 2; ++k) {
    for (int i = 0; i < 6; ++i) l.vertices.emplace_back(xs[i], ys[i], static_cast<float>(k) * 0.02f);
  }
  for (int i = 0; i < 6; ++i) {  // the walls, outward
    const int j = (i + 1) % 6;
    l.triangles.emplace_back(i, j, 6 + j);
    l.triangles.emplace_back(i, 6 + j, 6 + i);
  }
  // The caps: the L as two rectangles, 0-1-2-3-... (z = 0 faces −z, z = 0.02 faces +z).
  const int caps[4][3] = {{0, 3, 1}, {1, 3, 2}, {0, 5, 4}, {0, 4, 3}};
  for (const auto& c : caps) {
    l.triangles.emplace_back(c[0], c[1], c[2]);
    l.triangles.emplace_back(6 + c[0], 6 + c[2], 6 + c[1]);
  }
  const Skin lshape(l, 0.002, 0.008);
  ASSERT_TRUE(lshape.IsClosed());
  EXPECT_NEAR(lshape.SlideTurn(true), 1.0, 1e-6);
  EXPECT_NEAR(lshape.SlideTurn(false), 1.0, 1e-6);
  // Wound inward, a closed skin's valleys are still the ones seen from outside.
  auto inward = [](TriangleMesh m) {
    for (auto& t : m.triangles) std::swap(t[1], t[2]);
    return m;
  };
  EXPECT_NEAR(Skin(inward(l), 0.002, 0.008).SlideTurn(true), 1.0, 1e-6);
  EXPECT_NEAR(Skin(inward(MakeSkinMesh(Shape("box", {0.05, 0.05, 0.05}), ".")), 0.002, 0.008).SlideTurn(true), 0.0, 1e-6);
  // A regular tetrahedron's edges are sharper than a right angle (its faces' normals 109.5°
  // apart, sine 0.94): past one, the closest point turns by up to a right angle.
  TriangleMesh tet;
  tet.vertices = {{0.01f, 0.01f, 0.01f}, {0.01f, -0.01f, -0.01f}, {-0.01f, 0.01f, -0.01f}, {-0.01f, -0.01f, 0.01f}};
  tet.triangles = {{0, 1, 2}, {0, 3, 1}, {0, 2, 3}, {1, 3, 2}};
  const Skin blade(tet, 0.002, 0.008);
  ASSERT_TRUE(blade.IsClosed());
  EXPECT_NEAR(blade.SlideTurn(false), 1.0, 1e-6);
  EXPECT_NEAR(blade.SlideTurn(true), 0.0, 1e-6);
}

TEST(Skin, BadMeshesAreClearErrors) {
  TriangleMesh empty;
  EXPECT_THROW(Skin(empty, 0.002, 0.008), MeshError);
  TriangleMesh flat;
  flat.vertices = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}};
  flat.triangles = {{0, 1, 2}};
  EXPECT_THROW(Skin(flat, 0.002, 0.008), MeshError);
  TriangleMesh huge = MakeSkinMesh(Shape("plane", {0.1, 0.1}), ".");
  for (auto& v : huge.vertices) v *= 1e4f;
  EXPECT_THROW(Skin(huge, 1e-4, 4e-4), MeshError);

  SkinParams missing = Shape("plane");
  missing.mesh = "no_such_mesh.obj";
  EXPECT_THROW(MakeSkinMesh(missing, "/nonexistent"), MeshError);
  const auto garbage = std::filesystem::temp_directory_path() / "bleedsim_garbage.obj";
  std::ofstream(garbage) << "this is not a mesh\n";
  SkinParams bad = Shape("plane");
  bad.mesh = garbage.string();
  EXPECT_THROW(MakeSkinMesh(bad, "."), MeshError);
}

TEST(Skin, ReadsPlyAndStlFiles) {
  // The same unit quad as ASCII PLY and ASCII STL: assimp reads both, all meshes merged.
  const auto ply = std::filesystem::temp_directory_path() / "bleedsim_quad.ply";
  std::ofstream(ply) << "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
                        "property float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n"
                        "-1 0 -1\n1 0 -1\n1 0 1\n-1 0 1\n3 0 3 2\n3 0 2 1\n";
  const auto stl = std::filesystem::temp_directory_path() / "bleedsim_quad.stl";
  std::ofstream(stl) << "solid quad\n"
                        "facet normal 0 1 0\nouter loop\nvertex -1 0 -1\nvertex -1 0 1\nvertex 1 0 1\nendloop\nendfacet\n"
                        "facet normal 0 1 0\nouter loop\nvertex -1 0 -1\nvertex 1 0 1\nvertex 1 0 -1\nendloop\nendfacet\n"
                        "endsolid quad\n";
  for (const auto& path : {ply, stl}) {
    SkinParams p = Shape("plane");
    p.mesh = path.string();
    p.transform.scale = 0.05;
    const TriangleMesh mesh = MakeSkinMesh(p, ".");
    EXPECT_EQ(mesh.triangles.size(), 2u) << path;
    Skin skin(mesh, 0.002, 0.008);
    const SkinSample q = skin.Query({0.01, 0.004, -0.01});
    ASSERT_TRUE(q.near) << path;
    EXPECT_NEAR(q.distance, 0.004, 1e-7) << path;
    EXPECT_NEAR(q.normal.y(), 1.0, 1e-6) << path;
  }
}

TEST(Skin, ReadsObjFilesWithTransform) {
  const auto path = std::filesystem::temp_directory_path() / "bleedsim_quad.obj";
  std::ofstream(path) << "v -1 0 -1\nv 1 0 -1\nv 1 0 1\nv -1 0 1\nf 1 4 3\nf 1 3 2\n";
  SkinParams p = Shape("plane");
  p.mesh = path.string();
  p.transform.scale = 0.05;
  p.transform.translate = {0, 0.01, 0};
  Skin skin(MakeSkinMesh(p, "."), 0.002, 0.008);
  const SkinSample q = skin.Query({0.0, 0.013, 0.0});
  ASSERT_TRUE(q.near);
  EXPECT_NEAR(q.distance, 0.003, 1e-7);
}

}  // namespace
}  // namespace bleedsim
