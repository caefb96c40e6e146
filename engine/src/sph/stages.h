// The stages of one step. Each class is one published method; the .cpp cites its equations.
#pragma once

#include "sim/sim_state.h"

#include <cstdint>
#include <vector>

namespace bleedsim::detail {

/// @brief Rebuilds the neighbour grid; reorders all columns along the Morton curve every
/// kReorderInterval steps; clears accelerations.
class NeighborSearch final : public Stage {
 public:
  static constexpr long kReorderInterval = 16;
  const char* Name() const override { return "neighbors"; }
  void Run(SimState& s) override;

 private:
  std::vector<std::uint8_t> frozen_;  // scab gets lists only where flowing blood is near
  std::vector<std::uint32_t> order_;  // a reorder's: scab first, each part in Morton order
};

/// @brief ρ_i = Σ_j m W_poly6 [MCG03 eq. 3], with the skin's share.
class DensityMueller2003 final : public Stage {
 public:
  const char* Name() const override { return "density"; }
  void Run(SimState& s) override;
};

/// @brief What the two equations of state's pressure stages share: the symmetric spiky force's
/// pass over the pairs, eight pairs at a time in AVX2 lanes where the CPU has them.
class EquationOfStatePressure : public Stage {
 public:
  const char* Name() const override { return "pressure"; }
  /// @brief Whether the force's pair loop may use AVX2 where the CPU has it (default true; tests
  /// turn it off to compare with the portable loop).
  void SetVectorKernels(bool on) { vector_kernels_ = on; }

 protected:
  /// @brief p_i = eos(ρ_i) (negative clamped to 0) and the pressure and artificial viscosity
  /// forces into ps.a.
  template <class Eos>
  void Force(SimState& s, Eos eos, double alpha);

 private:
  bool vector_kernels_ = true;
  std::vector<float> p_over_rho2_;
  std::vector<Eigen::Vector4f> v4_;  // the velocities in float, four a row, for the vector loop
};

/// @brief p = k(ρ − ρ0) [MCG03 eq. 12] and the symmetric spiky pressure force.
class PressureMueller2003 final : public EquationOfStatePressure {
 public:
  explicit PressureMueller2003(double k) : k_(k) {}
  void Run(SimState& s) override;

 private:
  double k_;
};

/// @brief Tait p = B((ρ/ρ0)^γ − 1), γ = 7, B = ρ0 c²/γ [Becker & Teschner 2007].
class PressureTait final : public EquationOfStatePressure {
 public:
  explicit PressureTait(double b) : b_(b) {}
  void Run(SimState& s) override;

 private:
  double b_;
};

/// @brief Divergence-free SPH [Bender & Koschier 2017]: Run() computes the density (in the same
/// pass over the pairs as the factors: scenes with dfsph have no density stage) and the factors,
/// and runs the divergence-free solver; Integrate calls SolveDensity() once dt is known (its seconds are booked
/// to this stage). Steps are then CFL-limited by the flow speed, not a sound speed.
class PressureDfsph final : public Stage {
 public:
  /// @brief `target`: the constant-density solve's mean density error; `divergence_target`: the
  /// divergence-free solve's mean dt·(Dρ/Dt)/ρ0.
  PressureDfsph(double target, double divergence_target, int max_iterations)
      : target_(target), divergence_target_(divergence_target), max_iterations_(max_iterations) {}
  const char* Name() const override { return "pressure"; }
  void Run(SimState& s) override;
  /// @brief Corrects ps.v (every other force applied) until ρ + dt·Dρ/Dt is within the target.
  void SolveDensity(SimState& s, double dt);
  /// @brief Whether the factor pass may use AVX2 where the CPU has it (default true; tests turn
  /// it off to compare with the portable loop).
  void SetVectorKernels(bool on) { vector_kernels_ = on; }

 private:
  /// @brief Dρ_i/Dt = Σ_j m(v_i − v_j)·∇W_ij + the walls' share, from the float velocities.
  float DensityRate(const SimState& s, std::size_t i) const;
  void Correct(SimState& s, double dt);
  void CopyVelocities(const SimState& s);
  double target_;
  double divergence_target_;
  int max_iterations_;
  bool vector_kernels_ = true;
  bool vector_pairs_ = false;  // this step's iterations run their pair loops in AVX2
  std::vector<double> denominator_;
  std::vector<float> k_;
  std::vector<Eigen::Vector3f> boundary_grad_;  // the walls' gradient sum, frozen neighbours' with it
  // The velocities and the pairs' gradients four floats a row (the fourth 0; 1 in a frozen
  // particle's velocity row): the solvers' pair loops then take each pair in one SIMD register
  // (Eigen's packets) instead of three lanes.
  std::vector<Eigen::Vector4f> vf_;
  std::vector<std::uint32_t> pair_j_;        // from SimState::pair_offset[i]: the moving neighbours
  std::vector<std::size_t> pair_end_;        // per particle, the end of its moving neighbours' pairs
  std::vector<Eigen::Vector4f> pair_grad_;  // m∇W_ij, to pair_end_[i]
};

/// @brief Explicit viscosity of [UOF] eq. (4) with per-particle μ, symmetrised.
class ViscosityUeda final : public Stage {
 public:
  const char* Name() const override { return "viscosity"; }
  void Run(SimState& s) override;
  /// @brief Whether the pair loop may run eight pairs at a time in AVX2 lanes on the pressure
  /// stage's lengths (default true; tests compare with the portable loop).
  void SetVectorKernels(bool on) { vector_kernels_ = on; }

 private:
  bool vector_kernels_ = true;
  // Per particle in float, four a row: its velocity, and m/ρ, μ·m/ρ and 1 where frozen.
  std::vector<Eigen::Vector4f> velocity_, weight_;
};

/// @brief Implicit viscosity of [Weiler et al. 2018]: backward Euler on their eq. (12), solved by
/// matrix-free preconditioned CG inside the integration, once the step is known. Its stage Run()
/// does nothing: Integrate calls Solve(), whose seconds are booked to this stage.
class ViscosityWeiler2018 final : public Stage {
 public:
  ViscosityWeiler2018(const KernelsMueller2003& kernels, double spacing, double tolerance, int max_iterations);
  const char* Name() const override { return "viscosity"; }
  void Run(SimState&) override {}
  /// @brief Replaces ps.v (the velocity with every other force applied) by the solution of
  /// (I + dt·L) v = v*.
  void Solve(SimState& s, double dt);
  /// @brief Whether the preconditioner's pair loop may run eight pairs at a time in AVX2 lanes,
  /// and the iterations' a pair a register (where the CPU has it; on by default). Tests compare
  /// them with the portable loops.
  void SetVectorKernels(bool on) { vector_kernels_ = on; }
  /// @brief Whether the pairs of two soft particles (μ within the explicit limit) are taken
  /// forward, out of the iterations (default true; tests compare with the whole backward solve).
  void SetForwardSplit(bool on) { forward_split_ = on; }
  /// @brief A 3×3 block of the iterations with a zero fourth row, so that its products are rows
  /// of four doubles, as the unknowns are.
  using Block = Eigen::Matrix<double, 4, 3>;

 private:
  double PairCoefficient(const SimState& s, std::size_t i, std::uint32_t j, const Eigen::Vector3d& r) const;
  /// @brief The no-slip walls' friction on particle i, per unit velocity (1/s), and into `pull`
  /// the same weighted by the walls' own velocities (m/s²).
  static double WallFriction(const SimState& s, std::size_t i, Eigen::Vector3d& pull);
  double tolerance_;
  int max_iterations_;
  double correction_;  // makes the sum exact on a rest lattice (see the constructor)
  std::vector<Block> diagonal_;             // I + dt·(walls' friction + frozen neighbours' blocks)
  std::vector<std::size_t> end_;            // per unknown, the end of its moving neighbours' pairs
  std::vector<Eigen::Vector3d> wall_pull_;
  // Per unknown: whether its μ is past the explicit limit, and Σ e(e·(v*_i − v*_j)) over its
  // pairs taken forward (both ends within it), which the right-hand side takes.
  std::vector<std::uint8_t> stiff_;
  std::vector<Eigen::Vector3d> forward_;
  std::vector<Block> precond_;
  std::vector<Eigen::Vector3d> b_;
  std::vector<Eigen::Vector4d> x_, r_, z_, p_, q_;  // the unknowns' rows, the fourth double 0
  std::vector<std::uint32_t> slot_;         // per particle, its unknown (frozen: none)
  std::vector<std::size_t> offset_;         // per unknown, its first pair
  std::vector<Eigen::Vector3f> pair_;       // √(dt·c_ij)·x_ij (and one of slack: see Solve)
  std::vector<std::uint32_t> pair_j_;       // the neighbour's unknown
  // Per moving particle, its row in the iterations (kNone: solved on its own); per row, the particle.
  std::vector<std::uint32_t> unknown_, rows_;
  bool vector_kernels_ = true;
  bool forward_split_ = true;
};

/// @brief Cohesion and curvature surface tension [Akinci et al. 2013] on MCG03's colour field.
class SurfaceTensionAkinci2013 final : public Stage {
 public:
  SurfaceTensionAkinci2013(double sigma, double wetting) : sigma_(sigma), wetting_(wetting) {}
  const char* Name() const override { return "surface_tension"; }
  void Run(SimState& s) override;
  /// @brief Akinci's γ for surface tension σ: γ = kCalibration · σ / (ρ0² Δx²). The factor was
  /// measured: it makes the pressure inside a free 6 mm drop the Laplace pressure 2σ/R
  /// (Validation.FreeDropHoldsTogetherWithItsLaplacePressure).
  static double GammaFor(double sigma, double rho0, double spacing) {
    return kCalibration * sigma / (rho0 * rho0 * spacing * spacing);
  }
  static constexpr double kCalibration = 5.0;
  /// @brief Off: the force's pairs in the portable loop only (the tests compare the two).
  void SetVectorKernels(bool on) { vector_kernels_ = on; }

 private:
  double sigma_;
  double wetting_;
  bool vector_kernels_ = true;
  std::vector<Eigen::Vector3f> normals_;
};

/// @brief Van der Waals adsorption toward the skin, [UOF] eq. (3).
class AdsorptionUeda final : public Stage {
 public:
  explicit AdsorptionUeda(const AdsorptionParams& p) : p_(p) {}
  const char* Name() const override { return "adsorption"; }
  void Run(SimState& s) override;
  /// @brief |a| of eq. (3) divided by ρ at distance d (0 beyond the cut-off), m/s².
  static double Acceleration(const AdsorptionParams& p, double d);

 private:
  AdsorptionParams p_;
};

/// @brief Adaptive step and symplectic Euler; skin and domain boundaries; NaN guard.
class Integrate final : public Stage {
 public:
  const char* Name() const override { return "integrate"; }
  void Run(SimState& s) override;
  /// @brief The implicit viscosity to apply once dt is known (nullptr: none).
  void SetImplicitViscosity(ViscosityWeiler2018* v) { implicit_viscosity_ = v; }
  /// @brief The implicit pressure to apply once dt is known (nullptr: an equation of state).
  void SetImplicitPressure(PressureDfsph* p) { implicit_pressure_ = p; }
  /// @brief Particles flagged for removal by the open domain in the last Run().
  std::vector<std::uint8_t>& Leaving() { return leaving_; }
  /// @brief Whether the CFL pass may choose its pairs eight at a time in AVX2 lanes (where the
  /// CPU has it; on by default). Tests compare it with the portable loop.
  void SetVectorKernels(bool on) { vector_kernels_ = on; }

 private:
  std::vector<std::uint8_t> leaving_;
  std::vector<float> speed_;  // each particle's larger speed of the step's two ends (scab: 0)
  ViscosityWeiler2018* implicit_viscosity_ = nullptr;
  PressureDfsph* implicit_pressure_ = nullptr;
  bool vector_kernels_ = true;
};

/// @brief Hardening of [UOF] §2.3: layers by distance from the free surface, timers at the
/// layer's rate, μ from the timer (fig. 1a).
class HardeningUeda final : public Stage {
 public:
  /// @brief |∇c|·h above which a particle is on the free surface.
  static constexpr double kSurfaceThreshold = 0.5;
  /// @brief Density over ρ0 below which a particle's support is mostly empty: surface.
  static constexpr double kSparseDensity = 0.6;
  HardeningUeda(const HardeningParams& p, double mu_fresh) : p_(p), mu_fresh_(mu_fresh) {}
  const char* Name() const override { return "hardening"; }
  void Run(SimState& s) override;
  /// @brief μ at timer value t (paper fig. 1a; linear or log-linear between the ends).
  static double Viscosity(const HardeningParams& p, double mu_fresh, double timer);

 private:
  HardeningParams p_;
  double mu_fresh_;
  std::vector<std::uint8_t> surface_;
};

/// @brief Projects particles out of the skin and records d, n and side for the next forces.
void UpdateSkinContact(SimState& s, std::size_t i, bool project);

}  // namespace bleedsim::detail
