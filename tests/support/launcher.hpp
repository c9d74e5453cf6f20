#pragma once
// deploy/launch.sh run as a user runs it, bounded in time: its exit status and
// its output. The launcher is stopped by PID if it does not end in time (it
// stops what it started itself).
#include "process.hpp"

#include <sys/wait.h>

#include <chrono>
#include <string>
#include <vector>

namespace gaze::testing {

struct LaunchResult {
  int status = -1;  ///< exit status, -1: did not exit in time (then killed)
  std::string log;
};

inline std::string launcher() { return source_dir() + "/deploy/launch.sh"; }

inline LaunchResult launch(const std::vector<std::string>& args, const std::string& log_path, std::chrono::seconds timeout) {
  ProcessGroup procs;  // its destructor stops the launcher by PID whatever happens
  std::vector<std::string> argv = {"/bin/bash", launcher()};
  argv.insert(argv.end(), args.begin(), args.end());
  const size_t l = procs.start("launch.sh", argv, log_path);
  const int st = procs.wait(l, timeout);
  LaunchResult r;
  r.status = st != -1 && WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  r.log = ProcessGroup::read_file(log_path);
  return r;
}

}  // namespace gaze::testing
