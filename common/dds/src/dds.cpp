#include "gaze/dds/dds.hpp"
#include "gaze/dds/topics.hpp"
#include "gaze/dds/net_security.hpp"

#include "gaze/log_sink.hpp"

#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <pthread.h>
#include <thread>

namespace gaze::dds {

dds_return_t check(dds_return_t rc, const char* what) {
  if (rc < 0) throw DdsError(std::string(what) + ": " + dds_strretcode(rc));
  return rc;
}

void require_cyclone_config(bool required, LogSink* log) {
  DdsConfig d;
  d.require_config_uri = required;
  require_cyclone_config(d, log);
}

void require_cyclone_config(const DdsConfig& d, LogSink* log) {
  const char* uri = std::getenv("CYCLONEDDS_URI");
  const bool allow_plain = d.allow_plain_network || plain_network_allowed_by_env();
  const auto now_s = static_cast<int64_t>(std::time(nullptr));
  if (uri && *uri) {
    check_network_security(uri, allow_plain, d.cert_warn_days, now_s, log);
    return;
  }
  if (d.require_config_uri) {
    throw DdsError(
        "CYCLONEDDS_URI is not set: Cyclone's default configuration multicasts on the main network interface. "
        "Set it to the project's configuration, e.g. CYCLONEDDS_URI=file://$PWD/deploy/cyclonedds-loopback.xml "
        "(or dds.require_config_uri: false in the configuration to accept the default)");
  }
  logf(log, LogLevel::kWarn, "CYCLONEDDS_URI is not set: using Cyclone's default configuration (multicast on the main interface)");
  check_network_security("", allow_plain, d.cert_warn_days, now_s, log);  // plain on the main interface
}

void EntityCounters::fill(gaze_msgs_TopicHealth& h) const {
  copy_text(h.topic, topic.c_str());
  h.deadline_missed = deadline_missed.load();
  h.liveliness_lost = liveliness_lost.load();
  h.sample_lost = sample_lost.load();
  h.incompatible_qos = incompatible_qos.load();
  h.rejected = rejected.load();
  h.samples = samples.load();
  h.alive_writers = alive_writers.load();
}

dds_qos_t* make_qos(const QosSpec& s) {
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, s.reliable ? DDS_RELIABILITY_RELIABLE : DDS_RELIABILITY_BEST_EFFORT, DDS_MSECS(100));
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, s.history_depth);
  dds_qset_durability(q, s.transient_local ? DDS_DURABILITY_TRANSIENT_LOCAL : DDS_DURABILITY_VOLATILE);
  if (s.transient_local && s.late_joiner_depth > 1) {
    // A late joiner's history comes from the durability service QoS, not the
    // writer's history (docs/PLATFORM_NOTES.md: Cyclone 0.10).
    dds_qset_durability_service(q, 0, DDS_HISTORY_KEEP_LAST, s.late_joiner_depth, DDS_LENGTH_UNLIMITED,
                                DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED);
  }
  if (s.deadline_s > 0) dds_qset_deadline(q, seconds_to_ns(s.deadline_s));
  if (s.liveliness_lease_s > 0) {
    dds_qset_liveliness(q, DDS_LIVELINESS_MANUAL_BY_TOPIC, seconds_to_ns(s.liveliness_lease_s));
  }
  if (s.lifespan_s > 0) dds_qset_lifespan(q, seconds_to_ns(s.lifespan_s));
  if (s.exclusive_ownership) dds_qset_ownership(q, DDS_OWNERSHIP_EXCLUSIVE);
  // The strength is set on shared writers too: it is part of the writer's
  // discovered QoS, and the servo gateway arbitrates on it (docs/TOPICS.md).
  if (s.ownership_strength != 0) dds_qset_ownership_strength(q, s.ownership_strength);
  if (s.latency_budget_s > 0) dds_qset_latency_budget(q, seconds_to_ns(s.latency_budget_s));
  return q;
}

std::string robot_partition(const std::string& robot_id) { return "gaze." + robot_id; }

std::string effective_robot_id(const std::string& configured) {
  const char* env = std::getenv("GAZE_ROBOT_ID");
  const bool from_env = env && *env;
  const std::string id = from_env ? env : configured;
  if (!valid_robot_id(id)) {
    throw DdsError(std::string(from_env ? "GAZE_ROBOT_ID" : "system.robot_id") +
                   ": expected 1 to 31 letters, digits, '_' or '-', got '" + id + "'");
  }
  return id;
}

int effective_domain_id(int configured) {
  if (const char* env = std::getenv("GAZE_DDS_DOMAIN"); env && *env) {
    char* end = nullptr;
    const long d = std::strtol(env, &end, 10);
    if (*end != '\0' || d < 0 || d > 230) throw DdsError(std::string("GAZE_DDS_DOMAIN: expected an integer in [0, 230], got '") + env + "'");
    return static_cast<int>(d);
  }
  return configured;
}

Participant::Participant(const std::string& service_name, int domain_id, const std::string& robot_id, LogSink* log,
                         bool environment_overrides)
    : service_(service_name), robot_id_(robot_id), log_(log) {
  if (environment_overrides) domain_id = effective_domain_id(domain_id);
  domain_id_ = domain_id;
  if (environment_overrides) robot_id_ = effective_robot_id(robot_id_);
  if (!valid_robot_id(robot_id_)) throw DdsError("robot id: expected 1 to 31 letters, digits, '_' or '-', got '" + robot_id_ + "'");
  id_ = check(dds_create_participant(static_cast<dds_domainid_t>(domain_id), nullptr, nullptr), "dds_create_participant");
  // The identity in one place: every endpoint is created on these two.
  dds_qos_t* q = dds_create_qos();
  const std::string partition = robot_partition(robot_id_);
  dds_qset_partition1(q, partition.c_str());
  publisher_ = dds_create_publisher(id_, q, nullptr);
  subscriber_ = dds_create_subscriber(id_, q, nullptr);
  dds_delete_qos(q);
  if (publisher_ < 0 || subscriber_ < 0) {
    const dds_return_t rc = publisher_ < 0 ? publisher_ : subscriber_;
    dds_delete(id_);
    check(rc, "dds_create_publisher/subscriber");
  }
  logf(log_, LogLevel::kInfo, "DDS domain %d, robot id %s (partition %s)", domain_id, robot_id_.c_str(), partition.c_str());
}

Participant::~Participant() { dds_delete(id_); }

dds_entity_t Participant::topic(const dds_topic_descriptor_t* desc, const char* name) {
  for (const auto& [n, t] : topics_) {
    if (n == name) return t;
  }
  const dds_entity_t t = check(dds_create_topic(id_, desc, name, nullptr, nullptr), "dds_create_topic");
  topics_.emplace_back(name, t);
  return t;
}

namespace {

// Logs at most one line per second per endpoint (events can fire every period).
bool log_allowed(EntityCounters& c) {
  const int64_t now = dds_time();
  int64_t last = c.last_log_ns.load();
  if (now - last < DDS_SECS(1)) return false;
  return c.last_log_ns.compare_exchange_strong(last, now);
}

void on_requested_deadline_missed(dds_entity_t, const dds_requested_deadline_missed_status_t st, void* arg) {
  auto& c = *static_cast<EntityCounters*>(arg);
  c.deadline_missed.fetch_add(st.total_count_change);
  if (log_allowed(c)) logf(c.log, LogLevel::kWarn, "%s: requested deadline missed (total %u)", c.topic.c_str(), st.total_count);
}
void on_offered_deadline_missed(dds_entity_t, const dds_offered_deadline_missed_status_t st, void* arg) {
  auto& c = *static_cast<EntityCounters*>(arg);
  c.deadline_missed.fetch_add(st.total_count_change);
  if (log_allowed(c)) logf(c.log, LogLevel::kWarn, "%s: offered deadline missed (total %u)", c.topic.c_str(), st.total_count);
}
void on_liveliness_changed(dds_entity_t, const dds_liveliness_changed_status_t st, void* arg) {
  auto& c = *static_cast<EntityCounters*>(arg);
  c.alive_writers.store(static_cast<int32_t>(st.alive_count));
  c.last_liveliness_change_ns.store(dds_time());
  // not_alive_count_change > 0: writers that lost their lease (or were deleted).
  if (st.not_alive_count_change > 0) {
    c.liveliness_lost.fetch_add(static_cast<uint64_t>(st.not_alive_count_change));
    logf(c.log, LogLevel::kWarn, "%s: writer liveliness lost (%u alive, %u not alive)", c.topic.c_str(), st.alive_count,
         st.not_alive_count);
  } else if (st.alive_count_change > 0) {
    c.liveliness_gained.fetch_add(static_cast<uint64_t>(st.alive_count_change));
    logf(c.log, LogLevel::kInfo, "%s: writer alive (%u alive)", c.topic.c_str(), st.alive_count);
  } else if (st.alive_count_change < 0) {
    logf(c.log, LogLevel::kInfo, "%s: writer gone (%u alive)", c.topic.c_str(), st.alive_count);
  }
}
void on_liveliness_lost(dds_entity_t, const dds_liveliness_lost_status_t st, void* arg) {
  auto& c = *static_cast<EntityCounters*>(arg);
  c.liveliness_lost.fetch_add(st.total_count_change);
  logf(c.log, LogLevel::kWarn, "%s: this writer lost its liveliness (total %u)", c.topic.c_str(), st.total_count);
}
void on_sample_lost(dds_entity_t, const dds_sample_lost_status_t st, void* arg) {
  auto& c = *static_cast<EntityCounters*>(arg);
  c.sample_lost.fetch_add(st.total_count_change);
  if (log_allowed(c)) logf(c.log, LogLevel::kWarn, "%s: samples lost (total %u)", c.topic.c_str(), st.total_count);
}
void on_sample_rejected(dds_entity_t, const dds_sample_rejected_status_t st, void* arg) {
  auto& c = *static_cast<EntityCounters*>(arg);
  c.sample_rejected.fetch_add(st.total_count_change);
  if (log_allowed(c)) logf(c.log, LogLevel::kWarn, "%s: samples rejected by DDS (total %u)", c.topic.c_str(), st.total_count);
}
void on_requested_incompatible_qos(dds_entity_t, const dds_requested_incompatible_qos_status_t st, void* arg) {
  auto& c = *static_cast<EntityCounters*>(arg);
  c.incompatible_qos.fetch_add(st.total_count_change);
  logf(c.log, LogLevel::kError, "%s: a writer offers incompatible QoS (policy id %d, total %u)", c.topic.c_str(),
       static_cast<int>(st.last_policy_id), st.total_count);
}
void on_offered_incompatible_qos(dds_entity_t, const dds_offered_incompatible_qos_status_t st, void* arg) {
  auto& c = *static_cast<EntityCounters*>(arg);
  c.incompatible_qos.fetch_add(st.total_count_change);
  logf(c.log, LogLevel::kError, "%s: a reader requests incompatible QoS (policy id %d, total %u)", c.topic.c_str(),
       static_cast<int>(st.last_policy_id), st.total_count);
}
void on_subscription_matched(dds_entity_t, const dds_subscription_matched_status_t st, void* arg) {
  static_cast<EntityCounters*>(arg)->matched.store(static_cast<int32_t>(st.current_count));
}
void on_publication_matched(dds_entity_t, const dds_publication_matched_status_t st, void* arg) {
  static_cast<EntityCounters*>(arg)->matched.store(static_cast<int32_t>(st.current_count));
}

}  // namespace

void Endpoint::on_data_available(dds_entity_t reader, void* arg) {
  auto* self = static_cast<Endpoint*>(arg);
  self->on_data_(reader, self->on_data_arg_);
}

Endpoint::Endpoint(Participant& p, const dds_topic_descriptor_t* desc, const char* topic, const QosSpec& qs, bool reader,
                   DataCallback on_data, void* on_data_arg)
    : on_data_(on_data), on_data_arg_(on_data_arg), counters_(std::make_unique<EntityCounters>()), participant_(p) {
  counters_->topic = topic;
  counters_->reader = reader;
  counters_->log = p.log_sink();
  const dds_entity_t t = p.topic(desc, topic);
  dds_qos_t* qos = make_qos(qs);
  dds_listener_t* l = dds_create_listener(counters_.get());
  if (reader) {
    dds_lset_requested_deadline_missed(l, on_requested_deadline_missed);
    dds_lset_liveliness_changed(l, on_liveliness_changed);
    dds_lset_sample_lost(l, on_sample_lost);
    dds_lset_sample_rejected(l, on_sample_rejected);
    dds_lset_requested_incompatible_qos(l, on_requested_incompatible_qos);
    dds_lset_subscription_matched(l, on_subscription_matched);
    if (on_data_) dds_lset_data_available_arg(l, on_data_available, this, false);
    id_ = dds_create_reader(p.subscriber(), t, qos, l);
  } else {
    dds_lset_offered_deadline_missed(l, on_offered_deadline_missed);
    dds_lset_liveliness_lost(l, on_liveliness_lost);
    dds_lset_offered_incompatible_qos(l, on_offered_incompatible_qos);
    dds_lset_publication_matched(l, on_publication_matched);
    id_ = dds_create_writer(p.publisher(), t, qos, l);
  }
  dds_delete_listener(l);
  dds_delete_qos(qos);
  check(id_, reader ? "dds_create_reader" : "dds_create_writer");
}

Endpoint::~Endpoint() { close(); }

int32_t Endpoint::writer_strength(dds_instance_handle_t publication) const {
  if (id_ <= 0 || publication == 0) return -1;
  dds_builtintopic_endpoint_t* ep = dds_get_matched_publication_data(id_, publication);
  if (!ep) return -1;
  int32_t strength = 0;
  if (ep->qos && !dds_qget_ownership_strength(ep->qos, &strength)) strength = 0;
  dds_builtintopic_free_endpoint(ep);
  return strength;
}

void Endpoint::close() {
  // Deleting the entity first guarantees no listener runs on freed counters.
  if (id_ > 0) dds_delete(id_);
  id_ = 0;
}

struct ShutdownSignal::Impl {
  std::thread waiter;
};

void ShutdownSignal::block_signals() {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGUSR2);  // only ever taken by sigwait in the waiter thread
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
}

ShutdownSignal::ShutdownSignal(Participant& p) : impl_(std::make_unique<Impl>()) {
  LogSink* log = p.log_sink();
  guard_ = check(dds_create_guardcondition(p.id()), "dds_create_guardcondition");
  impl_->waiter = std::thread([this, log] {
    sigset_t set;
    sigemptyset(&set);
    sigaddset(&set, SIGINT);
    sigaddset(&set, SIGTERM);
    sigaddset(&set, SIGUSR2);  // internal: wakes the thread at destruction
    int sig = 0;
    sigwait(&set, &sig);
    if (sig != SIGUSR2) {
      signo_.store(sig);
      logf(log, LogLevel::kInfo, "%s received: shutting down", strsignal(sig));
    }
    request();
  });
}

void ShutdownSignal::request() {
  requested_.store(true);
  dds_set_guardcondition(guard_, true);
}

ShutdownSignal::~ShutdownSignal() {
  if (impl_->waiter.joinable()) {
    pthread_kill(impl_->waiter.native_handle(), SIGUSR2);
    impl_->waiter.join();
  }
}

void fill_health(gaze_msgs_ServiceHealth& h, const char* service, uint32_t instance, const char* state,
                 const std::vector<const EntityCounters*>& endpoints) {
  std::memset(&h, 0, sizeof h);
  h.stamp_ns = now_ns();
  copy_text(h.service, service);
  h.instance_id = instance;
  // A plain network or a certificate near its end leads the state text
  // (net_security.hpp); no allocation: the servo gateway fills it in its loop.
  char text[sizeof h.state + 96];
  security_notice(text, 96, static_cast<int64_t>(h.stamp_ns / 1000000000LL));
  if (text[0] != '\0') {
    const size_t n0 = std::strlen(text);
    std::snprintf(text + n0, sizeof text - n0, "%s", state ? state : "");
    copy_text_keep_end(h.state, text);
  } else {
    copy_text_keep_end(h.state, state);
  }
  uint32_t n = 0;
  for (const EntityCounters* c : endpoints) {
    if (n >= gaze_msgs_MAX_HEALTH_TOPICS) break;
    c->fill(h.topics[n++]);
  }
  h.n_topics = n;
}

SystemQos system_qos(const GazeConfig& c) {
  const DdsConfig& d = c.services.dds;
  const double T = c.control_period_s;
  SystemQos q;
  q.observation.reliable = false;
  q.observation.history_depth = 4;
  q.observation.deadline_s = d.deadline_margin * c.camera.period_s;

  q.truth.reliable = true;
  q.truth.history_depth = 64;

  q.joint_state.reliable = false;
  q.joint_state.history_depth = 1;
  q.joint_state.deadline_s = d.deadline_margin * T;
  q.joint_state.liveliness_lease_s = d.liveliness_lease_s;

  // Base motion (gaze/base_motion): a control stream like the joint state
  // (best effort: a retransmitted sample is older than the next fresh one),
  // but every sample is used (the controller interpolates the base's pose at
  // each observation's capture instant): keep last 16, more than the 6 that
  // arrive in one 30 ms cycle at 200 Hz. Deadline m x T like the joint state
  // (the reader takes once a cycle): m x its 5 ms period gave 7-10 false
  // alarms in a 10 s run with the servo loop SCHED_OTHER. Automatic
  // liveliness: the source writes nothing until it knows its time origin,
  // and a manual-by-topic lease then expired at every start; the controller's
  // own rule (egomotion.max_age_s, 50 ms since the last accepted arrival) is
  // what falls back, a dead writer is also seen by that.
  q.base_motion.reliable = false;
  q.base_motion.history_depth = 16;
  q.base_motion.deadline_s = d.deadline_margin * T;

  q.command.reliable = false;
  // The topic has no key: every controller writes the one instance, so keep
  // last 1 let a standby's command replace the primary's when both arrived
  // within one servo tick (1 ms) -- a primary in phase with its standby lost
  // its commands for good and the standby drove the head (Faults.HotStandby,
  // back_to_primary 1.8 s). 8 per reader: more than the writers a head has.
  q.command.history_depth = 8;
  q.command.deadline_s = d.deadline_margin * T;
  q.command.liveliness_lease_s = d.liveliness_lease_s;
  q.command.lifespan_s = d.command_lifespan_s;
  // Shared ownership: the servo gateway sees every controller's commands and
  // arbitrates on the writers' discovered strength (gaze::servo::ServoCore).
  // DDS exclusive ownership moves only when the owner's liveliness lease
  // (100 ms) expires, later than the head may coast on a last command, so a
  // hand-over under it was a stop and a restart.
  q.command.exclusive_ownership = false;
  q.command.ownership_strength = c.services.controller.ownership_strength;

  q.status.reliable = true;
  q.status.history_depth = 256;
  q.status.deadline_s = d.deadline_margin * T;

  q.servo_apply.reliable = true;
  q.servo_apply.history_depth = 256;

  q.health.reliable = true;
  q.health.history_depth = 32;
  q.health.transient_local = true;

  // Goals: reliable (a goal must not be lost), volatile (an old goal must not
  // steer a controller that starts later), keep last 16: a flood overwrites
  // itself in the reader's history instead of queueing.
  q.goal.reliable = true;
  q.goal.history_depth = 16;

  // Events: reliable and transient local, keep last 64, so that a client that
  // joins late sees the recent ones (its own GOAL_ACCEPTED among them).
  q.event.reliable = true;
  q.event.history_depth = 64;
  q.event.transient_local = true;
  q.event.late_joiner_depth = 64;
  return q;
}

}  // namespace gaze::dds
