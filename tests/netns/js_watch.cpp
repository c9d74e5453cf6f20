// The netns test's own reader of gaze/joint_state (tests/netns_test.cpp),
// run on the servo computer next to servo_gateway: an observer of the servo
// loop independent of the monitors. The system's joint-state QoS with a deep
// reader history (4096 samples, 20 s at 200 Hz), so that a slow reader
// loses nothing: a gap between the servo's own stamps is the servo loop not
// publishing, never this process. One line per sample, flushed per batch:
//   seq stamp_ns receive_ns      (stamp: the servo's; receive: this process, CLOCK_REALTIME)
// With GAZE_JS_WATCH_VELOCITY=1 (scripts/chaos.sh) three more columns: the
// largest |joint velocity| of the sample [rad/s], the servo mode (ServoMode)
// and the sequence number of the command the servo last applied (its own
// view of the last fresh command: the instant it stops advancing).
// Until SIGTERM/SIGINT; exit 0, 2 on a usage or configuration error.
//   js_watch OUT_FILE [CONFIG_YAML]
#include "gaze/config.hpp"
#include "gaze/dds/dds.hpp"
#include "gaze/dds/topics.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>

int main(int argc, char** argv) {
  gaze::dds::ShutdownSignal::block_signals();
  if (argc < 2 || argc > 3) {
    std::fprintf(stderr, "usage: js_watch OUT_FILE [CONFIG_YAML]\n");
    return 2;
  }
  const std::string config = argc > 2 ? argv[2] : std::string(GAZE_SOURCE_DIR) + "/config/gaze.yaml";
  gaze::GazeConfig cfg;
  try {
    gaze::dds::require_cyclone_config(true);
    cfg = gaze::load_config(config);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "js_watch: %s\n", e.what());
    return 2;
  }
  FILE* out = std::fopen(argv[1], "w");
  if (!out) {
    std::fprintf(stderr, "js_watch: cannot write %s\n", argv[1]);
    return 2;
  }
  gaze::dds::Participant p("js_watch", cfg.services.dds.domain_id);
  gaze::dds::ShutdownSignal shutdown(p);
  gaze::dds::QosSpec q = gaze::dds::system_qos(cfg).joint_state;
  q.history_depth = 4096;
  gaze::dds::Reader<gaze_msgs_JointState> js(p, gaze::dds::topic::kJointState, q);
  const dds_entity_t ws = dds_create_waitset(p.id());
  dds_waitset_attach(ws, js.read_condition(), 0);
  dds_waitset_attach(ws, shutdown.guard(), 1);
  auto buf = std::make_unique<gaze_msgs_JointState[]>(64);
  dds_sample_info_t info[64];
  long n = 0;
  const char* with_velocity = std::getenv("GAZE_JS_WATCH_VELOCITY");
  const bool velocity = with_velocity != nullptr && std::string(with_velocity) == "1";
  while (!shutdown.requested()) {
    dds_waitset_wait(ws, nullptr, 0, DDS_MSECS(100));
    for (int k; (k = js.take(buf.get(), info, 64)) > 0;) {
      const int64_t rx = gaze::dds::now_ns();
      for (int i = 0; i < k; ++i) {
        std::fprintf(out, "%llu %lld %lld", static_cast<unsigned long long>(buf[i].seq), static_cast<long long>(buf[i].stamp_ns),
                     static_cast<long long>(rx));
        if (velocity) {
          double v = 0.0;
          for (uint32_t j = 0; j < buf[i].n_joints && j < gaze_msgs_MAX_JOINTS; ++j) v = std::max(v, std::abs(buf[i].velocity_rad_s[j]));
          std::fprintf(out, " %.5f %d %llu", v, static_cast<int>(buf[i].mode),
                       static_cast<unsigned long long>(buf[i].applied_command_seq));
        }
        std::fputc('\n', out);
      }
      n += k;
    }
    std::fflush(out);
  }
  std::fclose(out);
  std::printf("js_watch: %ld joint states\n", n);
  dds_delete(ws);
  return 0;
}
