// The wound stage: each wound's internal blood-flow model (paper §2.4, fig. 2) and the emission
// of bled blood onto the skin.
#pragma once

#include "core/binary_io.h"
#include "sim/sim_state.h"
#include "wounds/wound_path.h"

#include <bleedsim/wounds.h>

#include <Eigen/Core>

#include <tbb/task_group.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

namespace bleedsim::detail {

/// @brief The particles near a wound, by cell, for the few queries a step makes there (the room
/// a bled particle needs, the clotting at the opening). A step's scan inserts those in the
/// wound's box, which Seal() sorts into the box's cells (a counting sort, where a hash of per-cell
/// vectors had been rebuilt each step); those inserted after (the step's bled particles, a
/// handful) are kept aside. Each cell gives its particles in the order inserted.
class NearbyParticles {
 public:
  /// @brief Empties it for cells of size `cell` over the box [lo, hi].
  void Clear(double cell, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi);
  void Insert(std::uint32_t i, const Eigen::Vector3d& x) {
    const std::array<std::int64_t, 3> c = CellOf(x);
    const std::int64_t flat = Flat(c);
    if (!sealed_ && flat >= 0) staged_.push_back({static_cast<std::uint64_t>(flat), i});
    else aside_.push_back({c, i});
  }
  /// @brief Sorts the particles inserted so far into the box's cells.
  void Seal();
  /// @brief Calls fn(i) for every particle in the 27 cells around x's (all within one cell), cell
  /// by cell, each cell's in the order inserted (those staged only once sealed).
  template <class Fn>
  void ForNear(const Eigen::Vector3d& x, Fn&& fn) const {
    const std::array<std::int64_t, 3> at = CellOf(x);
    for (int a = -1; a <= 1; ++a) {
      for (int b = -1; b <= 1; ++b) {
        for (int c = -1; c <= 1; ++c) {
          const std::array<std::int64_t, 3> cell = {at[0] + a, at[1] + b, at[2] + c};
          const std::int64_t flat = sealed_ ? Flat(cell) : -1;
          if (flat >= 0) {
            const auto [b0, b1] = Range(static_cast<std::uint64_t>(flat));
            for (std::uint32_t k = b0; k < b1; ++k) fn(items_[k]);
          }
          for (const Aside& p : aside_) {
            if (p.cell == cell) fn(p.index);
          }
        }
      }
    }
  }

 private:
  struct Staged {
    std::uint64_t cell;
    std::uint32_t index;
  };
  struct Aside {
    std::array<std::int64_t, 3> cell;
    std::uint32_t index;
  };
  std::array<std::int64_t, 3> CellOf(const Eigen::Vector3d& x) const {
    return {static_cast<std::int64_t>(std::floor(x.x() / cell_)), static_cast<std::int64_t>(std::floor(x.y() / cell_)),
            static_cast<std::int64_t>(std::floor(x.z() / cell_))};
  }
  // Where the cell's particles lie in items_.
  std::pair<std::uint32_t, std::uint32_t> Range(std::uint64_t flat) const;
  // The cell's place in the box (x slowest), −1 outside it.
  std::int64_t Flat(const std::array<std::int64_t, 3>& c) const {
    std::int64_t flat = 0;
    for (int a = 0; a < 3; ++a) {
      const std::int64_t k = c[a] - lo_[a];
      if (k < 0 || k >= dims_[a]) return -1;
      flat = flat * dims_[a] + k;
    }
    return flat;
  }

  double cell_ = 1.0;
  std::array<std::int64_t, 3> lo_{}, dims_{};
  bool sealed_ = false;
  std::vector<Staged> staged_;
  bool sparse_ = false;  // the box holds far more cells than particles: keys_ sorted, no start_
  std::vector<std::uint32_t> start_, items_;
  std::vector<std::uint64_t> keys_;  // sparse: each item's cell; dense: a cursor per cell
  std::vector<Aside> aside_;
};

/// @brief One wound: under the projected path s ∈ [0, L], a funnel-shaped slit (the frustum of
/// fig. 2) with the opening w(s) wide on the skin, widening by the depth below it, d(s) deep.
/// In-vivo particles fill the slit's (s, n) section, n the depth below the skin; each stands
/// for σ²·w(s) of blood. They are driven toward the opening by the blood-pressure acceleration
/// a(t) along the skin normal, pushed apart by a weakly compressible pressure, and held back by
/// the slit's viscous drag (Hele-Shaw: plane Poiseuille flow between the cut's walls), greatest
/// at the narrow opening, where clotted blood narrows it further. New
/// blood enters at the floor where there is room. A particle that crosses the opening (n = 0)
/// has bled: its volume collects in the opening's bucket, and each spacing³ collected becomes a
/// surface particle with the bled blood's velocity, where the skin above has room.
class WoundModel {
 public:
  WoundModel(int index, const WoundParams& params, WoundPath path, const SimState& s);

  /// @brief Opens the wound when the step reaches its start, closes it at its stop.
  void OpenOrClose(const SimState& s);
  /// @brief Whether OpenOrClose() opens the wound in this step.
  bool Opens(const SimState& s) const { return !opened_ && s.t + s.dt > params_.start; }
  /// @brief Takes the step [t, t + dt] for the internal model to cover, and the clotting at the
  /// opening from the surface particles near the wound (`nearby`), which the model reads.
  void Prepare(const SimState& s, const NearbyParticles& nearby);
  /// @brief Steps the internal model over the step Prepare() took (nothing if none). It touches
  /// the model alone, so it may run beside the next surface step.
  void StepModel();
  /// @brief Emits surface particles from the blood the model has bled, where there is room.
  void Emit(SimState& s, NearbyParticles& nearby);
  /// @brief Axis-aligned bounds of the path, widened by `margin`.
  void Bounds(double margin, Eigen::Vector3d& lo, Eigen::Vector3d& hi) const;
  bool Active() const { return active_; }
  WoundInfo Info() const;

  /// @brief Drive at time t: a·max(0, 1 + pulsation·wave), the wave 4·max(0, sin 2πft)² − 1
  /// (mean 0, three times the mean at systole).
  double DriveAt(double t) const;
  /// @brief The closed form of the model's outflow, m³/s, for drive a: per column of the slit,
  /// a·d = K·d·u + u²/2 (drive against drag, plus the kinetic energy of the outflow).
  double ModelRate(double a) const;
  /// @brief The blood's viscosity μ, Pa·s: the slit's drag and the bled particles' μ (a live
  /// change of /fluid/viscosity).
  void SetViscosity(double mu) { mu_ = mu; }

  /// @brief Writes what changes while the wound bleeds: in-vivo particles, held volumes, open
  /// fractions, counters (not what the constructor derives from params and path).
  void Save(BinaryWriter& out) const;
  /// @brief Reads what Save() wrote, into a wound built from the same params and path.
  /// @throw InputError for another wound (index, bucket count) or a stream cut short.
  void Load(BinaryReader& in);

 private:
  void Open();
  void Close();
  void Substep(double h, double t);
  double HeldVolume() const;  ///< m³ out of the model, not yet emitted
  bool EmitAt(SimState& s, int bucket, NearbyParticles& nearby);
  void UpdateOpenFraction(const SimState& s, const NearbyParticles& nearby);
  double WidthAt(double s) const;
  /// @brief The slit's drag integrated over depth y ∈ [from, to] below the opening, per velocity
  /// at the opening, m/s (a column of gap width + slope·y, opening `width` wide).
  double ColumnDrag(double width, double from, double to) const;
  double DepthAt(double s) const;
  double Kernel(double r) const;
  double KernelDerivative(double r) const;

  int index_;
  WoundParams params_;
  WoundPath path_;
  WidthProfile profile_;
  double variation_ = 0.0, period_ = 0.0;
  double spacing_;          // of the surface particles, m
  double sigma_;            // in-vivo particle spacing, m
  double support_;          // kernel support radius, m
  double rest_sum_ = 1.0;   // kernel sum of a rest lattice
  double sound_speed_;      // m/s
  double mu_, rho0_;
  bool opened_ = false, active_ = false;

  // Columns of the slit (for inflow and the closed form).
  int columns_;
  double column_len_;
  std::vector<double> column_width_, column_depth_;
  // Buckets of the opening (for emission).
  int buckets_;
  double bucket_len_;
  std::vector<double> held_volume_;              // m³ crossed, not yet emitted
  std::vector<Eigen::Vector2d> held_momentum_;   // volume × (u_s, u_n)
  std::vector<double> open_fraction_;
  long steps_ = 0;
  double pending_time_ = 0.0;  // s gathered since the internal model last stepped
  // The surface step Prepare() took for StepModel(): its start and length, and whether one is
  // waiting.
  struct Span {
    double t = 0.0, dt = 0.0;
    bool waiting = false;
  };
  Span span_;
  double max_speed_ = 0.0;     // m/s, fastest in-vivo particle of the last substep

  // In-vivo particles: position (s, n) and velocity.
  std::vector<Eigen::Vector2d> x_, v_;
  struct Pair {
    std::uint32_t i, j;  // i < j
    Eigen::Vector2d d;   // x_i − x_j
    double r;
  };
  std::vector<Pair> pairs_;
  std::vector<double> kernel_sum_;
  std::vector<float> pressure_;
  std::vector<Eigen::Vector2d> accel_;
  std::vector<std::uint32_t> cell_start_, cell_items_, cell_fill_;
  std::vector<long> lowest_;  // per column, the lowest particle (−1: none)
  int cells_s_ = 0, cells_n_ = 0;
  double depth_max_ = 0.0;

  std::size_t emitted_ = 0;
  double bled_volume_ = 0.0;
  double rate_ = 0.0;
  double model_rate_ = 0.0;
};

/// @brief A wound's figures that do not change as it bleeds: blade, sizes, times, its path.
WoundInfo DescribeWound(int index, const WoundParams& params, const WoundPath& path);

/// @brief The `wounds` stage: every wound of the simulation, in the order they were made.
class WoundsStage final : public Stage {
 public:
  const char* Name() const override { return "wounds"; }
  /// @brief Emits the blood the wounds' models bled over the last step, then starts their
  /// models on this one, as a task beside the next step: what the models bleed in a step comes
  /// out on the skin at the end of the next (a step, about a millisecond, later). Join() waits
  /// for the task; call it, inside the arena the stage runs in, before anything else reads or
  /// changes the wounds.
  void Run(SimState& s) override;
  /// @brief Waits for the wounds' models to finish the step they were started on (rethrows an
  /// error of theirs).
  void Join();
  void Add(std::unique_ptr<WoundModel> wound) { wounds_.push_back(std::move(wound)); }
  const std::vector<std::unique_ptr<WoundModel>>& Wounds() const { return wounds_; }
  /// @brief Sets every wound's viscosity (see WoundModel::SetViscosity).
  void SetViscosity(double mu) {
    for (auto& w : wounds_) w->SetViscosity(mu);
  }
  /// @brief Writes the wound count and each wound's state.
  void Save(BinaryWriter& out) const;
  /// @brief Reads what Save() wrote; on error every wound is left as it was.
  /// @throw InputError for another wound count, another wound, or a stream cut short.
  void Load(BinaryReader& in);

 private:
  std::vector<std::unique_ptr<WoundModel>> wounds_;
  std::vector<NearbyParticles> nearby_;
  // (Held by pointer: a task group's destructor may throw, which a stage's may not.)
  std::unique_ptr<tbb::task_group> models_ = std::make_unique<tbb::task_group>();
  bool running_ = false;  // models_ holds the models' step
};

}  // namespace bleedsim::detail
