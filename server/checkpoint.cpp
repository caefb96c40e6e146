// Session checkpoints: magic, header JSON, the engine's state, CRC-32 of all before it, written
// atomically; and bringing every session back from them at start.
#include "log.h"
#include "session.h"

#include <bleedsim/errors.h>

#include <boost/crc.hpp>

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace bleedsim::server {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr char kCheckpointMagic[] = "BLEEDSIM-CHECKPOINT 1\n";

void WriteAll(int fd, const std::string& data, const std::string& path) {
  std::size_t done = 0;
  while (done < data.size()) {
    const ssize_t n = ::write(fd, data.data() + done, data.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw Error("cannot write '" + path + "': " + std::strerror(errno));
    }
    done += static_cast<std::size_t>(n);
  }
}

// temporary file, fsync, rename, fsync of the folder: a reader sees the old file or the new one.
void WriteAtomically(const std::string& path, const std::string& data) {
  const std::string tmp = path + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw Error("cannot write '" + tmp + "': " + std::strerror(errno));
  try {
    WriteAll(fd, data, tmp);
    if (::fsync(fd) != 0) throw Error("cannot sync '" + tmp + "': " + std::strerror(errno));
  } catch (...) {
    ::close(fd);
    throw;
  }
  ::close(fd);
  if (std::rename(tmp.c_str(), path.c_str()) != 0) throw Error("cannot rename '" + tmp + "': " + std::strerror(errno));
  const int dir = ::open(fs::path(path).parent_path().c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir >= 0) {
    ::fsync(dir);
    ::close(dir);
  }
}

std::uint32_t Crc32(const std::string& data) {
  boost::crc_32_type crc;
  crc.process_bytes(data.data(), data.size());
  return crc.checksum();
}

void PutU64(std::string& out, std::uint64_t v) {
  for (int k = 0; k < 8; ++k) out.push_back(static_cast<char>((v >> (8 * k)) & 0xFF));
}

std::uint64_t GetU64(const std::string& in, std::size_t at) {
  if (at + 8 > in.size()) throw InputError("truncated");
  std::uint64_t v = 0;
  for (int k = 0; k < 8; ++k) v |= static_cast<std::uint64_t>(static_cast<unsigned char>(in[at + k])) << (8 * k);
  return v;
}

}  // namespace


std::string Registry::CheckpointPath(const std::string& id) const {
  return (fs::path(data_dir_) / "sessions" / (id + ".ckpt")).string();
}

void Registry::Checkpoint(Session& s) {
  if (data_dir_.empty()) return;
  try {
    std::ostringstream state;
    s.sim_->SaveState(state);
    const json header = {{"id", s.id_}, {"created", s.created_}, {"scene", s.sim_->GetScene().resolved},
                         {"sim_time", s.sim_->Time()}, {"written", NowIso()}};
    std::string data = kCheckpointMagic;
    const std::string h = header.dump(), blob = state.str();
    PutU64(data, h.size());
    data += h;
    PutU64(data, blob.size());
    data += blob;
    const std::uint32_t crc = Crc32(data);
    for (int k = 0; k < 4; ++k) data.push_back(static_cast<char>((crc >> (8 * k)) & 0xFF));
    WriteAtomically(CheckpointPath(s.id_), data);
    s.last_checkpoint_ = s.sim_->Time();
    metrics_.checkpoints += 1;
  } catch (const std::exception& e) {
    LogEvent({{"event", "checkpoint_failed"}, {"session", s.id_}, {"error", e.what()}});
  }
}

std::size_t Registry::Restore() {
  if (data_dir_.empty()) return 0;
  std::size_t restored = 0;
  for (const auto& entry : fs::directory_iterator(fs::path(data_dir_) / "sessions")) {
    if (entry.path().extension() != ".ckpt") continue;
    const std::string path = entry.path().string();
    try {
      std::ifstream in(path, std::ios::binary);
      const std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
      const std::size_t magic = sizeof(kCheckpointMagic) - 1;
      if (data.size() < magic + 20 || data.compare(0, magic, kCheckpointMagic) != 0) {
        throw InputError("not a bleedsim checkpoint");
      }
      std::uint32_t crc = 0;
      for (int k = 0; k < 4; ++k) crc |= static_cast<std::uint32_t>(static_cast<unsigned char>(data[data.size() - 4 + k])) << (8 * k);
      if (Crc32(data.substr(0, data.size() - 4)) != crc) throw InputError("checksum mismatch");
      const std::uint64_t hlen = GetU64(data, magic);
      if (magic + 8 + hlen + 8 > data.size() - 4) throw InputError("truncated");
      const json header = json::parse(data.substr(magic + 8, hlen));
      const std::uint64_t blen = GetU64(data, magic + 8 + hlen);
      if (magic + 16 + hlen + blen != data.size() - 4) throw InputError("truncated");
      std::istringstream blob(data.substr(magic + 16 + hlen, blen));
      const std::string id = header.at("id").get<std::string>();
      auto sim = std::make_unique<Simulation>(LoadClientScene(header.at("scene"), folders_),
                                              SimulationOptions{limits_.threads, nullptr});
      sim->RestoreState(blob);
      auto s = std::make_shared<Session>(id, std::move(sim), header.value("created", NowIso()));
      s->last_checkpoint_ = s->sim_->Time();
      std::lock_guard lock(mu_);
      sessions_[id] = s;
      metrics_.sessions = sessions_.size();
      ++restored;
      LogEvent({{"event", "session_restored"}, {"session", id}, {"sim_time", header.value("sim_time", 0.0)}});
    } catch (const std::exception& e) {
      metrics_.checkpoints_skipped += 1;
      LogEvent({{"event", "checkpoint_skipped"}, {"file", path}, {"reason", e.what()}});
    }
  }
  return restored;
}

}  // namespace bleedsim::server
