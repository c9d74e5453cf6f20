// Every service, started with a broken configuration or model, stops at
// start-up with exit status 2 and a message that names the file and the key
// (or the URDF element): missing file, invalid YAML, unknown key, wrong type,
// out-of-range value, a URDF joint without a limit. No DDS traffic happens.
#include "support/process.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <vector>

#include <unistd.h>


namespace gaze {
namespace {

using namespace std::chrono_literals;

struct Case {
  std::string name;
  std::string yaml;                  ///< written to <dir>/<name>.yaml ("" = do not write: missing file)
  std::vector<std::string> expect;   ///< substrings of the error message
};

std::string urdf_without_limit(const std::string& dir) {
  std::string u = testing::ProcessGroup::read_file(testing::source_dir() + "/config/armar3_head_6dof.urdf");
  // Drop the <limit .../> of the first revolute joint.
  const auto pos = u.find("<limit ");
  const auto end = u.find("/>", pos);
  u.erase(pos, end + 2 - pos);
  const std::string path = dir + "/no_limit.urdf";
  std::ofstream(path) << u;
  return path;
}

class ConfigStartup : public ::testing::TestWithParam<std::string> {};

TEST_P(ConfigStartup, BrokenConfigurationIsAClearErrorAndExitStatus2) {
  const std::string exe = GetParam();
  const std::string name = exe.substr(exe.find_last_of('/') + 1);
  const std::string dir = testing::test_dir("config_startup_" + name);
  testing::use_loopback_domain(57);
  const std::string urdf = "  urdf: " + testing::source_dir() + "/config/armar3_head_6dof.urdf\n";
  const std::vector<Case> cases = {
      {"missing", "", {"missing.yaml", "cannot open"}},
      {"invalid_yaml", "model:\n  urdf: [unclosed\n", {"invalid_yaml.yaml"}},
      {"unknown_key", "model:\n" + urdf + "controller_service:\n  controler_id: 3\n", {"unknown_key.yaml", "controller_service.controler_id", "unknown key"}},
      {"wrong_type", "model:\n" + urdf + "dds:\n  liveliness_lease_s: fast\n", {"wrong_type.yaml", "dds.liveliness_lease_s", "expected a number"}},
      {"out_of_range", "model:\n" + urdf + "dds:\n  deadline_margin: 0.5\n", {"out_of_range.yaml", "dds.deadline_margin", "[1.05, 10]"}},
      {"urdf_no_limit", "model:\n  urdf: " + urdf_without_limit(dir) + "\n", {"no_limit.urdf", "limit"}},
      {"bad_robot_id", "model:\n" + urdf + "system:\n  robot_id: \"head*\"\n",
       {"bad_robot_id.yaml", "system.robot_id", "expected 1 to 31 letters"}},
  };
  for (const Case& c : cases) {
    const std::string path = dir + "/" + c.name + ".yaml";
    if (!c.yaml.empty()) std::ofstream(path) << c.yaml;
    std::vector<std::string> argv = {exe, "--config", path};
    if (name == "gaze_monitor") argv.insert(argv.end(), {"--out", dir + "/out_" + c.name, "--prometheus", "", "--web", "off"});
    if (name == "gaze_sim_base") argv.insert(argv.end(), {"--base-motion", "torso-yaw"});
    testing::ProcessGroup procs;
    procs.start(name, argv, dir + "/" + c.name + ".log");
    const int st = procs.wait(0, 20s);
    const std::string log = testing::ProcessGroup::read_file(dir + "/" + c.name + ".log");
    ASSERT_NE(st, -1) << name << " " << c.name << ": did not exit";
    EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 2) << name << " " << c.name << ": status " << st << "\n" << log;
    for (const std::string& e : c.expect) EXPECT_NE(log.find(e), std::string::npos) << name << " " << c.name << ": no '" << e << "' in\n" << log;
  }
  // The robot id from the environment (deploy/gaze.env, launch.sh --robot-id) is checked as strictly.
  setenv("GAZE_ROBOT_ID", "two heads", 1);
  std::vector<std::string> argv = {exe, "--config", testing::source_dir() + "/config/gaze.yaml"};
  if (name == "gaze_monitor") argv.insert(argv.end(), {"--out", dir + "/out_env", "--prometheus", "", "--web", "off"});
  if (name == "gaze_sim_base") argv.insert(argv.end(), {"--base-motion", "torso-yaw"});
  testing::ProcessGroup procs;
  procs.start(name, argv, dir + "/env_robot_id.log");
  const int st = procs.wait(0, 20s);
  unsetenv("GAZE_ROBOT_ID");
  const std::string log = testing::ProcessGroup::read_file(dir + "/env_robot_id.log");
  EXPECT_TRUE(st != -1 && WIFEXITED(st) && WEXITSTATUS(st) == 2) << name << " GAZE_ROBOT_ID: status " << st << "\n" << log;
  EXPECT_NE(log.find("GAZE_ROBOT_ID: expected 1 to 31 letters, digits, '_' or '-', got 'two heads'"), std::string::npos)
      << log;
}

INSTANTIATE_TEST_SUITE_P(Services, ConfigStartup,
                         ::testing::Values(std::string(GAZE_BIN_DIR) + "/vision_gateway", std::string(GAZE_BIN_DIR) + "/gaze_controller",
                                           std::string(GAZE_BIN_DIR) + "/servo_gateway", std::string(GAZE_BIN_DIR) + "/gaze_monitor",
                                           std::string(GAZE_BIN_DIR) + "/gaze_sim_base"),
                         [](const auto& p) { return p.param.substr(p.param.find_last_of('/') + 1); });

// A full disk under the recording at start is not a configuration error:
// exit 1 (systemd starts the monitor again, RestartPreventExitStatus holds
// only 2 and 6), where it was 2 and the unit stayed failed after the disk had
// room again (found by scripts/chaos.sh: a recording tmpfs that filled up).
// Root only (a tmpfs mount).
TEST(MonitorStartup, AFullDiskIsExitStatus1NotAConfigurationError) {
  if (geteuid() != 0) GTEST_SKIP() << "needs root (a tmpfs mount)";
  const std::string dir = testing::test_dir("monitor_full_disk");
  const std::string mnt = dir + "/full";
  std::system(("mkdir -p '" + mnt + "'").c_str());
  if (std::system(("mount -t tmpfs -o size=2m gaze-monitor-full '" + mnt + "' 2>/dev/null").c_str()) != 0) {
    GTEST_SKIP() << "cannot mount a tmpfs here";
  }
  std::system(("mkdir -p '" + mnt + "/out'; dd if=/dev/zero of='" + mnt + "/fill' bs=64k >/dev/null 2>&1").c_str());
  testing::use_loopback_domain(57);
  testing::ProcessGroup procs;
  procs.start("gaze_monitor",
              {std::string(GAZE_BIN_DIR) + "/gaze_monitor", "--config", testing::source_dir() + "/config/gaze.yaml", "--out",
               mnt + "/out", "--prometheus", "", "--web", "off"},
              dir + "/monitor.log");
  const int st = procs.wait(0, 20s);
  std::system(("umount '" + mnt + "'").c_str());
  const std::string log = testing::ProcessGroup::read_file(dir + "/monitor.log");
  ASSERT_NE(st, -1) << "did not exit";
  EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 1) << "status " << st << "\n" << log;
  EXPECT_NE(log.find("is full"), std::string::npos) << log;
}

}  // namespace
}  // namespace gaze
