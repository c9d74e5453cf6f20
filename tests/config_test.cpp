// Configuration validation: every bad file fails start-up with a message that
// names the file, the key and what was expected.
#include "gaze/config.hpp"
#include "gaze/config_schema.hpp"
#include "gaze/make_trajectory.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <set>
#include <sstream>

namespace {

const std::string kConfigDir = std::string(GAZE_SOURCE_DIR) + "/config";

std::string error_of(const std::string& yaml) {
  try {
    gaze::load_config_string(yaml, "test.yaml", kConfigDir);
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

TEST(Config, ShippedFileLoadsWithThePaperValues) {
  const gaze::GazeConfig c = gaze::load_config(kConfigDir + "/gaze.yaml");
  ASSERT_EQ(c.head->dof(), 6);
  EXPECT_DOUBLE_EQ(c.controller.control.period_s, 0.030);
  EXPECT_DOUBLE_EQ(c.controller.control.kp_constant, 5.0);
  EXPECT_DOUBLE_EQ(c.controller.ik.damping, 0.1);
  EXPECT_DOUBLE_EQ(c.controller.estimator.sigma_r_m[0], 0.0156);
  EXPECT_DOUBLE_EQ(c.controller.estimator.sigma_r_m[1], 0.0088);
  EXPECT_DOUBLE_EQ(c.controller.estimator.sigma_r_m[2], 0.0050);
  const double f[] = {4, 4, 4, 3, 1, 1};
  for (int i = 0; i < 6; ++i) EXPECT_DOUBLE_EQ(c.controller.ik.priority[i], f[i]);
  EXPECT_DOUBLE_EQ(c.camera.period_s, 0.050);
}

TEST(Config, EmptyFileGivesDefaults) {
  EXPECT_EQ(error_of(""), "");
  EXPECT_EQ(error_of("{}"), "");
}

TEST(Config, MissingFile) {
  try {
    gaze::load_config("/nonexistent/gaze.yaml");
    FAIL() << "expected an error";
  } catch (const gaze::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/gaze.yaml"), std::string::npos);
  }
}

TEST(Config, InvalidYamlNamesTheLine) {
  const std::string e = error_of("control:\n  kp_constant: [1, 2\n");
  EXPECT_NE(e.find("test.yaml"), std::string::npos) << e;
  EXPECT_NE(e.find("invalid YAML at line"), std::string::npos) << e;
}

TEST(Config, UnknownKey) {
  const std::string e = error_of("control:\n  kp_constnat: 5\n");
  EXPECT_NE(e.find("test.yaml: control.kp_constnat: unknown key"), std::string::npos) << e;
  EXPECT_NE(error_of("controll:\n  kp_constant: 5\n").find("controll: unknown key"), std::string::npos);
}

TEST(Config, WrongType) {
  const std::string e = error_of("control:\n  kp_constant: fast\n");
  EXPECT_NE(e.find("control.kp_constant: expected a number in [0.01, 100] 1/s, got 'fast'"), std::string::npos) << e;
  EXPECT_NE(error_of("ik:\n  weighted: maybe\n").find("ik.weighted: expected true or false"), std::string::npos);
  EXPECT_NE(error_of("control: 3\n").find("control: expected a map"), std::string::npos);
  EXPECT_NE(error_of("control:\n  gain_mode: turbo\n").find("expected one of constant|adaptive, got 'turbo'"),
            std::string::npos);
}

TEST(Config, OutOfRange) {
  EXPECT_NE(error_of("ik:\n  damping: -1\n").find("ik.damping: expected a number in [0, 10]"), std::string::npos);
  EXPECT_NE(error_of("timing:\n  control_period_s: 0\n").find("timing.control_period_s"), std::string::npos);
  EXPECT_NE(error_of("estimator:\n  sigma_r_m: [0.01, .nan, 0.01]\n").find("estimator.sigma_r_m: element 1"),
            std::string::npos);
  EXPECT_NE(error_of("model:\n  priority: [4, 4, 4]\n").find("model.priority: expected 6 values, got 3"),
            std::string::npos);
  EXPECT_NE(error_of("model:\n  priority: [4, 4, 4, 3, 1, 0.5]\n").find("model.priority: element 5"), std::string::npos);
  EXPECT_NE(error_of("supervisor:\n  stale_after_s: 1\n  coast_s: 0.5\n").find("supervisor.coast_s"), std::string::npos);
  EXPECT_NE(error_of("control:\n  kp_max: 40\n").find("control.kp_max"), std::string::npos);
  EXPECT_NE(error_of("camera:\n  seed: 1.5\n").find("camera.seed: expected an integer"), std::string::npos);
}

TEST(Config, ServoBoardAddressesAreIpv4) {
  EXPECT_NE(error_of("servo_gateway:\n  board_address: servo-board.local\n")
                .find("test.yaml: servo_gateway.board_address: expected an IPv4 address a.b.c.d, got 'servo-board.local'"),
            std::string::npos);
  EXPECT_NE(error_of("servo_gateway:\n  board_address: 10.0.0.256\n").find("servo_gateway.board_address"),
            std::string::npos);
  EXPECT_NE(error_of("servo_gateway:\n  local_address: 0.0.0.0.1\n")
                .find("servo_gateway.local_address: expected auto (the interface toward board_address) or an IPv4"),
            std::string::npos);
  EXPECT_EQ(error_of("servo_gateway:\n  local_address: auto\n  board_address: 192.168.10.13\n"), "");
  EXPECT_EQ(error_of("servo_gateway:\n  local_address: 127.0.0.1\n"), "");
}

TEST(Config, RobotIdIsAPlainName) {
  EXPECT_EQ(gaze::load_config(kConfigDir + "/gaze.yaml").robot_id, gaze::kDefaultRobotId);
  EXPECT_NE(error_of("system:\n  robot_id: \"*\"\n")
                .find("test.yaml: system.robot_id: expected 1 to 31 letters, digits, '_' or '-', got '*'"),
            std::string::npos);
  EXPECT_NE(error_of("system:\n  robot_id: \"\"\n").find("system.robot_id"), std::string::npos);
  EXPECT_NE(error_of("system:\n  robot_id: head.1\n").find("system.robot_id"), std::string::npos);
  EXPECT_EQ(error_of("system:\n  robot_id: armar3-left_2\n"), "");
}

TEST(Config, UrdfProblemsAreReportedWithTheFileAndElement) {
  const auto dir = std::filesystem::temp_directory_path() / "gaze_config_test";
  std::filesystem::create_directories(dir);
  {
    std::ifstream in(kConfigDir + "/armar3_head_6dof.urdf");
    std::string urdf((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::string lim = "<limit lower=\"-0.5235987756\" upper=\"0.5235987756\" velocity=\"4.0\" effort=\"10\"/>";
    const auto pos = urdf.rfind(lim);
    ASSERT_NE(pos, std::string::npos);
    urdf.erase(pos, lim.size());  // the eye pan loses its limits
    std::ofstream(dir / "nolimit.urdf") << urdf;
  }
  try {
    gaze::load_config_string("model:\n  urdf: nolimit.urdf\n", "test.yaml", dir.string());
    FAIL() << "expected an error";
  } catch (const gaze::ModelError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("nolimit.urdf"), std::string::npos) << m;
    EXPECT_NE(m.find("eye_pan"), std::string::npos) << m;
  }
  try {
    gaze::load_config_string("model:\n  camera_link: nose\n", "test.yaml", kConfigDir);
    FAIL() << "expected an error";
  } catch (const gaze::ModelError& e) {
    EXPECT_NE(std::string(e.what()).find("camera link 'nose' not found"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

TEST(Config, SevenJointModelLoads) {
  const gaze::GazeConfig c = gaze::load_config_string(
      "model:\n  urdf: armar3_head_7dof.urdf\n  camera_link: eye_left_camera\n", "test.yaml", kConfigDir);
  EXPECT_EQ(c.head->dof(), 6);
  EXPECT_EQ(c.head->joint(5).name, "eye_left_pan");
}

// The two-eye head: from models.7dof of the shipped file, or from the model
// section itself; bad second cameras, lists of the wrong length and unknown
// variants fail start-up naming the file and the key.
TEST(Config, TwoEyeModelFromTheVariantOrTheSection) {
  const gaze::GazeConfig c7 = gaze::load_config(kConfigDir + "/gaze.yaml", "7dof");
  ASSERT_TRUE(c7.head->two_eyes());
  EXPECT_EQ(c7.head->dof(), 7);
  EXPECT_EQ(c7.head->joint(6).name, "eye_right_pan");
  EXPECT_EQ(c7.controller.ik.priority.size(), 7);
  EXPECT_EQ(c7.controller.ik.priority[6], 1.0);
  EXPECT_EQ(c7.controller.goals.saccade_priority.size(), 7);
  EXPECT_EQ(c7.sim_head.accel_max_radps2[6], 40.0);
  EXPECT_EQ(c7.model.variant, "7dof");
  const gaze::GazeConfig c6 = gaze::load_config(kConfigDir + "/gaze.yaml", "6dof");
  EXPECT_FALSE(c6.head->two_eyes());
  EXPECT_EQ(c6.head->dof(), 6);

  const std::string two =
      "model:\n  urdf: armar3_head_7dof.urdf\n  camera_link: eye_left_camera\n  second_camera_link: eye_right_camera\n";
  const gaze::GazeConfig s = gaze::load_config_string(two, "test.yaml", kConfigDir);
  EXPECT_TRUE(s.head->two_eyes());
  EXPECT_NE(error_of(two + "  priority: [4, 4, 4, 3, 1, 1]\n").find("test.yaml: model.priority: expected 7 values, got 6"),
            std::string::npos);
  const std::string bad = error_of("model:\n  urdf: armar3_head_7dof.urdf\n  camera_link: eye_left_camera\n"
                                   "  second_camera_link: eye_tilt_link\n");
  EXPECT_NE(bad.find("test.yaml: model.second_camera_link: 'eye_tilt_link': expected a camera whose pan joint"),
            std::string::npos) << bad;
  EXPECT_NE(bad.find("armar3_head_7dof.urdf"), std::string::npos) << bad;
  try {
    gaze::load_config(kConfigDir + "/gaze.yaml", "9dof");
    ADD_FAILURE() << "no error for an unknown variant";
  } catch (const gaze::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("models.9dof: no such model variant (expected one of 6dof|7dof)"), std::string::npos)
        << e.what();
  }
  EXPECT_NE(error_of("models:\n  x: 3\n").find("test.yaml: models.x: expected a map of sections"), std::string::npos);
  EXPECT_NE(error_of("models:\n  x:\n    model: 3\n").find("test.yaml: models.x.model: expected a map of keys"),
            std::string::npos);
  // An overlay key that the section does not know is an unknown key of that section.
  try {
    gaze::load_config_string("models:\n  x:\n    model:\n      camra_link: a\n", "test.yaml", kConfigDir, "x");
    ADD_FAILURE() << "no error for a typo in an overlay";
  } catch (const gaze::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("test.yaml: model.camra_link: unknown key"), std::string::npos) << e.what();
  }
}

TEST(Config, TrajectorySpecs) {
  const gaze::GazeConfig c = gaze::load_config(kConfigDir + "/gaze.yaml");
  EXPECT_EQ(gaze::make_trajectory("paper", c)->name(), "paper");
  EXPECT_EQ(gaze::make_trajectory("static", c)->name(), "static");
  EXPECT_EQ(gaze::make_trajectory("step", c)->name(), "step");
  EXPECT_EQ(gaze::make_trajectory("depth_near", c)->name(), "depth_near:1");
  EXPECT_EQ(gaze::make_trajectory("depth_near:4", c)->name(), "depth_near:4");
  EXPECT_THROW(gaze::make_trajectory("depth_near:x", c), gaze::TrajectoryError);
  EXPECT_THROW(gaze::make_trajectory("/nonexistent.csv", c), gaze::TrajectoryError);
  EXPECT_THROW(gaze::make_trajectory("point:-1,0,0", c), gaze::TrajectoryError);      // behind the head
  EXPECT_THROW(gaze::make_trajectory("point:1100,0,150", c), gaze::TrajectoryError);  // millimetres
  try {
    gaze::make_trajectory("papr", c);
    ADD_FAILURE() << "no error for an unknown name";
  } catch (const gaze::TrajectoryError& e) {
    EXPECT_NE(std::string(e.what()).find("expected one of paper, static, step, figure8, point:X,Y,Z"), std::string::npos)
        << e.what();
  }
}

TEST(Config, PrometheusAddressIsValidated) {
  for (const char* good : {"\"\"", "off", "127.0.0.1:9464", "127.0.0.1:0", "localhost:65535"}) {
    EXPECT_EQ(error_of(std::string("monitor:\n  prometheus_address: ") + good + "\n"), "") << good;
  }
  for (const char* bad : {"127.0.0.1", "127.0.0.1:70000", ":9464", "127.0.0.1:port"}) {
    const std::string e = error_of(std::string("monitor:\n  prometheus_address: \"") + bad + "\"\n");
    EXPECT_NE(e.find("test.yaml: monitor.prometheus_address: expected HOST:PORT"), std::string::npos) << bad << ": " << e;
  }
}

TEST(Config, WebAddressIsValidated) {
  for (const char* good : {"\"\"", "off", "127.0.0.1:9470", "127.0.0.1:0", "localhost:65535"}) {
    EXPECT_EQ(error_of(std::string("monitor:\n  web_address: ") + good + "\n"), "") << good;
  }
  for (const char* bad : {"127.0.0.1", "127.0.0.1:70000", ":9470", "127.0.0.1:port"}) {
    const std::string e = error_of(std::string("monitor:\n  web_address: \"") + bad + "\"\n");
    EXPECT_NE(e.find("test.yaml: monitor.web_address: expected HOST:PORT with a port in [0, 65535] (0: a free one), "
                     "\"\" or \"off\" (no web view), got '" + std::string(bad) + "'"),
              std::string::npos)
        << bad << ": " << e;
  }
  EXPECT_NE(error_of("monitor:\n  web_history_s: 1\n").find("test.yaml: monitor.web_history_s: expected a number in [5, 600] s"),
            std::string::npos)
      << error_of("monitor:\n  web_history_s: 1\n");
}

// The real servo loop's timing and limits have their own keys in
// servo_gateway (defaults: what the simulated head's section and the model
// gave before, so nothing changes), checked like their neighbours; the
// simulated head's section no longer sets them.
TEST(Config, TheServoLoopsTimingIsInTheServoGatewaySection) {
  const gaze::GazeConfig c = gaze::load_config(kConfigDir + "/gaze.yaml");
  EXPECT_DOUBLE_EQ(c.services.servo.period_s, c.sim_head.servo_period_s);
  EXPECT_DOUBLE_EQ(c.services.servo.servo_lag_s, c.sim_head.time_constant_s);
  ASSERT_EQ(c.services.servo.accel_max_radps2.size(), 6);
  for (int j = 0; j < 6; ++j) EXPECT_DOUBLE_EQ(c.services.servo.accel_max_radps2[j], c.sim_head.accel_max_radps2[j]) << j;
  const gaze::GazeConfig c7 = gaze::load_config(kConfigDir + "/gaze.yaml", "7dof");
  ASSERT_EQ(c7.services.servo.accel_max_radps2.size(), 7) << "the model variant's limits";
  const gaze::GazeConfig s = gaze::load_config_string(
      "servo_gateway:\n  period_s: 0.002\n  servo_lag_s: 0.02\n  accel_max_radps2: [5, 5, 5, 5, 20, 20]\n"
      "sim_head:\n  servo_period_s: 0.0005\n",
      "test.yaml", kConfigDir);
  EXPECT_DOUBLE_EQ(s.services.servo.period_s, 0.002);
  EXPECT_DOUBLE_EQ(s.services.servo.servo_lag_s, 0.02);
  EXPECT_DOUBLE_EQ(s.services.servo.accel_max_radps2[4], 20.0);
  EXPECT_DOUBLE_EQ(s.sim_head.servo_period_s, 0.0005) << "the simulated head's own";
  EXPECT_DOUBLE_EQ(s.sim_head.accel_max_radps2[4], 10.0) << "the model's (its default), not the servo gateway's";
  const std::string period = error_of("servo_gateway:\n  period_s: 0.02\n");
  EXPECT_NE(period.find("test.yaml: servo_gateway.period_s: expected a number in [0.0001, 0.01] s"), std::string::npos)
      << period;
  const std::string lag = error_of("servo_gateway:\n  servo_lag_s: -0.01\n");
  EXPECT_NE(lag.find("test.yaml: servo_gateway.servo_lag_s: expected a number in [0, 1] s"), std::string::npos) << lag;
  const std::string acc = error_of("servo_gateway:\n  accel_max_radps2: [10, 10, 10]\n");
  EXPECT_NE(acc.find("test.yaml: servo_gateway.accel_max_radps2: expected 6 values, got 3"), std::string::npos) << acc;
  const std::string acc0 = error_of("servo_gateway:\n  accel_max_radps2: [10, 10, 10, 10, 10, 0]\n");
  EXPECT_NE(acc0.find("test.yaml: servo_gateway.accel_max_radps2: element 5"), std::string::npos) << acc0;
}

TEST(Config, RecordingRetentionKeysAreValidated) {
  EXPECT_EQ(error_of("monitor:\n  recording_max_mb: 0\n  recording_max_age_s: 0\n"), "");
  EXPECT_EQ(error_of("monitor:\n  recording_max_mb: 50\n  recording_max_age_s: 3600\n  recording_joint_state_every_n: 10\n"), "");
  EXPECT_NE(error_of("monitor:\n  recording_max_mb: 0.5\n").find(
                "test.yaml: monitor.recording_max_mb: expected 0 (no size limit) or a number in [1, 1e+07] MB"),
            std::string::npos);
  EXPECT_NE(error_of("monitor:\n  recording_max_mb: -1\n").find("test.yaml: monitor.recording_max_mb: expected"),
            std::string::npos);
  EXPECT_NE(error_of("monitor:\n  recording_max_age_s: 10\n").find(
                "test.yaml: monitor.recording_max_age_s: expected 0 (no age limit) or a number in [60, 1e+08] s"),
            std::string::npos);
  EXPECT_NE(error_of("monitor:\n  recording_joint_state_every_n: 0\n").find(
                "test.yaml: monitor.recording_joint_state_every_n: expected a number in [1, 1000]"),
            std::string::npos)
      << error_of("monitor:\n  recording_joint_state_every_n: 0\n");
}

TEST(Config, McapKeysAreValidated) {
  EXPECT_EQ(error_of("monitor:\n  mcap: false\n  mcap_chunk_bytes: 4096\n  mcap_chunk_s: 0.05\n"), "");
  const std::string bytes = error_of("monitor:\n  mcap_chunk_bytes: 100\n");
  EXPECT_NE(bytes.find("test.yaml: monitor.mcap_chunk_bytes: expected a number in [4096, "), std::string::npos) << bytes;
  const std::string age = error_of("monitor:\n  mcap_chunk_s: 0\n");
  EXPECT_NE(age.find("test.yaml: monitor.mcap_chunk_s: expected a number in [0.05, 60]"), std::string::npos) << age;
  const std::string flag = error_of("monitor:\n  mcap: maybe\n");
  EXPECT_NE(flag.find("test.yaml: monitor.mcap"), std::string::npos) << flag;
}

// ---- Every declared key, from the declaration itself (gaze/config_schema.hpp):
// a value inside its range is read back into its field; just outside, the
// error names the file, the key and the range.

namespace schema = gaze::config_schema;

std::optional<gaze::GazeConfig> try_load(const std::string& yaml, std::string& error) {
  try {
    return gaze::load_config_string(yaml, "test.yaml", kConfigDir);
  } catch (const std::exception& e) {
    error = e.what();
  }
  return std::nullopt;
}

// Text that YAML reads back as exactly x.
std::string yaml_number(double x) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", x);
  return buf;
}

std::string yaml_list(const std::vector<double>& v) {
  std::string s = "[";
  for (size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + yaml_number(v[i]);
  return s + "]";
}

// The range as the messages give it.
std::string range_text(double lo, double hi) {
  std::ostringstream o;
  o << '[' << lo << ", " << hi << ']';
  return o.str();
}

std::string one_key(const schema::Section& s, const schema::Key& k, const std::string& value) {
  return std::string(s.name) + ":\n  " + k.name + ": " + value + "\n";
}

// Loads the section with the key at `value` and returns the key's field.
std::optional<schema::Value> read_back(const schema::Section& s, const schema::Key& k, const std::string& value,
                                       const std::string& more = "") {
  std::string error;
  const auto c = try_load(one_key(s, k, value) + more, error);
  if (!c) {
    ADD_FAILURE() << s.name << "." << k.name << ": " << value << ": " << error;
    return std::nullopt;
  }
  return k.get(*c);
}

void check_number(const schema::Section& s, const schema::Key& k, const gaze::GazeConfig& defaults) {
  const std::string where = "test.yaml: " + std::string(s.name) + "." + k.name + ": ";
  const schema::Bounds b = schema::bounds_of(k, defaults);
  const double d = k.get(defaults).number;
  EXPECT_GE(d, b.lo) << "the default is outside the range";
  EXPECT_LE(d, b.hi) << "the default is outside the range";
  const bool integer = k.kind == schema::Kind::kInteger;
  // Near the default, toward the middle: rules between keys still hold.
  const double step = integer ? 1.0 : (b.hi - b.lo) * 1e-3;
  const double v = d < 0.5 * (b.lo + b.hi) ? d + step : d - step;
  if (const auto got = read_back(s, k, yaml_number(v))) {
    EXPECT_EQ(got->number, v);
  }
  const std::string unit = integer ? std::string("(integer)")
                                   : std::string(k.unit) + (*k.bound_why ? std::string(" (") + k.bound_why + ")" : "");
  for (const double out : {b.lo - step, b.hi + step}) {
    EXPECT_EQ(error_of(one_key(s, k, yaml_number(out))),
              where + "expected a number in " + range_text(b.lo, b.hi) + " " + unit + ", got '" + yaml_number(out) + "'");
  }
  EXPECT_EQ(error_of(one_key(s, k, "fast")),
            where + "expected a number in " + range_text(b.lo, b.hi) + " " + unit + ", got 'fast'");
  if (integer) {
    EXPECT_EQ(error_of(one_key(s, k, yaml_number(v + 0.5))).rfind(where + "expected an integer in " + range_text(b.lo, b.hi), 0), 0u);
  }
}

// Lists whose numbers come in groups (one group per target id): a value to
// read back, values refused with the start of each message.
struct GroupedListCase {
  std::vector<double> good;
  std::vector<std::pair<std::string, std::string>> bad;  ///< value, message start
};
const std::map<std::string, GroupedListCase> kGroupedLists = {
    {"stereo.target_hsv",
     {{0, 20, 100, 255, 50, 255, 100, 130, 120, 255, 70, 255, 170, 10, 0, 255, 0, 255},
      {{"[]", "expected six numbers per target id"},
       {"[0, 20, 100, 255, 50]", "expected six numbers per target id (h_lo h_hi s_lo s_hi v_lo v_hi), got 5"},
       {"[0, 200, 100, 255, 50, 255]", "target 0: hue expected in [0, 179]"},
       {"[0, 20, 200, 100, 50, 255]", "target 0: expected s_lo <= s_hi and v_lo <= v_hi"},
       {"[0, 20.5, 100, 255, 50, 255]", "expected whole numbers"},
       {"[0, 20, 100, 255, 50, 256]", "element 5: expected a number in [0, 255]"}}}},
    {"stereo.ball_bgr",
     {{10, 20, 200, 30, 200, 40, 200, 40, 40},
      {{"[10, 20]", "expected three numbers (B G R) per target id, got 2"},
       {"[10, 20, 300]", "element 2: expected a number in [0, 255]"}}}},
};

void check_grouped_list(const schema::Section& s, const schema::Key& k, const GroupedListCase& c) {
  const std::string where = "test.yaml: " + std::string(s.name) + "." + k.name + ": ";
  if (const auto got = read_back(s, k, yaml_list(c.good))) {
    EXPECT_EQ(got->list, c.good);
  }
  for (const auto& [value, message] : c.bad) {
    const std::string e = error_of(one_key(s, k, value));
    EXPECT_EQ(e.rfind(where + message, 0), 0u) << value << ": " << e;
  }
}

void check_list(const schema::Section& s, const schema::Key& k, const gaze::GazeConfig& defaults) {
  const std::string where = "test.yaml: " + std::string(s.name) + "." + k.name + ": ";
  if (const auto g = kGroupedLists.find(std::string(s.name) + "." + k.name); g != kGroupedLists.end()) {
    check_grouped_list(s, k, g->second);
    return;
  }
  const schema::Bounds b = schema::bounds_of(k, defaults);
  const int n = k.size == schema::kPerJoint ? defaults.head->dof() : k.size > 0 ? k.size : k.max_size;
  for (const double x : k.get(defaults).list) {
    EXPECT_GE(x, b.lo) << "the default is outside the range";
    EXPECT_LE(x, b.hi) << "the default is outside the range";
  }
  std::vector<double> v;
  for (int i = 0; i < n; ++i) v.push_back(b.lo + (b.hi - b.lo) * (0.3 + 0.1 * i));
  if (const auto got = read_back(s, k, yaml_list(v))) {
    EXPECT_EQ(got->list, v);
  }
  std::vector<double> bad = v;
  bad[1] = b.lo - (b.hi - b.lo) * 1e-3;
  EXPECT_EQ(error_of(one_key(s, k, yaml_list(bad))), where + "element 1: expected a number in " + range_text(b.lo, b.hi) +
                                                          " " + k.unit + ", got '" + yaml_number(bad[1]) + "'");
  std::vector<double> wrong = v;
  if (k.size == 0) {
    wrong.push_back(v[0]);
    EXPECT_EQ(error_of(one_key(s, k, yaml_list(wrong))), where + "expected at most " + std::to_string(n) + " values ([] = " +
                                                              k.empty_means + "), got " + std::to_string(n + 1));
    if (const auto got = read_back(s, k, "[]")) {
      EXPECT_TRUE(got->list.empty());
    }
  } else {
    wrong.pop_back();
    EXPECT_EQ(error_of(one_key(s, k, yaml_list(wrong))),
              where + "expected " + std::to_string(n) + " values, got " + std::to_string(n - 1));
  }
  EXPECT_EQ(error_of(one_key(s, k, "3")).rfind(where + "expected a list of numbers in " + range_text(b.lo, b.hi), 0), 0u);
}

// The keys of any string: a value to read back (with more keys it needs), one
// refused and the start of the message ("": every string is accepted).
struct TextCase {
  std::string good, more, bad, message;
};
const std::map<std::string, TextCase> kTextCases = {
    {"model.urdf", {kConfigDir + "/armar3_head_6dof.urdf", "", "", ""}},
    {"model.base_link", {"head_base", "", "", ""}},
    {"model.camera_link", {"camera", "", "", ""}},
    {"model.second_camera_link",
     {"eye_right_camera", "  urdf: armar3_head_7dof.urdf\n  camera_link: eye_left_camera\n", "eye_tilt_link",
      "'eye_tilt_link': expected a camera whose pan joint branches off the chain to 'eye_left_camera'"}},
    {"system.robot_id", {"armar3-left_2", "", "head.1", "expected 1 to 31 letters, digits, '_' or '-', got 'head.1'"}},
    {"vision_gateway.udp_address", {"192.168.1.5", "", "", ""}},
    {"stereo.calibration",
     {"", "", "no_such_calibration.yml", kConfigDir + "/no_such_calibration.yml"}},
    {"stereo.calibration_second", {"", "", "extrinsics.yml", "given without stereo.calibration"}},
    {"stereo.wide_calibration",
     {"", "", "no_such_wide_calibration.yml", kConfigDir + "/no_such_wide_calibration.yml"}},
    {"stereo.wide_calibration_second", {"", "", "extrinsics.yml", "given without stereo.wide_calibration"}},
    {"stereo.left_source", {"/dev/video0", "", "", ""}},
    {"stereo.right_source", {"/dev/video2", "", "", ""}},
    {"stereo.wide_left_source", {"/dev/video4", "", "", ""}},
    {"stereo.wide_right_source", {"/dev/video6", "", "", ""}},
    {"vision_gateway.replay_file", {"/tmp/observations.csv", "", "", ""}},
    {"servo_gateway.board_address",
     {"192.168.10.13", "", "servo-board.local", "expected an IPv4 address a.b.c.d, got 'servo-board.local'"}},
    {"servo_gateway.local_address",
     {"127.0.0.1", "", "0.0.0.0.1",
      "expected auto (the interface toward board_address) or an IPv4 address a.b.c.d, got '0.0.0.0.1'"}},
    {"monitor.prometheus_address",
     {"127.0.0.1:0", "", "127.0.0.1",
      "expected HOST:PORT with a port in [0, 65535] (0: a free one), \"\" or \"off\" (no exporter), got '127.0.0.1'"}},
    {"monitor.web_address",
     {"localhost:65535", "", ":9470",
      "expected HOST:PORT with a port in [0, 65535] (0: a free one), \"\" or \"off\" (no web view), got ':9470'"}},
};

void check_text(const schema::Section& s, const schema::Key& k, std::set<std::string>& free_text) {
  const std::string full = std::string(s.name) + "." + k.name;
  const std::string where = "test.yaml: " + full + ": ";
  EXPECT_EQ(error_of(one_key(s, k, "[a]")), where + "expected a string, got a list");
  if (!k.allowed.empty()) {
    std::string list;
    for (const std::string& a : k.allowed) {
      if (const auto got = read_back(s, k, "\"" + a + "\"")) {
        EXPECT_EQ(got->text, a);
      }
      list += (list.empty() ? "" : "|") + a;
    }
    EXPECT_EQ(error_of(one_key(s, k, "bogus")), where + "expected one of " + list + ", got 'bogus'");
    return;
  }
  free_text.insert(full);
  const auto c = kTextCases.find(full);
  ASSERT_NE(c, kTextCases.end()) << full << ": a string key without a case in kTextCases";
  if (const auto got = read_back(s, k, "\"" + c->second.good + "\"", c->second.more)) {
    EXPECT_EQ(got->text, c->second.good);
  }
  if (!c->second.bad.empty()) {
    const std::string e = error_of(one_key(s, k, "\"" + c->second.bad + "\"") + c->second.more);
    EXPECT_EQ(e.rfind(where + c->second.message, 0), 0u) << e;
  }
}

TEST(ConfigSchema, EveryDeclaredKeyReadsBackAndItsRangeIsChecked) {
  const gaze::GazeConfig defaults = gaze::load_config_string("", "test.yaml", kConfigDir);
  std::set<std::string> names, free_text;
  for (const schema::Section& s : schema::sections()) {
    for (const schema::Key& k : s.keys) {
      const std::string full = std::string(s.name) + "." + k.name;
      SCOPED_TRACE(full);
      EXPECT_TRUE(names.insert(full).second) << "declared twice";
      EXPECT_STRNE(k.doc, "") << "no meaning for docs/CONFIG.md";
      switch (k.kind) {
        case schema::Kind::kNumber:
        case schema::Kind::kInteger:
          check_number(s, k, defaults);
          break;
        case schema::Kind::kList:
          check_list(s, k, defaults);
          break;
        case schema::Kind::kBool: {
          const bool d = k.get(defaults).flag;
          if (const auto got = read_back(s, k, d ? "false" : "true")) {
            EXPECT_EQ(got->flag, !d);
          }
          EXPECT_EQ(error_of(one_key(s, k, "maybe")), "test.yaml: " + full + ": expected true or false, got 'maybe'");
          break;
        }
        case schema::Kind::kText:
          check_text(s, k, free_text);
          break;
      }
    }
  }
  EXPECT_GT(names.size(), 170u);
  for (const auto& [key, c] : kTextCases) EXPECT_TRUE(free_text.count(key)) << key << ": no such string key";
}

// docs/CONFIG.md is the reference: every key of the shipped file is in it.
TEST(Config, EveryShippedKeyIsDocumented) {
  std::ifstream doc_in(std::string(GAZE_SOURCE_DIR) + "/docs/CONFIG.md");
  const std::string doc((std::istreambuf_iterator<char>(doc_in)), std::istreambuf_iterator<char>());
  std::ifstream yaml(kConfigDir + "/gaze.yaml");
  std::string line, section;
  int keys = 0;
  while (std::getline(yaml, line)) {
    const size_t colon = line.find(':');
    if (line.empty() || line[0] == '#' || colon == std::string::npos) continue;
    if (line[0] != ' ') {
      section = line.substr(0, colon);
      EXPECT_NE(doc.find("## `" + section + "`"), std::string::npos) << section;
    } else if (line.rfind("  ", 0) == 0 && line[2] != ' ' && line[2] != '#') {
      const std::string key = line.substr(2, colon - 2);
      EXPECT_NE(doc.find("| `" + key + "` |"), std::string::npos) << section << "." << key;
      ++keys;
    }
  }
  EXPECT_GT(keys, 100);
}

}  // namespace
