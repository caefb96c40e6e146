// The surface field's splat (a run of particles' kernel weights added to a brick's points) and φ
// from the sums, each in a portable loop and, where the CPU has AVX2, eight points to a register.
#pragma once

#include "core/cpu.h"
#include "surface/marching_cubes.h"

#include <Eigen/Core>

#include <array>
#include <cstdint>

namespace bleedsim::detail {

/// @brief A brick's points along each axis, and the kernel's reach.
struct SplatGrid {
  std::array<std::array<float, kSide>, 3> g;
  std::array<float, 3> lo;
  float r, inv_r2, inv_voxel;
};

/// @brief Adds the weights k = (1 − s²)³ of `count` particles at x (hardening h) to the sums at a
/// brick's own points (i, j, k < 8: those on its far faces are its neighbours' own, and the
/// marching takes them from there): Σw, Σw·x, Σw·y, Σw·z, Σw·h, kPoints floats each, one after
/// the other. The far faces' sums are left as they are.
void SplatRunPortable(const Eigen::Vector3f* x, const float* h, std::uint32_t count, const SplatGrid& grid,
                      float* sums);
#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
/// @brief The same with AVX2 (call only where CpuHasAvx2()): the same sums to the bit.
void SplatRunAvx2(const Eigen::Vector3f* x, const float* h, std::uint32_t count, const SplatGrid& grid,
                  float* sums);
#endif

/// @brief φ = |p − x̄| − radius and hardening Σw·h / Σw at a brick's own points from the sums
/// (x̄ = Σw·x / Σw); φ = `far` where Σw = 0, the hardening left as it is there.
void FinishRowsPortable(const float* sums, const SplatGrid& grid, float radius, float far, float* phi, float* hard);
#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
/// @brief The same with AVX2 (call only where CpuHasAvx2()), a row of 8 points to a register:
/// the same values to the bit.
void FinishRowsAvx2(const float* sums, const SplatGrid& grid, float radius, float far, float* phi, float* hard);
#endif

}  // namespace bleedsim::detail
