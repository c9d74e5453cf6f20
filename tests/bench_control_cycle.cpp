// Benchmarks of the gaze control cycle (Google Benchmark; not a CTest test).
//
//  BM_FullCycle/<model>         one 30 ms control cycle of GazeController with the
//                               defaults of config/gaze.yaml: the measurements of a
//                               50 ms camera (40 ms latency) that arrived since the
//                               last cycle (0 or 1, i.e. one every 5/3 cycles) via
//                               add_measurement, then step(), on a moving target;
//                               q is integrated from the command.
//  BM_FullCycleLatency/<model>  the same, 200000 single cycles each timed with
//                               std::chrono::steady_clock (clock_gettime(CLOCK_MONOTONIC)),
//                               reported as counters p50_ns, p99_ns, p999_ns, max_ns
//                               (clock_overhead_ns: median cost of one timer pair).
//  BM_Kinematics_Gaze/<model>   forward_kinematics + geometric_jacobian (FK + 6 x n Jacobian)
//  BM_Kinematics_KDL/<model>    ChainFkSolverPos_recursive::JntToCart + ChainJntToJacSolver::JntToJac
//                               (kdl_parser-style chain, n + 1 segments; _split: 2n + 1 segments)
//  BM_FK_Gaze / BM_FK_KDL       the forward kinematics alone
//  BM_TaskJacobian_Gaze/<model> forward_kinematics + task_jacobian (what step() uses)
//  BM_Estimator_PredictUpdate   TargetEstimator::add_measurement + predict_to
//  BM_Estimator_Predict         TargetEstimator::predict_to alone
//                               (each /imm: the two-model IMM of config/gaze.yaml; /imm_smooth: with the
//                               full controller's smooth models; /paper: the paper's single filter)
//  BM_IK_Step/<model>           InverseKinematics::step alone, on inputs recorded in the closed loop
//
// Models: 6dof (config/armar3_head_6dof.urdf), 7dof_left_eye_6joints
// (config/armar3_head_7dof.urdf, chain head_base -> eye_left_camera, 6 joints),
// synthetic_7joints (the 6-dof chain plus a duplicated eye pan joint).
// Kinematics benchmarks cycle through a pre-generated table of 1024 random
// configurations (the same for ours and KDL).
#include "gaze/config.hpp"
#include "gaze/gaze_controller.hpp"
#include "gaze/kinematics.hpp"
#include "kdl_chain.hpp"

#include <benchmark/benchmark.h>

#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainjnttojacsolver.hpp>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <numbers>
#include <random>
#include <string>
#include <vector>

namespace {

using gaze::HeadModel;
using gaze::VecJ;

constexpr size_t kTableSize = 1024;  // power of two: index & (kTableSize - 1)
constexpr int kLatencySamples = 200000;

// ---------------------------------------------------------------------------
// Models and parameters
// ---------------------------------------------------------------------------

const gaze::GazeConfig& config() {
  static const gaze::GazeConfig c = gaze::load_config(std::string(GAZE_SOURCE_DIR) + "/config/gaze.yaml");
  return c;
}

struct BenchModel {
  std::string name;
  std::shared_ptr<const HeadModel> model;
  gaze::GazeControllerParams params;
};

/// The config's controller parameters with the per-joint vectors fitted to n
/// joints (extra joints copy the last joint's values: the eye pan).
gaze::GazeControllerParams params_for(const HeadModel& model) {
  gaze::GazeControllerParams p = config().controller;
  const int n = model.dof();
  auto fit = [n](VecJ& v) {
    const int old = static_cast<int>(v.size());
    if (old == 0 || old == n) return;
    const double last = v[old - 1];
    v.conservativeResize(n);
    for (int i = old; i < n; ++i) v[i] = last;
  };
  fit(p.ik.priority);
  fit(p.ik.accel_max);
  return p;
}

const std::vector<BenchModel>& models() {
  static const std::vector<BenchModel> m = [] {
    std::vector<BenchModel> v;
    const std::string dir = std::string(GAZE_SOURCE_DIR) + "/config/";
    v.push_back({"6dof", config().head, config().controller});
    auto left = std::make_shared<const HeadModel>(
        HeadModel::from_urdf_file(dir + "armar3_head_7dof.urdf", "head_base", "eye_left_camera"));
    v.push_back({"7dof_left_eye_6joints", left, params_for(*left)});
    std::vector<gaze::Joint> joints = config().head->joints();
    gaze::Joint dup = joints.back();  // eye pan
    dup.name += "_dup";
    joints.push_back(dup);
    auto synth = std::make_shared<const HeadModel>(joints, config().head->tip(), "synthetic 7-joint chain");
    v.push_back({"synthetic_7joints", synth, params_for(*synth)});
    // The two-eye head with the vergence row (gaze_sim --model 7dof): the full cycle only.
    static const gaze::GazeConfig c7 = gaze::load_config(std::string(GAZE_SOURCE_DIR) + "/config/gaze.yaml", "7dof");
    v.push_back({"7dof_two_eyes", c7.head, c7.controller});
    return v;
  }();
  return m;
}

std::vector<VecJ> random_configurations(const HeadModel& model, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<VecJ> qs(kTableSize);
  for (VecJ& q : qs) {
    q.resize(model.dof());
    for (int i = 0; i < model.dof(); ++i) {
      std::uniform_real_distribution<double> u(model.joint(i).q_min_rad, model.joint(i).q_max_rad);
      q[i] = u(rng);
    }
  }
  return qs;
}

// ---------------------------------------------------------------------------
// The closed loop: camera, controller, integrated head
// ---------------------------------------------------------------------------

/// Noisy observations of a Lissajous target in the plane x = 1.1 m, one per
/// 50 ms camera tick; periodic over the table (150 s), so nothing is computed
/// in the timed loop but the controller and the integration.
class TargetTable {
 public:
  static constexpr size_t kTicks = 3000;  // 150 s at 50 ms
  static constexpr double kCameraPeriod = 0.050, kCameraPhase = 0.007, kLatency = 0.040;

  TargetTable() {
    std::mt19937_64 rng(1);
    const Eigen::Vector3d sigma = config().camera.sigma_m;
    std::normal_distribution<double> nx(0.0, sigma.x()), ny(0.0, sigma.y()), nz(0.0, sigma.z());
    constexpr double two_pi = 2.0 * std::numbers::pi;
    for (size_t j = 0; j < kTicks; ++j) {
      const double t = capture_time(j);
      // 0.5 Hz in y, 0.3 Hz in z: integer numbers of periods in 150 s. Peak speed ~1.3 m/s.
      const Eigen::Vector3d p(1.10, 0.40 * std::sin(two_pi * 0.5 * t), 0.15 + 0.25 * std::cos(two_pi * 0.3 * t));
      p_[j] = p + Eigen::Vector3d(nx(rng), ny(rng), nz(rng));
    }
  }
  static double capture_time(uint64_t j) { return kCameraPhase + kCameraPeriod * static_cast<double>(j); }
  const Eigen::Vector3d& position(uint64_t j) const { return p_[j % kTicks]; }

 private:
  std::array<Eigen::Vector3d, kTicks> p_;
};

const TargetTable& target_table() {
  static const TargetTable t;
  return t;
}

class ClosedLoop {
 public:
  ClosedLoop(const HeadModel& model, const gaze::GazeControllerParams& params)
      : controller_(model, params), T_(params.ik.period_s), table_(target_table()) {
    in_.q_rad = model.centre();
    in_.joint_state_valid = true;
  }

  /// One control cycle. Returns the status.
  gaze::GazeStatus cycle() {
    const double t = T_ * static_cast<double>(k_);
    // Deliver what the camera has delivered by now (0 or 1 per 30 ms cycle).
    while (TargetTable::capture_time(next_) + TargetTable::kLatency <= t) {
      gaze::Measurement m;
      m.capture_time_s = TargetTable::capture_time(next_);
      m.seq = next_ + 1;
      m.p_m = table_.position(next_);
      controller_.add_measurement(m, t);
      ++next_;
      ++measurements_;
    }
    in_.t_s = t;
    const gaze::CycleOutput& out = controller_.step(in_);
    in_.q_rad += T_ * out.qd_cmd_radps;
    ++k_;
    return out.status;
  }

  const gaze::CycleInput& input() const { return in_; }
  const gaze::GazeController& controller() const { return controller_; }
  uint64_t cycles() const { return k_; }
  uint64_t measurements() const { return measurements_; }

 private:
  gaze::GazeController controller_;
  double T_;
  const TargetTable& table_;
  gaze::CycleInput in_;
  uint64_t k_ = 0, next_ = 0, measurements_ = 0;
};

constexpr int kWarmupCycles = 400;  // 12 s: the filter and the gaze have converged

void BM_FullCycle(benchmark::State& state, const BenchModel* bm) {
  ClosedLoop loop(*bm->model, bm->params);
  for (int i = 0; i < kWarmupCycles; ++i) loop.cycle();
  const uint64_t c0 = loop.cycles(), m0 = loop.measurements();
  uint64_t tracking = 0;
  for (auto _ : state) {
    const gaze::GazeStatus s = loop.cycle();
    benchmark::DoNotOptimize(s);
    benchmark::ClobberMemory();
    tracking += s == gaze::GazeStatus::kTracking ? 1 : 0;
  }
  const double cycles = static_cast<double>(loop.cycles() - c0);
  state.counters["meas_per_cycle"] = static_cast<double>(loop.measurements() - m0) / cycles;
  state.counters["tracking"] = static_cast<double>(tracking) / cycles;
  state.SetLabel(std::to_string(bm->model->dof()) + " joints");
}

double percentile(const std::vector<int64_t>& sorted, double p) {
  const size_t i = std::min(sorted.size() - 1, static_cast<size_t>(std::ceil(p * static_cast<double>(sorted.size()))) - 1);
  return static_cast<double>(sorted[i]);
}

/// Median cost of one steady_clock::now() pair (what each sample includes on top of the cycle).
double clock_overhead_ns() {
  std::vector<int64_t> d(10001);
  for (auto& x : d) {
    const auto a = std::chrono::steady_clock::now();
    const auto b = std::chrono::steady_clock::now();
    x = std::chrono::duration_cast<std::chrono::nanoseconds>(b - a).count();
  }
  std::sort(d.begin(), d.end());
  return static_cast<double>(d[d.size() / 2]);
}

void BM_FullCycleLatency(benchmark::State& state, const BenchModel* bm) {
  ClosedLoop loop(*bm->model, bm->params);
  for (int i = 0; i < kWarmupCycles; ++i) loop.cycle();
  std::vector<int64_t> ns;
  ns.reserve(static_cast<size_t>(state.max_iterations));
  for (auto _ : state) {
    const auto a = std::chrono::steady_clock::now();
    const gaze::GazeStatus s = loop.cycle();
    benchmark::DoNotOptimize(s);
    benchmark::ClobberMemory();
    const auto b = std::chrono::steady_clock::now();
    ns.push_back(std::chrono::duration_cast<std::chrono::nanoseconds>(b - a).count());
  }
  // After the loop: not timed.
  std::sort(ns.begin(), ns.end());
  double sum = 0.0;
  for (int64_t x : ns) sum += static_cast<double>(x);
  state.counters["mean_ns"] = sum / static_cast<double>(ns.size());
  state.counters["p50_ns"] = percentile(ns, 0.50);
  state.counters["p99_ns"] = percentile(ns, 0.99);
  state.counters["p999_ns"] = percentile(ns, 0.999);
  state.counters["max_ns"] = static_cast<double>(ns.back());
  state.counters["clock_overhead_ns"] = clock_overhead_ns();
  state.SetLabel(std::to_string(bm->model->dof()) + " joints, " + std::to_string(ns.size()) + " timed cycles");
}

// ---------------------------------------------------------------------------
// Kinematics: ours vs KDL
// ---------------------------------------------------------------------------

void BM_Kinematics_Gaze(benchmark::State& state, const BenchModel* bm) {
  const HeadModel& model = *bm->model;
  const std::vector<VecJ> qs = random_configurations(model, 42);
  gaze::KinematicsData d;
  size_t i = 0;
  for (auto _ : state) {
    gaze::forward_kinematics(model, qs[i], d);
    auto jg = gaze::geometric_jacobian(model, d);
    benchmark::DoNotOptimize(d.T_base_cam);
    benchmark::DoNotOptimize(jg);
    benchmark::ClobberMemory();
    i = (i + 1) & (kTableSize - 1);
  }
}

void BM_Kinematics_KDL(benchmark::State& state, const BenchModel* bm, gaze_test::KdlLayout layout) {
  const HeadModel& model = *bm->model;
  const std::vector<VecJ> q_table = random_configurations(model, 42);
  std::vector<KDL::JntArray> qs;
  for (const VecJ& q : q_table) qs.push_back(gaze_test::to_kdl_joints(q));
  const KDL::Chain chain = gaze_test::to_kdl_chain(model, layout);
  KDL::ChainFkSolverPos_recursive fk(chain);
  KDL::ChainJntToJacSolver jac_solver(chain);
  KDL::Frame frame;
  KDL::Jacobian jac(chain.getNrOfJoints());
  size_t i = 0;
  for (auto _ : state) {
    int rc = fk.JntToCart(qs[i], frame);
    rc += jac_solver.JntToJac(qs[i], jac);
    benchmark::DoNotOptimize(rc);
    benchmark::DoNotOptimize(frame);
    benchmark::DoNotOptimize(jac.data);
    benchmark::ClobberMemory();
    i = (i + 1) & (kTableSize - 1);
  }
}

void BM_FK_Gaze(benchmark::State& state, const BenchModel* bm) {
  const HeadModel& model = *bm->model;
  const std::vector<VecJ> qs = random_configurations(model, 42);
  gaze::KinematicsData d;
  size_t i = 0;
  for (auto _ : state) {
    gaze::forward_kinematics(model, qs[i], d);
    benchmark::DoNotOptimize(d.T_base_cam);
    benchmark::ClobberMemory();
    i = (i + 1) & (kTableSize - 1);
  }
}

void BM_FK_KDL(benchmark::State& state, const BenchModel* bm) {
  const HeadModel& model = *bm->model;
  const std::vector<VecJ> q_table = random_configurations(model, 42);
  std::vector<KDL::JntArray> qs;
  for (const VecJ& q : q_table) qs.push_back(gaze_test::to_kdl_joints(q));
  const KDL::Chain chain = gaze_test::to_kdl_chain(model);
  KDL::ChainFkSolverPos_recursive fk(chain);
  KDL::Frame frame;
  size_t i = 0;
  for (auto _ : state) {
    int rc = fk.JntToCart(qs[i], frame);
    benchmark::DoNotOptimize(rc);
    benchmark::DoNotOptimize(frame);
    benchmark::ClobberMemory();
    i = (i + 1) & (kTableSize - 1);
  }
}

void BM_TaskJacobian_Gaze(benchmark::State& state, const BenchModel* bm) {
  const HeadModel& model = *bm->model;
  const std::vector<VecJ> qs = random_configurations(model, 42);
  gaze::KinematicsData d;
  size_t i = 0;
  for (auto _ : state) {
    gaze::forward_kinematics(model, qs[i], d);
    gaze::task_jacobian(model, d);
    benchmark::DoNotOptimize(d.theta_rad);
    benchmark::DoNotOptimize(d.J);
    benchmark::ClobberMemory();
    i = (i + 1) & (kTableSize - 1);
  }
}

// ---------------------------------------------------------------------------
// Estimator and IK alone
// ---------------------------------------------------------------------------

enum class Filter { kPaper, kImm, kImmSmooth };

gaze::EstimatorParams estimator_params(Filter f) {
  gaze::EstimatorParams p = config().controller.estimator;
  p.imm = f != Filter::kPaper;
  p.imm_smooth_sigma_q = {};
  if (f == Filter::kImmSmooth) {
    p.imm_smooth_sigma_q = config().controller.full.imm_smooth_sigma_q;
    p.imm_stay_smooth = config().controller.full.imm_stay_smooth;
    p.imm_enter_smooth = config().controller.full.imm_enter_smooth;
  }
  return p;
}

void BM_Estimator_PredictUpdate(benchmark::State& state, Filter imm) {
  gaze::TargetEstimator est(estimator_params(imm));
  const TargetTable& table = target_table();
  uint64_t j = 0;
  auto offer = [&] {
    gaze::Measurement m;
    m.capture_time_s = TargetTable::capture_time(j);
    m.seq = j + 1;
    m.p_m = table.position(j);
    const double now = m.capture_time_s + TargetTable::kLatency;
    const gaze::MeasurementVerdict v = est.add_measurement(m, now);
    est.predict_to(now);
    ++j;
    return v;
  };
  for (int i = 0; i < 200; ++i) offer();
  uint64_t fused = 0, n = 0;
  for (auto _ : state) {
    const gaze::MeasurementVerdict v = offer();
    benchmark::DoNotOptimize(v);
    benchmark::DoNotOptimize(est.prediction_m());
    benchmark::ClobberMemory();
    fused += v == gaze::MeasurementVerdict::kFused ? 1 : 0;
    ++n;
  }
  state.counters["fused"] = static_cast<double>(fused) / static_cast<double>(std::max<uint64_t>(n, 1));
}

void BM_Estimator_Predict(benchmark::State& state, Filter imm) {
  gaze::TargetEstimator est(estimator_params(imm));
  const TargetTable& table = target_table();
  for (uint64_t j = 0; j < 200; ++j) {
    gaze::Measurement m;
    m.capture_time_s = TargetTable::capture_time(j);
    m.seq = j + 1;
    m.p_m = table.position(j);
    est.add_measurement(m, m.capture_time_s + TargetTable::kLatency);
  }
  const double t0 = est.last_fusion_time_s();
  int k = 0;
  for (auto _ : state) {
    est.predict_to(t0 + 0.010 * static_cast<double>(1 + (k & 7)));  // 10 ... 80 ms after the fusion
    benchmark::DoNotOptimize(est.prediction_m());
    benchmark::ClobberMemory();
    ++k;
  }
}

void BM_IK_Step(benchmark::State& state, const BenchModel* bm) {
  const HeadModel& model = *bm->model;
  // Record realistic inputs (q, J, theta_dot) from the closed loop.
  ClosedLoop loop(model, bm->params);
  for (int i = 0; i < kWarmupCycles; ++i) loop.cycle();
  std::vector<VecJ> qs(kTableSize);
  std::vector<gaze::TaskJacobian> js(kTableSize);
  std::vector<Eigen::Vector2d> tds(kTableSize);
  for (size_t i = 0; i < kTableSize; ++i) {
    qs[i] = loop.input().q_rad;  // the q that the next step() sees
    loop.cycle();
    js[i] = loop.controller().kinematics_data().J;
    tds[i] = loop.controller().last().control.theta_dot_radps;
  }
  gaze::InverseKinematics ik(model, bm->params.ik);
  size_t i = 0;
  for (auto _ : state) {
    const gaze::IkOutput& out = ik.step(qs[i], js[i], tds[i]);
    benchmark::DoNotOptimize(out.qd_radps);
    benchmark::ClobberMemory();
    i = (i + 1) & (kTableSize - 1);
  }
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  try {
    const std::vector<BenchModel>& ms = models();
    for (const BenchModel& bm : ms) {
      benchmark::RegisterBenchmark(("BM_FullCycle/" + bm.name).c_str(), BM_FullCycle, &bm);
    }
    for (const BenchModel& bm : ms) {
      benchmark::RegisterBenchmark(("BM_FullCycleLatency/" + bm.name).c_str(), BM_FullCycleLatency, &bm)
          ->Iterations(kLatencySamples);
    }
    for (const BenchModel& bm : ms) {
      if (bm.name == "7dof_left_eye_6joints") continue;  // same joint count as 6dof
      if (bm.model->two_eyes()) continue;  // KDL and the 2-row task: serial chains only
      benchmark::RegisterBenchmark(("BM_Kinematics_Gaze/" + bm.name).c_str(), BM_Kinematics_Gaze, &bm);
      benchmark::RegisterBenchmark(("BM_Kinematics_KDL/" + bm.name).c_str(), BM_Kinematics_KDL, &bm,
                                   gaze_test::KdlLayout::kUrdf);
      benchmark::RegisterBenchmark(("BM_Kinematics_KDL_split/" + bm.name).c_str(), BM_Kinematics_KDL, &bm,
                                   gaze_test::KdlLayout::kSplit);
      benchmark::RegisterBenchmark(("BM_FK_Gaze/" + bm.name).c_str(), BM_FK_Gaze, &bm);
      benchmark::RegisterBenchmark(("BM_FK_KDL/" + bm.name).c_str(), BM_FK_KDL, &bm);
      benchmark::RegisterBenchmark(("BM_TaskJacobian_Gaze/" + bm.name).c_str(), BM_TaskJacobian_Gaze, &bm);
    }
    for (Filter imm : {Filter::kImm, Filter::kImmSmooth, Filter::kPaper}) {
      const std::string which = imm == Filter::kImm ? "/imm" : imm == Filter::kImmSmooth ? "/imm_smooth" : "/paper";
      benchmark::RegisterBenchmark(("BM_Estimator_PredictUpdate" + which).c_str(), BM_Estimator_PredictUpdate, imm);
      benchmark::RegisterBenchmark(("BM_Estimator_Predict" + which).c_str(), BM_Estimator_Predict, imm);
    }
    for (const BenchModel& bm : ms) {
      if (bm.model->two_eyes()) continue;  // the 2-row step; the 3-row one is in BM_FullCycle/7dof_two_eyes
      benchmark::RegisterBenchmark(("BM_IK_Step/" + bm.name).c_str(), BM_IK_Step, &bm);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_control_cycle: %s\n", e.what());
    return 1;
  }
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
