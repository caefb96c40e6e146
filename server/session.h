// Sessions: simulations hosted by the server. A registry owns them; a small pool of workers steps
// them in turns, a frame at a time, never on an I/O thread. This file knows no sockets: viewers
// are an interface the WebSocket code implements.
#pragma once

#include "metrics.h"
#include "wire.h"

#include <bleedsim/simulation.h>

#include <nlohmann/json.hpp>

#include <condition_variable>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

namespace bleedsim::server {

/// @brief An answer for a client: an HTTP status and a JSON body (a problem when status ≥ 400).
struct Reply {
  int status = 200;
  nlohmann::json body;
  std::string location;  ///< Location header of a 201, "" for none
};
using ReplyFn = std::function<void(Reply)>;

/// @brief An RFC 9457 problem body; `pointer` names the offending field when there is one.
nlohmann::json ProblemJson(int status, const std::string& detail, const std::string& pointer = "");
Reply ProblemReply(int status, const std::string& detail, const std::string& pointer = "");

/// @brief Someone watching a session (a WebSocket connection).
class Viewer {
 public:
  /// @brief Frames a lossless viewer may have unsent before its session waits for it.
  static constexpr std::size_t kLosslessWindow = 4;
  virtual ~Viewer() = default;
  virtual StreamFormat Format() const = 0;
  /// @brief Whether the viewer gets every frame: its session waits while kLosslessWindow frames
  /// are unsent to it (bleedsim submit). Otherwise the newest frame wins.
  virtual bool Lossless() const = 0;
  /// @brief Frames given to the viewer and not yet written (thread-safe).
  virtual std::size_t Backlog() const = 0;
  /// @brief A frame: replaces one not yet sent (the newest wins), or queues for a lossless viewer.
  virtual void SendFrame(std::shared_ptr<const std::string> message) = 0;
  /// @brief A control message (state, problem): always delivered, in order.
  virtual void SendControl(std::shared_ptr<const std::string> message) = 0;
  /// @brief The session is gone: close once the messages already given are sent.
  virtual void Finish() = 0;
};

/// @brief Where scenes may read meshes: the assets folder and the uploads folder.
struct MeshFolders {
  std::string assets;   ///< "" when the server reads no mesh files
  std::string uploads;  ///< uploaded meshes; scenes name them "uploads/NAME"
};

/// @brief Validates a scene from a client: meshes only by relative name inside the assets or
/// uploads folder (no "..", no absolute path, no link leading outside), then LoadScene.
/// @throw SceneError naming the key; MeshError.
Scene LoadClientScene(const nlohmann::json& doc, const MeshFolders& folders);

/// @brief Position precision of a session's MESHOPT frames: a sixth of its surface voxel.
float MeshPrecision(const Simulation& sim);

struct SessionLimits {
  std::size_t max_sessions = 16;
  std::size_t max_particles = 200000;   ///< per session
  double checkpoint_every = 2.0;        ///< simulated seconds between checkpoints while running
  int threads = 0;                      ///< threads per simulation (0: all cores)
};

class Registry;

/// @brief One hosted simulation. Every public method is thread-safe; the simulation itself is
/// touched only by the worker that holds the session.
class Session : public std::enable_shared_from_this<Session> {
 public:
  Session(std::string id, std::unique_ptr<Simulation> sim, std::string created);
  const std::string& Id() const { return id_; }
  /// @brief The state of GET /api/v1/sessions/{id}: run state, sim time, stats, wounds, scene.
  nlohmann::json State() const;
  /// @brief A short entry for the session list.
  nlohmann::json Summary() const;
  const SurfaceMesh& SkinMesh() const { return skin_; }

  void AddViewer(const std::shared_ptr<Viewer>& viewer);
  void RemoveViewer(const Viewer* viewer);

 private:
  friend class Registry;
  enum class RunState { kPaused, kRunning, kFailed };
  struct Target {
    double until = 0.0;
    long steps = -1;  ///< total steps to reach; −1: none
  };

  /// @brief Runs queued commands, then one frame when running. @return whether work remains.
  bool Work(Registry& registry);
  void Post(std::function<void(Simulation&)> command);
  void Publish(const FrameStats* stats);  ///< refreshes the snapshot; encodes and sends a frame
  void Broadcast(const std::string& message);
  void RefreshSnapshot();
  bool HasWork() const;

  const std::string id_;
  const std::string created_;
  std::unique_ptr<Simulation> sim_;  // worker only
  SurfaceMesh skin_;                 // immutable

  mutable std::mutex mu_;
  std::deque<std::function<void(Simulation&)>> commands_;
  RunState run_state_ = RunState::kPaused;
  Target target_;
  nlohmann::json problem_;           // why it failed or stopped, null when none
  nlohmann::json snapshot_;          // state without run state, refreshed by the worker
  std::optional<FrameStats> last_stats_;
  std::shared_ptr<const SurfaceMesh> mesh_;  // blood surface of mesh_frame_
  long mesh_frame_ = -1;
  std::map<StreamFormat, std::shared_ptr<const std::string>> last_frame_;  // encoded, of mesh_frame_
  std::vector<std::weak_ptr<Viewer>> viewers_;
  bool queued_ = false;              // in the registry's ready queue or being worked on
  bool waiting_ = false;             // running, but a lossless viewer has a full window
  bool deleted_ = false;
  double last_checkpoint_ = -1.0;    // sim time
};

/// @brief All sessions, the worker pool and the checkpoints.
class Registry {
 public:
  Registry(SessionLimits limits, MeshFolders folders, std::string data_dir, Metrics& metrics);
  ~Registry();
  Registry(const Registry&) = delete;
  Registry& operator=(const Registry&) = delete;

  /// @brief Starts the workers. @param workers number of sessions stepped at once.
  void Start(int workers);
  /// @brief Brings back every checkpointed session, paused; reports and skips bad checkpoints.
  /// @return the number restored.
  std::size_t Restore();
  /// @brief Stops the workers after their current frame and checkpoints every session.
  void Drain();

  /// @brief Creates a session from a scene (null: the default), paused; 201 with its state.
  void Create(const nlohmann::json& scene, ReplyFn reply);
  std::shared_ptr<Session> Find(const std::string& id) const;
  std::vector<std::shared_ptr<Session>> List() const;
  /// @return false when there is no such session.
  bool Delete(const std::string& id);

  /// @brief POST run: {"until": s} or {"steps": n}; {} runs to the scene's duration.
  void Run(const std::shared_ptr<Session>& s, const nlohmann::json& body, ReplyFn reply);
  void Pause(const std::shared_ptr<Session>& s, ReplyFn reply);
  /// @brief POST wounds: 201 with the projected wound; 422 naming the field otherwise.
  void AddWound(const std::shared_ptr<Session>& s, const nlohmann::json& wound, ReplyFn reply);
  /// @brief PATCH: an RFC 7396 merge patch of the scene; 409 naming a key that cannot change live.
  void Patch(const std::shared_ptr<Session>& s, const nlohmann::json& patch, ReplyFn reply);
  /// @brief The blood mesh of the current state (built on a worker when frames build none).
  void Mesh(const std::shared_ptr<Session>& s, std::function<void(std::shared_ptr<const SurfaceMesh>)> done);
  /// @brief A viewer joined: it gets the state and the newest frame (built when there is none).
  void Watch(const std::shared_ptr<Session>& s, const std::shared_ptr<Viewer>& viewer);
  /// @brief A lossless viewer caught up: a session waiting for it steps on.
  void Resume(const std::shared_ptr<Session>& s);

  const SessionLimits& Limits() const { return limits_; }
  const MeshFolders& Folders() const { return folders_; }
  std::size_t Count() const;

 private:
  friend class Session;
  void Wake(const std::shared_ptr<Session>& s);
  void WorkerLoop();
  void Checkpoint(Session& s);  // on the worker holding s
  std::string CheckpointPath(const std::string& id) const;

  SessionLimits limits_;
  MeshFolders folders_;
  std::string data_dir_;
  Metrics& metrics_;

  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::map<std::string, std::shared_ptr<Session>> sessions_;
  std::size_t creating_ = 0;  // sessions being built
  std::deque<std::shared_ptr<Session>> ready_;
  std::deque<std::function<void()>> tasks_;
  bool stopping_ = false;
  std::vector<std::thread> workers_;
};

}  // namespace bleedsim::server
