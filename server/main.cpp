// bleedsim-server: simulation sessions over HTTP and WebSocket (DESIGN §3, §7).
#include "listener.h"
#include "server.h"

#include <CLI/CLI.hpp>

#include <boost/asio/io_context.hpp>
#include <boost/asio/signal_set.hpp>
#include <boost/asio/steady_timer.hpp>

#include <tbb/global_control.h>

#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <thread>

#ifndef BLEEDSIM_VIEWER_DIR
#define BLEEDSIM_VIEWER_DIR ""
#endif

int main(int argc, char** argv) {
  using namespace bleedsim::server;
  ServerOptions o;
  o.viewer_dir = BLEEDSIM_VIEWER_DIR;
  bool print_routes = false;
  CLI::App app{"bleedsim-server: bleeding simulations over HTTP and WebSocket"};
  app.add_option("--host", o.host, "address to bind (loopback unless told otherwise)")->capture_default_str();
  app.add_option("--port", o.port, "port (0: any free port, printed at start)")->capture_default_str();
  app.add_option("--data-dir", o.data_dir, "folder for session checkpoints and uploaded meshes");
  app.add_option("--assets", o.assets, "folder skin meshes are read from (by relative name)");
  app.add_option("--viewer", o.viewer_dir, "folder of the browser viewer, served at / (default: the source tree's, "
                 "else the installed one)")->capture_default_str();
  app.add_option("--token", o.token, "token mutating requests must carry (also BLEEDSIM_TOKEN)")
      ->envname("BLEEDSIM_TOKEN");
  app.add_option("--cors", o.cors_origin, "an origin allowed cross-origin requests (off unless given)");
  app.add_option("--body-limit", o.body_limit, "largest JSON request body, bytes")->capture_default_str();
  app.add_option("--mesh-limit", o.mesh_limit, "largest uploaded mesh, bytes")->capture_default_str();
  app.add_option("--header-limit", o.header_limit, "largest request header, bytes")->capture_default_str();
  app.add_option("--message-limit", o.message_limit, "largest WebSocket message from a client, bytes")
      ->capture_default_str();
  app.add_option("--max-connections", o.max_connections, "open connections at most")->capture_default_str();
  app.add_option("--max-sessions", o.sessions.max_sessions, "sessions at most")->capture_default_str();
  app.add_option("--max-particles", o.sessions.max_particles, "particles per session at most")->capture_default_str();
  app.add_option("--header-timeout", o.header_timeout_s, "seconds to receive a request header")->capture_default_str();
  app.add_option("--body-timeout", o.body_timeout_s, "seconds to receive a request body")->capture_default_str();
  app.add_option("--idle-timeout", o.idle_timeout_s, "seconds an idle connection is kept")->capture_default_str();
  app.add_option("--checkpoint-every", o.sessions.checkpoint_every,
                 "simulated seconds between checkpoints of a running session")->capture_default_str();
  app.add_option("--workers", o.workers, "sessions stepped at once (0: half the cores, at least 1)")
      ->capture_default_str();
  app.add_option("--threads", o.sessions.threads, "threads per session's step (0: all cores)")->capture_default_str();
  app.add_flag("--print-routes", print_routes, "print the routes (METHOD PATH) and exit");
  CLI11_PARSE(app, argc, argv);
  if (print_routes) {
    for (const auto& r : RouteTable()) std::cout << boost::beast::http::to_string(r.method) << ' ' << r.path << '\n';
    return 0;
  }
  try {
    const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
    // Sessions' steps share the cores: TBB's workers never outnumber them.
    tbb::global_control parallelism(tbb::global_control::max_allowed_parallelism, cores);
    const int workers = o.workers > 0 ? o.workers : static_cast<int>(std::max(1u, cores / 2));
    // Uploaded meshes live with the checkpoints, or for this run only in a temporary folder.
    std::string temporary_uploads;
    if (!o.data_dir.empty()) {
      o.uploads_dir = o.data_dir + "/uploads";
      std::filesystem::create_directories(o.uploads_dir);
    } else {
      std::string pattern = (std::filesystem::temp_directory_path() / "bleedsim-uploads-XXXXXX").string();
      if (!mkdtemp(pattern.data())) throw std::runtime_error("cannot make a folder for uploaded meshes");
      o.uploads_dir = temporary_uploads = pattern;
    }
    if (!std::filesystem::is_directory(o.viewer_dir) && o.viewer_dir == BLEEDSIM_VIEWER_DIR) {
      // An installed server: the viewer is installed beside it, in ../share/bleedsim/web_viewer.
      std::error_code ec;
      const auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
      o.viewer_dir = ec ? "" : (exe.parent_path().parent_path() / "share/bleedsim/web_viewer").string();
    }
    if (!o.viewer_dir.empty() && !std::filesystem::is_directory(o.viewer_dir)) {
      std::cerr << "bleedsim-server: no viewer at '" << o.viewer_dir << "'; serving the API only\n";
      o.viewer_dir.clear();
    }

    boost::asio::io_context ioc{o.io_threads};
    Server server(ioc, o);
    const std::size_t restored = server.registry.Restore();
    server.registry.Start(workers);
    const auto address = boost::asio::ip::make_address(o.host);
    auto listener = std::make_shared<Listener>(ioc, boost::asio::ip::tcp::endpoint{address, o.port}, server);
    listener->Run();
    std::cout << "bleedsim-server listening on http://" << o.host << ":" << listener->Port() << "/ ("
              << restored << " sessions restored, " << workers << " workers)" << std::endl;

    // SIGTERM drains: stop accepting, finish the frames in progress, checkpoint, close, exit 0.
    boost::asio::signal_set signals(ioc, SIGINT, SIGTERM);
    std::thread drainer;
    signals.async_wait([&](const boost::system::error_code& ec, int) {
      if (ec) return;
      listener->Stop();
      drainer = std::thread([&] {
        std::thread watchdog([] {
          std::this_thread::sleep_for(std::chrono::seconds(9));
          std::cerr << "bleedsim-server: drain took too long; exiting\n";
          std::_Exit(0);
        });
        watchdog.detach();
        server.registry.Drain();
        server.CloseStreams();
        std::this_thread::sleep_for(std::chrono::milliseconds(300));  // close frames go out
        ioc.stop();
      });
    });
    std::vector<std::thread> io;
    for (int k = 1; k < o.io_threads; ++k) io.emplace_back([&ioc] { ioc.run(); });
    ioc.run();
    for (auto& t : io) t.join();
    if (drainer.joinable()) drainer.join();
    if (!temporary_uploads.empty()) std::filesystem::remove_all(temporary_uploads);
    std::cout << "bleedsim-server: drained" << std::endl;
  } catch (const std::exception& e) {
    std::cerr << "bleedsim-server: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
