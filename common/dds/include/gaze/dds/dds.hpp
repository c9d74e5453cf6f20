#pragma once
/// Thin C++ layer over the Cyclone DDS 0.10 C API: participant, typed writers
/// and readers with the project's QoS, listeners installed at creation that
/// count (and log) every deadline, liveliness, sample-lost and
/// incompatible-QoS event, and a SIGINT/SIGTERM handler that wakes waitsets.
/// Services poll the counters; nothing here allocates after construction.
#include "gaze/config.hpp"
#include "gaze/log_sink.hpp"
#include "gaze_msgs.h"

#include <dds/dds.h>

#include <atomic>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <cstring>
#include <string>
#include <vector>

namespace gaze::dds {

class DdsError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};
/// Throws DdsError "what: <dds_strretcode>" when rc < 0; returns rc.
dds_return_t check(dds_return_t rc, const char* what);

/// CLOCK_REALTIME in nanoseconds (the stamps on every topic).
inline int64_t now_ns() { return dds_time(); }
inline int64_t seconds_to_ns(double s) { return static_cast<int64_t>(s * 1e9); }

/// Where this layer's log lines go when no sink is given: spdlog's default
/// logger in gaze_dds (the services and tools), nowhere in the application
/// SDK's gaze_client (an application's output stays its own; it passes a log
/// callback to see them). Defined once per library (log_spdlog.cpp, log_none.cpp).
LogSink* default_log_sink();

/// Refuses to run without a project Cyclone configuration: the default one
/// multicasts on the main interface. Throws with the reason; when not
/// required, warns on `log` instead.
void require_cyclone_config(bool required, LogSink* log = default_log_sink());
/// The same with the configuration's dds section, then the network check
/// (net_security.hpp, check_network_security): a plain configuration on a
/// network interface is refused unless dds.allow_plain_network or
/// GAZE_ALLOW_PLAIN_NETWORK=1; a secure one's identity certificate must be
/// valid now (CertificateError otherwise), and warns dds.cert_warn_days before its end.
void require_cyclone_config(const DdsConfig& dds, LogSink* log = default_log_sink());

/// Counters of one reader or writer, filled by its listener (DDS threads) and
/// read by the service and the monitor. Cumulative since creation.
struct EntityCounters {
  std::string topic;
  bool reader = true;
  std::atomic<uint64_t> deadline_missed{0};
  std::atomic<uint64_t> liveliness_lost{0};     ///< reader: alive writers that became not alive; writer: lease lost
  std::atomic<uint64_t> liveliness_gained{0};
  std::atomic<uint64_t> sample_lost{0};
  std::atomic<uint64_t> sample_rejected{0};     ///< by DDS (resource limits)
  std::atomic<uint64_t> incompatible_qos{0};
  std::atomic<uint64_t> rejected{0};            ///< by the service's validation
  std::atomic<uint64_t> samples{0};             ///< taken or written
  std::atomic<int32_t> alive_writers{0};        ///< reader: writers currently alive
  std::atomic<int32_t> matched{0};              ///< publications/subscriptions matched now
  std::atomic<int64_t> last_liveliness_change_ns{0};
  std::atomic<int64_t> last_log_ns{0};          ///< rate limit of the log lines
  LogSink* log = nullptr;                       ///< the participant's sink (null: none)
  void fill(gaze_msgs_TopicHealth& h) const;
};

/// The QoS kinds of the system (docs/TOPICS.md has the table and the reasons).
struct QosSpec {
  bool reliable = false;
  int history_depth = 1;          ///< keep last N
  bool transient_local = false;
  int late_joiner_depth = 1;      ///< transient local: samples a late-joining reader gets (durability service history)
  double deadline_s = 0.0;        ///< 0: none
  double liveliness_lease_s = 0.0;///< 0: automatic with infinite lease; else MANUAL_BY_TOPIC
  double lifespan_s = 0.0;        ///< 0: infinite
  bool exclusive_ownership = false;
  int ownership_strength = 0;     ///< writer side
  double latency_budget_s = 0.0;
};
dds_qos_t* make_qos(const QosSpec& s);  ///< caller dds_delete_qos()

/// The DDS partition of a robot / head identity: every reader and writer of
/// every service is in it, so that two robots (or two runs) on one domain
/// never match (docs/DEPLOY.md, "Several robots").
std::string robot_partition(const std::string& robot_id);
/// GAZE_ROBOT_ID when set, else `configured`; throws DdsError naming the
/// variable (or system.robot_id) when it is not a valid robot id.
std::string effective_robot_id(const std::string& configured);
/// GAZE_DDS_DOMAIN when set, else `configured`: the domain a Participant
/// joins; throws DdsError naming the variable when it is not an integer in
/// [0, 230] (tools check it with the rest of their configuration).
int effective_domain_id(int configured);

class Participant {
 public:
  /// Joins `domain_id` (or GAZE_DDS_DOMAIN when set: tests use their own
  /// domain) as robot `robot_id` (or GAZE_ROBOT_ID when set; system.robot_id
  /// of the configuration; tools and tests without one: the shipped default):
  /// one publisher and one subscriber in its partition, for every endpoint.
  /// Throws DdsError for a bad GAZE_DDS_DOMAIN or GAZE_ROBOT_ID. Its log
  /// lines (and its endpoints') go to `log` (null: none). With
  /// environment_overrides false, domain_id and robot_id are used as given
  /// (the application SDK resolves them itself).
  Participant(const std::string& service_name, int domain_id, const std::string& robot_id = kDefaultRobotId,
              LogSink* log = default_log_sink(), bool environment_overrides = true);
  ~Participant();
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;
  dds_entity_t id() const { return id_; }
  dds_entity_t publisher() const { return publisher_; }
  dds_entity_t subscriber() const { return subscriber_; }
  const std::string& service() const { return service_; }
  const std::string& robot_id() const { return robot_id_; }
  LogSink* log_sink() const { return log_; }
  int domain_id() const { return domain_id_; }  ///< the domain joined
  /// Topic of the given type; the same name is created once per participant.
  dds_entity_t topic(const dds_topic_descriptor_t* desc, const char* name);

 private:
  dds_entity_t id_;
  dds_entity_t publisher_ = 0, subscriber_ = 0;
  std::string service_;
  std::string robot_id_;
  LogSink* log_ = nullptr;
  int domain_id_ = 0;
  std::vector<std::pair<std::string, dds_entity_t>> topics_;
};

/// Untyped base: creation with listener, counters.
class Endpoint {
 public:
  Endpoint(const Endpoint&) = delete;
  Endpoint& operator=(const Endpoint&) = delete;
  ~Endpoint();
  /// Deletes the reader/writer now (a writer unregisters gracefully: its
  /// readers see it gone, not a lost lease). Call on the control streams at
  /// shutdown before anything that may linger (reliable writers waiting for acks).
  void close();
  dds_entity_t id() const { return id_; }
  EntityCounters& counters() { return *counters_; }
  const EntityCounters& counters() const { return *counters_; }
  const std::string& topic_name() const { return counters_->topic; }
  /// Reader: the ownership strength of a matched writer (its discovered QoS;
  /// 0 when it sets none), -1 while it is not (yet) known as matched.
  /// Allocates inside Cyclone: call once per new writer, not per sample.
  int32_t writer_strength(dds_instance_handle_t publication) const;

 protected:
  /// on_data (readers only, optional): called in Cyclone's receive thread when
  /// data arrives (no thread hand-off), with on_data_arg.
  using DataCallback = void (*)(dds_entity_t reader, void* arg);
  Endpoint(Participant& p, const dds_topic_descriptor_t* desc, const char* topic, const QosSpec& qos, bool reader,
           DataCallback on_data = nullptr, void* on_data_arg = nullptr);
  static void on_data_available(dds_entity_t reader, void* arg);
  DataCallback on_data_ = nullptr;
  void* on_data_arg_ = nullptr;
  dds_entity_t id_ = 0;
  std::unique_ptr<EntityCounters> counters_;
  Participant& participant_;
};

template <class T>
struct Type;  // Type<T>::desc = &module_T_desc; specialised in gaze/dds/topics.hpp

template <class T>
class Writer : public Endpoint {
 public:
  Writer(Participant& p, const char* topic, const QosSpec& qos)
      : Endpoint(p, Type<T>::desc, topic, qos, false) {}
  /// Writes with the current time as source timestamp. Returns false (and
  /// counts nothing as written) on failure.
  bool write(const T& sample) {
    const dds_return_t rc = dds_write(id_, &sample);
    if (rc < 0) return false;
    counters_->samples.fetch_add(1, std::memory_order_relaxed);
    return true;
  }
  /// Writes with the given source timestamp [ns, realtime] (a benchmark
  /// carries its send instant in it, as ddsperf does).
  bool write_ts(const T& sample, dds_time_t source_timestamp_ns) {
    const dds_return_t rc = dds_write_ts(id_, &sample, source_timestamp_ns);
    if (rc < 0) return false;
    counters_->samples.fetch_add(1, std::memory_order_relaxed);
    return true;
  }
  /// Readers matched right now.
  int32_t matched() const { return counters_->matched.load(); }
};

template <class T>
class Reader : public Endpoint {
 public:
  Reader(Participant& p, const char* topic, const QosSpec& qos, DataCallback on_data = nullptr,
         void* on_data_arg = nullptr)
      : Endpoint(p, Type<T>::desc, topic, qos, true, on_data, on_data_arg) {}
  /// Takes up to max valid samples into out[]; infos[i] aligned. Returns the
  /// count (invalid samples, i.e. pure state changes, are skipped).
  int take(T* out, dds_sample_info_t* infos, int max) {
    void* ptrs[64];
    if (max > 64) max = 64;
    for (int i = 0; i < max; ++i) ptrs[i] = &out[i];
    const dds_return_t n = dds_take(id_, ptrs, infos, static_cast<size_t>(max), static_cast<uint32_t>(max));
    if (n <= 0) return 0;
    int k = 0;
    for (int i = 0; i < n; ++i) {
      if (!infos[i].valid_data) continue;
      if (k != i) {
        out[k] = out[i];
        infos[k] = infos[i];
      }
      ++k;
    }
    counters_->samples.fetch_add(static_cast<uint64_t>(k), std::memory_order_relaxed);
    return k;
  }
  /// Takes everything available and keeps only the newest valid sample.
  bool take_newest(T& out, dds_sample_info_t* info = nullptr) {
    T buf[8];
    dds_sample_info_t inf[8];
    bool got = false;
    for (;;) {
      const int n = take(buf, inf, 8);
      if (n <= 0) break;
      out = buf[n - 1];
      if (info) *info = inf[n - 1];
      got = true;
      if (n < 8) break;
    }
    return got;
  }
  /// A read condition on any sample not yet read (for waitsets).
  dds_entity_t read_condition() {
    if (!rc_) rc_ = check(dds_create_readcondition(id_, DDS_ANY_STATE), "dds_create_readcondition");
    return rc_;
  }

 private:
  dds_entity_t rc_ = 0;
};

/// Blocks SIGINT/SIGTERM in the calling thread (call first in main, before
/// any thread exists) and waits for them in a thread of its own; on a signal
/// it sets requested() and triggers a guard condition attached to waitsets.
class ShutdownSignal {
 public:
  explicit ShutdownSignal(Participant& p);
  ~ShutdownSignal();
  static void block_signals();  ///< call at the very start of main
  bool requested() const { return requested_.load(); }
  void request();
  int signal_number() const { return signo_.load(); }
  dds_entity_t guard() const { return guard_; }

 private:
  std::atomic<bool> requested_{false};
  std::atomic<int> signo_{0};
  dds_entity_t guard_;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The health sample of a service from its endpoints' counters.
void fill_health(gaze_msgs_ServiceHealth& h, const char* service, uint32_t instance, const char* state,
                 const std::vector<const EntityCounters*>& endpoints);

/// Copies a C string into a fixed char array, always terminated.
template <size_t N>
void copy_text(char (&dst)[N], const char* src) {
  size_t i = 0;
  for (; src && src[i] && i + 1 < N; ++i) dst[i] = src[i];
  dst[i] = '\0';
}

/// copy_text for a state that must keep its end (", stopped" tells the
/// monitor the run is over): a text longer than the field keeps its start
/// and its last `tail` characters, with "..." between them.
template <size_t N>
void copy_text_keep_end(char (&dst)[N], const char* src, size_t tail = 16) {
  const size_t len = src ? std::strlen(src) : 0;
  if (len + 1 <= N || tail + 4 >= N) {
    copy_text(dst, src);
    return;
  }
  const size_t head = N - 1 - tail - 3;
  std::memcpy(dst, src, head);
  std::memcpy(dst + head, "...", 3);
  std::memcpy(dst + head + 3, src + len - tail, tail);
  dst[N - 1] = '\0';
}

}  // namespace gaze::dds
