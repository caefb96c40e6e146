// bleedsim-server: serves the HTTP API of DESIGN §3 (so far: health, schema, default scene).
#include "listener.h"

#include <CLI/CLI.hpp>

#include <boost/asio/io_context.hpp>
#include <boost/asio/signal_set.hpp>

#include <iostream>

int main(int argc, char** argv) {
  using namespace bleedsim::server;
  ServerOptions o;
  CLI::App app{"bleedsim-server: bleeding simulations over HTTP"};
  app.add_option("--host", o.host, "address to bind (loopback unless told otherwise)");
  app.add_option("--port", o.port, "port (0: any free port, printed at start)");
  app.add_option("--data-dir", o.data_dir, "folder for session checkpoints");
  app.add_option("--assets", o.assets, "folder skin meshes are read from");
  app.add_option("--token", o.token, "token mutating requests must carry");
  app.add_option("--body-limit", o.body_limit, "largest request body, bytes");
  app.add_option("--header-limit", o.header_limit, "largest request header, bytes");
  app.add_option("--idle-timeout", o.idle_timeout_s, "seconds an idle connection is kept");
  CLI11_PARSE(app, argc, argv);
  try {
    boost::asio::io_context ioc{1};
    const auto address = boost::asio::ip::make_address(o.host);
    auto listener = std::make_shared<Listener>(ioc, boost::asio::ip::tcp::endpoint{address, o.port},
                                               std::make_shared<const Routes>(o));
    listener->Run();
    std::cout << "bleedsim-server listening on http://" << o.host << ":" << listener->Port() << "/"
              << std::endl;
    boost::asio::signal_set signals(ioc, SIGINT, SIGTERM);
    signals.async_wait([&ioc](const boost::system::error_code&, int) { ioc.stop(); });
    ioc.run();
  } catch (const std::exception& e) {
    std::cerr << "bleedsim-server: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
