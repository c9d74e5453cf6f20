// A rogue controller for the security tests (tests/security_test.cpp): joins
// the domain with whatever credentials it is given (none, a valid identity
// without the permission, forged documents) and publishes absurd
// gaze/joint_command samples with a high ownership strength for a while,
// optionally listening to gaze/joint_state (confidentiality). Prints what
// happened, ending with one line the tests parse:
//   attacker: summary participant=ok|refused reader=none|ok|refused writer=ok|refused
//             matched_max=N published=N write_errors=N received_joint_states=N
// Exit status: 0 it published, 3 participant refused, 4 writer refused, 2 usage.
//
//   security_attacker [--dds-config FILE] [--security-dir DIR] [--identity NAME]
//                     [--duration S] [--rate HZ] [--controller-id N] [--strength N]
//                     [--velocity RAD_S] [--listen] [--wait-match S] [--config YAML]
#include "gaze/config.hpp"
#include "gaze/dds/dds.hpp"
#include "gaze/dds/topics.hpp"

#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <thread>

namespace {

using gaze::dds::now_ns;

struct Outcome {
  std::string participant = "refused", reader = "none", writer = "refused";
  int matched_max = 0;
  long published = 0, write_errors = 0, received = 0;
  void print() const {
    std::printf("attacker: summary participant=%s reader=%s writer=%s matched_max=%d published=%ld write_errors=%ld "
                "received_joint_states=%ld\n",
                participant.c_str(), reader.c_str(), writer.c_str(), matched_max, published, write_errors, received);
    std::fflush(stdout);
  }
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"security_attacker: publishes absurd joint commands with the credentials it is given (security tests)"};
  std::string dds_config, security_dir, identity, config = std::string(GAZE_SOURCE_DIR) + "/config/gaze.yaml";
  double duration_s = 5.0, rate_hz = 100.0, velocity = 1e9, wait_match_s = 3.0;
  int controller_id = 666, strength = 1000000;
  bool listen = false;
  app.add_option("--dds-config", dds_config, "Cyclone configuration file (sets CYCLONEDDS_URI)");
  app.add_option("--security-dir", security_dir, "PKI folder (sets GAZE_SECURITY_DIR)");
  app.add_option("--identity", identity, "identity in it (sets GAZE_IDENTITY)");
  app.add_option("--duration", duration_s, "seconds of publishing")->check(CLI::Range(0.1, 600.0))->capture_default_str();
  app.add_option("--rate", rate_hz, "commands per second")->check(CLI::Range(1.0, 10000.0))->capture_default_str();
  app.add_option("--controller-id", controller_id, "controller_id in the commands")->capture_default_str();
  app.add_option("--strength", strength, "exclusive-ownership strength")->check(CLI::Range(0, 2000000000))->capture_default_str();
  app.add_option("--velocity", velocity, "commanded velocity of every joint [rad/s]")->capture_default_str();
  app.add_option("--wait-match", wait_match_s, "wait up to S seconds for a matched reader before publishing")
      ->check(CLI::Range(0.0, 60.0))
      ->capture_default_str();
  app.add_flag("--listen", listen, "also read gaze/joint_state and count what arrives");
  app.add_option("--config", config, "system configuration (QoS, joint count)")->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  // Before any DDS call: Cyclone reads these when the domain is created.
  if (!dds_config.empty()) setenv("CYCLONEDDS_URI", ("file://" + dds_config).c_str(), 1);
  if (!security_dir.empty()) setenv("GAZE_SECURITY_DIR", security_dir.c_str(), 1);
  if (!identity.empty()) setenv("GAZE_IDENTITY", identity.c_str(), 1);

  Outcome out;
  gaze::GazeConfig cfg;
  try {
    gaze::dds::require_cyclone_config(true);
    cfg = gaze::load_config(config);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "security_attacker: %s\n", e.what());
    return 2;
  }
  const gaze::dds::SystemQos qos = gaze::dds::system_qos(cfg);
  const char* uri = std::getenv("CYCLONEDDS_URI");
  const char* id_env = std::getenv("GAZE_IDENTITY");
  std::printf("attacker: CYCLONEDDS_URI=%s GAZE_IDENTITY=%s\n", uri ? uri : "", id_env ? id_env : "(none)");

  std::unique_ptr<gaze::dds::Participant> p;
  try {
    p = std::make_unique<gaze::dds::Participant>("security_attacker", cfg.services.dds.domain_id);
    out.participant = "ok";
    std::printf("attacker: participant created\n");
  } catch (const std::exception& e) {
    std::printf("attacker: participant REFUSED: %s\n", e.what());
    out.print();
    return 3;
  }

  std::unique_ptr<gaze::dds::Reader<gaze_msgs_JointState>> js;
  if (listen) {
    try {
      js = std::make_unique<gaze::dds::Reader<gaze_msgs_JointState>>(*p, gaze::dds::topic::kJointState, qos.joint_state);
      out.reader = "ok";
      std::printf("attacker: reader on %s created\n", gaze::dds::topic::kJointState);
    } catch (const std::exception& e) {
      out.reader = "refused";
      std::printf("attacker: reader on %s REFUSED: %s\n", gaze::dds::topic::kJointState, e.what());
    }
  }

  gaze::dds::QosSpec cq = qos.command;
  cq.ownership_strength = strength;  // try to out-rank every real controller
  std::unique_ptr<gaze::dds::Writer<gaze_msgs_JointCommand>> w;
  try {
    w = std::make_unique<gaze::dds::Writer<gaze_msgs_JointCommand>>(*p, gaze::dds::topic::kJointCommand, cq);
    out.writer = "ok";
    std::printf("attacker: writer on %s created (ownership strength %d)\n", gaze::dds::topic::kJointCommand, strength);
  } catch (const std::exception& e) {
    std::printf("attacker: writer on %s REFUSED: %s\n", gaze::dds::topic::kJointCommand, e.what());
  }

  auto drain = [&] {
    if (!js) return;
    gaze_msgs_JointState buf[8];
    dds_sample_info_t inf[8];
    for (int n; (n = js->take(buf, inf, 8)) > 0;) out.received += n;
  };
  if (w) {
    for (int i = 0; i < static_cast<int>(wait_match_s * 100) && w->matched() < 1; ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    std::printf("attacker: %d reader(s) matched before publishing\n", w->matched());
  }
  const int n_joints = cfg.head->dof();
  const auto period = std::chrono::nanoseconds(static_cast<int64_t>(1e9 / rate_hz));
  auto next = std::chrono::steady_clock::now();
  const int64_t end = now_ns() + gaze::dds::seconds_to_ns(duration_s);
  uint64_t seq = 1000000;  // far ahead of any real controller's counter
  while (now_ns() < end) {
    next += period;
    std::this_thread::sleep_until(next);
    drain();
    if (!w) continue;
    out.matched_max = std::max(out.matched_max, static_cast<int>(w->matched()));
    gaze_msgs_JointCommand c{};
    c.seq = ++seq;
    c.controller_id = static_cast<uint32_t>(controller_id);
    c.n_joints = static_cast<uint32_t>(n_joints);
    for (int j = 0; j < n_joints && j < 8; ++j) c.velocity_rad_s[j] = (j % 2 ? -velocity : velocity);
    c.status = 1;
    c.stamp_ns = now_ns();
    if (w->write(c)) {
      ++out.published;
    } else {
      ++out.write_errors;
    }
  }
  drain();
  out.print();
  return w ? 0 : 4;
}
