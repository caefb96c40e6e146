// Helpers of the pair loops that run eight pairs at a time in AVX2 float lanes (DFSPH's factor
// pass, the equations of state's force, the explicit viscosity, surface tension's force, the
// implicit viscosity's preconditioner, the CFL pass).
#pragma once

#include "core/cpu.h"
#include "sim/sim_state.h"

#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
#include <immintrin.h>

#include <Eigen/Core>

#include <cstddef>
#include <cstdint>

namespace bleedsim::detail {

/// @brief Whether a stage's pair loop may take the pairs eight at a time in AVX2 lanes on the
/// pressure stage's pair lengths and offsets: they are this step's, no axis wraps (the lanes take
/// no minimum image) and the CPU has AVX2.
inline bool PairLanesUsable(const SimState& s) {
  return s.PairDeltasCurrent() && !s.grid.AnyPeriodic() && CpuHasAvx2() && s.ps.Size() > 0;
}

/// @brief Eight neighbour indices from a list of either width, as 32-bit lanes.
__attribute__((target("avx2"))) inline __m256i LoadIndices(const std::uint16_t* j) {
  return _mm256_cvtepu16_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(j)));
}
__attribute__((target("avx2"))) inline __m256i LoadIndices(const std::uint32_t* j) {
  return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(j));
}

/// @brief Neighbour indices c … c + 7 of a list of m (c < m), and in `live` the lanes that hold
/// one: past the list's end a lane repeats j[0], an index that can be gathered at.
template <class Index>
__attribute__((target("avx2"))) inline __m256i LoadLiveIndices(const Index* j, std::size_t c, std::size_t m,
                                                              __m256i& live) {
  const int count = static_cast<int>(m - c < 8 ? m - c : 8);
  live = _mm256_cmpgt_epi32(_mm256_set1_epi32(count), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
  if (count == 8) return LoadIndices(j + c);
  alignas(32) std::uint32_t tail[8];
  for (int l = 0; l < 8; ++l) tail[l] = j[l < count ? c + l : 0];
  return _mm256_load_si256(reinterpret_cast<const __m256i*>(tail));
}

/// @brief Writes the lanes of v that LoadLiveIndices(j, c, m, ·) marked live to out[c …]: a plain
/// store for a full eight (AVX2's masked store is many times slower on some CPUs).
__attribute__((target("avx2"))) inline void StoreLive(float* out, std::size_t c, std::size_t m, __m256 v) {
  if (c + 8 <= m) {
    _mm256_storeu_ps(out + c, v);
    return;
  }
  alignas(32) float lanes[8];
  _mm256_store_ps(lanes, v);
  for (std::size_t l = 0; c + l < m; ++l) out[c + l] = lanes[l];
}

/// @brief Reads out[c …] into the live lanes (zero past m), as StoreLive wrote them.
__attribute__((target("avx2"))) inline __m256 LoadLive(const float* in, std::size_t c, std::size_t m,
                                                       __m256i live) {
  return c + 8 <= m ? _mm256_loadu_ps(in + c) : _mm256_maskload_ps(in + c, live);
}

/// @brief Pairs k … k + 7 of a list of m: their neighbours' indices and the pairs' lengths, the
/// last partial eight padded with empty pairs (index 0, length 0).
template <class Index>
__attribute__((target("avx2"))) inline void LoadPairs(const Index* j, const float* len, std::size_t k, std::size_t m,
                                                      __m256i& idx, __m256& l) {
  if (k + 8 <= m) {
    idx = LoadIndices(j + k);
    l = _mm256_loadu_ps(len + k);
    return;
  }
  alignas(32) std::uint32_t tail_j[8] = {};
  alignas(32) float tail_len[8] = {};
  for (std::size_t c = k; c < m; ++c) {
    tail_j[c - k] = j[c];
    tail_len[c - k] = len[c];
  }
  idx = _mm256_load_si256(reinterpret_cast<const __m256i*>(tail_j));
  l = _mm256_load_ps(tail_len);
}

/// @brief As LoadPairs, with the pairs' offsets x_i − x_j by axis (SimState::pair_delta from the
/// particle's first pair), padded with zeros.
template <class Index>
__attribute__((target("avx2"))) inline void LoadPairs(const Index* j, const float* len, const float* const* delta,
                                                      std::size_t k, std::size_t m, __m256i& idx, __m256& l,
                                                      __m256 (&r)[3]) {
  LoadPairs(j, len, k, m, idx, l);
  if (k + 8 <= m) {
    for (int a = 0; a < 3; ++a) r[a] = _mm256_loadu_ps(delta[a] + k);
    return;
  }
  alignas(32) float tail[3][8] = {};
  for (std::size_t c = k; c < m; ++c) {
    for (int a = 0; a < 3; ++a) tail[a][c - k] = delta[a][c];
  }
  for (int a = 0; a < 3; ++a) r[a] = _mm256_load_ps(tail[a]);
}

/// @brief The sum of the four lanes.
__attribute__((target("avx2"))) inline float HorizontalSum(__m128 v) {
  const __m128 s2 = _mm_add_ps(v, _mm_movehl_ps(v, v));
  return _mm_cvtss_f32(_mm_add_ss(s2, _mm_shuffle_ps(s2, s2, 1)));
}

/// @brief The sum of the eight lanes.
__attribute__((target("avx2"))) inline float HorizontalSum(__m256 v) {
  return HorizontalSum(_mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1)));
}

/// @brief The first three (or all four) lanes of eight rows of four floats, by axis: rows l and
/// l + 4 share a register (low and high half), and the 4×4 transpose then runs per half.
template <int kLanes>
__attribute__((target("avx2"))) inline void RowsByAxis(const __m128 (&row)[8], __m256 (&out)[kLanes]) {
  static_assert(kLanes == 3 || kLanes == 4);
  const __m256 r0 = _mm256_set_m128(row[4], row[0]), r1 = _mm256_set_m128(row[5], row[1]);
  const __m256 r2 = _mm256_set_m128(row[6], row[2]), r3 = _mm256_set_m128(row[7], row[3]);
  const __m256 t0 = _mm256_unpacklo_ps(r0, r1), t1 = _mm256_unpackhi_ps(r0, r1);
  const __m256 t2 = _mm256_unpacklo_ps(r2, r3), t3 = _mm256_unpackhi_ps(r2, r3);
  out[0] = _mm256_shuffle_ps(t0, t2, 0x44);
  out[1] = _mm256_shuffle_ps(t0, t2, 0xEE);
  out[2] = _mm256_shuffle_ps(t1, t3, 0x44);
  if constexpr (kLanes == 4) out[3] = _mm256_shuffle_ps(t1, t3, 0xEE);
}

/// @brief x_i − x_j by axis for eight neighbours, taken in double and rounded to float (as the
/// portable loops round Delta()): each row's three doubles in one masked load, less x_i, rounded
/// to four floats, then transposed. (On some CPUs, AMD's Zen, gathers cost more than the loads
/// they replace; the doubles' scalar loads took half as many instructions again.)
__attribute__((target("avx2"))) inline void OffsetsByRows(const double* x, __m256i idx, const Eigen::Vector3d& xi,
                                                          __m256 (&r)[3]) {
  alignas(32) std::uint32_t j[8];
  _mm256_store_si256(reinterpret_cast<__m256i*>(j), idx);
  const __m256i three = _mm256_setr_epi64x(-1, -1, -1, 0);
  const __m256d xi4 = _mm256_maskload_pd(xi.data(), three);
  __m128 rows[8];
  for (int l = 0; l < 8; ++l) {
    rows[l] = _mm256_cvtpd_ps(_mm256_sub_pd(xi4, _mm256_maskload_pd(x + 3 * std::size_t{j[l]}, three)));
  }
  RowsByAxis(rows, r);
}

/// @brief The first three of four floats a row (rows[4j …]) for eight rows j, by axis: eight
/// row loads and a transpose instead of three gathers.
template <int kLanes>
__attribute__((target("avx2"))) inline void LoadRows4(const float* rows, __m256i idx, __m256 (&out)[kLanes]) {
  static_assert(kLanes == 3 || kLanes == 4);
  alignas(32) std::uint32_t j[8];
  _mm256_store_si256(reinterpret_cast<__m256i*>(j), idx);
  __m128 row[8];
  for (int l = 0; l < 8; ++l) row[l] = _mm_loadu_ps(rows + 4 * std::size_t{j[l]});
  RowsByAxis(row, out);
}

/// @brief Eight rows of four floats (x, y, z, 0) from three vectors by axis, LoadRows4's inverse:
/// rows[l] for lane l, built by a transpose instead of lane by lane.
__attribute__((target("avx2"))) inline void TransposeRows4(__m256 x, __m256 y, __m256 z, __m128 (&rows)[8]) {
  const __m256 zero = _mm256_setzero_ps();
  const __m256 t0 = _mm256_unpacklo_ps(x, y), t1 = _mm256_unpackhi_ps(x, y);
  const __m256 t2 = _mm256_unpacklo_ps(z, zero), t3 = _mm256_unpackhi_ps(z, zero);
  const __m256 r[4] = {_mm256_shuffle_ps(t0, t2, 0x44), _mm256_shuffle_ps(t0, t2, 0xEE),
                       _mm256_shuffle_ps(t1, t3, 0x44), _mm256_shuffle_ps(t1, t3, 0xEE)};
  for (int l = 0; l < 4; ++l) {
    rows[l] = _mm256_castps256_ps128(r[l]);
    rows[l + 4] = _mm256_extractf128_ps(r[l], 1);
  }
}

}  // namespace bleedsim::detail
#endif
