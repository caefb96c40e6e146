// A simulation's checkpoint: SaveState() and RestoreState(), the counters, every particle column
// by name and each wound model, little-endian with a versioned header.
#include "sim/simulation_impl.h"

#include "core/binary_io.h"

#include <bleedsim/errors.h>

#include <algorithm>
#include <istream>
#include <ostream>
#include <string>
#include <type_traits>

namespace bleedsim {

using detail::SimState;

namespace {

// The header of a state stream: a magic word and the layout's version. Version 1 had no
// viscous_a column (the last): it is read with that column zero, as for new particles.
constexpr char kStateMagic[8] = {'B', 'L', 'D', 'S', 'T', 'A', 'T', 'E'};
constexpr std::uint32_t kStateVersion = 2;
constexpr std::uint32_t kOldestStateVersion = 1;

}  // namespace

void Simulation::SaveState(std::ostream& out) const {
  const SimState& s = *state_;
  detail::BinaryWriter w(out);
  w.Bytes(kStateMagic, sizeof kStateMagic);
  w.Put(kStateVersion);
  w.Put(s.spacing);
  w.Put(s.t);
  w.Put(s.dt);
  w.Put(static_cast<std::int64_t>(s.step));
  w.Put(static_cast<std::int64_t>(impl_->frame));
  w.Put(static_cast<std::int64_t>(impl_->total_steps));
  w.Put(static_cast<std::uint64_t>(s.emitted));
  w.Put(static_cast<std::uint64_t>(s.removed));
  w.Put(s.bled_volume);
  w.Put(s.next_id);
  // Every column by name, element size and count, so a store with other columns is refused.
  w.Put(static_cast<std::uint64_t>(s.ps.Size()));
  std::uint32_t columns = 0;
  s.ps.ForEachColumn([&](std::string_view, const auto&) { ++columns; });
  w.Put(columns);
  s.ps.ForEachColumn([&](std::string_view name, const auto& column) {
    w.PutString(name);
    w.Put(static_cast<std::uint32_t>(sizeof(column[0])));
    w.PutVector(column);
  });
  if (impl_->wounds) {
    impl_->wounds->Save(w);
  } else {
    detail::WoundsStage().Save(w);
  }
  if (!out) throw Error("checkpoint: the stream could not be written");
}

void Simulation::RestoreState(std::istream& in) {
  FinishSurface();  // a frame's surface still building reads the field cache
  SimState& s = *state_;
  detail::BinaryReader r(in);
  char magic[sizeof kStateMagic];
  r.Bytes(magic, sizeof magic, "header");
  if (!std::equal(magic, magic + sizeof magic, kStateMagic)) {
    throw InputError("checkpoint: not a bleedsim state (bad magic header)");
  }
  const auto version = r.Get<std::uint32_t>("version");
  if (version < kOldestStateVersion || version > kStateVersion) {
    throw InputError("checkpoint: version " + std::to_string(version) + ", this engine reads versions " +
                     std::to_string(kOldestStateVersion) + " to " + std::to_string(kStateVersion));
  }
  const auto spacing = r.Get<double>("particle spacing");
  if (spacing != s.spacing) {
    throw InputError("checkpoint: written for /fluid/spacing " + std::to_string(spacing) +
                     ", the simulation has " + std::to_string(s.spacing) + " (another scene)");
  }
  const auto t = r.Get<double>("time");
  const auto dt = r.Get<double>("step size");
  const auto step = r.Get<std::int64_t>("step counter");
  const auto frame = r.Get<std::int64_t>("frame counter");
  const auto total_steps = r.Get<std::int64_t>("step total");
  const auto emitted = r.Get<std::uint64_t>("emitted count");
  const auto removed = r.Get<std::uint64_t>("removed count");
  const auto bled_volume = r.Get<double>("bled volume");
  const auto next_id = r.Get<std::uint32_t>("next particle id");
  const auto particles = r.Get<std::uint64_t>("particle count");
  const auto columns = r.Get<std::uint32_t>("column count");
  ParticleStore ps;
  std::uint32_t expected = 0;
  ps.ForEachColumn([&](std::string_view, const auto&) { ++expected; });
  if (version == 1) --expected;  // no viscous_a
  if (columns != expected) {
    throw InputError("checkpoint: has " + std::to_string(columns) +
                     " particle columns, this engine " + std::to_string(expected));
  }
  ps.ForEachColumn([&](std::string_view name, auto& column) {
    if constexpr (std::is_same_v<std::decay_t<decltype(column[0])>, Eigen::Vector3f>) {
      if (version == 1 && name == "viscous_a") {
        column.assign(particles, Eigen::Vector3f::Zero());
        return;
      }
    }
    const std::string what = "column '" + std::string(name) + "'";
    const std::string given = r.GetString(what);
    if (given != name) {
      throw InputError("checkpoint: column '" + given + "' where '" + std::string(name) +
                       "' belongs");
    }
    const auto size = r.Get<std::uint32_t>(what);
    if (size != sizeof(column[0])) {
      throw InputError("checkpoint: " + what + " has " + std::to_string(size) +
                       "-byte entries, this engine " + std::to_string(sizeof(column[0])));
    }
    const auto count = r.Get<std::uint64_t>(what);
    if (count != particles) {
      throw InputError("checkpoint: " + what + " has " + std::to_string(count) + " entries for " +
                       std::to_string(particles) + " particles");
    }
    r.ReadElements(column, count, what);
  });
  // Wounds last: they load all or nothing, and nothing after them can fail.
  if (impl_->wounds) {
    impl_->wounds->Load(r);
  } else {
    detail::WoundsStage().Load(r);
  }
  s.ps = std::move(ps);
  s.t = t;
  s.dt = dt;
  s.step = static_cast<long>(step);
  impl_->frame = static_cast<long>(frame);
  impl_->total_steps = static_cast<long>(total_steps);
  s.emitted = static_cast<std::size_t>(emitted);
  s.removed = static_cast<std::size_t>(removed);
  s.bled_volume = bled_volume;
  s.next_id = next_id;
  // Each step rebuilds the grid first; build it now too, for MeanNeighbors() and the stats.
  impl_->arena.execute([&] { s.grid.Build(s.ps.x); });
  impl_->surface = SurfaceMesh{};
  impl_->surface_frame = impl_->frame;
  impl_->surface_seconds = 0.0;
}

}  // namespace bleedsim
