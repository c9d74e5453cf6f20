// Tests of the URDF head model (Sect. III-A, eq. 3 and Table I).
#include "gaze/head_model.hpp"
#include "gaze/kinematics.hpp"
#include "support/random_q.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <numbers>
#include <random>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;
using gaze::HeadModel;
using gaze::ModelError;
using gaze::VecJ;
using gaze::testing::random_q;  // uniform in the joint ranges

constexpr double kPi = std::numbers::pi;

std::string config_path(const std::string& file) { return std::string(GAZE_SOURCE_DIR) + "/config/" + file; }

HeadModel load_6dof() { return HeadModel::from_urdf_file(config_path("armar3_head_6dof.urdf"), "head_base", "camera"); }

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

Eigen::Isometry3d fk(const HeadModel& model, const VecJ& q) {
  gaze::KinematicsData data;
  gaze::forward_kinematics(model, q, data);
  return data.T_base_cam;
}

/// Paper Table I with the joint offsets and base of the URDF's header comment.
std::vector<gaze::DhRow> paper_dh_table() {
  const double phi = std::atan2(0.0545, 0.100);
  const double a4 = std::hypot(0.100, 0.0545);
  return {
      {-kPi / 2, 0.0, 0.0, kPi / 2},      // q1 lower pitch
      {kPi / 2, 0.0, 0.0, kPi / 2},       // q2 roll
      {kPi / 2, 0.0, -0.120, kPi / 2},    // q3 yaw, d3 < 0
      {kPi, a4, 0.0, kPi + phi},          // q4 upper pitch
      {kPi / 2, 0.0, 0.0, phi},           // q5 eye tilt
      {0.0, 0.020, 0.0, 0.0},             // q6 eye pan, a6
  };
}

Eigen::Isometry3d paper_base() {
  Eigen::Isometry3d b = Eigen::Isometry3d::Identity();
  b.linear() = Eigen::AngleAxisd(-kPi / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();  // B_T_0 = Rx(-pi/2)
  return b;
}

/// Runs `f`, expecting a ModelError; returns its message.
std::string model_error(const std::function<void()>& f) {
  try {
    f();
  } catch (const ModelError& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected gaze::ModelError, got another exception: " << e.what();
    return {};
  }
  ADD_FAILURE() << "expected gaze::ModelError, nothing was thrown";
  return {};
}

std::string error_for_string(const std::string& xml, const std::string& base, const std::string& cam,
                             const std::string& source) {
  return model_error([&] { (void)HeadModel::from_urdf_string(xml, base, cam, source); });
}

// Minimal URDF text helpers.
std::string link(const std::string& name) { return "<link name=\"" + name + "\"/>\n"; }
std::string limit_xml() { return "<limit lower=\"-1\" upper=\"1\" velocity=\"2\" effort=\"1\"/>"; }
std::string joint_xml(const std::string& name, const std::string& type, const std::string& parent,
                      const std::string& child, const std::string& xyz = "0 0 0", const std::string& rpy = "0 0 0",
                      const std::string& axis = "0 0 1", const std::string& extra = limit_xml()) {
  std::string s = "<joint name=\"" + name + "\" type=\"" + type + "\">\n";
  s += "  <parent link=\"" + parent + "\"/>\n  <child link=\"" + child + "\"/>\n";
  s += "  <origin xyz=\"" + xyz + "\" rpy=\"" + rpy + "\"/>\n";
  if (type != "fixed") s += "  <axis xyz=\"" + axis + "\"/>\n  " + extra + "\n";
  s += "</joint>\n";
  return s;
}
std::string robot(const std::string& body) { return "<?xml version=\"1.0\"?>\n<robot name=\"test\">\n" + body + "</robot>\n"; }

/// base -> j1 (revolute) -> l1 -> j2 (type of `j2_type`) -> l2 -> cam_fixed -> cam.
std::string two_joint_chain(const std::string& j2_type, const std::string& j2_extra = limit_xml()) {
  return robot(link("base") + link("l1") + link("l2") + link("cam") +
               joint_xml("j1", "revolute", "base", "l1", "0 0 0.1") +
               joint_xml("j2_bad", j2_type, "l1", "l2", "0.05 0 0", "0 0 0", "0 1 0", j2_extra) +
               joint_xml("cam_fixed", "fixed", "l2", "cam", "0.02 0 0"));
}

bool contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

// ---------------------------------------------------------------------------
// Loading the project's URDFs
// ---------------------------------------------------------------------------

TEST(HeadModel, Loads6DofUrdf) {
  const HeadModel m = load_6dof();
  ASSERT_EQ(m.dof(), 6);
  const std::vector<std::string> names{"neck_1_pitch", "neck_2_roll", "neck_3_yaw", "head_tilt", "eye_tilt", "eye_pan"};
  for (int i = 0; i < 6; ++i) EXPECT_EQ(m.joint(i).name, names[static_cast<size_t>(i)]);
  EXPECT_EQ(m.base_link(), "head_base");
  EXPECT_EQ(m.camera_link(), "camera");
  EXPECT_TRUE(contains(m.source(), "armar3_head_6dof.urdf"));
  // Limits of the Simox model (docs/PLATFORM_NOTES.md): neck +-45 deg, eye tilt -30..45 deg, eye pan +-30 deg.
  const double d45 = 45.0 * kPi / 180.0, d30 = 30.0 * kPi / 180.0;
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(m.joint(i).q_min_rad, -d45, 1e-9);
    EXPECT_NEAR(m.joint(i).q_max_rad, d45, 1e-9);
  }
  EXPECT_NEAR(m.joint(4).q_min_rad, -d30, 1e-9);
  EXPECT_NEAR(m.joint(4).q_max_rad, d45, 1e-9);
  EXPECT_NEAR(m.joint(5).q_min_rad, -d30, 1e-9);
  EXPECT_NEAR(m.joint(5).q_max_rad, d30, 1e-9);
  EXPECT_DOUBLE_EQ(m.qd_max()[0], 1.0);
  EXPECT_DOUBLE_EQ(m.qd_max()[3], 1.5);
  EXPECT_DOUBLE_EQ(m.qd_max()[5], 4.0);
  // Range centre is (q_max + q_min) / 2 (erratum to the text after eq. 19).
  EXPECT_NEAR(m.centre()[4], 0.5 * (d45 - d30), 1e-9);
  EXPECT_NEAR(m.centre()[0], 0.0, 1e-12);
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(m.joint(i).axis.norm(), 1.0, 1e-12);
}

TEST(HeadModel, Loads7DofUrdfForEitherCamera) {
  const std::string path = config_path("armar3_head_7dof.urdf");
  const HeadModel left = HeadModel::from_urdf_file(path, "head_base", "eye_left_camera");
  const HeadModel right = HeadModel::from_urdf_file(path, "head_base", "eye_right_camera");
  ASSERT_EQ(left.dof(), 6);
  ASSERT_EQ(right.dof(), 6);
  EXPECT_EQ(left.joint(5).name, "eye_left_pan");
  EXPECT_EQ(right.joint(5).name, "eye_right_pan");
  for (int i = 0; i < 5; ++i) EXPECT_EQ(left.joint(i).name, right.joint(i).name);
  // Stereo baseline 93 mm at q = 0 (docs/PLATFORM_NOTES.md: eye pans at +-46.5 mm lateral).
  const VecJ q0 = VecJ::Zero(6);
  const Eigen::Vector3d pl = fk(left, q0).translation();
  const Eigen::Vector3d pr = fk(right, q0).translation();
  EXPECT_NEAR((pl - pr).norm(), 0.093, 1e-12);
  EXPECT_NEAR(pl.y(), 0.0465, 1e-12);
  EXPECT_NEAR(pr.y(), -0.0465, 1e-12);
  EXPECT_NEAR(pl.x(), pr.x(), 1e-12);
  EXPECT_NEAR(pl.z(), pr.z(), 1e-12);
}

// ---------------------------------------------------------------------------
// Eq. (3): B_T_E(q) = B_T_0 0_T_6(q) 6_T_E with the DH parameters of Table I
// ---------------------------------------------------------------------------

TEST(HeadModel, UrdfForwardKinematicsEqualsPaperDhTable) {
  const HeadModel m = load_6dof();
  const auto table = paper_dh_table();
  const Eigen::Isometry3d base = paper_base();
  const Eigen::Isometry3d tip = Eigen::Isometry3d::Identity();  // 6_T_E = I
  std::mt19937_64 rng(20240601);
  double worst = 0.0;
  for (int k = 0; k < 1000; ++k) {
    const VecJ q = random_q(m, rng);
    const Eigen::Isometry3d t_urdf = fk(m, q);
    const Eigen::Isometry3d t_dh = gaze::dh_forward(table, base, tip, q);
    const double err = (t_urdf.matrix() - t_dh.matrix()).cwiseAbs().maxCoeff();  // rotation and translation
    worst = std::max(worst, err);
    ASSERT_LT(err, 1e-9) << "at sample " << k << ", q = " << q.transpose() << "\nURDF:\n"
                         << t_urdf.matrix() << "\nDH:\n"
                         << t_dh.matrix();
  }
  RecordProperty("worst_abs_error", std::to_string(worst));
}

TEST(HeadModel, ZeroPostureLooksStraightAhead) {
  const HeadModel m = load_6dof();
  const Eigen::Isometry3d t = fk(m, VecJ::Zero(6));
  // Camera 0.100 + 0.020 m forward, 0.120 + 0.0545 m up of the neck intersection point.
  EXPECT_NEAR((t.translation() - Eigen::Vector3d(0.12, 0.0, 0.1745)).norm(), 0.0, 1e-12);
  // Pointing direction n = x axis of E is +x of B; the whole frame is parallel to B.
  EXPECT_NEAR((t.linear().col(0) - Eigen::Vector3d::UnitX()).norm(), 0.0, 1e-12);
  EXPECT_NEAR((t.linear() - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-12);
  // The DH table agrees at q = 0 too.
  const Eigen::Isometry3d t_dh = gaze::dh_forward(paper_dh_table(), paper_base(), Eigen::Isometry3d::Identity(), VecJ::Zero(6));
  EXPECT_NEAR((t_dh.translation() - Eigen::Vector3d(0.12, 0.0, 0.1745)).norm(), 0.0, 1e-12);
}

// ---------------------------------------------------------------------------
// Rejected URDFs: ModelError naming the source and the offending element
// ---------------------------------------------------------------------------

TEST(HeadModelErrors, MissingFile) {
  const std::string path = "/nonexistent_gaze_dir/no_such_head.urdf";
  const std::string msg = model_error([&] { (void)HeadModel::from_urdf_file(path, "head_base", "camera"); });
  EXPECT_TRUE(contains(msg, path)) << msg;
}

TEST(HeadModelErrors, InvalidXml) {
  const std::string msg = error_for_string("<robot name=\"x\"><link name=\"a\">", "a", "a", "broken.urdf");
  EXPECT_TRUE(contains(msg, "broken.urdf")) << msg;
  // Not XML at all.
  const std::string msg2 = error_for_string("this is not xml", "a", "a", "garbage.urdf");
  EXPECT_TRUE(contains(msg2, "garbage.urdf")) << msg2;
}

TEST(HeadModelErrors, InvalidXmlFromFileNamesTheFile) {
  const fs::path path = fs::temp_directory_path() / ("gaze_head_model_test_" + std::to_string(::getpid()) + ".urdf");
  {
    std::ofstream out(path);
    out << "<robot name=\"x\"><link name=\"a\"></robot";
  }
  const std::string msg = model_error([&] { (void)HeadModel::from_urdf_file(path.string(), "a", "a"); });
  std::error_code ec;
  fs::remove(path, ec);
  EXPECT_TRUE(contains(msg, path.string())) << msg;
}

TEST(HeadModelErrors, MissingBaseLink) {
  const std::string xml = read_text(config_path("armar3_head_6dof.urdf"));
  const std::string msg = error_for_string(xml, "no_such_base", "camera", "six.urdf");
  EXPECT_TRUE(contains(msg, "six.urdf")) << msg;
  EXPECT_TRUE(contains(msg, "no_such_base")) << msg;
}

TEST(HeadModelErrors, MissingCameraLink) {
  const std::string xml = read_text(config_path("armar3_head_6dof.urdf"));
  const std::string msg = error_for_string(xml, "head_base", "no_such_camera", "six.urdf");
  EXPECT_TRUE(contains(msg, "six.urdf")) << msg;
  EXPECT_TRUE(contains(msg, "no_such_camera")) << msg;
}

TEST(HeadModelErrors, CameraNotBelowBase) {
  // Two branches from the root: base_a -> cam is not a chain from base_b.
  const std::string xml = robot(link("root") + link("base_b") + link("l1") + link("cam") +
                                joint_xml("jb", "revolute", "root", "base_b") +
                                joint_xml("j1", "revolute", "root", "l1") +
                                joint_xml("jc", "fixed", "l1", "cam"));
  const std::string msg = error_for_string(xml, "base_b", "cam", "branches.urdf");
  EXPECT_TRUE(contains(msg, "branches.urdf")) << msg;
  EXPECT_TRUE(contains(msg, "cam")) << msg;
  EXPECT_TRUE(contains(msg, "base_b")) << msg;
  // Base and camera swapped: the camera is above the base.
  const std::string xml6 = read_text(config_path("armar3_head_6dof.urdf"));
  const std::string msg2 = error_for_string(xml6, "camera", "head_base", "swapped.urdf");
  EXPECT_TRUE(contains(msg2, "swapped.urdf")) << msg2;
  EXPECT_TRUE(contains(msg2, "head_base")) << msg2;
}

TEST(HeadModelErrors, PrismaticJointInChain) {
  const std::string msg = error_for_string(two_joint_chain("prismatic"), "base", "cam", "prismatic.urdf");
  EXPECT_TRUE(contains(msg, "prismatic.urdf")) << msg;
  EXPECT_TRUE(contains(msg, "j2_bad")) << msg;
}

TEST(HeadModelErrors, ContinuousJointInChain) {
  const std::string msg = error_for_string(two_joint_chain("continuous"), "base", "cam", "continuous.urdf");
  EXPECT_TRUE(contains(msg, "continuous.urdf")) << msg;
  EXPECT_TRUE(contains(msg, "j2_bad")) << msg;
}

TEST(HeadModelErrors, FloatingJointInChain) {
  const std::string msg = error_for_string(two_joint_chain("floating", ""), "base", "cam", "floating.urdf");
  EXPECT_TRUE(contains(msg, "floating.urdf")) << msg;
  EXPECT_TRUE(contains(msg, "j2_bad")) << msg;
}

TEST(HeadModelErrors, RevoluteJointWithoutLimit) {
  const std::string msg = error_for_string(two_joint_chain("revolute", ""), "base", "cam", "nolimit.urdf");
  EXPECT_TRUE(contains(msg, "nolimit.urdf")) << msg;
  EXPECT_TRUE(contains(msg, "j2_bad")) << msg;
}

TEST(HeadModelErrors, RevoluteJointWithEmptyRange) {
  const std::string msg = error_for_string(
      two_joint_chain("revolute", "<limit lower=\"0.5\" upper=\"0.5\" velocity=\"1\" effort=\"1\"/>"), "base", "cam",
      "range.urdf");
  EXPECT_TRUE(contains(msg, "range.urdf")) << msg;
  EXPECT_TRUE(contains(msg, "j2_bad")) << msg;
}

TEST(HeadModelErrors, PublicConstructorValidates) {
  gaze::Joint j;
  j.name = "bad_joint";
  j.q_min_rad = -1.0;
  j.q_max_rad = 1.0;
  j.qd_max_radps = 0.0;  // velocity limit must be > 0
  const std::string msg = model_error([&] { HeadModel m({j}, Eigen::Isometry3d::Identity(), "synthetic"); });
  EXPECT_TRUE(contains(msg, "synthetic")) << msg;
  EXPECT_TRUE(contains(msg, "bad_joint")) << msg;
  const std::string msg2 = model_error([&] { HeadModel m({}, Eigen::Isometry3d::Identity(), "empty"); });
  EXPECT_TRUE(contains(msg2, "empty")) << msg2;
  j.qd_max_radps = 1.0;
  const std::vector<gaze::Joint> too_many(static_cast<size_t>(gaze::kMaxJoints + 1), j);
  const std::string msg3 = model_error([&] { HeadModel m(too_many, Eigen::Isometry3d::Identity(), "many"); });
  EXPECT_TRUE(contains(msg3, "many")) << msg3;
}

// ---------------------------------------------------------------------------
// Fixed joints inside the chain are folded into the next joint's origin
// ---------------------------------------------------------------------------

TEST(HeadModel, FixedJointsInsideTheChainAreFolded) {
  // j1 -> fixed (translation + rotation) -> j2, against j1 -> j2 with the
  // fixed transform put into j2's origin.
  const std::string xyz = "0.1 0.02 -0.03", rpy = "0.3 -0.2 0.5";
  const std::string with_fixed = robot(link("base") + link("l1") + link("mid") + link("l2") + link("cam") +
                                       joint_xml("j1", "revolute", "base", "l1", "0 0 0.1", "0 0 0", "0 1 0") +
                                       joint_xml("mid_fixed", "fixed", "l1", "mid", xyz, rpy) +
                                       joint_xml("j2", "revolute", "mid", "l2", "0 0 0", "0 0 0", "1 0 0") +
                                       joint_xml("cam_fixed", "fixed", "l2", "cam", "0.02 0 0"));
  const std::string without = robot(link("base") + link("l1") + link("l2") + link("cam") +
                                    joint_xml("j1", "revolute", "base", "l1", "0 0 0.1", "0 0 0", "0 1 0") +
                                    joint_xml("j2", "revolute", "l1", "l2", xyz, rpy, "1 0 0") +
                                    joint_xml("cam_fixed", "fixed", "l2", "cam", "0.02 0 0"));
  const HeadModel a = HeadModel::from_urdf_string(with_fixed, "base", "cam", "with_fixed");
  const HeadModel b = HeadModel::from_urdf_string(without, "base", "cam", "without");
  ASSERT_EQ(a.dof(), 2);
  ASSERT_EQ(b.dof(), 2);
  std::mt19937_64 rng(7);
  for (int k = 0; k < 200; ++k) {
    const VecJ q = random_q(a, rng);
    EXPECT_LT((fk(a, q).matrix() - fk(b, q).matrix()).cwiseAbs().maxCoeff(), 1e-12) << "q = " << q.transpose();
  }
}

TEST(HeadModel, FixedJointsSplittingTheArmarChainChangeNothing) {
  // Split the upper pitch origin (0 0 0.120) into two fixed joints plus a
  // shorter revolute origin, and fold the camera offset into two fixed joints.
  std::string xml = read_text(config_path("armar3_head_6dof.urdf"));
  const std::string old_tilt =
      "    <parent link=\"neck_yaw_link\"/>\n    <child link=\"head_tilt_link\"/>\n    <origin xyz=\"0 0 0.120\" rpy=\"0 0 0\"/>";
  const auto pos = xml.find(old_tilt);
  ASSERT_NE(pos, std::string::npos) << "the 6-dof URDF changed; update this test";
  xml.replace(pos, old_tilt.size(),
              "    <parent link=\"extra_b\"/>\n    <child link=\"head_tilt_link\"/>\n    <origin xyz=\"0 0 0.070\" rpy=\"0 0 0\"/>");
  const std::string extra = link("extra_a") + link("extra_b") +
                            joint_xml("extra_fixed_1", "fixed", "neck_yaw_link", "extra_a", "0 0 0.030") +
                            joint_xml("extra_fixed_2", "fixed", "extra_a", "extra_b", "0 0 0.020");
  const auto end = xml.find("</robot>");
  ASSERT_NE(end, std::string::npos);
  xml.insert(end, extra);
  const HeadModel split = HeadModel::from_urdf_string(xml, "head_base", "camera", "split.urdf");
  const HeadModel ref = load_6dof();
  ASSERT_EQ(split.dof(), 6);
  std::mt19937_64 rng(11);
  for (int k = 0; k < 200; ++k) {
    const VecJ q = random_q(ref, rng);
    EXPECT_LT((fk(split, q).matrix() - fk(ref, q).matrix()).cwiseAbs().maxCoeff(), 1e-12);
  }
}

}  // namespace
