// The blood surface: marching cubes on an analytic sphere, particle blobs, the skin contact.
#include "surface/marching_cubes.h"
#include "surface/splat.h"

#include <bleedsim/errors.h>
#include <bleedsim/scene.h>
#include <bleedsim/skin.h>
#include <bleedsim/surface.h>

#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <numbers>
#include <random>
#include <vector>

namespace bleedsim {
namespace {

// Each directed edge once and its reverse once: closed, manifold, consistently oriented.
struct Topology {
  bool closed_oriented = true;
  long euler = 0;
};
Topology Check(const SurfaceMesh& m) {
  std::map<std::pair<std::uint32_t, std::uint32_t>, int> directed;
  for (const auto& t : m.triangles) {
    for (int e = 0; e < 3; ++e) ++directed[{t[e], t[(e + 1) % 3]}];
  }
  Topology out;
  for (const auto& [edge, count] : directed) {
    const auto back = directed.find({edge.second, edge.first});
    if (count != 1 || back == directed.end() || back->second != 1) out.closed_oriented = false;
  }
  const long edges = static_cast<long>(directed.size() / 2);
  out.euler = static_cast<long>(m.vertices.size()) - edges + static_cast<long>(m.triangles.size());
  return out;
}

struct SphereField {
  double radius, voxel;
  void Evaluate(const detail::BrickKey& o, float* phi, float* hard) const {
    for (int k = 0; k < detail::kSide; ++k) {
      for (int j = 0; j < detail::kSide; ++j) {
        for (int i = 0; i < detail::kSide; ++i) {
          const Eigen::Vector3d p(double(o[0] + i), double(o[1] + j), double(o[2] + k));
          const int at = (k * detail::kSide + j) * detail::kSide + i;
          phi[at] = static_cast<float>((p * voxel).norm() - radius);
          hard[at] = 0.5f;
        }
      }
    }
  }
};

TEST(Surface, MarchingCubesOnASphereIsClosedWithItsAreaAndVolume) {
  const double r = 0.01, voxel = 0.0005;
  std::vector<detail::BrickKey> bricks;
  for (int z = -4; z < 4; ++z) {
    for (int y = -4; y < 4; ++y) {
      for (int x = -4; x < 4; ++x) bricks.push_back({x, y, z});
    }
  }
  const SurfaceMesh m = detail::MarchBricks(bricks, voxel, SphereField{r, voxel});
  ASSERT_GT(m.triangles.size(), 1000u);
  const Topology t = Check(m);
  EXPECT_TRUE(t.closed_oriented);
  EXPECT_EQ(t.euler, 2);
  const double area = 4.0 * std::numbers::pi * r * r, volume = 4.0 / 3.0 * std::numbers::pi * r * r * r;
  EXPECT_NEAR(m.Area(), area, 0.02 * area);
  EXPECT_NEAR(m.Volume(), volume, 0.02 * volume);
  for (std::size_t i = 0; i < m.vertices.size(); ++i) {
    EXPECT_NEAR(m.vertices[i].norm(), r, 0.02 * r);
    EXPECT_GT(m.normals[i].dot(m.vertices[i].normalized()), 0.99f);
    EXPECT_FLOAT_EQ(m.hardening[i], 0.5f);
  }
  std::cout << "sphere: " << m.triangles.size() << " triangles, area " << 100 * (m.Area() / area - 1)
            << " %, volume " << 100 * (m.Volume() / volume - 1) << " %\n";
}

// The built-in plane skin (y = 0) with a field of voxel dx and a 6 mm band.
std::unique_ptr<const Skin> PlaneSkin(double dx) {
  SkinParams sp;
  sp.enabled = true;
  sp.shape = "plane";
  return std::make_unique<const Skin>(MakeSkinMesh(sp, "."), dx, 0.006);
}

std::vector<Eigen::Vector3d> Block(int n, double dx, const Eigen::Vector3d& corner) {
  std::vector<Eigen::Vector3d> x;
  for (int k = 0; k < n; ++k) {
    for (int j = 0; j < n; ++j) {
      for (int i = 0; i < n; ++i) x.push_back(corner + dx * Eigen::Vector3d(i + 0.5, j + 0.5, k + 0.5));
    }
  }
  return x;
}

TEST(Surface, ABlobOfParticlesMeshesClosedAndOutward) {
  const double dx = 0.001;
  for (int smoothing : {0, 2}) {
    SurfaceOptions o{0.5 * dx, 0.75 * dx, 2 * dx, smoothing, 0.0};
    const auto x = Block(10, dx, Eigen::Vector3d(-0.0051, 0.0003, -0.0047));  // off the grid
    std::vector<float> hard(x.size());
    for (std::size_t i = 0; i < x.size(); ++i) hard[i] = x[i].y() > 0.005 ? 1.0f : 0.0f;
    const SurfaceMesh m = ExtractSurface(x, hard, o);
    const Topology t = Check(m);
    EXPECT_TRUE(t.closed_oriented) << "smoothing " << smoothing;
    EXPECT_EQ(t.euler, 2) << "smoothing " << smoothing;
    // The blob's volume: the block's, give or take the rounded edges and the radius.
    EXPECT_GT(m.Volume(), 0.8e-6) << "smoothing " << smoothing;
    EXPECT_LT(m.Volume(), 1.6e-6) << "smoothing " << smoothing;
    // Hardening comes from the particles: top vertices hard, bottom ones fresh.
    for (std::size_t i = 0; i < m.vertices.size(); ++i) {
      if (m.vertices[i].y() > 0.009) {
        EXPECT_GT(m.hardening[i], 0.9f);
      } else if (m.vertices[i].y() < 0.001) {
        EXPECT_LT(m.hardening[i], 0.1f);
      }
    }
  }
  // Two blobs far apart: two closed parts, Euler characteristic 4.
  auto x = Block(5, dx, Eigen::Vector3d::Zero());
  const auto y = Block(5, dx, Eigen::Vector3d(0.02, 0, 0));
  x.insert(x.end(), y.begin(), y.end());
  const SurfaceMesh two = ExtractSurface(x, {}, SurfaceOptions{0.5 * dx, 0.75 * dx, 2 * dx, 0, 0.0});
  EXPECT_EQ(Check(two).euler, 4);
  EXPECT_TRUE(Check(two).closed_oriented);
  // And a metre apart on each axis (too far for one grid of bricks over both: the bricks are
  // sorted instead): the near one's mesh first, as it is alone, then the far one's.
  const auto near = Block(5, dx, Eigen::Vector3d::Zero());
  auto pair = near;
  const auto far = Block(5, dx, Eigen::Vector3d(1.0, 1.0, 1.0));
  pair.insert(pair.end(), far.begin(), far.end());
  const SurfaceOptions o{0.5 * dx, 0.75 * dx, 2 * dx, 0, 0.0};
  const SurfaceMesh alone = ExtractSurface(near, {}, o), apart = ExtractSurface(pair, {}, o);
  EXPECT_EQ(Check(apart).euler, 4);
  EXPECT_TRUE(Check(apart).closed_oriented);
  ASSERT_EQ(apart.vertices.size(), 2 * alone.vertices.size());
  ASSERT_EQ(apart.triangles.size(), 2 * alone.triangles.size());
  for (std::size_t v = 0; v < alone.vertices.size(); ++v) ASSERT_EQ(apart.vertices[v], alone.vertices[v]) << v;
  for (std::size_t t = 0; t < alone.triangles.size(); ++t) ASSERT_EQ(apart.triangles[t], alone.triangles[t]) << t;
}

void ExpectSameMesh(const SurfaceMesh& a, const SurfaceMesh& b) {
  ASSERT_EQ(a.vertices.size(), b.vertices.size());
  ASSERT_EQ(a.triangles, b.triangles);
  for (std::size_t i = 0; i < a.vertices.size(); ++i) {
    ASSERT_EQ(a.vertices[i], b.vertices[i]) << i;
    ASSERT_EQ(a.normals[i], b.normals[i]) << i;
    ASSERT_EQ(a.hardening[i], b.hardening[i]) << i;
  }
}

TEST(Surface, TheSplatsAndFieldsVectorLoopsGiveThePortableLoopsValues) {
#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
  if (!detail::CpuHasAvx2()) GTEST_SKIP() << "this CPU has no AVX2";
  // Runs of particles in and around a brick (some beyond its reach, some on its faces and
  // corners), splatted onto sums already holding others': both loops add the same bits.
  std::mt19937 rng(7);
  const double voxel = 0.0005, support = 0.002;
  std::uniform_real_distribution<float> u(-0.003f, 0.007f), hardness(0.0f, 1.0f);
  detail::SplatGrid grid;
  grid.r = static_cast<float>(support);
  grid.inv_r2 = static_cast<float>(1.0 / (support * support));
  grid.inv_voxel = static_cast<float>(1.0 / voxel);
  for (int a = 0; a < 3; ++a) {
    grid.lo[a] = 0.0f;
    for (int i = 0; i < detail::kSide; ++i) grid.g[a][i] = static_cast<float>(i * voxel);
  }
  for (const std::uint32_t count : {1u, 7u, 8u, 9u, 64u, 300u}) {
    std::vector<Eigen::Vector3f> x(count);
    std::vector<float> h(count);
    for (std::uint32_t p = 0; p < count; ++p) {
      x[p] = Eigen::Vector3f(u(rng), u(rng), u(rng));
      h[p] = hardness(rng);
    }
    x[0] = Eigen::Vector3f(0.0f, 0.004f, 0.002f);  // on two faces of the brick
    std::vector<float> portable(5 * detail::kPoints), vector(5 * detail::kPoints);
    for (std::size_t k = 0; k < portable.size(); ++k) portable[k] = vector[k] = 1e-3f * float(k % 17);
    detail::SplatRunPortable(x.data(), h.data(), count, grid, portable.data());
    detail::SplatRunAvx2(x.data(), h.data(), count, grid, vector.data());
    std::size_t touched = 0;
    for (std::size_t k = 0; k < portable.size(); ++k) {
      ASSERT_EQ(portable[k], vector[k]) << count << " particles, sum " << k;
      touched += portable[k] != 1e-3f * float(k % 17);
    }
    EXPECT_GT(touched, 0u) << count;  // the test splatted something
    // And φ and hardening from those sums (Σw zeroed at some points: far there, the hardening
    // left as it was), the same bits in both.
    for (std::size_t k = 0; k < detail::kPoints; ++k) {
      if (k % 5 == 0) portable[k] = 0.0f;
    }
    const float radius = 0.00075f, far = static_cast<float>(support);
    std::vector<float> phi_p(detail::kPoints, -1.0f), phi_v(detail::kPoints, -1.0f);
    std::vector<float> hard_p(detail::kPoints, 0.25f), hard_v(detail::kPoints, 0.25f);
    detail::FinishRowsPortable(portable.data(), grid, radius, far, phi_p.data(), hard_p.data());
    detail::FinishRowsAvx2(portable.data(), grid, radius, far, phi_v.data(), hard_v.data());
    std::size_t empty = 0;
    for (int k = 0; k < detail::kBrick; ++k) {
      for (int j = 0; j < detail::kBrick; ++j) {
        for (int i = 0; i < detail::kBrick; ++i) {
          const int at = (k * detail::kSide + j) * detail::kSide + i;
          ASSERT_EQ(phi_p[at], phi_v[at]) << count << " particles, point " << at;
          ASSERT_EQ(hard_p[at], hard_v[at]) << count << " particles, point " << at;
          if (portable[at] > 0.0f) {
            EXPECT_TRUE(std::isfinite(phi_p[at]));
            continue;
          }
          ++empty;
          EXPECT_EQ(phi_p[at], far);
          EXPECT_EQ(hard_p[at], 0.25f);
        }
      }
    }
    EXPECT_GT(empty, 0u);
    EXPECT_EQ(phi_p[detail::kBrick], -1.0f);  // a far face's point: not its own, left alone
  }
#else
  GTEST_SKIP() << "no AVX2 loops on this target";
#endif
}

TEST(Surface, TheFieldCacheReusesStillBricksAndChangesNothing) {
  // A slab of scab 3 cm long with a blob of blood moving at one end, in the air and lying on a
  // skin (which clips φ, from the skin queries the cache keeps): the bricks that only the scab
  // reaches are taken from the last extraction, and the mesh is the one built afresh, to the
  // bit, whatever the particles' order.
  const double dx = 0.001;
  const auto plane = PlaneSkin(dx);
  for (const Skin* skin : {static_cast<const Skin*>(nullptr), plane.get()}) {
    const SurfaceOptions o{0.5 * dx, 0.75 * dx, 2 * dx, 2, 0.0};
    std::vector<Eigen::Vector3d> x;
    for (int i = 0; i < 30; ++i) {
      for (int k = 0; k < 8; ++k) {
        for (int j = 0; j < 2; ++j) x.emplace_back(dx * (i + 0.3), dx * (j + 0.5), dx * (k + 0.2));
      }
    }
    const std::size_t scab = x.size();
    const auto blob = Block(4, dx, Eigen::Vector3d(0.001, 0.0025, 0.002));
    x.insert(x.end(), blob.begin(), blob.end());
    std::vector<float> hard(x.size(), 0.0f);
    for (std::size_t i = 0; i < scab; ++i) hard[i] = 1.0f;
    SurfaceFieldCache cache;
    const SurfaceMesh first = ExtractSurface(x, hard, o, skin, &cache);
    ExpectSameMesh(first, ExtractSurface(x, hard, o, skin));
    EXPECT_EQ(cache.Reused(), 0u);
    // On the skin the blood stops at it (skin_overlap 0: the clip is at work); in the air the
    // slab's underside reaches a quarter spacing below y = 0.
    float lowest = 1.0f;
    for (const auto& v : first.vertices) lowest = std::min(lowest, v.y());
    if (skin) EXPECT_GT(lowest, -0.1 * dx);
    else EXPECT_LT(lowest, -0.2 * dx);
    for (int frame = 1; frame <= 3; ++frame) {
      for (std::size_t i = scab; i < x.size(); ++i) x[i] += Eigen::Vector3d(0.0003, -0.0001, 0.0002);
      // Reversed order, as after the store's sort: the same particles, other indices.
      std::vector<Eigen::Vector3d> xr(x.rbegin(), x.rend());
      std::vector<float> hr(hard.rbegin(), hard.rend());
      const SurfaceMesh cached = ExtractSurface(frame % 2 ? xr : x, frame % 2 ? hr : hard, o, skin, &cache);
      ExpectSameMesh(cached, ExtractSurface(x, hard, o, skin));
      EXPECT_GT(cache.Reused(), cache.Bricks() / 2) << frame;  // the far end of the slab
      EXPECT_LT(cache.Reused(), cache.Bricks()) << frame;      // the blob's bricks are new
      // Of those, the ones whose neighbours above are reused too keep their vertices and
      // triangles (the marching's work) as well.
      EXPECT_GT(cache.MeshKept(), cache.Bricks() / 4) << frame;
      EXPECT_LE(cache.MeshKept(), cache.Reused()) << frame;
    }
    // Marked still, the scab's share of the field is kept apart: the mesh is the one built
    // afresh with the same marks to the bit, and the one without marks but for float rounding,
    // also in the frame where part of the blob stops and joins the still ones.
    std::vector<std::uint8_t> still(x.size(), 0);
    for (std::size_t i = 0; i < scab; ++i) still[i] = 1;
    SurfaceFieldCache kept;
    for (int frame = 0; frame <= 3; ++frame) {
      if (frame == 3) {
        for (std::size_t i = scab; i < scab + 16; ++i) still[i] = 1;
      } else {
        for (std::size_t i = scab; i < x.size(); ++i) {
          if (!still[i]) x[i] += Eigen::Vector3d(0.0003, -0.0001, 0.0002);
        }
      }
      std::vector<Eigen::Vector3d> xr(x.rbegin(), x.rend());
      std::vector<float> hr(hard.rbegin(), hard.rend());
      std::vector<std::uint8_t> sr(still.rbegin(), still.rend());
      const SurfaceMesh cached = frame % 2 ? ExtractSurface(xr, hr, o, skin, &kept, &sr)
                                           : ExtractSurface(x, hard, o, skin, &kept, &still);
      ExpectSameMesh(cached, ExtractSurface(x, hard, o, skin, nullptr, &still));
      const SurfaceMesh plain = ExtractSurface(x, hard, o, skin);
      ASSERT_EQ(cached.triangles, plain.triangles) << frame;
      for (std::size_t v = 0; v < plain.vertices.size(); ++v) {
        ASSERT_LT((cached.vertices[v] - plain.vertices[v]).norm(), 1e-4 * dx) << frame;
      }
      if (frame > 0 && frame < 3) {
        EXPECT_GT(kept.Reused(), kept.Bricks() / 2) << frame;
        EXPECT_GT(kept.ReusedStill(), 0u) << frame;  // the bricks where the blob meets the slab
      }
    }
    const std::vector<std::uint8_t> short_marks(x.size() - 1, 1);
    EXPECT_THROW(ExtractSurface(x, hard, o, skin, &kept, &short_marks), InputError);
    // Another radius (the same bricks, the same particles): nothing is reused.
    SurfaceOptions coarse = o;
    coarse.radius = 0.8 * dx;
    ExpectSameMesh(ExtractSurface(x, hard, coarse, skin, &cache), ExtractSurface(x, hard, coarse, skin));
    EXPECT_EQ(cache.Reused(), 0u);
    EXPECT_EQ(cache.MeshKept(), 0u);
  }
}

TEST(Surface, AMeshHandedBackIsRebuiltInItsBuffersTheSame) {
  // A large blob's mesh handed back, then a small one's built in its buffers: the small mesh is
  // the one built afresh (no vertex or triangle left over from the large one).
  const double dx = 0.001;
  const SurfaceOptions o{0.5 * dx, 0.75 * dx, 2 * dx, 2, 0.0};
  const auto large = Block(8, dx, Eigen::Vector3d::Zero());
  const auto small = Block(3, dx, Eigen::Vector3d(0.0002, 0.0001, 0.0003));
  SurfaceFieldCache cache;
  SurfaceMesh big = ExtractSurface(large, {}, o, nullptr, &cache);
  const std::size_t big_vertices = big.vertices.size();
  cache.Recycle(std::move(big));
  const SurfaceMesh rebuilt = ExtractSurface(small, {}, o, nullptr, &cache);
  ExpectSameMesh(rebuilt, ExtractSurface(small, {}, o));
  EXPECT_LT(rebuilt.vertices.size(), big_vertices / 2);
  EXPECT_EQ(rebuilt.normals.size(), rebuilt.vertices.size());
  EXPECT_EQ(rebuilt.hardening.size(), rebuilt.vertices.size());
}

TEST(Surface, BloodOnTheSkinReachesIntoItAndStops) {
  const double dx = 0.001;
  const auto plane = PlaneSkin(dx);
  const Skin& skin = *plane;
  // A film one particle thick, half a spacing above the plane, as the skin holds it.
  std::vector<Eigen::Vector3d> x;
  for (int i = 0; i < 10; ++i) {
    for (int k = 0; k < 10; ++k) x.emplace_back(dx * (i + 0.3), 0.5 * dx, dx * (k + 0.2));
  }
  const double overlap = 0.25 * dx;
  const SurfaceMesh m = ExtractSurface(x, {}, SurfaceOptions{0.5 * dx, 0.75 * dx, 2 * dx, 0, overlap}, &skin);
  ASSERT_FALSE(m.triangles.empty());
  float lowest = 1, highest = -1;
  for (const auto& v : m.vertices) {
    lowest = std::min(lowest, v.y());
    highest = std::max(highest, v.y());
  }
  EXPECT_NEAR(lowest, -overlap, 0.1 * dx);  // under the skin, not on it: no gap, no z-fight
  EXPECT_GT(highest, 1.0 * dx);
  EXPECT_TRUE(Check(m).closed_oriented);
}

}  // namespace
}  // namespace bleedsim

namespace bleedsim {
namespace {

SurfaceMesh BlobMesh() {
  const double dx = 0.001;
  const auto x = Block(6, dx, Eigen::Vector3d(0.0, 0.0005, 0.0));
  std::vector<float> hard(x.size(), 0.25f);
  return ExtractSurface(x, hard, SurfaceOptions{0.5 * dx, 0.75 * dx, 2 * dx, 2, 0.0});
}

std::string Slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

TEST(Surface, ExportsReadBackWithTheirAttributes) {
  const SurfaceMesh m = BlobMesh();
  ASSERT_GT(m.vertices.size(), 100u);
  const auto dir = std::filesystem::temp_directory_path() / "bleedsim_exports";
  std::filesystem::create_directories(dir);
  for (const char* ext : {"ply", "obj", "glb"}) {
    const auto path = dir / (std::string("frame_0001.") + ext);
    WriteSurface(path.string(), ParseMeshFormat(ext), m, nullptr);
    Assimp::Importer importer;
    const aiScene* scene = importer.ReadFile(path.string(), aiProcess_JoinIdenticalVertices);
    ASSERT_NE(scene, nullptr) << ext << ": " << importer.GetErrorString();
    ASSERT_EQ(scene->mNumMeshes, 1u) << ext;
    const aiMesh* mesh = scene->mMeshes[0];
    EXPECT_EQ(mesh->mNumFaces, m.triangles.size()) << ext;
    EXPECT_EQ(mesh->mNumVertices, m.vertices.size()) << ext;
    EXPECT_TRUE(mesh->HasNormals()) << ext;
    if (std::string(ext) != "ply") {
      ASSERT_TRUE(mesh->HasVertexColors(0)) << ext;
      EXPECT_GT(mesh->mColors[0][0].r, 2.0f * mesh->mColors[0][0].g) << ext << ": blood is red";
    }
  }
  // What assimp does not read: PLY's hardening property and glTF's _HARDENING attribute.
  const std::string ply = Slurp(dir / "frame_0001.ply");
  EXPECT_NE(ply.find("property float hardening"), std::string::npos);
  const std::string glb = Slurp(dir / "frame_0001.glb");
  const auto json_len = *reinterpret_cast<const std::uint32_t*>(glb.data() + 12);
  const auto gltf = nlohmann::json::parse(glb.substr(20, json_len));
  const int accessor = gltf["meshes"][0]["primitives"][0]["attributes"]["_HARDENING"].get<int>();
  EXPECT_EQ(gltf["accessors"][accessor]["count"].get<std::size_t>(), m.vertices.size());
  EXPECT_THROW(ParseMeshFormat("fbx"), InputError);
}

TEST(Surface, PovRayRendersBloodColouredPixels) {
  const auto dir = std::filesystem::temp_directory_path() / "bleedsim_pov";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  SkinParams sp;
  sp.enabled = true;
  sp.shape = "plane";
  sp.size = {0.02, 0.02};
  const TriangleMesh skin = MakeSkinMesh(sp, ".");
  for (const char* palette : {"1", "0"}) {
    WriteSurface((dir / "frame_0001.pov").string(), MeshFormat::kPov, BlobMesh(), &skin);
    const auto ppm = dir / (std::string("out") + palette + ".ppm");
    const std::string cmd = "cd '" + dir.string() + "' && povray +Iframe_0001.pov +O'" + ppm.string() +
                            "' +W64 +H48 +FP8 -D Declare=Palette=" + palette + " > povray.log 2>&1";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << Slurp(dir / "povray.log");
    // Binary PPM: "P6\n64 48\n255\n" then RGB bytes.
    const std::string img = Slurp(ppm);
    ASSERT_EQ(img.substr(0, 2), "P6");
    const std::size_t start = img.size() - 64 * 48 * 3;
    int red = 0;
    for (std::size_t p = start; p + 2 < img.size(); p += 3) {
      const int r = static_cast<unsigned char>(img[p]), g = static_cast<unsigned char>(img[p + 1]),
                b = static_cast<unsigned char>(img[p + 2]);
      // Blood in either palette: red to blue, with little green (unlike skin and background).
      if (std::max(r, b) > 40 && 2 * g < std::max(r, b)) ++red;
    }
    EXPECT_GT(red, 20) << "palette " << palette << ": no blood-coloured pixels";
  }
}

}  // namespace
}  // namespace bleedsim
