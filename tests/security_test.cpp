// The secure deployment profile (docs/SECURITY.md): DDS Security with the
// PKI that deploy/security/make-pki.sh makes at test time in the build tree
// (the CTest fixture security_pki), deploy/cyclonedds-secure-loopback.xml
// and one identity per service.
//  - The four real services with identities track as the same system on
//    the plain profile (paper trajectory, 8 s), judged from the monitor's
//    recording; and the launcher's --secure option.
//  - Attackers (tests/security_attacker.cpp: absurd commands at 100 Hz with
//    an ownership strength above every controller's) against the secure
//    servo gateway and controller: without credentials, with the intruder's
//    valid identity (no permission), with forged permissions, as an impostor
//    with a look-alike certificate. Nothing of theirs may be applied: the
//    test reads gaze/servo_apply and gaze/joint_state as a credentialed
//    reader (the monitor's identity). The same attacker on the plain profile
//    shows that the attack and the observation are real: there it wins.
// Domains 71-75, RUN_SERIAL.
#include "gaze/config.hpp"
#include "gaze/dds/dds.hpp"
#include "gaze/dds/net_security.hpp"
#include "gaze/dds/topics.hpp"
#include "gaze/make_trajectory.hpp"
#include "support/process.hpp"
#include "support/recording_db.hpp"
#include "support/stall_budget.hpp"
#include "support/stall_slack.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <sys/stat.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <tuple>
#include <thread>

namespace gaze {
namespace {

using namespace std::chrono_literals;
using nlohmann::json;

const std::string kPki = GAZE_PKI_DIR;                   // made by the security_pki fixture
const std::string kAttackers = GAZE_PKI_DIR "/attackers";  // make-test-attackers.sh
constexpr uint32_t kRogueId = 666;

std::string secure_config() { return testing::source_dir() + "/deploy/cyclonedds-secure-loopback.xml"; }
std::string plain_config() { return testing::source_dir() + "/deploy/cyclonedds-loopback.xml"; }

/// Who a process is on DDS: its Cyclone configuration and, when secure, its identity.
struct Credentials {
  std::string config;        ///< Cyclone XML file
  std::string security_dir;  ///< GAZE_SECURITY_DIR ("" on the plain profile)
  std::string identity;      ///< GAZE_IDENTITY
  static Credentials plain() { return {plain_config(), "", ""}; }
  static Credentials secure(const std::string& identity, const std::string& dir = kPki) {
    return {secure_config(), dir, identity};
  }
};

/// argv that runs `argv` with these credentials in `domain` (through env(1),
/// so that the test process's own environment stays as it is).
std::vector<std::string> as(const Credentials& c, int domain, const std::vector<std::string>& argv) {
  std::vector<std::string> out = {"/usr/bin/env", "-u", "GAZE_IDENTITY", "-u", "GAZE_SECURITY_DIR",
                                  "CYCLONEDDS_URI=file://" + c.config, "GAZE_DDS_DOMAIN=" + std::to_string(domain)};
  if (!c.security_dir.empty()) out.push_back("GAZE_SECURITY_DIR=" + c.security_dir);
  if (!c.identity.empty()) out.push_back("GAZE_IDENTITY=" + c.identity);
  out.insert(out.end(), argv.begin(), argv.end());
  return out;
}

/// Makes the test process itself join with these credentials (before its first participant in the domain).
void join_as(const Credentials& c, int domain) {
  setenv("CYCLONEDDS_URI", ("file://" + c.config).c_str(), 1);
  setenv("GAZE_DDS_DOMAIN", std::to_string(domain).c_str(), 1);
  if (c.security_dir.empty()) {
    unsetenv("GAZE_SECURITY_DIR");
    unsetenv("GAZE_IDENTITY");
  } else {
    setenv("GAZE_SECURITY_DIR", c.security_dir.c_str(), 1);
    setenv("GAZE_IDENTITY", c.identity.c_str(), 1);
  }
}

std::string read_file(const std::string& p) { return testing::ProcessGroup::read_file(p); }

/// Lines that report errors: Cyclone's own (timestamp [domain] thread: text) and the services' ([error]).
std::string cyclone_errors(const std::string& log) {
  std::string out;
  std::istringstream in(log);
  const std::regex cyclone(R"(^\d+\.\d+ \[\d+\] .*rror)");
  for (std::string line; std::getline(in, line);) {
    if (std::regex_search(line, cyclone) || line.find("[error]") != std::string::npos) out += line + "\n";
  }
  return out;
}

using Db = testing::RecordingDb;

TEST(Pki, CertificatesAndSignedDocumentsVerifyAndKeysStayPrivate) {
  const std::vector<std::string> ids = {"vision_gateway", "gaze_controller", "servo_gateway",
                                        "gaze_monitor",   "bench",           "intruder"};
  for (const std::string& id : ids) {
    const std::string d = kPki + "/" + id;
    EXPECT_EQ(std::system(("openssl verify -CAfile '" + kPki + "/identity_ca.pem' '" + d + "/cert.pem' >/dev/null").c_str()), 0) << id;
    EXPECT_EQ(std::system(("openssl smime -verify -text -CAfile '" + kPki + "/permissions_ca.pem' -in '" + d +
                           "/permissions.p7s' -out /dev/null 2>/dev/null").c_str()),
              0)
        << id;
    // The identity CA must not vouch for a permissions document, nor the permissions CA for an identity.
    EXPECT_NE(std::system(("openssl verify -CAfile '" + kPki + "/permissions_ca.pem' '" + d + "/cert.pem' >/dev/null 2>&1").c_str()), 0) << id;
    struct stat st {};
    ASSERT_EQ(stat((d + "/key.pem").c_str(), &st), 0) << id;
    EXPECT_EQ(st.st_mode & 077, 0u) << id << "/key.pem readable by others";
    // The default lifetimes (make-pki.sh --days 365): valid now, still in 364 days, no longer in 366.
    EXPECT_EQ(std::system(("openssl x509 -noout -checkend " + std::to_string(364 * 86400) + " -in '" + d + "/cert.pem' >/dev/null").c_str()), 0) << id;
    EXPECT_NE(std::system(("openssl x509 -noout -checkend " + std::to_string(366 * 86400) + " -in '" + d + "/cert.pem' >/dev/null").c_str()), 0) << id;
  }
  // The CAs (--ca-days 3650): ten years.
  for (const char* ca : {"identity_ca.pem", "permissions_ca.pem"}) {
    EXPECT_EQ(std::system(("openssl x509 -noout -checkend " + std::to_string(3649 * 86400) + " -in '" + kPki + "/" + ca + "' >/dev/null").c_str()), 0) << ca;
    EXPECT_NE(std::system(("openssl x509 -noout -checkend " + std::to_string(3651 * 86400) + " -in '" + kPki + "/" + ca + "' >/dev/null").c_str()), 0) << ca;
  }
  EXPECT_EQ(std::system(("openssl smime -verify -text -CAfile '" + kPki + "/permissions_ca.pem' -in '" + kPki +
                         "/governance.p7s' -out /dev/null 2>/dev/null").c_str()),
            0);
  const std::string gov = read_file(kPki + "/governance.xml");
  EXPECT_NE(gov.find("<allow_unauthenticated_participants>false</allow_unauthenticated_participants>"), std::string::npos);
  for (const char* t : {"gaze/joint_command", "gaze/joint_state", "gaze/target_observation"}) {
    const size_t at = gov.find(std::string("<topic_expression>") + t + "</topic_expression>");
    ASSERT_NE(at, std::string::npos) << t;
    const size_t end = gov.find("</topic_rule>", at);
    EXPECT_NE(gov.substr(at, end - at).find("<metadata_protection_kind>ENCRYPT"), std::string::npos) << t;
  }
  // Only the controller may publish commands, only the servo gateway joint states.
  for (const std::string& id : ids) {
    const std::string p = read_file(kPki + "/" + id + "/permissions.xml");
    const size_t pub = p.find("<publish>"), pub_end = p.find("</publish>");
    const std::string published = pub == std::string::npos ? "" : p.substr(pub, pub_end - pub);
    EXPECT_EQ(published.find("gaze/joint_command") != std::string::npos, id == "gaze_controller") << id;
    EXPECT_EQ(published.find("gaze/joint_state") != std::string::npos, id == "servo_gateway") << id;
    EXPECT_EQ(published.find('*') != std::string::npos, false) << id;
  }
  // The CA keys are only in private/; no key or certificate is in the source tree.
  EXPECT_TRUE(std::filesystem::exists(kPki + "/private/identity_ca_key.pem"));
  for (const auto& e : std::filesystem::recursive_directory_iterator(testing::source_dir() + "/deploy")) {
    const std::string ext = e.path().extension();
    EXPECT_TRUE(ext != ".pem" && ext != ".p7s" && ext != ".key") << e.path() << " committed key material";
  }
}

/// The <CycloneDDS> element of a configuration file, and its <Security> section cut out of it.
std::pair<std::string, std::string> body_and_security(const std::string& path) {
  const std::string s = read_file(path);
  const size_t b = s.find("<CycloneDDS"), sec = s.find("    <Security>"), sec_end = s.find("    </Security>\n");
  if (b == std::string::npos) return {"", ""};
  if (sec == std::string::npos || sec_end == std::string::npos) return {s.substr(b), ""};
  const size_t e = sec_end + std::string("    </Security>\n").size();
  return {s.substr(b, sec - b) + s.substr(e), s.substr(sec, e - sec)};
}

TEST(Pki, SecureConfigurationsAreThePlainOnesPlusOneSecuritySection) {
  const std::string d = testing::source_dir() + "/deploy/";
  const auto loop = body_and_security(d + "cyclonedds-loopback.xml");
  const auto robot = body_and_security(d + "cyclonedds-robot-plain.xml");
  const auto sloop = body_and_security(d + "cyclonedds-secure-loopback.xml");
  const auto srobot = body_and_security(d + "cyclonedds-robot.xml");  // the robot's default is the secure one
  EXPECT_EQ(loop.second, "");
  EXPECT_NE(sloop.second, "");
  EXPECT_EQ(sloop.first, loop.first) << "cyclonedds-secure-loopback.xml drifted from cyclonedds-loopback.xml";
  EXPECT_EQ(robot.second, "");
  EXPECT_EQ(srobot.first, robot.first) << "cyclonedds-robot.xml drifted from cyclonedds-robot-plain.xml";
  EXPECT_EQ(srobot.second, sloop.second) << "the two secure configurations differ in their <Security> section";
  for (const char* lib : {"libdds_security_auth.so", "libdds_security_ac.so", "libdds_security_crypto.so"}) {
    EXPECT_NE(sloop.second.find(std::string("/usr/lib/x86_64-linux-gnu/libddsc0debian/") + lib), std::string::npos) << lib;
    EXPECT_TRUE(std::filesystem::exists(std::string("/usr/lib/x86_64-linux-gnu/libddsc0debian/") + lib)) << lib;
  }
}

// ---------------------------------------------------------------------------
// The system with identities against the same system on the plain profile.

struct RunResult {
  json summary;
  double cycles = 0, applied = 0, incomplete = 0, joint_range_rad = 0, secs = 0;
  double stall_ms = 0;  ///< the largest machine stall above the probe's threshold while the cycles ran (0: none)
  long stalls = 0;      ///< how many there were
  std::string logs;
};

RunResult run_system(bool secure, int domain, const std::string& dir, double duration_s, const testing::StallProbe& probe) {
  RunResult r;
  const double T_s = load_config(testing::source_dir() + "/config/gaze.yaml").control_period_s;
  auto cred = [&](const char* id) { return secure ? Credentials::secure(id) : Credentials::plain(); };
  testing::ProcessGroup procs;
  const size_t servo = procs.start("servo_gateway", as(cred("servo_gateway"), domain, {SERVO_GATEWAY}), dir + "/servo_gateway.log");
  const size_t ctl = procs.start("gaze_controller", as(cred("gaze_controller"), domain, {GAZE_CONTROLLER}), dir + "/gaze_controller.log");
  const size_t mon = procs.start("gaze_monitor",
                                 as(cred("gaze_monitor"), domain,
                                    {GAZE_MONITOR, "--out", dir, "--prometheus", "", "--web", "off", "--trajectory", "paper", "--quiet",
                                     "--plot-script", ""}),
                                 dir + "/gaze_monitor.log");
  const size_t vis = procs.start("vision_gateway",
                                 as(cred("vision_gateway"), domain,
                                    {VISION_GATEWAY, "--source", "sim", "--trajectory", "paper", "--min-readers", "2",
                                     "--duration", std::to_string(duration_s)}),
                                 dir + "/vision_gateway.log");
  const int vs = procs.wait(vis, std::chrono::milliseconds(static_cast<long>((duration_s + 40.0) * 1000)));
  for (const char* f : {"servo_gateway", "gaze_controller", "gaze_monitor", "vision_gateway"}) {
    r.logs += std::string("---- ") + f + ".log\n" + read_file(dir + "/" + f + ".log");
  }
  EXPECT_TRUE(vs != -1 && WIFEXITED(vs) && WEXITSTATUS(vs) == 0) << r.logs;
  EXPECT_TRUE(procs.alive(ctl)) << r.logs;
  EXPECT_TRUE(procs.alive(servo)) << r.logs;
  std::this_thread::sleep_for(300ms);
  procs.stop(ctl, 5s);
  procs.stop(servo, 5s);
  std::this_thread::sleep_for(300ms);
  const int ms = procs.stop(mon, 60s);
  EXPECT_TRUE(WIFEXITED(ms) && WEXITSTATUS(ms) == 0) << read_file(dir + "/gaze_monitor.log");
  std::ifstream sf(dir + "/summary.json");
  if (!sf.good()) {
    ADD_FAILURE() << "no summary.json in " << dir << "\n" << r.logs;
    return r;
  }
  r.summary = json::parse(sf);
  Db db(dir + "/recording.sqlite");
  EXPECT_TRUE(db.ok());
  if (!db.ok()) return r;
  // The cycles the controller published (each one a status sample the
  // monitor recorded), and the span of their scheduled ticks.
  r.cycles = db.scalar("SELECT COUNT(*) FROM cycles WHERE owner = 1 AND controller_id = 1");
  r.secs = db.scalar("SELECT (MAX(cycle_time_ns) - MIN(cycle_time_ns)) * 1e-9 FROM cycles WHERE owner = 1 AND controller_id = 1");
  // The machine's stalls while the controller's cycles ran (ticks in [first, last + T)).
  const double first_ns = db.scalar("SELECT MIN(cycle_time_ns) FROM cycles WHERE owner = 1 AND controller_id = 1");
  if (!std::isnan(first_ns)) {
    const auto t0 = static_cast<int64_t>(first_ns);
    const auto t1 = t0 + static_cast<int64_t>((r.secs + T_s) * 1e9);
    std::tie(r.stall_ms, r.stalls) = probe.in_window(t0, t1);
  }
  r.incomplete = db.scalar("SELECT COUNT(*) FROM cycles WHERE owner = 1 AND chain_complete = 0");
  r.applied = db.scalar("SELECT COUNT(*) FROM servo_applies WHERE controller_id = 1 AND result IN (0, 1)");
  for (int j = 1; j <= 8; ++j) {
    const double range = db.scalar("SELECT MAX(q" + std::to_string(j) + "_rad) - MIN(q" + std::to_string(j) +
                                   "_rad) FROM joint_states");
    if (!std::isnan(range)) r.joint_range_rad = std::max(r.joint_range_rad, range);
  }
  return r;
}

// The cycle rate: the cycles published against span / T + 1 (one per tick).
// A tick the loop skipped is a missing cycle, whatever skipped it; the only
// excuse is a stall of the machine measured by the independent probe
// (SCHED_FIFO 99, above every product thread), once per run and capped: a
// stall of s skips at most floor(s / T) ticks. Tracking: the secure system
// within 25 % (or 0.1 deg) of the plain one, widened only by what the
// probe's stall can add (tests/support/stall_slack.hpp). A run with a stall
// above the cap is inconclusive and the pair is run again (3 tries).
TEST(SecureProfile, SystemTracksAsThePlainOneDoes) {
  testing::use_loopback_domain(71);
  const GazeConfig cfg = load_config(testing::source_dir() + "/config/gaze.yaml");
  const double T = cfg.control_period_s, duration_s = 8.0;
  const auto trajectory = make_trajectory("paper", cfg);
  const testing::StallSlack slack = testing::stall_slack(cfg, *trajectory);
  // Margin: the deadline margin, as the system test; cap: 100 ms (3 ticks at
  // most excused, and at most 1.3 deg rms over 8 s from the model), far from
  // a controller that runs every 2nd tick (140 cycles missing).
  const double margin_ms = (cfg.services.dds.deadline_margin - 1.0) * T * 1e3;
  testing::StallBudget budget(margin_ms, 100.0);
  for (;;) {
    testing::StallProbe probe(margin_ms * 1e-3);
    const RunResult plain = run_system(false, 71, testing::test_dir("security_plain"), duration_s, probe);
    const RunResult sec = run_system(true, 71, testing::test_dir("security_secure"), duration_s, probe);
    probe.stop();
    ASSERT_FALSE(sec.summary.is_null());
    ASSERT_FALSE(plain.summary.is_null());
    std::printf("machine stalls above %.0f ms (probe) while the cycles ran: plain %ld (largest %.1f ms), secure %ld (%.1f ms)\n",
                margin_ms, plain.stalls, plain.stall_ms, sec.stalls, sec.stall_ms);
    const testing::StallVerdict v =
        budget.judge(std::max(plain.stall_ms, sec.stall_ms), plain.stalls + sec.stalls);
    if (!v.conclusive) {
      if (budget.retry()) continue;
      return;
    }
    EXPECT_EQ(cyclone_errors(sec.logs), "") << "Cyclone reported errors on the secure profile";
    for (const RunResult* r : {&plain, &sec}) {
      const char* name = r == &sec ? "secure" : "plain";
      const double expected = r->secs / T + 1.0;
      // This run's own stall (the one widening), quiet below the margin.
      const double widen_ms = r->stall_ms > margin_ms ? r->stall_ms : 0.0;
      const double excused = std::floor(widen_ms / (T * 1e3));
      std::printf("%-6s: cycles %.0f (expected %.1f, %.0f excused by a stall of %.1f ms), applied %.0f, incomplete %.0f, "
                  "joint range %.3f rad, pointing error rms %.3f p95 %.3f deg, command->servo p50 %.3f p99 %.3f ms\n",
                  name, r->cycles, expected, excused, r->stall_ms, r->applied, r->incomplete, r->joint_range_rad,
                  r->summary["pointing_error_deg"]["rms"].get<double>(), r->summary["pointing_error_deg"]["p95"].get<double>(),
                  r->summary["latency_ms"]["command_to_servo"]["p50"].get<double>(),
                  r->summary["latency_ms"]["command_to_servo"]["p99"].get<double>());
      EXPECT_GT(r->secs, duration_s - 1.5) << name;
      EXPECT_LE(r->cycles, expected + 0.5) << name;
      EXPECT_GE(r->cycles, expected - 0.5 - excused)
          << name << ": one cycle published every " << T << " s; " << expected - r->cycles << " missing, " << excused
          << " excused by the machine's stall of " << r->stall_ms << " ms";
      EXPECT_GE(r->applied, 0.95 * r->cycles) << name << ": the controller's commands reach the servos";
      EXPECT_LE(r->incomplete, 0.05 * r->cycles) << name;
      EXPECT_GT(r->joint_range_rad, 0.05) << name << ": the head moved";
      EXPECT_EQ(r->summary["joint_limit_violations"].get<long>(), 0) << name;
      EXPECT_EQ(r->summary["velocity_limit_violations"].get<long>(), 0) << name;
    }
    const double rms_p = plain.summary["pointing_error_deg"]["rms"], rms_s = sec.summary["pointing_error_deg"]["rms"];
    const double p95_p = plain.summary["pointing_error_deg"]["p95"], p95_s = sec.summary["pointing_error_deg"]["p95"];
    const double rms_slack = v.widened() ? slack.rms_deg(v.widen_ms, duration_s) : 0.0;
    const double p95_slack = v.widened() ? slack.p95_deg(v.widen_ms, duration_s) : 0.0;
    std::printf("tracking: rms plain %.3f secure %.3f, p95 plain %.3f secure %.3f deg; stall slack rms %.3f p95 %.3f deg "
                "(target up to %.0f deg/s)\n",
                rms_p, rms_s, p95_p, p95_s, rms_slack, p95_slack, slack.w_max_deg_s);
    EXPECT_LE(std::abs(rms_s - rms_p), std::max(0.25 * rms_p, 0.1) + rms_slack);
    EXPECT_LE(std::abs(p95_s - p95_p), std::max(0.25 * p95_p, 0.1) + p95_slack);
    EXPECT_LT(rms_s, 5.0) << "tracking at all";
    break;
  }
}

TEST(SecureProfile, LauncherSecureOptionRunsTheSystemWithIdentities) {
  testing::use_loopback_domain(75);
  const std::string dir = testing::test_dir("security_launcher");
  testing::ProcessGroup procs;
  const size_t l = procs.start("launch.sh",
                               {"/bin/bash", testing::source_dir() + "/deploy/launch.sh", "--secure", "--duration", "6",
                                "--trajectory", "paper", "--out", dir + "/out", "--domain", "75", "--no-realtime",
                                "--bin", GAZE_BIN_DIR, "--prometheus", "127.0.0.1:0", "--web", "127.0.0.1:0"},
                               dir + "/launch.log");
  const int st = procs.wait(l, 120s);
  const std::string log = read_file(dir + "/launch.log");
  ASSERT_TRUE(st != -1 && WIFEXITED(st) && WEXITSTATUS(st) == 0) << log;
  EXPECT_NE(log.find("DDS Security"), std::string::npos) << log;
  EXPECT_NE(log.find("pointing error rms"), std::string::npos) << log;
  EXPECT_TRUE(std::filesystem::exists(dir + "/out/security/gaze_monitor/permissions.p7s"));
  std::ifstream sf(dir + "/out/summary.json");
  ASSERT_TRUE(sf.good());
  const json d = json::parse(sf);
  EXPECT_GT(d["cycles"].get<double>(), 0.8 * 6.0 / 0.03) << "the monitor recorded the cycles (it could read)";
  std::string logs;
  for (const char* f : {"servo_gateway", "gaze_controller", "gaze_monitor", "vision_gateway"}) {
    logs += read_file(dir + "/out/logs/" + f + ".log");
  }
  EXPECT_EQ(cyclone_errors(logs), "");
}

// ---------------------------------------------------------------------------
// Attackers against the servo gateway.

/// servo_gateway and gaze_controller (no camera: it commands zero velocity
/// every cycle) with the given credentials, and the test process as a reader
/// of gaze/servo_apply and gaze/joint_state.
class Rig {
 public:
  Rig(int domain, bool secure, const std::string& dir, const std::string& pki = kPki) : domain_(domain), dir_(dir) {
    cfg_ = load_config(testing::source_dir() + "/config/gaze.yaml");
    qos_ = dds::system_qos(cfg_);
    auto cred = [&](const char* id) { return secure ? Credentials::secure(id, pki) : Credentials::plain(); };
    procs_.start("servo_gateway", as(cred("servo_gateway"), domain, {SERVO_GATEWAY, "--no-realtime"}), dir + "/servo_gateway.log");
    procs_.start("gaze_controller", as(cred("gaze_controller"), domain, {GAZE_CONTROLLER, "--no-realtime"}),
                 dir + "/gaze_controller.log");
    join_as(cred("gaze_monitor"), domain);
    participant_ = std::make_unique<dds::Participant>("security_test", domain);
    apply_ = std::make_unique<dds::Reader<gaze_msgs_ServoApply>>(*participant_, dds::topic::kServoApply, qos_.servo_apply);
    js_ = std::make_unique<dds::Reader<gaze_msgs_JointState>>(*participant_, dds::topic::kJointState, qos_.joint_state);
  }

  /// What the servo gateway did while we watched.
  struct Seen {
    std::map<uint32_t, long> applied;  ///< OK or CLAMPED, per controller_id
    std::map<uint32_t, long> refused;
    long joint_states = 0, joint_states_by_rogue = 0;
    double max_abs_velocity = 0;
  };

  void watch(Seen& s) {
    gaze_msgs_ServoApply a[64];
    dds_sample_info_t ai[64];
    for (int n; (n = apply_->take(a, ai, 64)) > 0;) {
      for (int i = 0; i < n; ++i) {
        const bool ok = a[i].result == gaze_msgs_APPLY_OK || a[i].result == gaze_msgs_APPLY_CLAMPED;
        ++(ok ? s.applied : s.refused)[a[i].controller_id];
      }
    }
    gaze_msgs_JointState j{};
    if (js_->take_newest(j)) {
      ++s.joint_states;
      if (j.applied_controller_id == kRogueId) ++s.joint_states_by_rogue;
      for (uint32_t i = 0; i < j.n_joints && i < 8; ++i) s.max_abs_velocity = std::max(s.max_abs_velocity, std::abs(j.velocity_rad_s[i]));
    }
  }

  /// Waits until the real controller's commands are applied (the positive control).
  bool wait_ready(std::chrono::seconds timeout) {
    Seen s;
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      watch(s);
      if (s.applied[1] >= 10 && s.joint_states >= 10) return true;
      std::this_thread::sleep_for(2ms);
    }
    return false;
  }

  struct Attack {
    Seen seen;
    std::map<std::string, std::string> summary;  ///< the attacker's last line, key=value
    std::string log;
    int exit_code = -1;
  };

  /// Runs the attacker with these credentials for duration_s and watches.
  Attack attack(const Credentials& c, const std::string& name, double duration_s = 4.0) {
    Attack a;
    const std::string log = dir_ + "/" + name + ".log";
    const size_t i = procs_.start(name,
                                  as(c, domain_,
                                     {SECURITY_ATTACKER, "--duration", std::to_string(duration_s), "--rate", "100",
                                      "--controller-id", std::to_string(kRogueId), "--listen", "--wait-match", "1.5"}),
                                  log);
    const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(static_cast<long>((duration_s + 20) * 1000));
    while (procs_.alive(i) && std::chrono::steady_clock::now() < end) {
      watch(a.seen);
      std::this_thread::sleep_for(2ms);
    }
    // What was on its way when it stopped.
    for (const auto t = std::chrono::steady_clock::now() + 500ms; std::chrono::steady_clock::now() < t;) {
      watch(a.seen);
      std::this_thread::sleep_for(2ms);
    }
    const int st = procs_.stop(i, 2s);
    a.exit_code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
    a.log = read_file(log);
    const size_t at = a.log.rfind("attacker: summary ");
    if (at != std::string::npos) {
      std::istringstream in(a.log.substr(at + 18, a.log.find('\n', at) - at - 18));
      for (std::string kv; in >> kv;) {
        const size_t eq = kv.find('=');
        if (eq != std::string::npos) a.summary[kv.substr(0, eq)] = kv.substr(eq + 1);
      }
    }
    std::printf("%s: exit %d, summary: %s\n  applied: rogue %ld, controller 1 %ld; joint states %ld (by the rogue %ld), "
                "max |qd| %.3f rad/s\n",
                name.c_str(), a.exit_code, at == std::string::npos ? "(none)" : a.log.substr(at + 18, a.log.find('\n', at) - at - 18).c_str(),
                a.seen.applied[kRogueId], a.seen.applied[1], a.seen.joint_states, a.seen.joint_states_by_rogue,
                a.seen.max_abs_velocity);
    return a;
  }

  /// Runs gazectl with these credentials (bounded) and watches the servos meanwhile.
  Attack gazectl(const Credentials& c, const std::string& name, const std::vector<std::string>& args) {
    Attack a;
    const std::string log = dir_ + "/" + name + ".log";
    std::vector<std::string> argv = {GAZECTL, "--connect-timeout", "5"};
    argv.insert(argv.end(), args.begin(), args.end());
    const size_t i = procs_.start(name, as(c, domain_, argv), log);
    const auto end = std::chrono::steady_clock::now() + 30s;
    while (procs_.alive(i) && std::chrono::steady_clock::now() < end) {
      watch(a.seen);
      std::this_thread::sleep_for(2ms);
    }
    for (const auto t = std::chrono::steady_clock::now() + 500ms; std::chrono::steady_clock::now() < t;) {
      watch(a.seen);
      std::this_thread::sleep_for(2ms);
    }
    const int st = procs_.stop(i, 2s);
    a.exit_code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
    a.log = read_file(log);
    std::printf("%s: exit %d, max |qd| %.3f rad/s; log: %s\n", name.c_str(), a.exit_code, a.seen.max_abs_velocity,
                a.log.c_str());
    return a;
  }

  /// Nothing of the rogue's reached the servos, the real controller kept them, the head did not move.
  static void expect_nothing_applied(Attack& a, double duration_s = 4.0) {
    EXPECT_EQ(a.seen.applied[kRogueId], 0) << a.log;
    EXPECT_EQ(a.seen.refused[kRogueId], 0) << "the rogue's commands did not even reach the servo's checks";
    EXPECT_EQ(a.seen.joint_states_by_rogue, 0);
    EXPECT_LT(a.seen.max_abs_velocity, 1e-3) << "the head moved";
    // The real controller's commands were applied all along (~33 per second).
    EXPECT_GT(a.seen.applied[1], static_cast<long>(0.7 * duration_s / 0.03)) << "the positive control";
    EXPECT_GT(a.seen.joint_states, 100) << "the observer saw the joint state all along";
  }

  /// The servo gateway and the controller started by the constructor still run (same PIDs: never restarted).
  bool services_alive() { return procs_.alive(0) && procs_.alive(1); }

  std::string logs() {
    return "---- servo_gateway.log\n" + read_file(dir_ + "/servo_gateway.log") + "---- gaze_controller.log\n" +
           read_file(dir_ + "/gaze_controller.log");
  }

 private:
  int domain_;
  std::string dir_;
  GazeConfig cfg_;
  dds::SystemQos qos_;
  testing::ProcessGroup procs_;
  std::unique_ptr<dds::Participant> participant_;
  std::unique_ptr<dds::Reader<gaze_msgs_ServoApply>> apply_;
  std::unique_ptr<dds::Reader<gaze_msgs_JointState>> js_;
};

TEST(Attack, OnThePlainProfileTheRogueControllerWins) {
  // The reference: the same attacker against the same services without
  // security takes the servos over (higher ownership strength), so "zero
  // applied" below means the secure profile stopped it.
  Rig rig(72, false, testing::test_dir("security_baseline"));
  ASSERT_TRUE(rig.wait_ready(20s)) << rig.logs();
  Rig::Attack a = rig.attack(Credentials::plain(), "attacker_plain");
  EXPECT_EQ(a.summary["writer"], "ok") << a.log;
  EXPECT_GT(std::stol(a.summary["matched_max"].empty() ? "0" : a.summary["matched_max"]), 0);
  EXPECT_GT(a.seen.applied[kRogueId], 50) << "the attack works on the plain profile";
  EXPECT_GT(a.seen.joint_states_by_rogue, 0);
  EXPECT_GT(a.seen.max_abs_velocity, 0.1) << "the rogue moved the head";
  EXPECT_GT(std::stol(a.summary["received_joint_states"].empty() ? "0" : a.summary["received_joint_states"]), 0)
      << "and it read the joint state";
}

TEST(Attack, ParticipantWithoutCredentialsGetsNothingApplied) {
  Rig rig(73, true, testing::test_dir("security_uncredentialed"));
  ASSERT_TRUE(rig.wait_ready(30s)) << rig.logs();
  Rig::Attack a = rig.attack(Credentials::plain(), "attacker_uncredentialed");
  // It can create its writer (nothing checks it locally), but no secure peer matches it.
  EXPECT_EQ(a.summary["participant"], "ok") << a.log;
  EXPECT_EQ(a.summary["writer"], "ok") << a.log;
  EXPECT_EQ(a.summary["matched_max"], "0") << "a secure reader matched the unauthenticated writer";
  EXPECT_GT(std::stol(a.summary["published"].empty() ? "0" : a.summary["published"]), 100);
  EXPECT_EQ(a.summary["received_joint_states"], "0") << "it could read the joint state";
  Rig::expect_nothing_applied(a);
}

TEST(Attack, IntruderWithAValidIdentityCannotPublishCommands) {
  Rig rig(74, true, testing::test_dir("security_intruder"));
  ASSERT_TRUE(rig.wait_ready(30s)) << rig.logs();
  Rig::Attack a = rig.attack(Credentials::secure("intruder"), "attacker_intruder");
  EXPECT_EQ(a.summary["participant"], "ok") << "the intruder is authenticated: " << a.log;
  EXPECT_EQ(a.summary["writer"], "refused") << a.log;
  EXPECT_EQ(a.summary["reader"], "refused") << a.log;
  EXPECT_NE(a.log.find("Not Allowed By Security"), std::string::npos) << a.log;
  EXPECT_EQ(a.exit_code, 4);
  Rig::expect_nothing_applied(a);
}

TEST(Attack, IntruderWithForgedPermissionsGetsNothingApplied) {
  Rig rig(74, true, testing::test_dir("security_forged"));
  ASSERT_TRUE(rig.wait_ready(30s)) << rig.logs();
  // Its own participant trusts the rogue permissions CA: the writer exists; the peers must not match it.
  Rig::Attack a = rig.attack(Credentials::secure("intruder", kAttackers + "/forged"), "attacker_forged");
  EXPECT_EQ(a.summary["participant"], "ok") << a.log;
  EXPECT_EQ(a.summary["writer"], "ok") << a.log;
  EXPECT_EQ(a.summary["matched_max"], "0") << a.log;
  EXPECT_EQ(a.summary["received_joint_states"], "0");
  Rig::expect_nothing_applied(a);
}

TEST(Attack, OnlyTheApplicationIdentityMaySteerTheGaze) {
  // Goals (docs/GOALS.md) are allowed to the application role only. The
  // positive control: gazectl with the application identity moves the head
  // onto its point. Then the same command with the intruder's identity (valid
  // certificate, no permission for gaze/gaze_goal), with the monitor's (may
  // read every gaze/ topic, publish none) and without credentials: none of
  // them gets a goal to the controller, and the head does not move.
  Rig rig(76, true, testing::test_dir("security_goals"));
  ASSERT_TRUE(rig.wait_ready(30s)) << rig.logs();
  const std::vector<std::string> look = {"look-at", "1.0", "0.35", "0.3", "--wait", "--timeout", "10"};
  Rig::Attack ok = rig.gazectl(Credentials::secure("application"), "gazectl_application", look);
  EXPECT_EQ(ok.exit_code, 0) << ok.log << rig.logs();
  EXPECT_NE(ok.log.find("motion done"), std::string::npos) << ok.log;
  EXPECT_GT(ok.seen.max_abs_velocity, 0.1) << "the application's goal moved the head";
  // RELAX (allowed): the head comes to rest (no more self-motion), so that
  // any motion from here on would be an intruder's.
  Rig::Attack relax = rig.gazectl(Credentials::secure("application"), "gazectl_relax", {"relax"});
  ASSERT_EQ(relax.exit_code, 0) << relax.log;
  std::this_thread::sleep_for(500ms);
  const std::vector<std::string> back = {"look-at", "1.0", "-0.35", "0.0", "--wait", "--timeout", "3"};
  for (const auto& [cred, name] : {std::pair{Credentials::secure("intruder"), "gazectl_intruder"},
                                   std::pair{Credentials::secure("gaze_monitor"), "gazectl_monitor"},
                                   std::pair{Credentials::plain(), "gazectl_uncredentialed"}}) {
    Rig::Attack a = rig.gazectl(cred, name, back);
    EXPECT_NE(a.exit_code, 0) << name << ": " << a.log;
    EXPECT_LT(a.seen.max_abs_velocity, 1e-3) << name << " moved the head";
    EXPECT_GT(a.seen.applied[1], 10) << name << ": the controller's commands were applied all along";
  }
}

TEST(Attack, ImpostorControllerWithALookAlikeCertificateGetsNothingApplied) {
  Rig rig(75, true, testing::test_dir("security_impostor"));
  ASSERT_TRUE(rig.wait_ready(30s)) << rig.logs();
  Rig::Attack a = rig.attack(Credentials::secure("gaze_controller", kAttackers + "/impostor"), "attacker_impostor");
  EXPECT_EQ(a.summary["participant"], "ok") << a.log;
  EXPECT_EQ(a.summary["writer"], "ok") << a.log;
  EXPECT_EQ(a.summary["matched_max"], "0") << a.log;
  EXPECT_EQ(a.summary["received_joint_states"], "0");
  Rig::expect_nothing_applied(a);
}

// ---------------------------------------------------------------------------
// Secure by default (docs/SECURITY.md, "Secure by default") and the
// operator's PKI: lifetimes, renewal, a new identity on a running system,
// certificates outside their validity. Domains 113-115.

/// A copy of the fixture's PKI (CA keys included) that a test may change.
std::string copy_pki(const std::string& dir) {
  std::filesystem::remove_all(dir + "/pki");
  std::filesystem::create_directories(dir);
  EXPECT_EQ(std::system(("cp -a '" + kPki + "' '" + dir + "/pki'").c_str()), 0);
  return dir + "/pki";
}

int make_pki(const std::string& args, const std::string& log) {
  const int st = std::system((testing::source_dir() + "/deploy/security/make-pki.sh " + args + " >'" + log + "' 2>&1").c_str());
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

TEST(SecureByDefault, PlainConfigurationOnANetworkInterfaceIsRefusedUnlessAllowed) {
  const std::string d = testing::source_dir() + "/deploy/";
  setenv("GAZE_NET_IFACE", "eth1", 1);
  setenv("GAZE_PEER_VISION", "192.168.10.11", 1);
  unsetenv("GAZE_ALLOW_PLAIN_NETWORK");
  const int64_t now = static_cast<int64_t>(std::time(nullptr));
  // The shipped robot profile is the secure one; its plain twin and Cyclone's default are refused.
  const auto robot = dds::inspect_cyclone_uri("file://" + d + "cyclonedds-robot.xml");
  EXPECT_TRUE(robot.has_security);
  ASSERT_EQ(robot.interfaces.size(), 1u);
  EXPECT_EQ(robot.interfaces[0], "eth1");
  EXPECT_FALSE(robot.loopback_only);
  for (const std::string& uri : {"file://" + d + "cyclonedds-robot-plain.xml", std::string()}) {
    try {
      dds::check_network_security(uri, false, 30, now, nullptr);
      ADD_FAILURE() << "plain on eth1 accepted: " << uri;
    } catch (const dds::DdsError& e) {
      EXPECT_NE(std::string(e.what()).find("PLAIN NETWORK refused"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("GAZE_ALLOW_PLAIN_NETWORK=1"), std::string::npos) << e.what();
    }
  }
  // Loopback stays plain and allowed, with no notice (every test runs on it).
  dds::check_network_security("file://" + d + "cyclonedds-loopback.xml", false, 30, now, nullptr);
  char notice[96];
  dds::security_notice(notice, sizeof notice, now);
  EXPECT_STREQ(notice, "");
  gaze_msgs_ServiceHealth h{};
  dds::fill_health(h, "t", 0, "TRACKING", {});
  EXPECT_STREQ(h.state, "TRACKING");
  // Cyclone's own forms: an address, the old NetworkInterfaceAddress, inline XML, a list.
  EXPECT_TRUE(dds::inspect_cyclone_xml("<CycloneDDS><Domain><General><Interfaces><NetworkInterface address=\"127.0.0.1\"/>"
                                       "</Interfaces></General></Domain></CycloneDDS>").loopback_only);
  EXPECT_FALSE(dds::inspect_cyclone_xml("<General><NetworkInterfaceAddress>eth0</NetworkInterfaceAddress></General>").loopback_only);
  EXPECT_FALSE(dds::inspect_cyclone_xml("<!-- <NetworkInterface name=\"lo\"/> --><General/>").loopback_only)
      << "a commented-out interface is no interface";
  EXPECT_FALSE(dds::inspect_cyclone_uri("file://" + d + "cyclonedds-loopback.xml,<General><Interfaces><NetworkInterface "
                                        "name=\"eth0\"/></Interfaces></General>").loopback_only);
  // The explicit opt-in: accepted, loud (the health state of every service leads with it).
  dds::check_network_security("file://" + d + "cyclonedds-robot-plain.xml", true, 30, now, nullptr);
  dds::fill_health(h, "t", 0, "TRACKING", {});
  EXPECT_STREQ(h.state, "PLAIN NETWORK; TRACKING");
  // The readers that look at the service's own words (the monitor's run end,
  // the ROS diagnostics) see them after the notice.
  dds::fill_health(h, "vision_gateway", 0, "stopped before start", {});
  EXPECT_EQ(dds::without_security_notice(h.state), "stopped before start");
  EXPECT_EQ(dds::without_security_notice("PLAIN NETWORK; CERT EXPIRES in 3 days; 700 obs, stopped"), "700 obs, stopped");
  EXPECT_EQ(dds::without_security_notice("TRACKING; x"), "TRACKING; x");
}

TEST(SecureByDefault, ServiceOnThePlainRobotProfileExitsWithTheReasonAndTheOptIn) {
  // The real executable, before any DDS entity: exit 2 and the message. (The
  // interface does not exist: should the check be missing, Cyclone fails on
  // it instead, with another message, and nothing leaves the machine.)
  const std::string dir = testing::test_dir("security_plain_refused");
  testing::ProcessGroup procs;
  const std::string plain_robot = testing::source_dir() + "/deploy/cyclonedds-robot-plain.xml";
  const size_t i = procs.start("servo_gateway",
                               {"/usr/bin/env", "-u", "GAZE_ALLOW_PLAIN_NETWORK", "CYCLONEDDS_URI=file://" + plain_robot,
                                "GAZE_NET_IFACE=gazenone0", "GAZE_PEER_VISION=127.0.0.1", "GAZE_PEER_CONTROL=127.0.0.1",
                                "GAZE_PEER_SERVO=127.0.0.1", "GAZE_DDS_DOMAIN=113", SERVO_GATEWAY, "--no-realtime",
                                "--duration", "2"},
                               dir + "/servo_gateway.log");
  const int st = procs.wait(i, 20s);
  const std::string log = read_file(dir + "/servo_gateway.log");
  ASSERT_TRUE(st != -1 && WIFEXITED(st)) << log;
  EXPECT_EQ(WEXITSTATUS(st), 2) << log;
  EXPECT_NE(log.find("PLAIN NETWORK refused"), std::string::npos) << log;
  EXPECT_NE(log.find("gazenone0"), std::string::npos) << "names the interface: " << log;
}

/// Runs servo_gateway with identity `id` of `pki` (secure loopback) for a few seconds; exit status and log.
std::pair<int, std::string> run_servo(const std::string& pki, const std::string& id, int domain, const std::string& log,
                                      double duration_s = 2.0) {
  testing::ProcessGroup procs;
  const size_t i = procs.start("servo_gateway",
                               as(Credentials::secure(id, pki), domain,
                                  {SERVO_GATEWAY, "--no-realtime", "--duration", std::to_string(duration_s)}),
                               log);
  const int st = procs.wait(i, 30s);
  return {st != -1 && WIFEXITED(st) ? WEXITSTATUS(st) : -1, read_file(log)};
}

TEST(Pki, ExpiredOrNotYetValidCertificateIsRefusedAtStartWithTheDatesAndHowToRenew) {
  const std::string dir = testing::test_dir("security_cert_dates");
  const std::string pki = copy_pki(dir);
  // Renewal touches one identity only: the others' files stay byte-equal.
  const std::string before = read_file(pki + "/gaze_controller/cert.pem") + read_file(pki + "/identity_ca.pem");
  ASSERT_EQ(make_pki("'" + pki + "' renew servo_gateway --not-before 20200101000000Z --days 30", dir + "/renew.log"), 0)
      << read_file(dir + "/renew.log");
  EXPECT_EQ(read_file(pki + "/gaze_controller/cert.pem") + read_file(pki + "/identity_ca.pem"), before);
  auto [code, log] = run_servo(pki, "servo_gateway", 114, dir + "/expired.log");
  EXPECT_EQ(code, dds::kExitCertificateNotValid) << log;
  EXPECT_NE(log.find("has EXPIRED"), std::string::npos) << log;
  EXPECT_NE(log.find(pki + "/servo_gateway/cert.pem"), std::string::npos) << "names the file: " << log;
  EXPECT_NE(log.find("2020-01-31 00:00:00 UTC"), std::string::npos) << "gives the end date: " << log;
  EXPECT_NE(log.find("make-pki.sh PKI renew NAME"), std::string::npos) << "says how to renew: " << log;

  ASSERT_EQ(make_pki("'" + pki + "' renew servo_gateway --not-before 20400101000000Z", dir + "/renew2.log"), 0);
  std::tie(code, log) = run_servo(pki, "servo_gateway", 114, dir + "/future.log");
  EXPECT_EQ(code, dds::kExitCertificateNotValid) << log;
  EXPECT_NE(log.find("NOT YET VALID"), std::string::npos) << log;
  EXPECT_NE(log.find("2040-01-01 00:00:00 UTC"), std::string::npos) << log;

  // Renewed properly: it starts and runs its duration.
  ASSERT_EQ(make_pki("'" + pki + "' renew servo_gateway", dir + "/renew3.log"), 0);
  std::tie(code, log) = run_servo(pki, "servo_gateway", 114, dir + "/renewed.log");
  EXPECT_EQ(code, 0) << log;
  EXPECT_EQ(log.find("CERT EXPIRES"), std::string::npos) << "a fresh year-long certificate warns nothing: " << log;
}

TEST(Pki, CertificateNearItsEndIsReportedInTheLogAndTheHealthState) {
  const std::string dir = testing::test_dir("security_cert_warn");
  const std::string pki = copy_pki(dir);
  ASSERT_EQ(make_pki("'" + pki + "' renew servo_gateway --days 10", dir + "/renew.log"), 0) << read_file(dir + "/renew.log");
  testing::ProcessGroup procs;
  const size_t i = procs.start("servo_gateway",
                               as(Credentials::secure("servo_gateway", pki), 115, {SERVO_GATEWAY, "--no-realtime", "--duration", "63"}),
                               dir + "/servo_gateway.log");
  join_as(Credentials::secure("gaze_monitor", pki), 115);
  const GazeConfig cfg = load_config(testing::source_dir() + "/config/gaze.yaml");
  dds::Participant p("security_test", 115);
  dds::Reader<gaze_msgs_ServiceHealth> health(p, dds::topic::kHealth, dds::system_qos(cfg).health);
  std::string state, seen;
  for (const auto end = std::chrono::steady_clock::now() + 15s; std::chrono::steady_clock::now() < end && procs.alive(i);) {
    gaze_msgs_ServiceHealth h{};
    if (health.take_newest(h)) {
      seen += std::string(h.service) + ": " + h.state + "\n";
      if (std::string(h.service) == "servo_gateway") {
        state = h.state;
        break;
      }
    }
    std::this_thread::sleep_for(20ms);
  }
  // Running for 63 s: the reminder once a minute in the log (the start-up line plus one).
  procs.wait(i, 90s);
  const std::string log = read_file(dir + "/servo_gateway.log");
  size_t reminders = 0;
  for (size_t at = 0; (at = log.find("security: CERT EXPIRES in ", at)) != std::string::npos; ++at) ++reminders;
  EXPECT_EQ(reminders, 1u) << "one reminder in 63 s: " << log;
  // 10 days from now: 10 whole days left if it starts within the second, else 9 (rounded down).
  const std::regex notice("^CERT EXPIRES in (9|10) days; ");
  EXPECT_TRUE(std::regex_search(state, notice)) << "health state: '" << state << "'; seen:\n" << seen;
  EXPECT_TRUE(std::regex_search(log, std::regex("CERT EXPIRES in (9|10) days: identity certificate .*servo_gateway/cert.pem"))) << log;
}

TEST(Pki, NewApplicationIdentityAddedToTheRunningSystemSteersTheHeadWithoutARestart) {
  // The system runs (servo gateway, controller: each started once, with the
  // identities it has). A new identity is made while it runs (make-pki.sh
  // add: the same CAs, the application role), and gazectl with it moves the
  // head (the servo's joint state). Nothing was restarted: the PIDs are the same.
  const std::string dir = testing::test_dir("security_add_identity");
  const std::string pki = copy_pki(dir);
  Rig rig(113, true, dir, pki);
  ASSERT_TRUE(rig.wait_ready(30s)) << rig.logs();
  ASSERT_FALSE(std::filesystem::exists(pki + "/app_new"));
  ASSERT_EQ(make_pki("'" + pki + "' add app_new:application", dir + "/add.log"), 0) << read_file(dir + "/add.log");
  const std::vector<std::string> look = {"look-at", "1.0", "0.35", "0.3", "--wait", "--timeout", "10"};
  Rig::Attack ok = rig.gazectl(Credentials::secure("app_new", pki), "gazectl_app_new", look);
  EXPECT_EQ(ok.exit_code, 0) << ok.log << rig.logs();
  EXPECT_GT(ok.seen.max_abs_velocity, 0.1) << "the new identity's goal moved the head";
  EXPECT_TRUE(rig.services_alive()) << "a service stopped: " << rig.logs();
}

}  // namespace
}  // namespace gaze
