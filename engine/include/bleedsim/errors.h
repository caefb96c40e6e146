// The engine's exceptions: one base and a few kinds, so callers map them to exit codes or HTTP.
#pragma once

#include <cstddef>
#include <stdexcept>
#include <string>

namespace bleedsim {

/// @brief Base of every exception the engine throws.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

/// @brief Bad input: a scene key, value or file the user can fix (CLI exit 2, HTTP 4xx).
class InputError : public Error {
 public:
  explicit InputError(const std::string& what) : Error(what) {}
};

/// @brief A scene error at a JSON pointer, e.g. "/fluid/spacing: 0 is out of range [1e-05, 0.1]".
class SceneError : public InputError {
 public:
  SceneError(std::string pointer, const std::string& message)
      : InputError((pointer.empty() ? std::string("/") : pointer) + ": " + message),
        pointer_(std::move(pointer)) {}
  /// @brief The JSON pointer (RFC 6901) of the offending key; "" for the whole document.
  const std::string& Pointer() const { return pointer_; }

 private:
  std::string pointer_;
};

/// @brief A skin mesh that cannot be read, is empty or degenerate, or would need absurd memory.
class MeshError : public InputError {
 public:
  explicit MeshError(const std::string& what) : InputError(what) {}
};

/// @brief NaN or Inf appeared in the state: names the step and the first bad particle.
class DivergenceError : public Error {
 public:
  DivergenceError(long step, std::size_t particle_id, const std::string& what)
      : Error(what), step_(step), particle_id_(particle_id) {}
  long Step() const { return step_; }
  std::size_t ParticleId() const { return particle_id_; }

 private:
  long step_;
  std::size_t particle_id_;
};

/// @brief Raised between stages when an interrupter asked the run to stop.
class Cancelled : public Error {
 public:
  Cancelled() : Error("cancelled") {}
};

}  // namespace bleedsim
