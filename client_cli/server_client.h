// The `bleedsim` commands' client of bleedsim-server: HTTP requests and a session's WebSocket
// stream, each operation bounded by a timeout, speaking the same wire format as the viewer.
#pragma once

#include <nlohmann/json.hpp>

#include <chrono>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

namespace bleedsim::cli {

/// @brief The server could not be reached, or the connection dropped or timed out.
class Unreachable : public std::runtime_error {
 public:
  explicit Unreachable(const std::string& what) : std::runtime_error(what) {}
};

/// @brief The server answered with a problem (status ≥ 400).
class ServerProblem : public std::runtime_error {
 public:
  ServerProblem(int status, nlohmann::json problem);
  int Status() const { return status_; }
  const nlohmann::json& Body() const { return problem_; }

 private:
  int status_;
  nlohmann::json problem_;
};

struct HttpReply {
  int status = 0;
  std::string content_type;
  std::string body;
};

class Stream;

class ServerClient {
 public:
  /// @param url http://HOST:PORT[/]. @param token sent as a bearer token when not empty.
  /// @throw std::invalid_argument for a URL that is not http://HOST:PORT.
  ServerClient(const std::string& url, std::string token, std::chrono::milliseconds timeout = std::chrono::seconds(10));
  ~ServerClient();

  /// @brief One request; a fresh connection each time. @throw Unreachable.
  HttpReply Request(const std::string& method, const std::string& target, const std::string& body = "",
                    const std::string& accept = "application/json");
  /// @brief A JSON request whose answer must succeed. @throw ServerProblem, Unreachable.
  nlohmann::json Call(const std::string& method, const std::string& target, const nlohmann::json* body = nullptr);

  /// @brief Opens /api/v1/sessions/ID/stream?QUERY. @throw Unreachable, ServerProblem (refused upgrade).
  std::unique_ptr<Stream> Open(const std::string& session, const std::string& query);
  const std::string& Url() const { return url_; }

 private:
  std::string url_, host_, port_, token_;
  std::chrono::milliseconds timeout_;
};

/// @brief A session's WebSocket: binary ServerMessages in, ClientMessages out.
class Stream {
 public:
  ~Stream();
  /// @brief The next message; nullopt when none came within `wait`.
  /// @throw Unreachable when the connection closed or failed.
  std::optional<std::string> Read(std::chrono::milliseconds wait);
  void Close();
  /// @brief The close code the server sent (0 before a close).
  int CloseCode() const;

 private:
  friend class ServerClient;
  struct Impl;
  explicit Stream(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

/// @brief "x,y,z;x,y,z;..." (metres) as a JSON list of points. @throw std::invalid_argument.
nlohmann::json ParseStroke(const std::string& text);

}  // namespace bleedsim::cli
