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
    nearby_[w].Clear(std::max(s.h, 1.5 * s.spacing));  // the kernel and the clotting reach
    if (!wounds_[w]->Active() && !wounds_[w]->Opens(s)) continue;
    wounds_[w]->Bounds(4.0 * s.spacing, boxes[w].first, boxes[w].second);
    active.push_back(w);
  }
  if (!active.empty()) {
    for (std::size_t i = 0; i < s.ps.Size(); ++i) {
      const Vector3d& x = s.ps.x[i];
      for (const std::size_t w : active) {
        if ((x.array() >= boxes[w].first.array()).all() && (x.array() <= boxes[w].second.array()).all()) {
          nearby_[w].Insert(static_cast<std::uint32_t>(i), x);
        }
      }
    }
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
