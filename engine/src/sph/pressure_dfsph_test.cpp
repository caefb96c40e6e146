// The AVX2 pair loops against the portable ones (DFSPH's factor pass, the equations of state's
// force and the explicit viscosity, surface tension's force, the implicit viscosity's
// preconditioner and iterations, the CFL pass), on a jittered, moving block of
// water beside two walls; and the pairs' offsets and the colour gradient taken on them.
#include "sph/color_field.h"
#include "sph/stages.h"

#include <bleedsim/scene.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <string>

namespace bleedsim::detail {
namespace {

// A 12³ block at spacing 0.05 m in a walled box, its corner against two walls, jittered by a
// tenth of a spacing and moving at up to 1 m/s; the grid built, and a step of 2 ms to come.
struct Block {
  Scene scene = LoadScene(nlohmann::json{
      {"fluid", {{"spacing", 0.05}, {"rest_density", 1000.0}}},
      {"domain", {{"min", {0, 0, 0}}, {"max", {2, 2, 2}}, {"boundary", {"wall", "wall", "wall"}}}}});
  SimState s{scene, 0.1};
  /// @param scab freeze every third particle (its timer past the threshold): the factor pass then
  /// folds their pairs into the walls' sum and packs the moving ones.
  explicit Block(bool scab = false) {
    s.spacing = 0.05;
    s.h = 0.1;
    s.rho0 = 1000.0;
    s.mass = LatticeMass(s.kernels, s.spacing, s.rho0);
    s.any_wall = true;
    s.wall.emplace(s.kernels, s.spacing, s.mass, s.rho0);
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> jitter(-0.005, 0.005), speed(-1.0, 1.0);
    for (int i = 0; i < 12; ++i) {
      for (int j = 0; j < 12; ++j) {
        for (int k = 0; k < 12; ++k) {
          const std::size_t p = s.ps.Size();
          s.ps.Resize(p + 1);
          s.ps.id[p] = static_cast<std::uint32_t>(p);
          s.ps.x[p] = Eigen::Vector3d(0.025 + 0.05 * i + jitter(rng), 0.025 + 0.05 * j + jitter(rng),
                                      0.025 + 0.05 * k + jitter(rng));
          s.ps.v[p] = Eigen::Vector3d(speed(rng), speed(rng), speed(rng));
          if (scab && p % 3 == 0) s.ps.timer[p] = 2.0f;
        }
      }
    }
    if (scab) s.freeze_threshold = 1.0f;
    s.dt = 0.002;
    NeighborSearch().Run(s);
  }
};

TEST(PressureDfsph, VectorFactorPassMatchesThePortableLoop) {
  for (const bool scab : {false, true}) {
    SCOPED_TRACE(scab ? "with scab" : "without scab");
    Block vector(scab), portable(scab);
    PressureDfsph a(0.0005, 0.0005, 100), b(0.0005, 0.0005, 100);
    b.SetVectorKernels(false);
    a.Run(vector.s);
    b.Run(portable.s);
    ASSERT_EQ(vector.s.pair_length.size(), portable.s.pair_length.size());
    double rho_err = 0, v_err = 0, len_err = 0;
    for (std::size_t i = 0; i < vector.s.ps.Size(); ++i) {
      rho_err = std::max(rho_err, std::abs(double(vector.s.ps.rho[i]) - portable.s.ps.rho[i]) / 1000.0);
      v_err = std::max(v_err, (vector.s.ps.v[i] - portable.s.ps.v[i]).norm());
    }
    for (std::size_t k = 0; k < vector.s.pair_length.size(); ++k) {
      len_err = std::max(len_err, double(std::abs(vector.s.pair_length[k] - portable.s.pair_length[k])));
    }
    // The same sums in another order and in float lanes: within float rounding.
    EXPECT_LT(rho_err, 1e-5);
    EXPECT_LT(v_err, 1e-4);  // after the divergence-free solve, velocities of order 1 m/s
    EXPECT_LT(len_err, 1e-6);
    // And the block is dense where it should be: interior particles near ρ0 (scab counted).
    std::size_t mid = 0;
    const Eigen::Vector3d centre = Eigen::Vector3d::Constant(0.3);
    for (std::size_t i = 0; i < vector.s.ps.Size(); ++i) {
      if (vector.s.IsFrozen(i)) continue;
      if (vector.s.IsFrozen(mid) || (vector.s.ps.x[i] - centre).norm() < (vector.s.ps.x[mid] - centre).norm()) mid = i;
    }
    EXPECT_NEAR(vector.s.ps.rho[mid], 1000.0, 30.0);
  }
}

TEST(PressureDfsph, DivergenceFreeSolveStopsAtItsOwnTolerance) {
  // The divergence-free solve (Run) follows divergence_tolerance alone: a looser one stops in
  // fewer iterations, and the constant-density solve's tolerance changes nothing there.
  auto run = [](double density_target, double divergence_target, int& iterations) {
    Block b;
    b.s.pressure_iterations = 0;
    PressureDfsph(density_target, divergence_target, 100).Run(b.s);
    iterations = b.s.pressure_iterations;
    return b.s.ps.v;
  };
  int strict = 0, loose = 0, other_density = 0;
  const std::vector<Eigen::Vector3d> v_strict = run(0.0005, 1e-4, strict);
  const std::vector<Eigen::Vector3d> v_loose = run(0.0005, 1e-2, loose);
  const std::vector<Eigen::Vector3d> v_other = run(0.05, 1e-4, other_density);
  EXPECT_GT(strict, loose);
  EXPECT_GE(loose, 1);
  EXPECT_EQ(other_density, strict);
  ASSERT_EQ(v_other.size(), v_strict.size());
  for (std::size_t i = 0; i < v_strict.size(); ++i) ASSERT_EQ(v_other[i], v_strict[i]) << i;
  double moved = 0.0;
  for (std::size_t i = 0; i < v_strict.size(); ++i) moved = std::max(moved, (v_loose[i] - v_strict[i]).norm());
  EXPECT_GT(moved, 0.0);
}

TEST(ColorGradient, FromThePressureStagesOffsetsAsFromThePositions) {
  // The colour gradient (surface tension's normals, hardening's layers) summed in float on the
  // pair offsets the pressure stage keeps, against the double sum on the positions.
  Block b(true);
  PressureDfsph(0.0005, 0.0005, 100).Run(b.s);
  ASSERT_TRUE(b.s.PairLengthsCurrent());
  std::vector<Eigen::Vector3d> stored;
  for (std::size_t k = 0; k < b.s.MovingCount(); ++k) stored.push_back(ColorGradient(b.s, b.s.MovingAt(k), 0.5));
  b.s.pair_length_step = -1;  // not this step's: the positions
  double largest = 0, err = 0;
  for (std::size_t k = 0; k < b.s.MovingCount(); ++k) {
    const Eigen::Vector3d want = ColorGradient(b.s, b.s.MovingAt(k), 0.5);
    largest = std::max(largest, want.norm());
    err = std::max(err, (stored[k] - want).norm());
  }
  // On the block's faces the gradient is about 1/h (10/m); float rounding is far below that.
  EXPECT_GT(largest, 5.0);
  EXPECT_LT(err, 1e-5 * largest);
}

TEST(PairOffsets, BothPressureStagesKeepThemWhereWanted) {
  // DFSPH's factor pass and the equation of state's force pass (where the explicit viscosity wants
  // the lengths) keep each pair's x_i − x_j, rounded to float, in the order of the lists; where no
  // stage reads them they are not this step's.
  for (const bool dfsph : {true, false}) {
    for (const bool wanted : {true, false}) {
      SCOPED_TRACE(std::string(dfsph ? "dfsph" : "tait") + (wanted ? ", wanted" : ", not wanted"));
      Block b(true);
      b.s.want_pair_length = !dfsph;
      b.s.want_pair_delta = wanted;
      if (dfsph) PressureDfsph(0.0005, 0.0005, 100).Run(b.s);
      else PressureTait(1e5).Run(b.s);
      ASSERT_TRUE(b.s.PairLengthsCurrent());
      ASSERT_EQ(b.s.PairDeltasCurrent(), wanted);
      if (!wanted) continue;
      std::size_t checked = 0;
      for (std::size_t i = 0; i < b.s.ps.Size(); ++i) {
        std::size_t k = b.s.pair_offset[i];
        for (const std::uint32_t j : b.s.grid.Neighbors(i)) {
          const Eigen::Vector3f want = b.s.grid.Delta(b.s.ps.x[i], b.s.ps.x[j]).cast<float>();
          for (int a = 0; a < 3; ++a) ASSERT_EQ(b.s.pair_delta[a][k], want[a]) << i << " " << j;
          ++k;
          ++checked;
        }
      }
      EXPECT_GT(checked, 10 * b.s.MovingCount());
    }
  }
}

TEST(EquationOfState, VectorForceAndViscosityLoopsMatchThePortableLoops) {
  // Tait's pressure force with the artificial viscosity (which keeps the pairs' lengths, and their
  // offsets where wanted) and the explicit viscosity on the lengths, eight pairs at a time, against
  // the portable loops.
  for (const bool scab : {false, true}) {
    for (const bool offsets : {false, true}) {
      SCOPED_TRACE(std::string(scab ? "with scab" : "without scab") + (offsets ? ", offsets kept" : ""));
      Block vector(scab), portable(scab);
      std::mt19937 rng(3);
      std::uniform_real_distribution<float> mu(0.001f, 0.1f);
      for (Block* b : {&vector, &portable}) {
        b->scene.fluid.artificial_viscosity = 0.1;
        b->s.sound_speed = 20.0;
        b->s.want_pair_length = true;  // the explicit viscosity reads the lengths
        b->s.want_pair_delta = offsets;  // (a dam break: no stage reads them)
        std::fill(b->s.ps.rho.begin(), b->s.ps.rho.end(), 1000.0f);  // scab's, as it froze
      }
      for (std::size_t i = 0; i < vector.s.ps.Size(); ++i) vector.s.ps.mu[i] = portable.s.ps.mu[i] = mu(rng);
      DensityMueller2003 density;
      PressureTait pa(1e5), pb(1e5);
      ViscosityUeda va, vb;
      pb.SetVectorKernels(false);
      vb.SetVectorKernels(false);
      density.Run(vector.s);
      density.Run(portable.s);
      auto compare = [&](const char* what, double at_least) {
        double largest = 0, err = 0;
        for (std::size_t i = 0; i < vector.s.ps.Size(); ++i) {
          largest = std::max(largest, double(portable.s.ps.a[i].norm()));
          err = std::max(err, double((vector.s.ps.a[i] - portable.s.ps.a[i]).norm()));
        }
        SCOPED_TRACE(what);
        EXPECT_GT(largest, at_least);
        EXPECT_LT(err, 1e-5 * largest);
      };
      pa.Run(vector.s);
      pb.Run(portable.s);
      compare("pressure", 1.0);
      ASSERT_TRUE(vector.s.PairLengthsCurrent());
      double len_err = 0;
      for (std::size_t k = 0; k < vector.s.pair_length.size(); ++k) {
        len_err = std::max(len_err, double(std::abs(vector.s.pair_length[k] - portable.s.pair_length[k])));
      }
      EXPECT_LT(len_err, 1e-6);
      ASSERT_EQ(vector.s.PairDeltasCurrent(), offsets);
      for (int a = 0; a < 3 && offsets; ++a) {
        for (std::size_t k = 0; k < vector.s.pair_length.size(); ++k) {
          ASSERT_NEAR(vector.s.pair_delta[a][k], portable.s.pair_delta[a][k], 1e-7f) << a << " " << k;
        }
      }
      for (Block* b : {&vector, &portable}) std::fill(b->s.ps.a.begin(), b->s.ps.a.end(), Eigen::Vector3f::Zero());
      va.Run(vector.s);
      vb.Run(portable.s);
      compare("viscosity", 0.01);
    }
  }
}

TEST(SurfaceTensionAkinci2013, VectorForceLoopMatchesThePortableLoop) {
  for (const bool scab : {false, true}) {
    SCOPED_TRACE(scab ? "with scab" : "without scab");
    Block vector(scab), portable(scab);
    // The pressure stage leaves the pairs' lengths, which the vector loop needs.
    PressureDfsph(0.0005, 0.0005, 100).Run(vector.s);
    PressureDfsph(0.0005, 0.0005, 100).Run(portable.s);
    for (Block* b : {&vector, &portable}) std::fill(b->s.ps.a.begin(), b->s.ps.a.end(), Eigen::Vector3f::Zero());
    SurfaceTensionAkinci2013 a(0.072, 1.0), b(0.072, 1.0);
    b.SetVectorKernels(false);
    a.Run(vector.s);
    b.Run(portable.s);
    double largest = 0, err = 0;
    std::size_t pulled = 0;
    for (std::size_t i = 0; i < vector.s.ps.Size(); ++i) {
      largest = std::max(largest, double(portable.s.ps.a[i].norm()));
      err = std::max(err, double((vector.s.ps.a[i] - portable.s.ps.a[i]).norm()));
      pulled += portable.s.ps.a[i].norm() > 0.0f;
    }
    // Most particles feel a force (scab none), and the loops agree within float rounding.
    EXPECT_GT(pulled, vector.s.ps.Size() / (scab ? 2 : 1) - 1);
    EXPECT_GT(largest, 0.0);
    EXPECT_LT(err, 1e-5 * largest);
  }
}

TEST(ViscosityWeiler2018, VectorPairLoopsMatchThePortableLoops) {
  for (const int which : {0, 1, 2}) {
    const bool scab = which > 0, soft = which == 2;
    SCOPED_TRACE(soft ? "with scab and soft blood" : scab ? "with scab" : "without scab");
    Block vector(scab), portable(scab);
    // Hardening blood, 20 to 200 Pa·s: stiff enough at this step for the backward solve; with
    // `soft`, a third of the block at 5 Pa·s, whose pairs among themselves go forward.
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> mu(20.0f, 200.0f);
    for (std::size_t i = 0; i < vector.s.ps.Size(); ++i) {
      vector.s.ps.mu[i] = portable.s.ps.mu[i] = soft && vector.s.ps.x[i].x() < 0.2 ? 5.0f : mu(rng);
    }
    // Scab keeps the density it froze with (the pressure stage updates the moving particles').
    for (Block* b : {&vector, &portable}) std::fill(b->s.ps.rho.begin(), b->s.ps.rho.end(), 1000.0f);
    // The pressure stage leaves the pairs' lengths, which the vector loop needs.
    PressureDfsph(0.0005, 0.0005, 100).Run(vector.s);
    PressureDfsph(0.0005, 0.0005, 100).Run(portable.s);
    const std::vector<Eigen::Vector3d> before = portable.s.ps.v;
    ViscosityWeiler2018 a(vector.s.kernels, 0.05, 1e-10, 500), b(portable.s.kernels, 0.05, 1e-10, 500);
    b.SetVectorKernels(false);
    a.Solve(vector.s, 0.002);
    b.Solve(portable.s, 0.002);
    double largest = 0, change = 0, err = 0;
    for (std::size_t i = 0; i < vector.s.ps.Size(); ++i) {
      largest = std::max(largest, portable.s.ps.v[i].norm());
      change = std::max(change, (portable.s.ps.v[i] - before[i]).norm());
      err = std::max(err, (vector.s.ps.v[i] - portable.s.ps.v[i]).norm());
    }
    // The solve changes the velocities by much (the blood is stiff), and the vector loops (the
    // preconditioner's and the iterations') give the same velocities within float rounding (7·10⁻⁸
    // of the largest here).
    EXPECT_GT(change, 0.3 * largest);
    EXPECT_LT(err, 1e-6 * largest);
  }
}

TEST(ViscosityWeiler2018, SoftPairsTakenForwardKeepTheBackwardSolvesVelocities) {
  // Half the block soft (5 Pa·s, within the explicit limit at this step: 12.5), half stiff
  // (100 Pa·s), in slabs along x: the split solve against the whole backward solve.
  Block split, whole;
  for (Block* b : {&split, &whole}) {
    for (std::size_t i = 0; i < b->s.ps.Size(); ++i) b->s.ps.mu[i] = b->s.ps.x[i].x() < 0.3 ? 5.0f : 100.0f;
    PressureDfsph(0.0005, 0.0005, 100).Run(b->s);
  }
  const std::vector<Eigen::Vector3d> before = whole.s.ps.v;
  ViscosityWeiler2018 a(split.s.kernels, 0.05, 1e-10, 500), b(whole.s.kernels, 0.05, 1e-10, 500);
  b.SetForwardSplit(false);
  a.Solve(split.s, 0.002);
  b.Solve(whole.s, 0.002);
  // In each half: how much the whole solve changes the velocities, and how far the split's are.
  double change[2] = {0, 0}, err[2] = {0, 0};
  for (std::size_t i = 0; i < whole.s.ps.Size(); ++i) {
    const int stiff = whole.s.ps.mu[i] > 50.0f;
    change[stiff] = std::max(change[stiff], (whole.s.ps.v[i] - before[i]).norm());
    err[stiff] = std::max(err[stiff], (split.s.ps.v[i] - whole.s.ps.v[i]).norm());
  }
  // The soft half's own viscosity changes its velocities by much (dropping its pairs would be
  // all of that), and forward they come within a tenth of backward; the stiff half alike.
  EXPECT_GT(change[0], 0.2);
  EXPECT_GT(change[1], 0.5);
  EXPECT_LT(err[0], 0.1 * change[0]);
  EXPECT_LT(err[1], 0.1 * change[1]);
}

TEST(Integrate, VectorCflPassTakesThePortablePassStep) {
  // Random motion (the moving pairs close fastest), and one particle in scab moving at its first
  // listed neighbour (a frozen pair sets the step; the eight-lane pass must not drop it).
  for (const int which : {0, 1, 2}) {
    const bool scab = which > 0, lone = which == 2;
    SCOPED_TRACE(lone ? "one particle in scab" : scab ? "with scab" : "without scab");
    Block vector(scab), portable(scab);
    for (Block* block : {&vector, &portable}) {
      auto& s = block->s;
      if (lone) {
        for (std::size_t i = 0; i < s.ps.Size(); ++i) {
          s.ps.timer[i] = i == s.ps.Size() / 2 ? 0.0f : 2.0f;
          s.ps.v[i].setZero();
        }
        NeighborSearch().Run(s);
        ASSERT_EQ(s.MovingCount(), 1u);
        const std::size_t i = s.MovingAt(0);
        ASSERT_GE(s.grid.Neighbors(i).size(), 8u);
        const std::size_t j = *s.grid.Neighbors(i).begin();
        s.ps.v[i] = (s.ps.x[j] - s.ps.x[i]).normalized();
      }
      // The pairs' closing speeds set the step, far below max_dt.
      block->scene.time.cfl_speed = TimeParams::CflSpeed::kApproach;
      block->scene.time.max_dt = 0.05;
      s.t_limit = 1.0;
    }
    PressureDfsph pa(0.0005, 0.0005, 100), pb(0.0005, 0.0005, 100);
    Integrate a, b;
    b.SetVectorKernels(false);
    a.SetImplicitPressure(&pa);
    b.SetImplicitPressure(&pb);
    pa.Run(vector.s);
    pb.Run(portable.s);
    a.Run(vector.s);
    b.Run(portable.s);
    // Both passes find the same closing speed, to the bit.
    EXPECT_LT(portable.s.dt, 0.9 * portable.scene.time.max_dt);
    EXPECT_EQ(vector.s.dt, portable.s.dt);
  }
}

}  // namespace
}  // namespace bleedsim::detail
