#include "foxglove_ws.hpp"

#include <civetweb.h>
#include <dds/ddsi/ddsi_serdata.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <thread>

namespace gaze::ros_bridge {

struct FoxgloveServer::Client {
  mg_connection* conn = nullptr;
  std::mutex m;
  std::condition_variable cv;
  struct Frame {
    int opcode;
    std::string data;
  };
  std::deque<Frame> queue;
  size_t bytes = 0;
  bool closing = false;
  std::vector<std::pair<uint32_t, uint32_t>> subs;  ///< (subscription id, channel id)
  std::thread sender;
  uint64_t dropped = 0;

  /// Queues a frame; drops the oldest ones while the queue is full. Returns the number dropped.
  uint64_t push(int opcode, std::string data) {
    std::lock_guard<std::mutex> lock(m);
    uint64_t d = 0;
    while (!queue.empty() && (queue.size() >= kQueueFrames || bytes + data.size() > kQueueBytes)) {
      bytes -= queue.front().data.size();
      queue.pop_front();
      ++d;
    }
    bytes += data.size();
    queue.push_back({opcode, std::move(data)});
    dropped += d;
    cv.notify_one();
    return d;
  }

  void run(std::atomic<uint64_t>& sent) {
    for (;;) {
      Frame f;
      {
        std::unique_lock<std::mutex> lock(m);
        cv.wait(lock, [this] { return closing || !queue.empty(); });
        if (closing) return;
        f = std::move(queue.front());
        queue.pop_front();
        bytes -= f.data.size();
      }
      if (mg_websocket_write(conn, f.opcode, f.data.data(), f.data.size()) <= 0) {
        std::lock_guard<std::mutex> lock(m);
        closing = true;  // the connection is gone: nothing more to send
        return;
      }
      if (f.opcode == MG_WEBSOCKET_OPCODE_BINARY) sent.fetch_add(1);
    }
  }
};

namespace {

std::string status_json(int level, const std::string& message) {
  return nlohmann::json{{"op", "status"}, {"level", level}, {"message", message}}.dump();
}

const char* kSubprotocols[] = {"foxglove.websocket.v1"};
mg_websocket_subprotocols g_subprotocols{1, kSubprotocols};

thread_local std::string start_log;
int log_start_message(const mg_connection*, const char* message) {
  if (start_log.empty() && message) start_log = message;
  return 1;
}

}  // namespace

FoxgloveServer::FoxgloveServer(dds::Participant& p, const std::string& address, std::vector<FoxgloveChannel> channels)
    : channels_(std::move(channels)), latched_(channels_.size()) {
  for (const FoxgloveChannel& c : channels_) {
    dds_qos_t* q = dds_create_qos();
    dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
    dds_qset_history(q, DDS_HISTORY_KEEP_LAST, c.latched ? 1 : 64);
    dds_qset_durability(q, c.latched ? DDS_DURABILITY_TRANSIENT_LOCAL : DDS_DURABILITY_VOLATILE);
    const dds_entity_t r = dds_create_reader(p.id(), p.topic(c.desc, c.dds_topic.c_str()), q, nullptr);
    dds_delete_qos(q);
    readers_.push_back(dds::check(r, ("dds_create_reader " + c.dds_topic).c_str()));
  }
  mg_init_library(MG_FEATURES_WEBSOCKET);
  const std::string threads = std::to_string(kMaxClients + 2);
  const char* options[] = {"listening_ports", address.c_str(), "num_threads", threads.c_str(), "request_timeout_ms", "5000",
                           "websocket_timeout_ms", "3600000", "enable_websocket_ping_pong", "yes", nullptr};
  mg_callbacks callbacks{};
  callbacks.log_message = &log_start_message;
  start_log.clear();
  mg_init_data init{};
  init.callbacks = &callbacks;
  init.user_data = this;
  init.configuration_options = options;
  std::array<char, 256> text{};
  unsigned code = 0;
  mg_error_data error{&code, text.data(), text.size()};
  ctx_ = mg_start2(&init, &error);
  if (!ctx_) {
    mg_exit_library();
    for (dds_entity_t r : readers_) dds_delete(r);
    std::string why = text[0] ? std::string(text.data()) : std::string("unknown error");
    if (!start_log.empty()) why += " (" + start_log + ")";
    throw std::runtime_error("Foxglove WebSocket: cannot listen on " + address + ": " + why +
                             " (another process on the port? --foxglove HOST:PORT, port 0: a free one, or off)");
  }
  mg_set_websocket_handler_with_subprotocols(ctx_, "/", &g_subprotocols, &on_connect, &on_ready, &on_data, &on_close, this);
  std::array<mg_server_port, 4> ports{};
  const int np = mg_get_server_ports(ctx_, static_cast<int>(ports.size()), ports.data());
  url_ = "ws://" + address.substr(0, address.rfind(':')) + ":" + std::to_string(np > 0 ? ports[0].port : 0);
}

FoxgloveServer::~FoxgloveServer() {
  if (ctx_) {
    mg_stop(ctx_);  // closes every connection (on_close joins its sender)
    mg_exit_library();
  }
  for (dds_entity_t r : readers_) dds_delete(r);
}

void FoxgloveServer::attach(dds_entity_t waitset) {
  for (dds_entity_t r : readers_) {
    dds::check(dds_waitset_attach(waitset, dds_create_readcondition(r, DDS_ANY_STATE), 0), "dds_waitset_attach");
  }
}

int FoxgloveServer::on_connect(const mg_connection*, void* self) {
  auto* s = static_cast<FoxgloveServer*>(self);
  std::lock_guard<std::mutex> lock(s->mutex_);
  if (s->clients_.size() >= kMaxClients) {
    s->refused_.fetch_add(1);
    spdlog::warn("Foxglove WebSocket: connection refused: {} clients already (the most)", kMaxClients);
    return 1;
  }
  return 0;
}

void FoxgloveServer::on_ready(mg_connection* c, void* self) {
  auto* s = static_cast<FoxgloveServer*>(self);
  auto cl = std::make_shared<Client>();
  cl->conn = c;
  mg_set_user_connection_data(c, cl.get());
  nlohmann::json info = {{"op", "serverInfo"},
                         {"name", "gaze_ros_bridge"},
                         {"capabilities", nlohmann::json::array()},
                         {"supportedEncodings", nlohmann::json::array()},
                         {"metadata", nlohmann::json::object()},
                         {"sessionId", std::to_string(dds::now_ns())}};
  nlohmann::json adv = {{"op", "advertise"}, {"channels", nlohmann::json::array()}};
  for (size_t i = 0; i < s->channels_.size(); ++i) {
    const FoxgloveChannel& ch = s->channels_[i];
    adv["channels"].push_back({{"id", i + 1},
                               {"topic", ch.topic},
                               {"encoding", "cdr"},
                               {"schemaName", ch.schema_name},
                               {"schema", ch.schema},
                               {"schemaEncoding", "ros2msg"}});
  }
  cl->push(MG_WEBSOCKET_OPCODE_TEXT, info.dump());
  cl->push(MG_WEBSOCKET_OPCODE_TEXT, adv.dump());
  cl->sender = std::thread([cl, s] { cl->run(s->sent_); });
  std::lock_guard<std::mutex> lock(s->mutex_);
  s->clients_.push_back(cl);
  s->connections_.fetch_add(1);
  const mg_request_info* ri = mg_get_request_info(c);
  spdlog::info("Foxglove WebSocket: client {}:{} connected ({} now)", ri ? ri->remote_addr : "?", ri ? ri->remote_port : 0,
               s->clients_.size());
}

int FoxgloveServer::on_data(mg_connection* c, int bits, char* data, size_t len, void* self) {
  auto* s = static_cast<FoxgloveServer*>(self);
  auto* cl = static_cast<Client*>(mg_get_user_connection_data(c));
  if (cl == nullptr) return 0;
  const int opcode = bits & 0x0f;
  if (opcode == MG_WEBSOCKET_OPCODE_CONNECTION_CLOSE) return 0;
  if (opcode == MG_WEBSOCKET_OPCODE_PING || opcode == MG_WEBSOCKET_OPCODE_PONG) return 1;
  if (opcode == MG_WEBSOCKET_OPCODE_BINARY || opcode == MG_WEBSOCKET_OPCODE_CONTINUATION || len > kMaxTextBytes) {
    s->bad_.fetch_add(1);
    spdlog::warn("Foxglove WebSocket: {} frame of {} bytes: the server is read-only and takes text frames up to {} "
                 "bytes; connection closed",
                 opcode == MG_WEBSOCKET_OPCODE_BINARY ? "binary" : "text", len, kMaxTextBytes);
    return 0;
  }
  s->handle_text(*cl, std::string(data, len));
  return 1;
}

void FoxgloveServer::handle_text(Client& cl, const std::string& text) {
  nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  const std::string op = j.is_object() && j.contains("op") && j["op"].is_string() ? j["op"].get<std::string>() : "";
  auto refuse = [&](const std::string& why) {
    bad_.fetch_add(1);
    cl.push(MG_WEBSOCKET_OPCODE_TEXT, status_json(2, why));
  };
  if (op == "subscribe" && j.contains("subscriptions") && j["subscriptions"].is_array()) {
    for (const auto& sub : j["subscriptions"]) {
      if (!sub.is_object() || !sub.contains("id") || !sub["id"].is_number_unsigned() || !sub.contains("channelId") ||
          !sub["channelId"].is_number_unsigned()) {
        refuse("subscribe: each subscription needs an unsigned id and channelId");
        continue;
      }
      const uint32_t id = sub["id"].get<uint32_t>(), ch = sub["channelId"].get<uint32_t>();
      std::string latched;
      {
        std::lock_guard<std::mutex> lock(cl.m);
        const bool taken = std::any_of(cl.subs.begin(), cl.subs.end(), [id](const auto& p) { return p.first == id; });
        if (ch == 0 || ch > channels_.size() || taken || cl.subs.size() >= kMaxSubscriptions) {
          cl.queue.push_back({MG_WEBSOCKET_OPCODE_TEXT,
                              status_json(2, "subscribe " + std::to_string(id) + " to channel " + std::to_string(ch) +
                                                 ": unknown channel, id in use, or more than " +
                                                 std::to_string(kMaxSubscriptions) + " subscriptions")});
          cl.cv.notify_one();
          bad_.fetch_add(1);
          continue;
        }
        cl.subs.emplace_back(id, ch);
      }
      std::lock_guard<std::mutex> lock(mutex_);
      const auto& l = latched_[ch - 1];
      if (!l.empty()) {
        std::string f(13, '\0');
        f[0] = 0x01;
        std::memcpy(&f[1], &id, 4);
        const uint64_t t = static_cast<uint64_t>(dds::now_ns());
        std::memcpy(&f[5], &t, 8);
        f.append(reinterpret_cast<const char*>(l.data()), l.size());
        dropped_.fetch_add(cl.push(MG_WEBSOCKET_OPCODE_BINARY, std::move(f)));
      }
    }
  } else if (op == "unsubscribe" && j.contains("subscriptionIds") && j["subscriptionIds"].is_array()) {
    std::lock_guard<std::mutex> lock(cl.m);
    for (const auto& id : j["subscriptionIds"]) {
      if (!id.is_number_unsigned()) continue;
      const uint32_t v = id.get<uint32_t>();
      cl.subs.erase(std::remove_if(cl.subs.begin(), cl.subs.end(), [v](const auto& p) { return p.first == v; }), cl.subs.end());
    }
  } else if (op.empty()) {
    refuse("not a JSON object with an \"op\"");
  } else {
    refuse("op '" + op + "' not supported: this server is read-only (subscribe, unsubscribe)");
  }
}

void FoxgloveServer::on_close(const mg_connection* c, void* self) {
  auto* s = static_cast<FoxgloveServer*>(self);
  auto* raw = static_cast<Client*>(mg_get_user_connection_data(c));
  std::shared_ptr<Client> cl;
  {
    std::lock_guard<std::mutex> lock(s->mutex_);
    const auto it = std::find_if(s->clients_.begin(), s->clients_.end(), [raw](const auto& p) { return p.get() == raw; });
    if (it == s->clients_.end()) return;
    cl = *it;
    s->clients_.erase(it);
  }
  {
    std::lock_guard<std::mutex> lock(cl->m);
    cl->closing = true;
    cl->cv.notify_one();
  }
  if (cl->sender.joinable()) cl->sender.join();
  spdlog::info("Foxglove WebSocket: client gone ({} frames dropped for it)", cl->dropped);
}

void FoxgloveServer::pump() {
  for (size_t ch = 0; ch < readers_.size(); ++ch) {
    for (;;) {
      ddsi_serdata* sd[16];
      dds_sample_info_t si[16];
      const dds_return_t n = dds_takecdr(readers_[ch], sd, 16, si, DDS_ANY_STATE);
      if (n <= 0) break;
      std::lock_guard<std::mutex> lock(mutex_);
      for (int i = 0; i < n; ++i) {
        if (si[i].valid_data) {
          const size_t size = ddsi_serdata_size(sd[i]);
          std::string f(13 + size, '\0');
          f[0] = 0x01;
          const uint64_t t = static_cast<uint64_t>(si[i].source_timestamp);
          std::memcpy(&f[5], &t, 8);
          ddsi_serdata_to_ser(sd[i], 0, size, &f[13]);
          if (channels_[ch].latched) latched_[ch].assign(f.begin() + 13, f.end());
          for (const auto& cl : clients_) {
            std::vector<uint32_t> ids;
            {
              std::lock_guard<std::mutex> cl_lock(cl->m);
              for (const auto& [id, chan] : cl->subs) {
                if (chan == ch + 1) ids.push_back(id);
              }
            }
            for (uint32_t id : ids) {
              std::string copy = f;
              std::memcpy(&copy[1], &id, 4);
              dropped_.fetch_add(cl->push(MG_WEBSOCKET_OPCODE_BINARY, std::move(copy)));
            }
          }
        }
        ddsi_serdata_unref(sd[i]);
      }
    }
  }
}

FoxgloveCounts FoxgloveServer::counts() const {
  FoxgloveCounts c;
  c.connections = connections_.load();
  c.refused_connections = refused_.load();
  c.messages_sent = sent_.load();
  c.dropped = dropped_.load();
  c.bad_requests = bad_.load();
  return c;
}

}  // namespace gaze::ros_bridge
