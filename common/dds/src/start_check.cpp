#include "gaze/dds/start_check.hpp"

#include "gaze/dds/topics.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <memory>
#include <mutex>
#include <thread>
#include <unistd.h>

namespace gaze::dds {

const char* role_name(HeadRole r) {
  switch (r) {
    case HeadRole::kVisionSource: return "vision source";
    case HeadRole::kController: return "controller";
    case HeadRole::kServoGateway: return "servo gateway";
  }
  return "?";
}

const char* role_topic(HeadRole r) {
  switch (r) {
    case HeadRole::kVisionSource: return topic::kObservation;
    case HeadRole::kController: return topic::kJointCommand;
    case HeadRole::kServoGateway: return topic::kJointState;
  }
  return "?";
}

std::string HeadWriter::describe() const {
  std::string s = pid > 0 ? "pid " + std::to_string(pid) : std::string("pid unknown");
  if (!process.empty()) s += " (" + process + ")";
  s += host.empty() ? std::string(" on an unknown host") : " on host " + host;
  if (role == HeadRole::kController) {
    s += ", ownership strength " + std::to_string(strength);
    s += controller_id >= 0 ? ", controller id " + std::to_string(controller_id) : std::string(", controller id unknown");
  }
  return s;
}

namespace {

const dds_topic_descriptor_t* role_desc(HeadRole r) {
  switch (r) {
    case HeadRole::kVisionSource: return Type<gaze_msgs_TargetObservation>::desc;
    case HeadRole::kController: return Type<gaze_msgs_JointCommand>::desc;
    case HeadRole::kServoGateway: return Type<gaze_msgs_JointState>::desc;
  }
  return nullptr;
}

// The writers DDS reports alive (liveliness changed, one call per change):
// a writer whose lease expired (kill -9, SIGSTOP) is matched but not alive.
struct AliveSet {
  std::mutex m;
  std::vector<dds_instance_handle_t> handles;
  bool has(dds_instance_handle_t h) {
    std::lock_guard<std::mutex> g(m);
    return std::find(handles.begin(), handles.end(), h) != handles.end();
  }
};

void on_alive_changed(dds_entity_t, const dds_liveliness_changed_status_t st, void* arg) {
  auto& a = *static_cast<AliveSet*>(arg);
  std::lock_guard<std::mutex> g(a.m);
  auto it = std::find(a.handles.begin(), a.handles.end(), st.last_publication_handle);
  if (st.alive_count_change > 0 && it == a.handles.end()) a.handles.push_back(st.last_publication_handle);
  if (st.alive_count_change < 0 && it != a.handles.end()) a.handles.erase(it);
}

std::string prop(const dds_qos_t* q, const char* name) {
  char* v = nullptr;
  if (q == nullptr || !dds_qget_prop(q, name, &v) || v == nullptr) return "";
  std::string s = v;
  dds_free(v);
  return s;
}

// Host, process and pid of the participant `key` (Cyclone 0.10 puts them in
// every participant's discovered QoS properties).
void fill_process(dds_entity_t participants, const dds_guid_t& key, HeadWriter& w) {
  void* samples[64] = {};
  dds_sample_info_t infos[64];
  const dds_return_t n = dds_read(participants, samples, infos, 64, 64);
  for (dds_return_t i = 0; i < n; ++i) {
    const auto* p = static_cast<const dds_builtintopic_participant_t*>(samples[i]);
    if (!infos[i].valid_data || std::memcmp(&p->key, &key, sizeof key) != 0) continue;
    w.host = prop(p->qos, "__Hostname");
    w.process = prop(p->qos, "__ProcessName");
    const std::string pid = prop(p->qos, "__Pid");
    if (!pid.empty()) w.pid = std::strtol(pid.c_str(), nullptr, 10);
  }
  if (n > 0) dds_return_loan(participants, samples, n);
}

// A process of this host with that pid and name (its pid not reused by
// another program since): kill(pid, 0), and /proc/PID/comm (the first 15
// characters of the name) when there is one.
bool same_process_alive(long pid, const std::string& name) {
  if (kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH) return false;
  std::ifstream comm("/proc/" + std::to_string(pid) + "/comm");
  std::string c;
  if (!name.empty() && comm && std::getline(comm, c)) return c == name.substr(0, std::min<size_t>(name.size(), 15));
  return true;
}

std::string this_host() {
  char h[256] = {};
  if (gethostname(h, sizeof h - 1) != 0) return "";
  return h;
}

// A controller's id, by participant: from its gaze/controller_status samples.
struct ControllerIds {
  std::vector<std::pair<dds_guid_t, long>> ids;
  void take(dds_entity_t reader) {
    void* samples[16] = {};
    dds_sample_info_t infos[16];
    const dds_return_t n = dds_take(reader, samples, infos, 16, 16);
    for (dds_return_t i = 0; i < n; ++i) {
      if (!infos[i].valid_data) continue;
      const long id = static_cast<long>(static_cast<const gaze_msgs_ControllerStatus*>(samples[i])->controller_id);
      dds_builtintopic_endpoint_t* ep = dds_get_matched_publication_data(reader, infos[i].publication_handle);
      if (ep == nullptr) continue;
      if (find(ep->participant_key) < 0) ids.emplace_back(ep->participant_key, id);
      dds_builtintopic_free_endpoint(ep);
    }
    if (n > 0) dds_return_loan(reader, samples, n);
  }
  long find(const dds_guid_t& key) const {
    for (const auto& [k, id] : ids) {
      if (std::memcmp(&k, &key, sizeof key) == 0) return id;
    }
    return -1;
  }
};

struct Looker {
  Looker(Participant& participant, HeadRole r, const StartCheckOptions& opt) : p(participant), role(r), o(opt) {}
  Participant& p;
  HeadRole role;
  StartCheckOptions o;
  AliveSet alive;
  ControllerIds ids;
  dds_entity_t reader = 0, status = 0, participants = 0;
  dds_entity_t publications = 0;  // DCPSPublication: when the permissions refuse the role's reader (DDS Security)
  std::string host = this_host();

  // Whether w is in the way (after its process and strength are known).
  bool in_the_way(const HeadWriter& w) const {
    // A process of this host that is gone: its discovery lingers (up to the
    // participant lease) after a kill -9; a restart is no second system.
    if (!host.empty() && w.host == host && w.pid > 0 && !same_process_alive(w.pid, w.process)) return false;
    // A standby beside a primary (or the primary beside its standby).
    return !(role == HeadRole::kController && o.own_strength >= 0 && w.strength != o.own_strength &&
             (w.controller_id < 0 || w.controller_id != o.own_controller_id));
  }

  // Without the role's reader: every discovered writer of the topic in the
  // partition (DCPSPublication), alive or not by its liveliness (not known
  // there; a gone process of this host is still not counted).
  std::vector<HeadWriter> look_builtin() {
    std::vector<HeadWriter> found;
    void* samples[64] = {};
    dds_sample_info_t infos[64];
    const dds_return_t n = dds_read(publications, samples, infos, 64, 64);
    const std::string partition = robot_partition(p.robot_id());
    for (dds_return_t i = 0; i < n; ++i) {
      const auto* ep = static_cast<const dds_builtintopic_endpoint_t*>(samples[i]);
      if (!infos[i].valid_data || infos[i].instance_state != DDS_IST_ALIVE || ep->topic_name == nullptr ||
          std::strcmp(ep->topic_name, role_topic(role)) != 0) {
        continue;
      }
      uint32_t np = 0;
      char** ps = nullptr;
      bool in_partition = false;
      if (ep->qos != nullptr && dds_qget_partition(ep->qos, &np, &ps)) {
        for (uint32_t k = 0; k < np; ++k) {
          in_partition = in_partition || partition == ps[k];
          dds_free(ps[k]);
        }
        dds_free(ps);
      }
      if (!in_partition) continue;
      HeadWriter w;
      w.role = role;
      if (ep->qos == nullptr || !dds_qget_ownership_strength(ep->qos, &w.strength)) w.strength = 0;
      fill_process(participants, ep->participant_key, w);
      if (in_the_way(w)) found.push_back(w);
    }
    if (n > 0) dds_return_loan(publications, samples, n);
    return found;
  }

  // The writers in the way now (a controller of another strength whose id
  // is not known, from its status, is taken as a standby).
  std::vector<HeadWriter> look() {
    if (publications > 0) return look_builtin();
    if (status > 0) ids.take(status);
    dds_instance_handle_t hs[64];
    const dds_return_t n = dds_get_matched_publications(reader, hs, 64);
    std::vector<HeadWriter> found;
    for (dds_return_t i = 0; i < std::min<dds_return_t>(n, 64); ++i) {
      if (!alive.has(hs[i])) continue;
      dds_builtintopic_endpoint_t* ep = dds_get_matched_publication_data(reader, hs[i]);
      if (ep == nullptr) continue;
      HeadWriter w;
      w.role = role;
      if (ep->qos == nullptr || !dds_qget_ownership_strength(ep->qos, &w.strength)) w.strength = 0;
      fill_process(participants, ep->participant_key, w);
      w.controller_id = ids.find(ep->participant_key);
      dds_builtintopic_free_endpoint(ep);
      if (in_the_way(w)) found.push_back(w);
    }
    return found;
  }
};

}  // namespace

namespace {

// Opens l's readers. A best-effort, volatile reader with no deadline and an
// automatic, infinite liveliness: compatible with every writer of the topic,
// in the participant's partition (its subscriber's). Returns a bad return
// code, or 0.
dds_return_t open(Looker& l) {
  Participant& p = l.p;
  l.participants = dds_create_reader(p.id(), DDS_BUILTIN_TOPIC_DCPSPARTICIPANT, nullptr, nullptr);
  if (l.participants < 0) return l.participants;
  // DDS Security: a service may not subscribe to its own role's topic, nor
  // even create it (its permissions, deploy/security/rules.sh): then the
  // discovered writers of the topic instead (DCPSPublication).
  dds_entity_t topic = 0, status_topic = 0;
  try {
    topic = p.topic(role_desc(l.role), role_topic(l.role));
    if (l.role == HeadRole::kController) status_topic = p.topic(Type<gaze_msgs_ControllerStatus>::desc, topic::kStatus);
  } catch (const DdsError&) {
    topic = 0;
  }
  if (topic > 0) {
    dds_qos_t* q = dds_create_qos();
    dds_qset_reliability(q, DDS_RELIABILITY_BEST_EFFORT, 0);
    dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 1);
    dds_listener_t* lis = dds_create_listener(&l.alive);
    dds_lset_liveliness_changed(lis, on_alive_changed);
    l.reader = dds_create_reader(p.subscriber(), topic, q, lis);
    dds_delete_listener(lis);
    if (status_topic > 0) {
      dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
      dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 16);
      l.status = dds_create_reader(p.subscriber(), status_topic, q, nullptr);
    }
    dds_delete_qos(q);
  }
  if (topic <= 0 || l.reader == DDS_RETCODE_NOT_ALLOWED_BY_SECURITY || l.status == DDS_RETCODE_NOT_ALLOWED_BY_SECURITY) {
    if (l.reader > 0) dds_delete(l.reader);
    if (l.status > 0) dds_delete(l.status);
    l.reader = l.status = 0;
    l.publications = dds_create_reader(p.id(), DDS_BUILTIN_TOPIC_DCPSPUBLICATION, nullptr, nullptr);
    return l.publications < 0 ? l.publications : 0;
  }
  return l.reader < 0 ? l.reader : l.status < 0 ? l.status : 0;
}

void close(Looker& l) {
  // The readers go before the listener's set does.
  for (dds_entity_t e : {l.reader, l.status, l.participants, l.publications}) {
    if (e > 0) dds_delete(e);
  }
}

bool cyclone_config_has_security() {
  const char* uri = std::getenv("CYCLONEDDS_URI");
  if (uri == nullptr) return false;
  std::string text = uri, all;
  // A list of file:// URIs and inline XML, separated by commas.
  size_t at = 0;
  while (at <= text.size()) {
    const size_t comma = text.find(',', at);
    const std::string part = text.substr(at, comma == std::string::npos ? std::string::npos : comma - at);
    if (part.rfind("file://", 0) == 0) {
      std::ifstream f(part.substr(7));
      all += std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
    } else {
      all += part;
    }
    if (comma == std::string::npos) break;
    at = comma + 1;
  }
  return all.find("<Security>") != std::string::npos || all.find("<DDSSecurity>") != std::string::npos;
}

}  // namespace

double start_check_wait_s(const DdsConfig& d) {
  return cyclone_config_has_security() ? std::max(d.start_check_s, d.start_check_secure_s) : d.start_check_s;
}

std::vector<HeadWriter> find_head_writers(Participant& p, const std::vector<HeadRole>& roles, const StartCheckOptions& o) {
  std::vector<std::unique_ptr<Looker>> lookers;
  dds_return_t bad = 0;
  for (const HeadRole role : roles) {
    lookers.push_back(std::make_unique<Looker>(p, role, o));
    if (bad >= 0) bad = open(*lookers.back());
  }
  std::vector<HeadWriter> found;
  if (bad >= 0) {
    // All the roles' readers at once: one wait for discovery (and under DDS
    // Security, for the handshakes and the endpoints' key exchange).
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(o.wait_s);
    for (;;) {
      found.clear();
      for (auto& l : lookers) {
        for (HeadWriter& w : l->look()) found.push_back(std::move(w));
      }
      // A controller found: its id (from its status, every cycle) for the message, up to 0.1 s more.
      const bool ids_known = std::all_of(found.begin(), found.end(), [](const HeadWriter& w) {
        return w.role != HeadRole::kController || w.controller_id >= 0;
      });
      const auto now = std::chrono::steady_clock::now();
      if (!found.empty() && (ids_known || now >= deadline + std::chrono::milliseconds(100))) break;
      if (now >= deadline) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  }
  for (auto& l : lookers) close(*l);
  if (bad < 0) throw DdsError(std::string("start check: cannot create a reader: ") + dds_strretcode(bad));
  return found;
}

std::string head_taken_message(const std::string& service, HeadRole role, const Participant& p,
                               const std::vector<HeadWriter>& found) {
  std::string s = service + ": refused at start: this head (robot id " + p.robot_id() + ", partition " +
                  robot_partition(p.robot_id()) + ", DDS domain " + std::to_string(p.domain_id()) +
                  ") already has a live " + role_name(role) + " (a writer of " + role_topic(role) + "): ";
  for (size_t i = 0; i < found.size(); ++i) s += (i ? "; " : "") + found[i].describe();
  s += ". Nothing was written. To start beside it: another robot id (--robot-id of deploy/launch.sh, GAZE_ROBOT_ID, "
       "system.robot_id) or another DDS domain (--domain, GAZE_DDS_DOMAIN, dds.domain_id)";
  if (role == HeadRole::kController) {
    s += "; a hot standby: another --controller-id and a lower --ownership-strength (deploy/launch.sh --standby)";
  }
  s += ". Exit status " + std::to_string(kExitHeadTaken) + ".";
  return s;
}

int check_head_free(const std::string& service, HeadRole role, int domain_id, const std::string& robot_id,
                    const StartCheckOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  Participant p(service, domain_id, robot_id, nullptr);
  const std::vector<HeadWriter> found = find_head_writers(p, {role}, o);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  if (!found.empty()) {
    spdlog::error("{}", head_taken_message(service, role, p, found));
    return kExitHeadTaken;
  }
  spdlog::info("start check: no other live {} for robot id {} on DDS domain {} (looked {:.0f} ms; wait {} s: "
               "dds.start_check_s, on DDS Security dds.start_check_secure_s)",
               role_name(role), p.robot_id(), p.domain_id(), ms, o.wait_s);
  return 0;
}

}  // namespace gaze::dds
