// gaze_monitor: records, exports and summarises what the distributed gaze
// controller does. It only reads: it has no DDS writer, so a dead, slow or
// absent monitor never affects control (every reader below is either best
// effort or reliable keep-last, whose writers never wait for a reader).
//
// Topics read (QoS from gaze::dds::system_qos(config), docs/TOPICS.md):
//   gaze/controller_status   reliable, keep last 256, deadline 1.5 T     one per 30 ms cycle per controller
//   gaze/servo_apply         reliable, keep last 256                    one per command reaching the servo loop
//   gaze/target_truth        reliable, keep last 64                     10 ms, simulated source only
//   gaze/target_observation  best effort, keep last 4, deadline 1.5x50 ms  every camera frame
//   gaze/joint_state         best effort, keep last 1, deadline, lease  200 Hz
//   gaze/joint_command       best effort, shared ownership, lease       30 ms; only for its liveliness and deadline counters
//   gaze/health              reliable, transient local, keep last 32    1 Hz per service and on every QoS event
// The monitor's own reader counters (deadline missed, liveliness lost,
// samples lost, incompatible QoS, rejected) are recorded like a service's,
// as service "gaze_monitor", every second.
//
// Per control cycle: the status is held in a bounded ring (256) until its
// ServoApply (controller_id, command_seq == cycle) arrives, then written;
// after 200 ms without it the cycle is written with an incomplete latency
// chain. The true target is interpolated at the status's joint-state stamp.
//
// Outputs: DIR/recording.mcap beside the SQLite file (monitor.mcap: the same
// samples as MCAP, zstd chunks of monitor.mcap_chunk_bytes or mcap_chunk_s,
// the same segments; docs/MONITORING.md "MCAP recordings"),
// DIR/recording.sqlite (WAL, one transaction per monitor.batch_cycles
// cycles; schema in docs/RECORDING.md; with monitor.recording_max_mb /
// recording_max_age_s older segments DIR/recording.NNNNNN.sqlite, the oldest
// deleted, and the report covers the segments kept), Prometheus metrics on
// monitor.prometheus_address (127.0.0.1 only by default), a live web view on
// monitor.web_address (127.0.0.1:9470 by default; web_server.hpp; `--view DIR`
// serves it on a finished recording without DDS), a live status line
// every monitor.status_period_s, and on exit DIR/summary.json plus PNG plots
// (scripts/plot_recording.py). `gaze_monitor report` rebuilds those from a recording.
// With --stop-at-run-end (the launcher) it ends 0.25 s after the vision
// gateway's last health (its source stopped): the end of the run, after
// which QoS counters are recorded but not counted (Monitor::run_end_ns).
//
// Failure reactions: a malformed sample (n_joints > MAX_JOINTS or different
// from the head model, NaN or infinite values) is counted as rejected and
// dropped; a missing ServoApply marks the cycle incomplete; no truth stream
// leaves the true pointing error NULL; SIGKILL loses at most the batch being
// written (SQLite) and the open chunk (MCAP, at most monitor.mcap_chunk_s); a
// failing MCAP write is logged and ends the MCAP side only; a bad configuration, output folder or Prometheus address ends
// start-up with status 2 and a message, and so does a web address that cannot
// be bound (a port taken); missing python3/matplotlib only skips
// the plots (warning).
#include "live_view.hpp"
#include "metrics.hpp"
#include "monitor.hpp"
#include "recorder.hpp"
#include "report.hpp"
#include "web_server.hpp"

#include "gaze/config.hpp"
#include "gaze/dds/dds.hpp"
#include "gaze/dds/sd_notify.hpp"
#include "gaze/dds/service.hpp"

#include "gaze/install.hpp"
#include "gaze/version.hpp"

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <numbers>
#include <filesystem>
#include <csignal>
#include <fstream>
#include <sstream>
#include <unistd.h>

namespace {

namespace fs = std::filesystem;
using gaze::monitor::PlotOptions;

std::string default_config() { return gaze::default_config_path(); }
std::string default_plot_script() { return gaze::data_dir() + "/scripts/plot_recording.py"; }
// Debian's python3-matplotlib belongs to /usr/bin/python3 (another python3 may come first on the PATH).
std::string default_python() { return access("/usr/bin/python3", X_OK) == 0 ? "/usr/bin/python3" : "python3"; }

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string utc_iso(int64_t ns) {
  const auto t = static_cast<time_t>(ns / 1000000000LL);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

std::string number(double v) {
  std::ostringstream o;
  o.precision(17);
  o << v;
  return o.str();
}

void write_start_meta(gaze::monitor::Recorder& rec, const gaze::GazeConfig& c, const std::string& config_path,
                      const std::string& model, const std::string& trajectory, int domain) {
  const int64_t now = gaze::dds::now_ns();
  rec.meta("config_path", fs::absolute(config_path).string());
  rec.meta("config_yaml", read_text(config_path));
  rec.meta("model", gaze::service::effective_model(model));
  rec.meta("urdf_path", c.model.urdf_path);
  rec.meta("start_time_ns", std::to_string(now));
  rec.meta("start_time_utc", utc_iso(now));
  rec.meta("pid", std::to_string(getpid()));
  rec.meta("dds_domain", std::to_string(domain));
  rec.meta("control_period_s", number(c.control_period_s));
  rec.meta("settle_s", number(c.sim.settle_s));
  rec.meta("truth_period_s", number(c.services.dds.truth_period_s));
  rec.meta("batch_cycles", std::to_string(c.services.monitor.batch_cycles));
  rec.meta("trajectory", trajectory);
  const gaze::PaperTrajectoryParams& p = c.paper_trajectory;
  rec.meta("paper_trajectory",
           nlohmann::json{{"plane_x_m", p.plane_x_m}, {"centre_y_m", p.centre_y_m}, {"centre_z_m", p.centre_z_m},
                          {"ellipse_a_m", p.ellipse_a_m}, {"ellipse_b_m", p.ellipse_b_m},
                          {"ellipse_turns", p.ellipse_turns}, {"segment_length_m", p.segment_length_m},
                          {"segment_angle_rad", p.segment_angle_rad}, {"segment_passes", p.segment_passes},
                          {"peak_speed_mps", p.peak_speed_mps}, {"rest_s", p.rest_s}}
               .dump());
  nlohmann::json joints = nlohmann::json::array();
  for (const gaze::Joint& j : c.head->joints()) {
    joints.push_back({{"name", j.name}, {"q_min_rad", j.q_min_rad}, {"q_max_rad", j.q_max_rad}, {"qd_max_rad_s", j.qd_max_radps}});
  }
  rec.meta("joints", joints.dump());
}

bool web_off(const std::string& a) { return a.empty() || a == "off"; }

// The web view's joints: names and limits of the head model [deg].
std::vector<gaze::monitor::ViewJoint> view_joints(const gaze::GazeConfig& c) {
  std::vector<gaze::monitor::ViewJoint> out;
  for (const gaze::Joint& j : c.head->joints()) out.push_back({j.name, j.q_min_rad * 180.0 / std::numbers::pi, j.q_max_rad * 180.0 / std::numbers::pi});
  return out;
}

void announce_web(const gaze::monitor::WebServer* web, bool quiet) {
  const std::string url = web ? web->url() : std::string();
  spdlog::info("web view {}", url.empty() ? "off" : url);
  if (!quiet) {
    std::printf("web view: %s\n", url.empty() ? "off (no web view)" : url.c_str());
    std::fflush(stdout);
  }
}

int record(const std::string& config_path, const std::string& model, const std::string& out_dir, double duration_s, const std::string* prometheus,
           const std::string* web_address, const std::string& web_dir, bool quiet, bool overwrite, bool stop_at_run_end,
           const std::string& trajectory, const PlotOptions& plot) {
  const gaze::GazeConfig config = gaze::service::load_or_exit(config_path, model);
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (ec || !fs::is_directory(out_dir)) {
    spdlog::critical("--out {}: cannot create the output folder ({})", out_dir, ec ? ec.message() : "not a folder");
    return ec == std::errc::no_space_on_device ? 1 : 2;  // a full disk passes: started again (exit 1)
  }
  const std::string db_path = (fs::path(out_dir) / gaze::monitor::kRecordingFile).string();
  std::unique_ptr<gaze::monitor::Recorder> recorder;
  std::unique_ptr<gaze::monitor::Metrics> metrics;
  std::unique_ptr<gaze::monitor::LiveView> view;
  std::unique_ptr<gaze::monitor::WebServer> web;
  const std::string web_at = web_address ? *web_address : config.services.monitor.web_address;
  try {
    gaze::monitor::Recorder::Options ro;
    ro.path = db_path;
    ro.overwrite = overwrite;
    ro.batch_cycles = config.services.monitor.batch_cycles;
    ro.max_batch_age_s = std::max(1.0, 2.0 * config.services.monitor.batch_cycles * config.control_period_s);
    ro.max_bytes = static_cast<uint64_t>(config.services.monitor.recording_max_mb * 1e6);
    ro.max_age_s = config.services.monitor.recording_max_age_s;
    ro.joint_state_every_n = config.services.monitor.recording_joint_state_every_n;
    ro.low_free_bytes = static_cast<uint64_t>(config.services.monitor.recording_low_free_mb * 1e6);
    ro.mcap = config.services.monitor.mcap;
    ro.mcap_options.writer.chunk_bytes = static_cast<uint64_t>(config.services.monitor.mcap_chunk_bytes);
    ro.mcap_options.writer.chunk_s = config.services.monitor.mcap_chunk_s;
    ro.mcap_options.writer.library = gaze::version_line("gaze_monitor");
    for (const gaze::Joint& j : config.head->joints()) ro.mcap_options.joint_names.push_back(j.name);
    ro.mcap_options.ros_namespace = gaze::dds::effective_robot_id(config.robot_id);
    ro.mcap_options.robot_description = read_text(config.model.urdf_path);
    try {
      recorder = std::make_unique<gaze::monitor::Recorder>(ro);
    } catch (const std::exception& e) {
      // A full disk is not a configuration error (exit 2: not restarted by
      // systemd): it passes, so exit 1 and let the unit start again.
      std::error_code space_ec;
      const fs::space_info room = fs::space(out_dir, space_ec);
      if (!space_ec && room.available < gaze::monitor::Recorder::kResumeFreeBytes) {
        spdlog::critical("{}: the disk under {} is full ({} bytes free): exit 1, to be started again once there is room "
                         "(docs/RECORDING.md \"A full disk\")",
                         e.what(), out_dir, room.available);
        return 1;
      }
      throw;
    }
    metrics = std::make_unique<gaze::monitor::Metrics>(prometheus ? *prometheus : config.services.monitor.prometheus_address);
    if (!web_off(web_at)) {
      // The owner's cycles of the last web_history_s: one ring, allocated here.
      const auto capacity = static_cast<size_t>(config.services.monitor.web_history_s / config.control_period_s) + 1;
      view = std::make_unique<gaze::monitor::LiveView>(capacity, view_joints(config), "live");
      web = std::make_unique<gaze::monitor::WebServer>(web_at, web_dir, *view);
    }
  } catch (const std::exception& e) {
    spdlog::critical("{}", e.what());
    return 2;
  }
  std::string reason;
  try {
    gaze::monitor::MonitorOptions mo;
    mo.duration_s = duration_s;
    mo.quiet = quiet;
    mo.view = view.get();
    if (stop_at_run_end) mo.stop_after_run_end_s = 0.25;  // > apply_timeout_s: the last cycles get their applies
    gaze::service::SystemdNotifier sd;  // Type=notify: READY=1, then WATCHDOG=1 from the loop
    mo.on_iteration = [&sd](int64_t now_mono) { sd.alive(now_mono); };
    gaze::monitor::Monitor monitor(config, mo, *recorder, *metrics);
    write_start_meta(*recorder, config, config_path, model, trajectory, monitor.effective_domain());
    recorder->commit();
    spdlog::info("recording to {}{} (batches of {} cycles; retention: {} MB, {} s, 1 in {} joint states); Prometheus {}; "
                 "DDS domain {}",
                 db_path,
                 recorder->mcap_path().empty()
                     ? std::string()
                     : fmt::format(" and {} (chunks of {} bytes or {} s)", recorder->mcap_path(),
                                   config.services.monitor.mcap_chunk_bytes, config.services.monitor.mcap_chunk_s),
                 config.services.monitor.batch_cycles, config.services.monitor.recording_max_mb,
                 config.services.monitor.recording_max_age_s, config.services.monitor.recording_joint_state_every_n,
                 metrics->endpoint().empty() ? "off" : metrics->endpoint(), monitor.effective_domain());
    if (!quiet) {
      std::printf("metrics: %s\n", metrics->endpoint().empty() ? "off (no Prometheus exporter)" : metrics->endpoint().c_str());
      std::fflush(stdout);
    }
    announce_web(web.get(), quiet);
    sd.ready("recording to " + db_path);
    reason = monitor.run();
    sd.stopping("writing the report");
    recorder->meta("end_time_ns", std::to_string(gaze::dds::now_ns()));
    recorder->meta("end_reason", reason);
    recorder->meta("truth_trajectory_time_first_s", number(monitor.truth_first_trajectory_time_s()));
    recorder->meta("truth_trajectory_time_last_s", number(monitor.truth_last_trajectory_time_s()));
    recorder->meta("samples_rejected", std::to_string(monitor.rejected()));
    recorder->commit();
  } catch (const std::exception& e) {
    spdlog::critical("{}", e.what());
    return 1;
  }
  recorder.reset();  // closes the file (checkpoints the WAL)
  try {
    gaze::monitor::write_report(db_path, out_dir, config, plot);
  } catch (const std::exception& e) {
    spdlog::error("report: {}", e.what());
    return 1;
  }
  return 0;
}

int report(const std::string& db_path, const std::string& out_dir, std::string config_path, std::string model,
           const PlotOptions& plot) {
  if (!fs::exists(db_path)) {
    spdlog::critical("--db {}: no such recording", db_path);
    return 2;
  }
  try {
    const auto meta = gaze::monitor::read_meta(db_path);
    if (model.empty()) {
      const auto m = meta.find("model");
      if (m != meta.end()) model = m->second;
    }
    if (config_path.empty()) {
      const auto it = meta.find("config_path");
      if (it == meta.end()) throw std::runtime_error(db_path + ": the recording names no configuration; pass --config");
      config_path = it->second;
      if (!fs::exists(config_path)) {
        throw std::runtime_error(db_path + ": its configuration " + config_path + " no longer exists; pass --config");
      }
    }
  } catch (const std::exception& e) {
    spdlog::critical("{}", e.what());
    return 2;
  }
  gaze::GazeConfig config;
  try {
    config = gaze::load_config(config_path, model);
  } catch (const std::exception& e) {
    spdlog::critical("{}", e.what());
    return 2;
  }
  try {
    gaze::monitor::write_report(db_path, out_dir, config, plot);
  } catch (const std::exception& e) {
    spdlog::critical("report: {}", e.what());
    return 1;
  }
  return 0;
}

// A finished recording on the web view, without DDS: until SIGINT/SIGTERM or the duration.
int view_recording(const std::string& what, const std::string& web_address, const std::string& web_dir, double duration_s) {
  const std::string db_path =
      fs::is_directory(what) ? (fs::path(what) / gaze::monitor::kRecordingFile).string() : what;
  if (!fs::exists(db_path)) {
    spdlog::critical("--view {}: no recording there (expected DIR/{} or a .sqlite file)", what, gaze::monitor::kRecordingFile);
    return 2;
  }
  if (web_off(web_address)) {
    spdlog::critical("--view needs a web address (--web HOST:PORT or monitor.web_address), got '{}'", web_address);
    return 2;
  }
  std::unique_ptr<gaze::monitor::LiveView> view;
  std::unique_ptr<gaze::monitor::WebServer> web;
  try {
    view = gaze::monitor::load_recording_view(db_path);
  } catch (const std::exception& e) {
    spdlog::critical("--view {}: {}", db_path, e.what());
    return 2;
  }
  try {
    web = std::make_unique<gaze::monitor::WebServer>(web_address, web_dir, *view);
  } catch (const std::exception& e) {
    spdlog::critical("{}", e.what());
    return 2;
  }
  spdlog::info("showing the recording {} ({} cycles kept)", db_path, view->capacity());
  announce_web(web.get(), false);
  // The signals are blocked in every thread (main): taken here, synchronously.
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  const auto start = std::chrono::steady_clock::now();
  for (;;) {
    timespec ts{0, 200'000'000};
    const int sig = sigtimedwait(&set, nullptr, &ts);
    if (sig == SIGINT || sig == SIGTERM) break;
    if (duration_s > 0 && std::chrono::steady_clock::now() - start >= std::chrono::duration<double>(duration_s)) break;
  }
  spdlog::info("stopped the web view of {}", db_path);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  gaze::dds::ShutdownSignal::block_signals();  // before any thread exists

  CLI::App app{
      "gaze_monitor: records every topic of the distributed gaze controller (SQLite), exports Prometheus metrics, "
      "serves a live web view (pointing error, pan/tilt, joints against limits, latency chain, each service's health "
      "and QoS events), prints a live status line and writes summary.json and plots on exit. Read-only on DDS. "
      "--view DIR shows a finished recording on the web view."};
  app.set_version_flag("--version", gaze::version_line("gaze_monitor"));
  std::string config_path = default_config();
  std::string out_dir;
  double duration_s = 0.0;
  std::string prometheus;
  bool quiet = false, overwrite = false;
  std::string log_level = "info";
  std::string trajectory;
  PlotOptions plot{default_plot_script(), default_python()};
  app.add_option("--config", config_path, "configuration file (YAML)")->capture_default_str();
  std::string model, report_model;
  gaze::service::add_model_option(app, model);
  app.add_option("--out", out_dir, "output folder: recording.sqlite, recording.mcap (monitor.mcap), summary.json, plots (required to record)");
  app.add_option("--duration", duration_s, "stop after this many seconds [s]; 0 = until SIGINT/SIGTERM")
      ->check(CLI::Range(0.0, 1e7))
      ->capture_default_str();
  CLI::Option* prom = app.add_option("--prometheus", prometheus,
                                     "Prometheus exporter address host:port (overrides monitor.prometheus_address; "
                                     "\"off\" or \"\" disables it; port 0 picks a free one); the URL is printed at start");
  std::string web_address, view_dir, web_dir = gaze::monitor::default_web_dir();
  CLI::Option* web_opt = app.add_option(
      "--web", web_address,
      "live web view address host:port (overrides monitor.web_address, default 127.0.0.1:9470; \"off\" or \"\" "
      "disables it; port 0 picks a free one); the URL is printed at start (\"web view: http://...\")");
  app.add_option("--view", view_dir,
                 "show a finished recording on the web view (DIR with recording.sqlite, or the file) without DDS, "
                 "until SIGINT/SIGTERM or --duration; no --out needed");
  app.add_option("--web-dir", web_dir, "the page and its charting library (default: share/gaze/web beside bin/)")
      ->capture_default_str();
  app.add_option("--trajectory", trajectory, "name of the target trajectory, stored in the recording and the summary");
  app.add_flag("--overwrite", overwrite, "replace an existing recording in --out");
  bool stop_at_run_end = false;
  app.add_flag("--stop-at-run-end", stop_at_run_end,
               "stop 0.25 s after the vision gateway's source stops (the end of the run), before the other services "
               "stop (deploy/launch.sh)");
  app.add_flag("--quiet", quiet, "no live status line on stdout");
  app.add_option("--log-level", log_level, "trace|debug|info|warn|error")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error"}))
      ->capture_default_str();
  app.add_option("--plot-script", plot.script, "plot script run on exit (\"\" = no plots)")->capture_default_str();
  app.add_option("--python", plot.python, "python interpreter for the plot script")->capture_default_str();

  CLI::App* rep = app.add_subcommand("report", "rebuild summary.json and the plots from a recording");
  std::string db_path, report_out, report_config;
  rep->add_option("--db", db_path, "the recording (recording.sqlite)")->required();
  rep->add_option("--out", report_out, "output folder for summary.json and the plots")->required();
  rep->add_option("--config", report_config, "configuration (default: the one named in the recording)");
  rep->add_option("--model", report_model, "head model variant (default: the one named in the recording)");
  rep->add_option("--plot-script", plot.script, "plot script (\"\" = no plots)")->capture_default_str();
  rep->add_option("--python", plot.python, "python interpreter for the plot script")->capture_default_str();
  rep->add_option("--log-level", log_level, "trace|debug|info|warn|error")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error"}));
  CLI11_PARSE(app, argc, argv);

  gaze::service::setup_logging("gaze_monitor", log_level);
  if (rep->parsed()) return report(db_path, report_out, report_config, report_model, plot);
  if (!view_dir.empty()) {
    std::string address = web_address;
    if (!web_opt->count()) {
      // The configuration's address (validated) when it can be read; else the default.
      try {
        address = gaze::load_config(config_path, model).services.monitor.web_address;
      } catch (const std::exception& e) {
        spdlog::critical("{}", e.what());
        return 2;
      }
    }
    return view_recording(view_dir, address, web_dir, duration_s);
  }
  if (out_dir.empty()) {
    spdlog::critical("--out DIR is required to record (see --help)");
    return 2;
  }
  return record(config_path, model, out_dir, duration_s, prom->count() ? &prometheus : nullptr,
                web_opt->count() ? &web_address : nullptr, web_dir, quiet, overwrite, stop_at_run_end, trajectory, plot);
}
