// Bytes per triangle of the wire encodings: a real blood surface (a sheet of blood poured over the
// forearm), encoded RAW and MESHOPT, each also through DEFLATE as permessage-deflate sends it
// (Beast's deflate, level 6, 15-bit window, one message). Prints one JSON object.
//   bleedsim_wire_bench [--voxel M] [--time S]
#include "wire.h"

#include "bleedsim.pb.h"

#include <bleedsim/scene.h>
#include <bleedsim/simulation.h>

#include <boost/beast/zlib/deflate_stream.hpp>

#include <chrono>
#include <cstring>
#include <iostream>
#include <string>

namespace {

std::size_t Deflated(const std::string& in) {
  boost::beast::zlib::deflate_stream d;
  d.reset(6, 15, 8, boost::beast::zlib::Strategy::normal);  // as the server's permessage-deflate
  std::string out(in.size() + 1024, '\0');
  boost::beast::zlib::z_params z;
  z.next_in = in.data();
  z.avail_in = in.size();
  z.next_out = out.data();
  z.avail_out = out.size();
  boost::beast::error_code ec;
  d.write(z, boost::beast::zlib::Flush::sync, ec);
  return out.size() - z.avail_out;
}

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

int main(int argc, char** argv) {
  double voxel = 0.00025, t_end = 0.15;
  for (int k = 1; k + 1 < argc; k += 2) {
    if (!std::strcmp(argv[k], "--voxel")) voxel = std::stod(argv[k + 1]);
    if (!std::strcmp(argv[k], "--time")) t_end = std::stod(argv[k + 1]);
  }
  using nlohmann::json;
  json doc = {{"skin", {{"shape", "forearm"}}},
              {"fluid", {{"spacing", 0.001}, {"pressure", "dfsph"}}},
              {"blocks", {{{"min", {-0.05, 0.045, -0.02}}, {"max", {0.05, 0.051, 0.02}}}}},
              {"hardening", {{"t_start", 0.0}, {"t_congealed", 0.3}}},
              {"surface", {{"voxel", voxel}}},
              {"time", {{"fps", 30}}}};
  bleedsim::Simulation sim(bleedsim::LoadScene(doc));
  std::cerr << "wire_bench: " << sim.Particles().Size() << " particles, simulating " << t_end << " s\n";
  while (sim.Time() < t_end - 1e-9) sim.AdvanceFrame();
  const bleedsim::SurfaceMesh& mesh = sim.BuildSurface();
  const double tris = static_cast<double>(mesh.triangles.size());
  json out = {{"particles", sim.Particles().Size()}, {"voxel", voxel}, {"sim_time", sim.Time()},
              {"triangles", mesh.triangles.size()}, {"vertices", mesh.vertices.size()}};
  for (const auto enc : {bleedsim::server::MeshEncoding::kRaw, bleedsim::server::MeshEncoding::kMeshopt}) {
    const auto t0 = std::chrono::steady_clock::now();
    bleedsim::FrameStats stats;
    const std::string msg = bleedsim::server::EncodeFrameMessage(1, stats, mesh, enc, static_cast<float>(voxel / 6));
    const double encode = Seconds(t0);
    const std::size_t deflated = Deflated(msg);
    const auto per_tri = [tris](std::size_t bytes) { return static_cast<double>(bytes) / tris; };
    json e = {{"bytes", msg.size()}, {"bytes_per_triangle", per_tri(msg.size())}, {"deflate_bytes", deflated},
              {"deflate_bytes_per_triangle", per_tri(deflated)}, {"encode_ms", 1e3 * encode}};
    bleedsim::wire::ServerMessage decoded;
    decoded.ParseFromString(msg);
    const auto& m = decoded.frame().blood();
    if (enc == bleedsim::server::MeshEncoding::kMeshopt) {
      e["streams_per_triangle"] = {{"vertex", per_tri(m.vertex_stream().size())},
                                   {"normal", per_tri(m.normal_stream().size())},
                                   {"index", per_tri(m.index_stream().size())}};
    }
    out[bleedsim::server::MeshEncodingName(enc)] = e;
  }
  std::cout << out.dump(2) << "\n";
  return 0;
}
