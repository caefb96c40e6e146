// bleedsim submit, cut and sessions: the commands that talk to a bleedsim-server.
#include "commands.h"
#include "outputs.h"
#include "progress.h"
#include "server_client.h"

#include "wire.h"

#include <bleedsim/errors.h>
#include <bleedsim/scene.h>
#include <bleedsim/simulation.h>
#include <bleedsim/surface.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <thread>

namespace bleedsim::cli {
namespace {

using nlohmann::json;
using namespace std::chrono_literals;

// The answer to a problem: its detail on stderr, exit 2 for the client's fault, 1 for the server's.
int Report(const ServerProblem& p, bool as_json) {
  if (as_json) {
    std::cout << p.Body().dump(2) << "\n";
  }
  std::cerr << "bleedsim: the server answered " << p.Status() << ": " << p.what();
  if (p.Body().contains("pointer")) std::cerr << " (at " << p.Body()["pointer"].get<std::string>() << ")";
  std::cerr << "\n";
  return p.Status() >= 500 ? 1 : 2;
}

int Report(const Unreachable& e, const std::string& url) {
  const std::string what = e.what();
  std::cerr << "bleedsim: " << (what.find(url) == std::string::npos ? url + ": " : "") << what << "\n";
  return 1;
}

TriangleMesh ToTriangles(const SurfaceMesh& m) {
  TriangleMesh t;
  t.vertices = m.vertices;
  for (const auto& f : m.triangles) t.triangles.emplace_back(int(f[0]), int(f[1]), int(f[2]));
  return t;
}

std::string Human(double bytes) {
  char s[32];
  if (bytes > 1e6) {
    std::snprintf(s, sizeof(s), "%.1f MB", bytes / 1e6);
  } else {
    std::snprintf(s, sizeof(s), "%.0f kB", bytes / 1e3);
  }
  return s;
}

}  // namespace

int SubmitCommand(const SubmitOptions& o) {
  // The scene, read and parsed here so that a broken file is a usage error before any request.
  json scene;
  {
    std::ifstream in(o.scene_path);
    if (!in) throw InputError("scene file '" + o.scene_path + "' cannot be read");
    try {
      scene = json::parse(in);
    } catch (const json::exception& e) {
      throw InputError("scene file '" + o.scene_path + "' is not valid JSON: " + e.what());
    }
  }
  if (o.duration >= 0) scene["time"]["duration"] = o.duration;
  const MeshFormat format = ParseMeshFormat(o.format);
  std::filesystem::create_directories(o.out_dir);
  ServerClient client(o.server, o.token);
  std::string id;
  json state;
  try {
    state = client.Call("POST", "/api/v1/sessions", &scene);
    id = state["id"].get<std::string>();
  } catch (const ServerProblem& p) {
    return Report(p, o.json);
  } catch (const Unreachable& e) {
    return Report(e, client.Url());
  }
  const double until = state["scene"]["time"]["duration"].get<double>();
  const double fps = state["scene"]["time"]["fps"].get<double>();
  const long frames = std::lround(until * fps);
  // What the files need from the scene: hardening's curve for particle files, the skin for POV-Ray.
  const Scene resolved = LoadScene(state["scene"], ".");
  std::optional<TriangleMesh> skin;
  CameraFocus focus;
  if (format == MeshFormat::kPov && resolved.skin.enabled) {
    const HttpReply r = client.Request("GET", "/api/v1/sessions/" + id + "/skin?encoding=raw", "",
                                       "application/x-protobuf");
    if (r.status != 200) throw ServerProblem(r.status, json{{"detail", "the skin could not be fetched"}});
    skin = ToTriangles(server::DecodeMeshMessage(r.body));
    std::vector<Eigen::Vector3d> points;
    for (const auto& w : state["wounds"]) {
      for (const auto& p : w["path"]) points.emplace_back(p[0].get<double>(), p[1].get<double>(), p[2].get<double>());
    }
    focus = FocusOn(points);
  }

  // The wounds with their projected paths, as `run` writes them.
  WriteWoundsJson(o.out_dir, state["wounds"]);
  std::ofstream stats(std::filesystem::path(o.out_dir) / "stats.jsonl");
  if (!stats) throw InputError("cannot write stats.jsonl in '" + o.out_dir + "'");
  std::string query = "encoding=" + o.encoding + "&lossless=1";
  if (o.particles) query += "&particles=1";
  if (!o.token.empty()) query += "&access_token=" + o.token;
  Progress progress(until);
  long last = -1;
  double bytes = 0.0;
  const auto t0 = std::chrono::steady_clock::now();
  int failures = 0;
  std::unique_ptr<Stream> stream;
  while (last < frames) {
    try {
      if (!stream) {
        // (Re)join: a restarted server brings the session back paused at its last checkpoint.
        stream = client.Open(id, query);
        const json s = client.Call("GET", "/api/v1/sessions/" + id);
        if (s["state"] == "failed") {
          std::cerr << "bleedsim: the session failed: " << s["problem"].value("detail", std::string()) << "\n";
          return 1;
        }
        if (s["state"] != "running" && s["sim_time"].get<double>() < until - 1e-9) {
          const json run = {{"until", until}};
          client.Call("POST", "/api/v1/sessions/" + id + "/run", &run);
        }
        failures = 0;
      }
      const auto message = stream->Read(15s);
      if (!message) throw Unreachable("no message from the server in 15 s");
      const server::ServerEvent e = server::DecodeServerMessage(*message);
      bytes += static_cast<double>(message->size());
      if (e.kind == server::ServerEvent::Kind::kProblem) {
        if (e.status >= 500 || e.status == 410) {
          std::cerr << "\nbleedsim: " << e.title << ": " << e.detail << "\n";
          return 1;
        }
        continue;
      }
      if (e.kind != server::ServerEvent::Kind::kFrame) continue;
      const long f = static_cast<long>(e.seq);
      if (f == 0) {
        if (o.particles && e.particles) {
          WriteParticlesPly(FrameName(o.out_dir, "particles", 0, "ply"), *e.particles, resolved.hardening);
        }
        continue;
      }
      if (f <= last) continue;  // seen before a reconnect
      stats << e.stats.dump() << "\n";
      stats.flush();
      if (o.particles && e.particles) {
        WriteParticlesPly(FrameName(o.out_dir, "particles", f, "ply"), *e.particles, resolved.hardening);
      }
      WriteSurface(FrameName(o.out_dir, "frame", f, MeshFormatExtension(format)), format, e.mesh,
                   skin ? &*skin : nullptr, focus);
      last = f;
      const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      char detail[200];
      std::snprintf(detail, sizeof(detail), "t=%.3f/%.3f s frame %ld/%ld %.1f frames/s %s", e.sim_time, until, f,
                    frames, static_cast<double>(f) / std::max(wall, 1e-9), Human(bytes).c_str());
      progress.Update(e.sim_time, detail);
    } catch (const Unreachable& e) {
      // Back off and rejoin: 0.5, 1, 2, 4, 4 ... s, for about a minute.
      stream.reset();
      if (++failures > 16) {
        progress.Finish();
        return Report(e, client.Url());
      }
      const auto wait = std::chrono::milliseconds(std::min(4000, 250 << std::min(failures, 4)));
      std::cerr << "\nbleedsim: " << e.what() << "; reconnecting in " << static_cast<double>(wait.count()) / 1000.0
                << " s\n";
      std::this_thread::sleep_for(wait);
    } catch (const ServerProblem& p) {
      progress.Finish();
      return Report(p, o.json);
    }
  }
  progress.Finish();
  if (stream) stream->Close();
  if (!o.keep) {
    try {
      client.Call("DELETE", "/api/v1/sessions/" + id);
    } catch (const std::exception&) {
    }
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (o.json) {
    std::cout << json{{"session", id}, {"frames", last}, {"sim_time", until}, {"wall_s", wall}, {"bytes", bytes},
                      {"out", o.out_dir}}
                     .dump(2)
              << "\n";
  } else {
    std::cout << "wrote " << last << " frames to " << o.out_dir << " (" << wall << " s, " << Human(bytes)
              << " received, session " << id << (o.keep ? ", kept" : "") << ")\n";
  }
  return 0;
}

int CutCommand(const CutOptions& o) {
  ServerClient client(o.server, o.token);
  json wound = {{"stroke", ParseStroke(o.stroke)}};
  if (!o.blade.empty()) wound["blade"] = o.blade;
  if (!o.bleeding.empty()) wound["bleeding"] = o.bleeding;
  try {
    const json w = client.Call("POST", "/api/v1/sessions/" + o.session + "/wounds", &wound);
    if (o.json) {
      std::cout << w.dump(2) << "\n";
    } else {
      const auto& a = w["path"].front();
      const auto& b = w["path"].back();
      std::printf("wound %d on session %s: %s, %s, %.1f mm along the skin, %zu path points from "
                  "(%.1f, %.1f, %.1f) to (%.1f, %.1f, %.1f) mm\n",
                  w.value("index", 0), o.session.c_str(), w.value("blade", "").c_str(), w.value("bleeding", "").c_str(),
                  w.value("length", 0.0) * 1e3, w["path"].size(), a[0].get<double>() * 1e3, a[1].get<double>() * 1e3,
                  a[2].get<double>() * 1e3, b[0].get<double>() * 1e3, b[1].get<double>() * 1e3, b[2].get<double>() * 1e3);
    }
  } catch (const ServerProblem& p) {
    return Report(p, o.json);
  } catch (const Unreachable& e) {
    return Report(e, client.Url());
  }
  return 0;
}

int SessionsCommand(const SessionsOptions& o) {
  ServerClient client(o.server, o.token);
  try {
    if (o.action == "list") {
      const json list = client.Call("GET", "/api/v1/sessions");
      if (o.json) {
        std::cout << list.dump(2) << "\n";
      } else {
        std::printf("%-14s %-8s %10s %8s %10s %7s\n", "id", "state", "sim_time", "frame", "particles", "viewers");
        for (const auto& s : list["sessions"]) {
          std::printf("%-14s %-8s %10.3f %8ld %10ld %7ld\n", s["id"].get<std::string>().c_str(),
                      s["state"].get<std::string>().c_str(), s["sim_time"].get<double>(), s["frame"].get<long>(),
                      s["particles"].get<long>(), s["viewers"].get<long>());
        }
      }
    } else if (o.action == "show") {
      json s = client.Call("GET", "/api/v1/sessions/" + o.id);
      if (!o.json) s.erase("scene");  // the whole scene only in --json
      std::cout << s.dump(2) << "\n";
    } else {
      client.Call("DELETE", "/api/v1/sessions/" + o.id);
      if (o.json) {
        std::cout << json{{"deleted", o.id}}.dump() << "\n";
      } else {
        std::cout << "deleted session " << o.id << "\n";
      }
    }
  } catch (const ServerProblem& p) {
    return Report(p, o.json);
  } catch (const Unreachable& e) {
    return Report(e, client.Url());
  }
  return 0;
}

}  // namespace bleedsim::cli
