#pragma once
/// The Foxglove WebSocket protocol (foxglove.websocket.v1) on the bridge:
/// Foxglove and Lichtblick connect to ws://HOST:PORT and see the bridge's ROS
/// topics live (the 3-D head from robot_description and /tf, joint states,
/// target and fixation points, diagnostics), decoded with the `ros2msg`
/// schemas the server advertises (ros2_schemas.hpp). docs/ROS2.md "Foxglove".
///
/// Read-only: the server advertises no client-publish, parameter or service
/// capability; a client's advertise, publish or any unknown op is answered
/// with a status message (level error) and counted. Per connection: at most
/// kMaxSubscriptions subscriptions; a text frame over kMaxTextBytes or a
/// binary frame closes the connection; at most kMaxClients connections (more
/// are refused at the handshake). Each connection has its own sender thread
/// and a bounded queue (kQueueFrames frames, kQueueBytes bytes): when a slow
/// client's queue is full the oldest frame is dropped and counted, so a slow
/// or stalled client never slows the bridge, the DDS side or other clients.
/// Latched channels (robot_description, /tf_static) send their newest
/// message on subscribe.
#include "gaze/dds/dds.hpp"

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

struct mg_context;
struct mg_connection;

namespace gaze::ros_bridge {

struct FoxgloveChannel {
  std::string topic;        ///< the ROS name, e.g. /head0/joint_states
  std::string dds_topic;    ///< rt/head0/joint_states
  std::string schema_name;  ///< sensor_msgs/msg/JointState
  std::string schema;       ///< ros2msg text
  const dds_topic_descriptor_t* desc = nullptr;
  bool latched = false;     ///< transient local: its newest message goes to every new subscriber
};

struct FoxgloveCounts {
  uint64_t connections = 0, refused_connections = 0, messages_sent = 0, dropped = 0, bad_requests = 0;
};

class FoxgloveServer {
 public:
  static constexpr size_t kMaxClients = 8;
  static constexpr size_t kMaxSubscriptions = 64;
  static constexpr size_t kMaxTextBytes = 65536;
  static constexpr size_t kQueueFrames = 512;
  static constexpr size_t kQueueBytes = 4u << 20;

  /// Listens on address (HOST:PORT, port 0: a free one); readers of every
  /// channel's DDS topic on the participant (no partition, reliable). Throws
  /// std::runtime_error naming the address when it cannot listen.
  FoxgloveServer(dds::Participant& p, const std::string& address, std::vector<FoxgloveChannel> channels);
  ~FoxgloveServer();
  FoxgloveServer(const FoxgloveServer&) = delete;
  FoxgloveServer& operator=(const FoxgloveServer&) = delete;
  const std::string& url() const { return url_; }
  /// Attaches the channel readers to the waitset.
  void attach(dds_entity_t waitset);
  /// Takes what arrived on every channel and queues it for its subscribers.
  void pump();
  FoxgloveCounts counts() const;

  struct Client;  // one connection (foxglove_ws.cpp)

 private:
  static int on_connect(const mg_connection* c, void* self);
  static void on_ready(mg_connection* c, void* self);
  static int on_data(mg_connection* c, int bits, char* data, size_t len, void* self);
  static void on_close(const mg_connection* c, void* self);
  void handle_text(Client& cl, const std::string& text);

  std::vector<FoxgloveChannel> channels_;
  std::vector<dds_entity_t> readers_;
  std::vector<std::vector<unsigned char>> latched_;  ///< newest CDR of each latched channel
  mg_context* ctx_ = nullptr;
  std::string url_;
  mutable std::mutex mutex_;
  std::vector<std::shared_ptr<Client>> clients_;
  std::atomic<uint64_t> connections_{0}, refused_{0}, sent_{0}, dropped_{0}, bad_{0};
};

}  // namespace gaze::ros_bridge
