// Property tests of the [MCG03] kernels: normalisation, symmetry, support, derivatives.
#include "sph/kernels.h"
#include "sph/wall_tables.h"

#include <gtest/gtest.h>

#include <numbers>

namespace bleedsim::detail {
namespace {

constexpr double kH = 0.002;

// The kernels' own functions, for finite differences: spiky and viscosity of [MCG03].
double Spiky(double r) { return r < kH ? 15.0 / (std::numbers::pi * std::pow(kH, 6)) * std::pow(kH - r, 3) : 0.0; }
double Visc(double r) {
  if (r >= kH) return 0.0;
  return 15.0 / (2 * std::numbers::pi * std::pow(kH, 3)) *
         (-r * r * r / (2 * kH * kH * kH) + r * r / (kH * kH) + kH / (2 * r) - 1);
}

// Midpoint-rule integral of f over the kernel's support on an n³ grid.
template <class F>
double Integrate(F f, int n = 80) {
  const double step = 2 * kH / n;
  double sum = 0;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k) {
        const Eigen::Vector3d r(-kH + (i + 0.5) * step, -kH + (j + 0.5) * step, -kH + (k + 0.5) * step);
        sum += f(r);
      }
  return sum * step * step * step;
}

TEST(Kernels, Poly6IsNormalisedNonNegativeAndCompact) {
  KernelsMueller2003 w(kH);
  EXPECT_NEAR(Integrate([&](const Eigen::Vector3d& r) { return w.Poly6(r.squaredNorm()); }), 1.0, 2e-3);
  for (double q = 0; q <= 1.5; q += 0.01) EXPECT_GE(w.Poly6(q * q * kH * kH), 0.0);
  EXPECT_EQ(w.Poly6(kH * kH), 0.0);
  EXPECT_EQ(w.Poly6(1.01 * kH * kH), 0.0);
  EXPECT_EQ(w.ViscLaplacian(kH * kH * 1.0001), 0.0);
  EXPECT_EQ(w.SpikyGrad(Eigen::Vector3d(kH, 0, 0), kH * kH).norm(), 0.0);
}

TEST(Kernels, SpikyAndViscosityKernelsAreNormalised) {
  EXPECT_NEAR(Integrate([](const Eigen::Vector3d& r) { return Spiky(r.norm()); }), 1.0, 3e-3);
  EXPECT_NEAR(Integrate([](const Eigen::Vector3d& r) { return Visc(r.norm()); }, 160), 1.0, 2e-2);
}

TEST(Kernels, GradientsIntegrateToZeroAndAreAntisymmetric) {
  KernelsMueller2003 w(kH);
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(Integrate([&](const Eigen::Vector3d& r) { return w.SpikyGrad(r, r.squaredNorm())[a]; }), 0.0, 1e-6);
    EXPECT_NEAR(Integrate([&](const Eigen::Vector3d& r) { return w.Poly6Grad(r, r.squaredNorm())[a]; }), 0.0, 1e-6);
  }
  const Eigen::Vector3d r(0.0003, -0.0007, 0.0011);
  EXPECT_TRUE(w.SpikyGrad(r, r.squaredNorm()).isApprox(-w.SpikyGrad(-r, r.squaredNorm())));
  EXPECT_TRUE(w.Poly6Grad(r, r.squaredNorm()).isApprox(-w.Poly6Grad(-r, r.squaredNorm())));
  EXPECT_DOUBLE_EQ(w.Poly6(r.squaredNorm()), w.Poly6((-r).squaredNorm()));
}

TEST(Kernels, DerivativesMatchFiniteDifferences) {
  KernelsMueller2003 w(kH);
  const double e = 1e-8;
  for (const Eigen::Vector3d& r : {Eigen::Vector3d(0.0003, -0.0007, 0.0011), Eigen::Vector3d(0.0015, 0.0002, 0.0),
                                  Eigen::Vector3d(-0.0001, 0.0004, -0.0002)}) {
    Eigen::Vector3d fd_poly6, fd_spiky;
    double lap_poly6 = 0, lap_visc = 0;
    for (int a = 0; a < 3; ++a) {
      const Eigen::Vector3d d = e * Eigen::Vector3d::Unit(a);
      const Eigen::Vector3d D = 1e-6 * Eigen::Vector3d::Unit(a);
      fd_poly6[a] = (w.Poly6((r + d).squaredNorm()) - w.Poly6((r - d).squaredNorm())) / (2 * e);
      fd_spiky[a] = (Spiky((r + d).norm()) - Spiky((r - d).norm())) / (2 * e);
      lap_poly6 += (w.Poly6((r + D).squaredNorm()) - 2 * w.Poly6(r.squaredNorm()) + w.Poly6((r - D).squaredNorm())) / 1e-12;
      lap_visc += (Visc((r + D).norm()) - 2 * Visc(r.norm()) + Visc((r - D).norm())) / 1e-12;
    }
    EXPECT_LT((fd_poly6 - w.Poly6Grad(r, r.squaredNorm())).norm(), 1e-5 * fd_poly6.norm());
    EXPECT_LT((fd_spiky - w.SpikyGrad(r, r.squaredNorm())).norm(), 1e-5 * fd_spiky.norm());
    EXPECT_NEAR(lap_poly6, w.Poly6Laplacian(r.squaredNorm()), 1e-3 * std::abs(lap_poly6));
    EXPECT_NEAR(lap_visc, w.ViscLaplacian(r.squaredNorm()), 2e-3 * std::abs(lap_visc));
  }
}

TEST(Kernels, LatticeMassGivesRestDensityAndWallContinuesIt) {
  KernelsMueller2003 w(kH);
  const double dx = 0.001, rho0 = 1060;
  const double m = LatticeMass(w, dx, rho0);
  EXPECT_NEAR(m, rho0 * dx * dx * dx, 0.05 * rho0 * dx * dx * dx);
  // A particle half a spacing above a wall: its fluid half-space plus the wall's lattice is the
  // full lattice, so the density is ρ0 again.
  WallTables wall(w, dx, m, rho0);
  double fluid = 0;
  for (int i = -3; i <= 3; ++i)
    for (int j = 0; j <= 3; ++j)
      for (int k = -3; k <= 3; ++k) fluid += m * w.Poly6(dx * dx * (i * i + j * j + k * k));
  EXPECT_NEAR(fluid + wall.Get(WallTables::kDensity, 0.5 * dx), rho0, 0.02 * rho0);
  EXPECT_LT(wall.Get(WallTables::kSpikyGradNormal, 0.5 * dx), 0.0);
  EXPECT_EQ(wall.Get(WallTables::kDensity, kH), 0.0);
  EXPECT_GT(wall.Get(WallTables::kDensity, 0.2 * dx), wall.Get(WallTables::kDensity, 1.5 * dx));
}

}  // namespace
}  // namespace bleedsim::detail
