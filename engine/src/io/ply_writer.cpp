// Particle output: one binary little-endian PLY per frame (DESIGN §3).
#include <bleedsim/errors.h>
#include <bleedsim/simulation.h>

#include <algorithm>
#include <fstream>
#include <vector>

namespace bleedsim {

double HardeningValue(double timer, const HardeningParams& h) {
  if (!h.enabled) return 0.0;
  return std::clamp((timer - h.t_start) / (h.t_congealed - h.t_start), 0.0, 1.0);
}

void WriteParticlesPly(const std::string& path, const ParticleStore& ps,
                       const HardeningParams& hardening) {
  std::ofstream out(path, std::ios::binary);
  if (!out) throw Error("cannot write '" + path + "'");
  out << "ply\nformat binary_little_endian 1.0\ncomment bleedsim particles\n"
      << "element vertex " << ps.Size() << "\n"
      << "property float x\nproperty float y\nproperty float z\n"
      << "property float vx\nproperty float vy\nproperty float vz\n"
      << "property float hardening\nproperty uchar layer\nproperty float mu\nend_header\n";
  struct __attribute__((packed)) Record {
    float x, y, z, vx, vy, vz, hardening;
    std::uint8_t layer;
    float mu;
  };
  std::vector<Record> rows(ps.Size());
  for (std::size_t i = 0; i < ps.Size(); ++i) {
    rows[i] = {static_cast<float>(ps.x[i].x()), static_cast<float>(ps.x[i].y()),
               static_cast<float>(ps.x[i].z()), static_cast<float>(ps.v[i].x()),
               static_cast<float>(ps.v[i].y()), static_cast<float>(ps.v[i].z()),
               static_cast<float>(HardeningValue(ps.timer[i], hardening)),
               static_cast<std::uint8_t>(ps.layer[i]), ps.mu[i]};
  }
  out.write(reinterpret_cast<const char*>(rows.data()),
            static_cast<std::streamsize>(rows.size() * sizeof(Record)));
  if (!out) throw Error("cannot write '" + path + "'");
}

}  // namespace bleedsim
