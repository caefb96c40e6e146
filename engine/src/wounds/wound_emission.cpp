// Bleeding onto the skin: the clotting at a wound's opening from the surface particles over
// it, the room a bled particle needs there, its emission from the fullest buckets, and the
// stage's scan for the surface particles near each open wound.
#include "wounds/wound_stage.h"

#include "sph/stages.h"

#include <bleedsim/simulation.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <vector>

namespace bleedsim::detail {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;

constexpr double kRoom = 0.85;            // spacings of clearance a bled particle needs
constexpr double kMaxCompression = 1.01;  // density a bled particle may give its neighbours, of ρ0

}  // namespace

void NearbyParticles::Clear(double cell, const Vector3d& lo, const Vector3d& hi) {
  cell_ = cell;
  lo_ = CellOf(lo);
  const std::array<std::int64_t, 3> top = CellOf(hi);
  for (int a = 0; a < 3; ++a) dims_[a] = std::max<std::int64_t>(0, top[a] - lo_[a] + 1);
  sealed_ = false;
  staged_.clear();
  aside_.clear();
}

void NearbyParticles::Seal() {
  const std::uint64_t cells = static_cast<std::uint64_t>(dims_[0] * dims_[1] * dims_[2]);
  items_.resize(staged_.size());
  sparse_ = cells > 16 * staged_.size() + 65536;
  if (sparse_) {
    std::stable_sort(staged_.begin(), staged_.end(), [](const Staged& p, const Staged& q) { return p.cell < q.cell; });
    keys_.resize(staged_.size());
    for (std::size_t k = 0; k < staged_.size(); ++k) {
      keys_[k] = staged_[k].cell;
      items_[k] = staged_[k].index;
    }
  } else {
    start_.assign(cells + 1, 0);
    for (const Staged& p : staged_) ++start_[p.cell + 1];
    for (std::uint64_t c = 0; c < cells; ++c) start_[c + 1] += start_[c];
    keys_.assign(start_.begin(), start_.end() - 1);
    for (const Staged& p : staged_) items_[keys_[p.cell]++] = p.index;
  }
  sealed_ = true;
}

std::pair<std::uint32_t, std::uint32_t> NearbyParticles::Range(std::uint64_t flat) const {
  if (!sparse_) return {start_[flat], start_[flat + 1]};
  const auto [b, e] = std::equal_range(keys_.begin(), keys_.end(), flat);
  return {static_cast<std::uint32_t>(b - keys_.begin()), static_cast<std::uint32_t>(e - keys_.begin())};
}

void WoundModel::UpdateOpenFraction(const SimState& s, const NearbyParticles& nearby) {
  const double reach2 = std::pow(1.5 * spacing_, 2);
  for (int b = 0; b < buckets_; ++b) {
    Vector3d p, nrm, tan;
    path_.At((b + 0.5) * bucket_len_, p, nrm, tan);
    const Vector3d centre = p + 0.5 * spacing_ * nrm;
    double sum = 0.0;
    int count = 0;
    nearby.ForNear(centre, [&](std::uint32_t i) {
      if ((s.ps.x[i] - centre).squaredNorm() > reach2) return;
      sum += HardeningValue(s.ps.timer[i], s.scene.hardening);
      ++count;
    });
    open_fraction_[b] = count ? 1.0 - sum / count : 1.0;
  }
}

bool WoundModel::EmitAt(SimState& s, int b, NearbyParticles& nearby) {
  const double vs = spacing_ * spacing_ * spacing_;
  // A new particle closer than this to another would meet a pressure spike and splash.
  const double room2 = std::pow(kRoom * spacing_, 2);
  auto& ps = s.ps;
  Vector3d p, nrm, tan;
  path_.At((b + 0.5) * bucket_len_, p, nrm, tan);
  const Vector3d across = nrm.cross(tan);
  // Spots above the opening, nearest first: on the skin, beside, then on top of blood there.
  for (const double up : {0.5, 1.0, 1.5, 2.0, 2.5}) {
    for (const Vector3d& side : {Vector3d::Zero().eval(), Vector3d(0.5 * spacing_ * tan),
                                 Vector3d(-0.5 * spacing_ * tan), Vector3d(0.5 * spacing_ * across),
                                 Vector3d(-0.5 * spacing_ * across)}) {
      const Vector3d x = p + up * spacing_ * nrm + side;
      // Room: no particle too close, and none compressed beyond 1 % by the newcomer (blood
      // resting at the cut sits at ρ0, closer than the lattice, and would spring apart).
      bool free = true;
      double rho_new = s.mass * s.kernels.Poly6(0.0);
      if (s.wall) rho_new += s.wall->Get(WallTables::kDensity, up * spacing_);
      nearby.ForNear(x, [&](std::uint32_t i) {
        const double r2 = (ps.x[i] - x).squaredNorm();
        const double w = s.mass * s.kernels.Poly6(r2);
        rho_new += w;
        free = free && r2 >= room2 && ps.rho[i] + w <= kMaxCompression * s.rho0;
      });
      if (!free || rho_new > kMaxCompression * s.rho0) continue;
      const Vector2d u = held_momentum_[b] / held_volume_[b];
      const std::size_t i = ps.Size();
      ps.Resize(i + 1);
      ps.x[i] = x;
      ps.v[i] = u.x() * tan + u.y() * nrm;
      ps.a[i].setZero();
      ps.rho[i] = static_cast<float>(rho_new);
      ps.p[i] = 0.0f;
      ps.mu[i] = static_cast<float>(mu_);
      ps.timer[i] = 0.0f;
      ps.side[i] = 0;
      ps.layer[i] = Layer::kSurface;
      ps.skin_n[i] = nrm.cast<float>();
      ps.id[i] = s.next_id++;
      if (s.skin) UpdateSkinContact(s, i, false);
      nearby.Insert(static_cast<std::uint32_t>(i), x);
      held_momentum_[b] *= (held_volume_[b] - vs) / held_volume_[b];
      held_volume_[b] -= vs;
      ++emitted_;
      bled_volume_ += vs;
      ++s.emitted;
      s.bled_volume += vs;
      return true;
    }
  }
  return false;
}

void WoundModel::Emit(SimState& s, NearbyParticles& nearby) {
  const double vs = spacing_ * spacing_ * spacing_;
  double total = 0.0;
  int fullest = 0;
  for (int b = 0; b < buckets_; ++b) {
    if (held_volume_[b] >= vs) EmitAt(s, b, nearby);
    total += held_volume_[b];
    if (held_volume_[b] > held_volume_[fullest]) fullest = b;
  }
  // A slow wound fills no single bucket for a long time: once the whole opening holds a
  // particle's worth, it comes out at the fullest bucket, drawn from all of them.
  if (total < vs || held_volume_[fullest] >= vs) return;
  const std::vector<double> volume_before = held_volume_;
  const std::vector<Vector2d> momentum_before = held_momentum_;
  Vector2d momentum = Vector2d::Zero();
  for (int b = 0; b < buckets_; ++b) momentum += held_momentum_[b];
  const double keep = (total - vs) / total;
  for (int b = 0; b < buckets_; ++b) {
    held_volume_[b] *= keep;
    held_momentum_[b] *= keep;
  }
  held_volume_[fullest] += vs;
  held_momentum_[fullest] += momentum * (vs / total);
  if (!EmitAt(s, fullest, nearby)) {
    held_volume_ = volume_before;  // no room: the blood stays where it was
    held_momentum_ = momentum_before;
  }
}

double WoundModel::HeldVolume() const {
  double held = 0.0;
  for (const double v : held_volume_) held += v;
  return held;
}

void WoundsStage::Join() {
  if (!running_) return;
  running_ = false;
  models_->wait();
}

void WoundsStage::Run(SimState& s) {
  Join();
  // The surface particles near each open wound, for the room check and clotting at its opening.
  nearby_.resize(wounds_.size());
  std::vector<std::pair<Vector3d, Vector3d>> boxes(wounds_.size());
  std::vector<std::size_t> active;
  for (std::size_t w = 0; w < wounds_.size(); ++w) {
    wounds_[w]->Bounds(4.0 * s.spacing, boxes[w].first, boxes[w].second);
    // Cells of the kernel's and the clotting's reach.
    nearby_[w].Clear(std::max(s.h, 1.5 * s.spacing), boxes[w].first, boxes[w].second);
    if (!wounds_[w]->Active() && !wounds_[w]->Opens(s)) continue;
    active.push_back(w);
  }
  if (!active.empty()) {
    const std::size_t n = s.ps.Size();
    const Vector3d* x = s.ps.x.data();
    for (const std::size_t w : active) {
      const double lx = boxes[w].first.x(), ly = boxes[w].first.y(), lz = boxes[w].first.z();
      const double hx = boxes[w].second.x(), hy = boxes[w].second.y(), hz = boxes[w].second.z();
      NearbyParticles& near = nearby_[w];
      for (std::size_t i = 0; i < n; ++i) {
        // Out at the first bound missed: on the default scene's course half the time of a test
        // of all six without branches.
        if (x[i].x() >= lx && x[i].x() <= hx && x[i].y() >= ly && x[i].y() <= hy && x[i].z() >= lz &&
            x[i].z() <= hz) {
          near.Insert(static_cast<std::uint32_t>(i), x[i]);
        }
      }
    }
    for (const std::size_t w : active) nearby_[w].Seal();
  }
  // What the models bled over the last step comes out (before a wound at its stop closes), then
  // they take this one.
  for (const std::size_t w : active) {
    if (wounds_[w]->Active()) wounds_[w]->Emit(s, nearby_[w]);
    wounds_[w]->OpenOrClose(s);
    wounds_[w]->Prepare(s, nearby_[w]);
  }
  if (active.empty()) return;
  models_->run([this, active] {
    for (const std::size_t w : active) wounds_[w]->StepModel();
  });
  running_ = true;
}

}  // namespace bleedsim::detail
