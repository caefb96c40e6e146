// The particle store: one set of named, typed columns (structure of arrays).
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <string_view>
#include <vector>

namespace bleedsim {

/// @brief Layer of a particle by its distance from the blood's free surface (paper fig. 1b).
enum class Layer : std::uint8_t { kSurface = 0, kSubsurface = 1, kInterior = 2 };

/// @brief All per-particle state. Every column has one entry per particle; Permute(), Resize()
/// and EraseIf() act on all columns at once through ForEachColumn(), the only place that lists
/// them.
struct ParticleStore {
  std::vector<Eigen::Vector3d> x;        ///< position, m
  std::vector<Eigen::Vector3d> v;        ///< velocity, m/s
  std::vector<Eigen::Vector3f> a;        ///< acceleration of the current step, m/s²
  std::vector<float> rho;                ///< density, kg/m³
  std::vector<float> p;                  ///< pressure, Pa
  std::vector<float> mu;                 ///< dynamic viscosity, Pa·s
  std::vector<float> timer;              ///< hardening timer, s
  std::vector<float> skin_d;             ///< distance to the skin on the particle's side, m
  std::vector<Eigen::Vector3f> skin_n;   ///< skin normal toward the particle's side
  std::vector<std::int8_t> side;         ///< +1 outside a skin, ±1 the side of an open sheet, 0 far
  std::vector<Layer> layer;
  std::vector<std::uint32_t> id;         ///< stable identity, for outputs and error messages
  /// @brief Acceleration the viscosity gave the particle in its last step, m/s² (kept by the
  /// implicit solver only): its next solve starts from v* + dt·viscous_a. Zero for a new particle.
  std::vector<Eigen::Vector3f> viscous_a;

  std::size_t Size() const { return x.size(); }

  /// @brief Calls fn(name, column) for every column.
  template <class Fn>
  void ForEachColumn(Fn&& fn) {
    fn(std::string_view("x"), x);
    fn(std::string_view("v"), v);
    fn(std::string_view("a"), a);
    fn(std::string_view("rho"), rho);
    fn(std::string_view("p"), p);
    fn(std::string_view("mu"), mu);
    fn(std::string_view("timer"), timer);
    fn(std::string_view("skin_d"), skin_d);
    fn(std::string_view("skin_n"), skin_n);
    fn(std::string_view("side"), side);
    fn(std::string_view("layer"), layer);
    fn(std::string_view("id"), id);
    fn(std::string_view("viscous_a"), viscous_a);  // last: a version-1 state lacks it
  }

  template <class Fn>
  void ForEachColumn(Fn&& fn) const {
    const_cast<ParticleStore*>(this)->ForEachColumn(
        [&fn](std::string_view name, const auto& column) { fn(name, column); });
  }

  /// @brief Grows or shrinks every column to n particles (new entries zero).
  void Resize(std::size_t n);
  /// @brief Reorders every column: new particle k is old particle order[k].
  void Permute(const std::vector<std::uint32_t>& order);
  /// @brief Removes the particles whose flag is non-zero, keeping the others' order.
  /// @return the number removed.
  std::size_t EraseIf(const std::vector<std::uint8_t>& flag);
  /// @brief Bytes held by the columns (capacity).
  std::size_t Bytes() const;
};

}  // namespace bleedsim
