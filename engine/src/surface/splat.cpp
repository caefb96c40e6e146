// The surface field's splat and φ (splat.h). Both loops take each row of a brick's own points whole
// and do the same arithmetic in the same order, with no fused multiply-add (target "avx2" alone
// has none), so that they give the same sums to the bit.
#include "surface/splat.h"

#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
#include <immintrin.h>
#endif

#include <algorithm>
#include <cmath>

namespace bleedsim::detail {
namespace {

// A row of a brick's points along x: its first point's index and its squared distance dy² + dz²
// from a particle.
struct Row {
  int first;
  float dyz;
};
using Rows = std::array<Row, kSide * kSide>;

// The rows of a brick's own points (j, k < 8) that pass within R of a particle at height py, pz;
// their count.
inline int RowsInReach(const SplatGrid& grid, float py, float pz, Rows& rows) {
  const float ry = (py - grid.lo[1]) * grid.inv_voxel, rz = (pz - grid.lo[2]) * grid.inv_voxel;
  const float reach = grid.r * grid.inv_voxel;
  const int j0 = std::max(0, static_cast<int>(std::ceil(ry - reach)));
  const int j1 = std::min(kBrick - 1, static_cast<int>(std::floor(ry + reach)));
  const int k0 = std::max(0, static_cast<int>(std::ceil(rz - reach)));
  const int k1 = std::min(kBrick - 1, static_cast<int>(std::floor(rz + reach)));
  const float r2 = grid.r * grid.r;
  int n = 0;
  for (int k = k0; k <= k1; ++k) {
    const float dz = grid.g[2][k] - pz;
    for (int j = j0; j <= j1; ++j) {
      const float dy = grid.g[1][j] - py;
      const float dyz = dy * dy + dz * dz;
      if (dyz < r2) rows[n++] = {(k * kSide + j) * kSide, dyz};
    }
  }
  return n;
}

}  // namespace

// Adds a run of particles' weights k = (1 − s²)³ to the sums at a brick's own points. The points
// within R lie in a box of rows along x; each row is taken whole (its 8 own points, the weight
// clamped to 0 beyond R), as the vector version below takes it.
void SplatRunPortable(const Eigen::Vector3f* x, const float* h, std::uint32_t count, const SplatGrid& grid,
                      float* __restrict sums) {
  float* __restrict w = sums;
  float* __restrict wx = w + kPoints;
  float* __restrict wy = wx + kPoints;
  float* __restrict wz = wy + kPoints;
  float* __restrict wh = wz + kPoints;
  Rows rows;
  for (std::uint32_t p = 0; p < count; ++p) {
    const float px = x[p].x(), py = x[p].y(), pz = x[p].z(), hp = h[p];
    const int nrows = RowsInReach(grid, py, pz, rows);
    for (int r = 0; r < nrows; ++r) {
      const auto [row, dyz] = rows[r];
      for (int i = 0; i < kBrick; ++i) {
        const float dx = grid.g[0][i] - px;
        const float q = std::max(0.0f, 1.0f - (dx * dx + dyz) * grid.inv_r2);
        const float kw = q * q * q;
        w[row + i] += kw;
        wx[row + i] += kw * px;
        wy[row + i] += kw * py;
        wz[row + i] += kw * pz;
        wh[row + i] += kw * hp;
      }
    }
  }
}

#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
// The same with a row's 8 own points in one register (and the same arithmetic: no fused
// multiply-add, so both give the same sums to the bit).
__attribute__((target("avx2"))) void SplatRunAvx2(const Eigen::Vector3f* x, const float* h, std::uint32_t count,
                                                  const SplatGrid& grid, float* sums) {
  static_assert(kBrick == 8, "a row's own points are 8, a register");
  float* w = sums;
  float* wx = w + kPoints;
  float* wy = wx + kPoints;
  float* wz = wy + kPoints;
  float* wh = wz + kPoints;
  Rows rows;
  const __m256 gx = _mm256_loadu_ps(grid.g[0].data());
  const __m256 zero = _mm256_setzero_ps(), one = _mm256_set1_ps(1.0f), inv_r2 = _mm256_set1_ps(grid.inv_r2);
  for (std::uint32_t p = 0; p < count; ++p) {
    const float px = x[p].x(), py = x[p].y(), pz = x[p].z(), hp = h[p];
    const int nrows = RowsInReach(grid, py, pz, rows);
    const __m256 dx = _mm256_sub_ps(gx, _mm256_set1_ps(px));
    const __m256 dx2 = _mm256_mul_ps(dx, dx);
    const __m256 vx = _mm256_set1_ps(px), vy = _mm256_set1_ps(py), vz = _mm256_set1_ps(pz), vh = _mm256_set1_ps(hp);
    for (int r = 0; r < nrows; ++r) {
      const auto [row, dyz] = rows[r];
      const __m256 q = _mm256_max_ps(
          zero, _mm256_sub_ps(one, _mm256_mul_ps(_mm256_add_ps(dx2, _mm256_set1_ps(dyz)), inv_r2)));
      const __m256 kw = _mm256_mul_ps(_mm256_mul_ps(q, q), q);
      _mm256_storeu_ps(w + row, _mm256_add_ps(_mm256_loadu_ps(w + row), kw));
      _mm256_storeu_ps(wx + row, _mm256_add_ps(_mm256_loadu_ps(wx + row), _mm256_mul_ps(kw, vx)));
      _mm256_storeu_ps(wy + row, _mm256_add_ps(_mm256_loadu_ps(wy + row), _mm256_mul_ps(kw, vy)));
      _mm256_storeu_ps(wz + row, _mm256_add_ps(_mm256_loadu_ps(wz + row), _mm256_mul_ps(kw, vz)));
      _mm256_storeu_ps(wh + row, _mm256_add_ps(_mm256_loadu_ps(wh + row), _mm256_mul_ps(kw, vh)));
    }
  }
}
#endif

// The same arithmetic in the same order as the vector loop: x̄'s components each a division,
// the squared distance (dx² + dy²) + dz².
void FinishRowsPortable(const float* sums, const SplatGrid& grid, float radius, float far, float* __restrict phi,
                        float* __restrict hard) {
  const float* w = sums;
  const float* wx = w + kPoints;
  const float* wy = wx + kPoints;
  const float* wz = wy + kPoints;
  const float* wh = wz + kPoints;
  for (int k = 0; k < kBrick; ++k) {
    for (int j = 0; j < kBrick; ++j) {
      const int row = (k * kSide + j) * kSide;
      for (int i = 0; i < kBrick; ++i) {
        const int at = row + i;
        if (!(w[at] > 0.0f)) {
          phi[at] = far;
          continue;
        }
        const float dx = grid.g[0][i] - wx[at] / w[at];
        const float dy = grid.g[1][j] - wy[at] / w[at];
        const float dz = grid.g[2][k] - wz[at] / w[at];
        phi[at] = std::sqrt(dx * dx + dy * dy + dz * dz) - radius;
        hard[at] = wh[at] / w[at];
      }
    }
  }
}

#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
__attribute__((target("avx2"))) void FinishRowsAvx2(const float* sums, const SplatGrid& grid, float radius,
                                                    float far, float* phi, float* hard) {
  const float* w = sums;
  const float* wx = w + kPoints;
  const float* wy = wx + kPoints;
  const float* wz = wy + kPoints;
  const float* wh = wz + kPoints;
  const __m256 gx = _mm256_loadu_ps(grid.g[0].data());
  const __m256 zero = _mm256_setzero_ps(), r = _mm256_set1_ps(radius), outside = _mm256_set1_ps(far);
  for (int k = 0; k < kBrick; ++k) {
    const __m256 gz = _mm256_set1_ps(grid.g[2][k]);
    for (int j = 0; j < kBrick; ++j) {
      const int row = (k * kSide + j) * kSide;
      const __m256 sw = _mm256_loadu_ps(w + row);
      const __m256 some = _mm256_cmp_ps(sw, zero, _CMP_GT_OQ);
      const __m256 dx = _mm256_sub_ps(gx, _mm256_div_ps(_mm256_loadu_ps(wx + row), sw));
      const __m256 dy = _mm256_sub_ps(_mm256_set1_ps(grid.g[1][j]), _mm256_div_ps(_mm256_loadu_ps(wy + row), sw));
      const __m256 dz = _mm256_sub_ps(gz, _mm256_div_ps(_mm256_loadu_ps(wz + row), sw));
      const __m256 dxy = _mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy));
      const __m256 d2 = _mm256_add_ps(dxy, _mm256_mul_ps(dz, dz));
      const __m256 value = _mm256_sub_ps(_mm256_sqrt_ps(d2), r);
      _mm256_storeu_ps(phi + row, _mm256_blendv_ps(outside, value, some));
      const __m256 h = _mm256_div_ps(_mm256_loadu_ps(wh + row), sw);
      _mm256_storeu_ps(hard + row, _mm256_blendv_ps(_mm256_loadu_ps(hard + row), h, some));
    }
  }
}
#endif

}  // namespace bleedsim::detail
