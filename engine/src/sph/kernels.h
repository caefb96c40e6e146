// SPH kernels of Müller, Charypar & Gross 2003 [MCG03]: poly6, spiky gradient, viscosity Laplacian.
#pragma once

#include <Eigen/Core>

#include <cmath>
#include <numbers>

namespace bleedsim::detail {

/// @brief The three kernels of [MCG03] for support radius h, with precomputed constants.
/// Each is zero for r ≥ h.
class KernelsMueller2003 {
 public:
  explicit KernelsMueller2003(double h)
      : h_(h),
        h2_(h * h),
        poly6_(315.0 / (64.0 * std::numbers::pi * std::pow(h, 9))),
        spiky_grad_(-45.0 / (std::numbers::pi * std::pow(h, 6))),
        visc_lap_(45.0 / (std::numbers::pi * std::pow(h, 6))) {}

  double H() const { return h_; }

  /// @brief Poly6, eq. (20) in [MCG03]: 315/(64πh⁹)(h² − r²)³, from r².
  double Poly6(double r2) const {
    if (r2 >= h2_) return 0.0;
    const double q = h2_ - r2;
    return poly6_ * q * q * q;
  }
  /// @brief ∇W_poly6 = −6·315/(64πh⁹)(h² − r²)² r.
  Eigen::Vector3d Poly6Grad(const Eigen::Vector3d& r, double r2) const {
    if (r2 >= h2_) return Eigen::Vector3d::Zero();
    const double q = h2_ - r2;
    return (-6.0 * poly6_ * q * q) * r;
  }
  /// @brief ∇²W_poly6 = −6·315/(64πh⁹)(h² − r²)(3h² − 7r²).
  double Poly6Laplacian(double r2) const {
    if (r2 >= h2_) return 0.0;
    return -6.0 * poly6_ * (h2_ - r2) * (3.0 * h2_ - 7.0 * r2);
  }
  /// @brief Spiky gradient, eq. (21) in [MCG03]: −45/(πh⁶)(h − r)² r/|r|.
  Eigen::Vector3d SpikyGrad(const Eigen::Vector3d& r, double r2) const {
    if (r2 >= h2_ || r2 <= 0.0) return Eigen::Vector3d::Zero();
    const double len = std::sqrt(r2);
    const double q = h_ - len;
    return (spiky_grad_ * q * q / len) * r;
  }
  /// @brief Magnitude factor of the spiky gradient: ∇W = SpikyGradScalar(r)·r.
  double SpikyGradScalar(double r2) const {
    if (r2 >= h2_ || r2 <= 0.0) return 0.0;
    const double len = std::sqrt(r2);
    const double q = h_ - len;
    return spiky_grad_ * q * q / len;
  }
  /// @brief The spiky gradient's constant −45/(πh⁶), for loops that evaluate it in float.
  double SpikyGradConstant() const { return spiky_grad_; }
  /// @brief 315/(64πh⁹): W_poly6 = this·(h² − r²)³.
  double Poly6Constant() const { return poly6_; }
  /// @brief Viscosity kernel Laplacian, eq. (22) in [MCG03]: 45/(πh⁶)(h − r).
  double ViscLaplacian(double r2) const {
    if (r2 >= h2_) return 0.0;
    return visc_lap_ * (h_ - std::sqrt(r2));
  }

 private:
  double h_, h2_, poly6_, spiky_grad_, visc_lap_;
};

}  // namespace bleedsim::detail
