// Wounds: the internal blood-flow model of [UOF] §2.4 and fig. 2 — a slit under the cut filled
// with in-vivo particles accelerated along the skin normal — and the bled blood it emits onto
// the skin. The slit's drag is that of plane Poiseuille flow, 12μ/(ρw²) (the Hele-Shaw
// approximation); the in-vivo pressure is a weakly compressible SPH pressure on a Wendland C2
// kernel [Wendland 1995] in the slit's (s, n) section.
#include "wounds/wound_stage.h"

#include "sph/stages.h"

#include <bleedsim/simulation.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace bleedsim::detail {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;

constexpr double kFunnelSlope = 1.0;    // the slit widens by this much per depth (fig. 2's frustum)
constexpr double kTaperFloor = 0.25;    // width and depth at the ends of the cut, of the middle's
constexpr double kRowsPerDepth = 4.0;   // in-vivo particles across the depth, at least
constexpr double kSupport = 2.2;        // kernel support over the in-vivo spacing
constexpr double kExitLayer = 1.5;      // spacings below the opening where clotting narrows it
constexpr double kMaxHeld = 4.0;        // surface particles' worth of blood a bucket may hold
constexpr double kRateTime = 0.1;       // s, smoothing of the reported rate
constexpr double kArtificial = 0.1;     // Monaghan's α inside the slit
constexpr std::size_t kMaxInVivo = 50000;
constexpr long kOpenInterval = 8;       // steps between updates of the open fraction

// Smooth value noise in [−1, 1] with unit length scale, the same for the same seed.
double Noise(double x, unsigned seed) {
  auto hash = [seed](long k) {
    std::uint64_t z = static_cast<std::uint64_t>(k) * 0x9E3779B97F4A7C15ull + seed * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    return static_cast<double>(z >> 11) / static_cast<double>(1ull << 53) * 2.0 - 1.0;
  };
  const double f = std::floor(x);
  const double w = 0.5 - 0.5 * std::cos(std::numbers::pi * (x - f));
  return (1 - w) * hash(static_cast<long>(f)) + w * hash(static_cast<long>(f) + 1);
}

double Spindle(double s, double length) {
  const double u = 2.0 * s / length - 1.0;
  return std::max(kTaperFloor, std::sqrt(std::max(0.0, 1.0 - u * u)));
}

}  // namespace

WoundModel::WoundModel(int index, const WoundParams& params, WoundPath path, const SimState& s)
    : index_(index),
      params_(params),
      path_(std::move(path)),
      spacing_(s.spacing),
      mu_(s.scene.fluid.viscosity),
      rho0_(s.rho0) {
  const Blade& blade = FindBlade(params.blade);
  profile_ = blade.profile;
  variation_ = blade.variation;
  period_ = blade.period;
  const double length = path_.length;
  sigma_ = std::min(spacing_, params.depth / kRowsPerDepth);
  // Keep the model small: a very long, deep cut takes a coarser in-vivo spacing.
  const double area = length * params.depth;
  sigma_ = std::max(sigma_, std::sqrt(area / static_cast<double>(kMaxInVivo)));
  support_ = kSupport * sigma_;
  // Rest sum of the kernel on a square lattice of spacing σ.
  double sum = 0.0;
  const int reach = static_cast<int>(std::ceil(kSupport)) + 1;
  for (int i = -reach; i <= reach; ++i) {
    for (int j = -reach; j <= reach; ++j) sum += Kernel(sigma_ * std::hypot(i, j));
  }
  rest_sum_ = sigma_ * sigma_ * sum;
  // Sound speed: ten times the fastest outflow the drive could give (free acceleration).
  const double a_max = params.drive * (1.0 + 3.0 * params.pulsation);
  sound_speed_ = std::max(0.01, 10.0 * std::sqrt(2.0 * a_max * params.depth));

  columns_ = std::max(2, static_cast<int>(std::round(length / sigma_)));
  column_len_ = length / columns_;
  for (int j = 0; j < columns_; ++j) {
    const double sj = (j + 0.5) * column_len_;
    column_width_.push_back(WidthAt(sj));
    column_depth_.push_back(DepthAt(sj));
  }
  depth_max_ = *std::max_element(column_depth_.begin(), column_depth_.end());
  buckets_ = std::max(1, static_cast<int>(std::round(length / spacing_)));
  bucket_len_ = length / buckets_;
  held_volume_.assign(buckets_, 0.0);
  held_momentum_.assign(buckets_, Vector2d::Zero());
  open_fraction_.assign(buckets_, 1.0);
  model_rate_ = 0.0;
}

double WoundModel::WidthAt(double s) const {
  double f = 1.0;
  if (profile_ == WidthProfile::kSerrated) {
    f += variation_ * std::sin(2.0 * std::numbers::pi * s / period_);
  } else if (profile_ == WidthProfile::kIrregular) {
    f += variation_ * Noise(s / period_, 7919u * static_cast<unsigned>(index_ + 1));
  }
  return params_.width * Spindle(s, path_.length) * std::max(0.2, f);
}

double WoundModel::DepthAt(double s) const { return params_.depth * Spindle(s, path_.length); }

// Wendland C2 in 2D with support R: 7/(πR²)(1 − q)⁴(1 + 4q), q = r/R.
double WoundModel::Kernel(double r) const {
  const double q = r / support_;
  if (q >= 1.0) return 0.0;
  const double a = 1.0 - q;
  return 7.0 / (std::numbers::pi * support_ * support_) * a * a * a * a * (1.0 + 4.0 * q);
}

double WoundModel::KernelDerivative(double r) const {
  const double q = r / support_;
  if (q >= 1.0) return 0.0;
  const double a = 1.0 - q;
  return 7.0 / (std::numbers::pi * support_ * support_) * (-20.0 * q * a * a * a) / support_;
}

double WoundModel::DriveAt(double t) const {
  if (params_.pulsation <= 0) return params_.drive;
  const double beat = std::max(0.0, std::sin(2.0 * std::numbers::pi * params_.heart_rate / 60.0 * t));
  return params_.drive * std::max(0.0, 1.0 + params_.pulsation * (4.0 * beat * beat - 1.0));
}

double WoundModel::ColumnDrag(double width, double from, double to) const {
  // ∫ 12μ/ρ · w/(w + m·y)³ dy from `from` to `to` below the opening.
  const double m = kFunnelSlope;
  const double a = width + m * from, b = width + m * to;
  return 12.0 * mu_ / rho0_ * width / (2.0 * m) * (1.0 / (a * a) - 1.0 / (b * b));
}

double WoundModel::ModelRate(double a) const {
  double q = 0.0;
  for (int j = 0; j < columns_; ++j) {
    const double w = column_width_[j], d = column_depth_[j];
    const double layer = std::min(kExitLayer * sigma_, d);
    // Drag over the column, clotting at the opening included; the outflow's kinetic energy is
    // the u²/2.
    const int b = std::min(buckets_ - 1, static_cast<int>((j + 0.5) * column_len_ / bucket_len_));
    const double f = std::max(0.05, open_fraction_[b]);
    const double kd = ColumnDrag(w, 0.0, layer) / (f * f) + ColumnDrag(w, layer, d);
    const double u = -kd + std::sqrt(kd * kd + 2.0 * a * d);
    q += w * column_len_ * u;
  }
  return q;
}

void WoundModel::Open() {
  opened_ = active_ = true;
  // Fill the slit at rest, row by row from the floor.
  for (int j = 0; j < columns_; ++j) {
    const double sj = (j + 0.5) * column_len_;
    for (double n = -column_depth_[j] + 0.5 * sigma_; n < -0.25 * sigma_; n += sigma_) {
      x_.emplace_back(sj, n);
      v_.emplace_back(Vector2d::Zero());
    }
  }
  cells_s_ = static_cast<int>(std::ceil(path_.length / support_)) + 1;
  cells_n_ = static_cast<int>(std::ceil(depth_max_ / support_)) + 2;
}

void WoundModel::Close() {
  active_ = false;
  x_ = {};
  v_ = {};
  pressure_ = {};
  accel_ = {};
  held_volume_.assign(buckets_, 0.0);
  held_momentum_.assign(buckets_, Vector2d::Zero());
  rate_ = 0.0;
}

void WoundModel::Bounds(double margin, Vector3d& lo, Vector3d& hi) const {
  lo = Vector3d::Constant(std::numeric_limits<double>::max());
  hi = -lo;
  for (const auto& p : path_.points) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  lo -= Vector3d::Constant(margin);
  hi += Vector3d::Constant(margin);
}

void WoundModel::OpenOrClose(const SimState& s) {
  if (Opens(s)) Open();
  if (active_ && s.t >= params_.stop) Close();
}

void WoundModel::Prepare(const SimState& s, const NearbyParticles& nearby) {
  if (!active_) return;
  if (steps_++ % kOpenInterval == 0 && s.scene.hardening.enabled) UpdateOpenFraction(s, nearby);
  span_ = {s.t, s.dt, true};
}

void WoundModel::StepModel() {
  if (!span_.waiting) return;
  span_.waiting = false;
  const double t_end = span_.t + span_.dt;
  const double crossed_before = bled_volume_ + HeldVolume();
  // The internal model steps at its own step: it waits until that much time has gathered (its
  // blood is slow), then takes whole steps of it and keeps the rest for the next surface step,
  // so that a surface step a little longer than its own costs one step of it, not two halves.
  // At the wound's stop it catches up to the present in equal substeps.
  const double t0 = std::max(span_.t, params_.start);
  const double t_now = std::min(t_end, params_.stop);
  pending_time_ += std::max(0.0, t_now - t0);
  const double dt_in = 0.3 * sigma_ / (sound_speed_ + max_speed_);
  if (pending_time_ >= dt_in || t_end >= params_.stop) {
    const bool flush = t_end >= params_.stop;
    const int substeps = flush ? std::max(1, static_cast<int>(std::ceil(pending_time_ / dt_in - 1e-9)))
                               : static_cast<int>(std::floor(pending_time_ / dt_in));
    const double h = flush ? pending_time_ / substeps : dt_in;
    const double t_from = t_now - pending_time_;
    for (int k = 0; k < substeps; ++k) Substep(h, t_from + (k + 0.5) * h);
    pending_time_ = flush ? 0.0 : std::max(0.0, pending_time_ - substeps * h);
  }
  const double crossed = bled_volume_ + HeldVolume() - crossed_before;
  if (span_.dt > 0) {
    const double blend = 1.0 - std::exp(-span_.dt / kRateTime);
    rate_ += (crossed / span_.dt - rate_) * blend;
  }
  model_rate_ = ModelRate(DriveAt(t_end));
}

void WoundModel::Substep(double h, double t) {
  const std::size_t n = x_.size();
  max_speed_ = 0.0;
  const double area = sigma_ * sigma_;
  const double c2 = sound_speed_ * sound_speed_;
  // Cells of the support's size over the section.
  const auto cell_of = [&](const Vector2d& x) {
    const int cs = std::clamp(static_cast<int>(x.x() / support_), 0, cells_s_ - 1);
    const int cn = std::clamp(static_cast<int>(-x.y() / support_), 0, cells_n_ - 1);
    return cs * cells_n_ + cn;
  };
  const int ncells = cells_s_ * cells_n_;
  cell_start_.assign(static_cast<std::size_t>(ncells) + 1, 0);
  for (std::size_t i = 0; i < n; ++i) ++cell_start_[cell_of(x_[i]) + 1];
  for (int c = 0; c < ncells; ++c) cell_start_[c + 1] += cell_start_[c];
  cell_items_.resize(n);
  cell_fill_.assign(cell_start_.begin(), cell_start_.end() - 1);
  for (std::size_t i = 0; i < n; ++i) cell_items_[cell_fill_[cell_of(x_[i])]++] = static_cast<std::uint32_t>(i);
  // Each pair within the support once, for both sums below: a cell's own pairs, and those with
  // the four cells after it (along n, and the next column's three), none of them twice.
  const double support2 = support_ * support_;
  pairs_.clear();
  auto pair_up = [&](std::uint32_t i, std::uint32_t j) {
    const Vector2d d = x_[i] - x_[j];
    const double r2 = d.squaredNorm();
    if (r2 < support2) pairs_.push_back({i, j, d, std::sqrt(r2)});
  };
  for (int cs = 0; cs < cells_s_; ++cs) {
    for (int cn = 0; cn < cells_n_; ++cn) {
      const int c = cs * cells_n_ + cn;
      const std::uint32_t b = cell_start_[c], e = cell_start_[c + 1];
      if (b == e) continue;
      const int after[4][2] = {{cs, cn + 1}, {cs + 1, cn - 1}, {cs + 1, cn}, {cs + 1, cn + 1}};
      for (std::uint32_t k = b; k < e; ++k) {
        const std::uint32_t i = cell_items_[k];
        for (std::uint32_t q = k + 1; q < e; ++q) pair_up(i, cell_items_[q]);
        for (const auto& [as, an] : after) {
          if (as >= cells_s_ || an < 0 || an >= cells_n_) continue;
          const int o = as * cells_n_ + an;
          for (std::uint32_t q = cell_start_[o]; q < cell_start_[o + 1]; ++q) pair_up(i, cell_items_[q]);
        }
      }
    }
  }
  // Pressure p/ρ from the kernel sum: c²(ratio − 1), no tension (the opening is a free surface).
  pressure_.resize(n);
  kernel_sum_.assign(n, Kernel(0.0));
  for (const Pair& q : pairs_) {
    const double w = Kernel(q.r);
    kernel_sum_[q.i] += w;
    kernel_sum_[q.j] += w;
  }
  for (std::size_t i = 0; i < n; ++i) {
    pressure_[i] = static_cast<float>(c2 * std::max(0.0, area * kernel_sum_[i] / rest_sum_ - 1.0));
  }
  // Pressure and artificial viscosity, equal and opposite on the pair.
  const double a = DriveAt(t);
  accel_.assign(n, Vector2d(0.0, a));
  for (const Pair& q : pairs_) {
    if (q.r <= 0) continue;
    const Vector2d grad = KernelDerivative(q.r) / q.r * q.d;
    double pij = pressure_[q.i] + pressure_[q.j];
    const double vr = (v_[q.i] - v_[q.j]).dot(q.d);
    if (vr < 0) pij -= kArtificial * sound_speed_ * support_ * vr / (q.r * q.r + 0.01 * support_ * support_);
    const Vector2d f = area * pij * grad;
    accel_[q.i] -= f;
    accel_[q.j] += f;
  }
  // Symplectic Euler with the slit's drag taken implicitly (it is stiff in narrow cuts).
  for (std::size_t i = 0; i < n; ++i) {
    // Hele-Shaw drag of the funnel at this depth, per sheet velocity (the velocity at the
    // opening): the blood there moves w/w_local as fast, in a gap w_local wide.
    const double w = WidthAt(x_[i].x());
    const double w_local = w - kFunnelSlope * std::min(0.0, x_[i].y());
    double k = 12.0 * mu_ * w / (rho0_ * w_local * w_local * w_local);
    const double layer = std::min(kExitLayer * sigma_, DepthAt(x_[i].x()));
    if (x_[i].y() > -layer) {
      // The opening: clotted blood narrows it (slot drag ∝ 1/width²), and the outflow leaves
      // with its kinetic energy, a loss of u²/2 over the layer.
      const int b = std::clamp(static_cast<int>(x_[i].x() / bucket_len_), 0, buckets_ - 1);
      const double f = std::max(0.05, open_fraction_[b]);
      k = k / (f * f) + std::abs(v_[i].y()) / (2.0 * layer);
    }
    v_[i] = (v_[i] + h * accel_[i]) / (1.0 + h * k);
    x_[i] += h * v_[i];
    max_speed_ = std::max(max_speed_, v_[i].norm());
    // Walls: the ends of the cut and its floor.
    const double lo = 0.25 * sigma_, hi = path_.length - 0.25 * sigma_;
    if (x_[i].x() < lo) {
      x_[i].x() = lo;
      v_[i].x() = std::max(0.0, v_[i].x());
    } else if (x_[i].x() > hi) {
      x_[i].x() = hi;
      v_[i].x() = std::min(0.0, v_[i].x());
    }
    const double floor = -DepthAt(x_[i].x()) + 0.25 * sigma_;
    if (x_[i].y() < floor) {
      x_[i].y() = floor;
      v_[i].y() = std::max(0.0, v_[i].y());
    }
  }
  // The opening: a particle above n = 0 has bled, unless its bucket is full (then it waits).
  for (std::size_t i = 0; i < x_.size();) {
    if (x_[i].y() < 0) {
      ++i;
      continue;
    }
    const int b = std::clamp(static_cast<int>(x_[i].x() / bucket_len_), 0, buckets_ - 1);
    const double vs = spacing_ * spacing_ * spacing_;
    if (held_volume_[b] >= kMaxHeld * vs) {
      x_[i].y() = -1e-9;
      v_[i].y() = std::min(0.0, v_[i].y());
      ++i;
      continue;
    }
    const double volume = area * WidthAt(x_[i].x());
    held_volume_[b] += volume;
    held_momentum_[b] += volume * v_[i];
    x_[i] = x_.back();
    v_[i] = v_.back();
    x_.pop_back();
    v_.pop_back();
  }
  // Inflow at the floor: blood from the cut vessels enters a column one spacing below its
  // lowest particle, moving with it, once there is room above the floor.
  lowest_.assign(columns_, -1);
  for (std::size_t i = 0; i < x_.size(); ++i) {
    const int j = std::clamp(static_cast<int>(x_[i].x() / column_len_), 0, columns_ - 1);
    if (lowest_[j] < 0 || x_[i].y() < x_[lowest_[j]].y()) lowest_[j] = static_cast<long>(i);
  }
  for (int j = 0; j < columns_ && x_.size() < kMaxInVivo; ++j) {
    const double floor = -column_depth_[j];
    const double top = lowest_[j] < 0 ? 0.0 : x_[lowest_[j]].y();
    if (top - floor < 1.5 * sigma_) continue;
    const Vector2d u = lowest_[j] < 0 ? Vector2d::Zero() : v_[lowest_[j]];
    x_.emplace_back((j + 0.5) * column_len_, std::max(floor + 0.5 * sigma_, top - sigma_));
    v_.push_back(u);
  }
}

WoundInfo DescribeWound(int index, const WoundParams& params, const WoundPath& path) {
  WoundInfo info;
  info.index = index;
  info.blade = params.blade;
  info.bleeding = params.bleeding;
  info.width = params.width;
  info.depth = params.depth;
  info.length = path.length;
  info.start = params.start;
  info.stop = params.stop;
  info.path = path.points;
  info.normals = path.normals;
  return info;
}

WoundInfo WoundModel::Info() const {
  WoundInfo info = DescribeWound(index_, params_, path_);
  info.active = active_;
  info.in_vivo = x_.size();
  info.emitted = emitted_;
  info.bled_volume = bled_volume_;
  info.rate = rate_;
  info.model_rate = active_ ? model_rate_ : 0.0;
  double open = 0.0;
  for (const double f : open_fraction_) open += f;
  info.open_fraction = open / static_cast<double>(open_fraction_.size());
  info.held_volume = HeldVolume();
  return info;
}

void WoundModel::Save(BinaryWriter& out) const {
  out.Put(static_cast<std::int32_t>(index_));
  out.Put(static_cast<std::uint32_t>(buckets_));
  out.PutBool(opened_);
  out.PutBool(active_);
  out.Put(mu_);
  out.PutVector(held_volume_);
  out.PutVector(held_momentum_);
  out.PutVector(open_fraction_);
  out.Put(static_cast<std::int64_t>(steps_));
  out.Put(pending_time_);
  out.Put(max_speed_);
  out.PutVector(x_);
  out.PutVector(v_);
  out.PutVector(pressure_);
  out.Put(static_cast<std::int32_t>(cells_s_));
  out.Put(static_cast<std::int32_t>(cells_n_));
  out.Put(static_cast<std::uint64_t>(emitted_));
  out.Put(bled_volume_);
  out.Put(rate_);
  out.Put(model_rate_);
}

void WoundModel::Load(BinaryReader& in) {
  const std::string name = "wound " + std::to_string(index_);
  const auto index = in.Get<std::int32_t>(name);
  if (index != index_) BinaryReader::Fail(name, "holds wound " + std::to_string(index));
  const auto buckets = in.Get<std::uint32_t>(name);
  if (buckets != static_cast<std::uint32_t>(buckets_)) {
    BinaryReader::Fail(name, "has " + std::to_string(buckets) +
                                 " buckets along its opening, this wound " +
                                 std::to_string(buckets_) + " (another cut)");
  }
  opened_ = in.GetBool(name);
  active_ = in.GetBool(name);
  mu_ = in.Get<double>(name);
  held_volume_ = in.GetVector<double>(name);
  held_momentum_ = in.GetVector<Vector2d>(name);
  open_fraction_ = in.GetVector<double>(name);
  if (held_volume_.size() != buckets || held_momentum_.size() != buckets ||
      open_fraction_.size() != buckets) {
    BinaryReader::Fail(name, "has bucket lists of another length than its bucket count");
  }
  steps_ = static_cast<long>(in.Get<std::int64_t>(name));
  pending_time_ = in.Get<double>(name);
  max_speed_ = in.Get<double>(name);
  x_ = in.GetVector<Vector2d>(name);
  v_ = in.GetVector<Vector2d>(name);
  pressure_ = in.GetVector<float>(name);
  if (v_.size() != x_.size())
    BinaryReader::Fail(name, "has in-vivo velocities of another count than positions");
  cells_s_ = in.Get<std::int32_t>(name);
  cells_n_ = in.Get<std::int32_t>(name);
  emitted_ = static_cast<std::size_t>(in.Get<std::uint64_t>(name));
  bled_volume_ = in.Get<double>(name);
  rate_ = in.Get<double>(name);
  model_rate_ = in.Get<double>(name);
}

void WoundsStage::Save(BinaryWriter& out) const {
  out.Put(static_cast<std::uint32_t>(wounds_.size()));
  for (const auto& w : wounds_) w->Save(out);
}

void WoundsStage::Load(BinaryReader& in) {
  const auto count = in.Get<std::uint32_t>("wound count");
  if (count != wounds_.size()) {
    BinaryReader::Fail("wound count", "is " + std::to_string(count) + ", the simulation has " +
                                          std::to_string(wounds_.size()) + " wounds");
  }
  // Load into copies and swap them in at the end: a bad stream leaves every wound as it was.
  std::vector<std::unique_ptr<WoundModel>> loaded;
  for (const auto& w : wounds_) {
    loaded.push_back(std::make_unique<WoundModel>(*w));
    loaded.back()->Load(in);
  }
  wounds_ = std::move(loaded);
}

}  // namespace bleedsim::detail
