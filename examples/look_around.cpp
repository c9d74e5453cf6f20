// look_around: an application of the gaze SDK (README "Write an application").
// Looks at two points in turn, waits for each motion to be done, then prints
// every event the controller sent meanwhile (the waits take none of them).
//
//   look_around [X1 Y1 Z1 X2 Y2 Z2]     points [m] in the head base frame
//                                       (x forward, y left, z up)
// Exit status: 0 both reached, 1 one was not, 2 the client could not start,
// 4 no controller. The configuration, head model and DDS domain come from the
// environment (GAZE_CONFIG, GAZE_MODEL, GAZE_DDS_DOMAIN, CYCLONEDDS_URI).
#include <gaze/client.hpp>

#include <cstdio>
#include <cstdlib>

int main(int argc, char** argv) {
  Eigen::Vector3d points[2] = {{1.0, 0.3, 0.2}, {1.0, -0.3, 0.0}};
  if (argc == 7) {
    for (int i = 0; i < 6; ++i) points[i / 3][i % 3] = std::atof(argv[i + 1]);
  }
  gaze::ClientOptions options;
  if (std::getenv("LOOK_AROUND_VERBOSE")) {
    options.log = [](gaze::LogLevel, const std::string& line) { std::fprintf(stderr, "[gaze] %s\n", line.c_str()); };
  }
  gaze::Client head(options);
  if (!head.ok()) {
    std::fprintf(stderr, "look_around: %s\n", head.error().c_str());
    return 2;
  }
  if (!head.wait_for_controller(5.0)) {
    std::fprintf(stderr, "look_around: no gaze controller on DDS domain %d within 5 s\n", head.domain_id());
    return 4;
  }
  int reached = 0;
  for (const Eigen::Vector3d& p : points) {
    const uint64_t goal = head.look_at(p);
    const gaze::Client::Result r = head.wait_motion_done(goal, 10.0);
    std::printf("look at (%.2f, %.2f, %.2f) m: goal %llu %s, error %.2f deg %s\n", p.x(), p.y(), p.z(),
                static_cast<unsigned long long>(goal), gaze::to_string(r.outcome), r.error_rad * 57.29578,
                r.text.c_str());
    if (r.outcome == gaze::Client::Outcome::kDone) ++reached;
  }
  gaze::Event e;
  int mine = 0, others = 0;
  while (head.next_event(e, 0.2)) {
    std::printf("event %-16s client %u goal %llu%s: %s\n", e.type_name(), e.client_id,
                static_cast<unsigned long long>(e.goal_seq), e.mine ? " (mine)" : "", e.text.c_str());
    (e.mine ? mine : others) += 1;
  }
  std::printf("%d of 2 points reached; events: %d of my goals, %d of others\n", reached, mine, others);
  return reached == 2 ? 0 : 1;
}
