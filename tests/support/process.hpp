#pragma once
// Multi-process test support: starts the real executables as child processes
// (posix_spawn) with the project's loopback Cyclone configuration and a test
// domain of their own, and cleans every one of them up by PID (SIGTERM, then
// SIGKILL after a bound) when the test ends, whatever happens.
#include <dirent.h>
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

extern char** environ;

namespace gaze::testing {

#ifndef GAZE_SOURCE_DIR
#error "GAZE_SOURCE_DIR must be defined"
#endif

inline std::string source_dir() { return GAZE_SOURCE_DIR; }
inline std::string loopback_uri() { return "file://" + source_dir() + "/deploy/cyclonedds-loopback.xml"; }

/// Sets CYCLONEDDS_URI (loopback) and GAZE_DDS_DOMAIN for this process and its children.
inline void use_loopback_domain(int domain) {
  setenv("CYCLONEDDS_URI", loopback_uri().c_str(), 1);
  setenv("GAZE_DDS_DOMAIN", std::to_string(domain).c_str(), 1);
}

struct Child {
  pid_t pid = -1;
  std::string name;
  std::string log_path;
  int exit_status = -1;  ///< from waitpid, once reaped
  bool reaped = false;
};

class ProcessGroup {
 public:
  ProcessGroup() = default;
  ProcessGroup(const ProcessGroup&) = delete;
  ProcessGroup& operator=(const ProcessGroup&) = delete;
  ~ProcessGroup() { stop_all(std::chrono::milliseconds(3000)); }

  /// Starts argv[0] with argv; stdout and stderr go to log_path. Returns the index.
  size_t start(const std::string& name, const std::vector<std::string>& argv, const std::string& log_path) {
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&fa, 1, 2);
    std::vector<char*> args;
    for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    Child c;
    c.name = name;
    c.log_path = log_path;
    const int rc = posix_spawn(&c.pid, args[0], &fa, nullptr, args.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    if (rc != 0) c.pid = -1;
    children_.push_back(c);
    return children_.size() - 1;
  }

  Child& child(size_t i) { return children_[i]; }

  bool alive(size_t i) {
    Child& c = children_[i];
    if (c.pid <= 0 || c.reaped) return false;
    int st = 0;
    const pid_t r = waitpid(c.pid, &st, WNOHANG);
    if (r == c.pid) {
      c.reaped = true;
      c.exit_status = st;
      return false;
    }
    return true;
  }

  void signal(size_t i, int sig) {
    if (alive(i)) ::kill(children_[i].pid, sig);
  }

  /// Waits up to `timeout` for the child to exit; returns its wait status or -1.
  int wait(size_t i, std::chrono::milliseconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      if (!alive(i)) return children_[i].exit_status;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return alive(i) ? -1 : children_[i].exit_status;
  }

  /// SIGTERM, wait up to `grace`, then SIGKILL; reaps the child.
  int stop(size_t i, std::chrono::milliseconds grace) {
    if (!alive(i)) return children_[i].exit_status;
    ::kill(children_[i].pid, SIGTERM);
    const int st = wait(i, grace);
    if (st != -1) return st;
    ::kill(children_[i].pid, SIGKILL);
    return wait(i, std::chrono::milliseconds(2000));
  }

  void stop_all(std::chrono::milliseconds grace) {
    for (size_t i = children_.size(); i-- > 0;) stop(i, grace);
  }

  static std::string read_file(const std::string& path) {
    std::ifstream in(path);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }

 private:
  std::vector<Child> children_;
};

/// PIDs of processes whose environment has GAZE_DDS_DOMAIN=<domain>.
inline std::vector<int> processes_in_domain(int domain) {
  std::vector<int> out;
  const std::string needle = "GAZE_DDS_DOMAIN=" + std::to_string(domain);
  DIR* d = opendir("/proc");
  if (!d) return out;
  while (dirent* e = readdir(d)) {
    const int pid = std::atoi(e->d_name);
    if (pid <= 0 || pid == getpid()) continue;
    std::ifstream env("/proc/" + std::string(e->d_name) + "/environ", std::ios::binary);
    std::string s((std::istreambuf_iterator<char>(env)), std::istreambuf_iterator<char>());
    for (size_t pos = 0; (pos = s.find(needle, pos)) != std::string::npos; pos += needle.size()) {
      const bool starts = pos == 0 || s[pos - 1] == '\0';
      const size_t end = pos + needle.size();
      if (starts && (end == s.size() || s[end] == '\0')) {
        out.push_back(pid);
        break;
      }
    }
  }
  closedir(d);
  return out;
}

/// Waits up to `timeout` until no process of `domain` is left; returns those left.
inline std::vector<int> wait_none_left(int domain, std::chrono::milliseconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  std::vector<int> left = processes_in_domain(domain);
  while (!left.empty() && std::chrono::steady_clock::now() < end) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    left = processes_in_domain(domain);
  }
  return left;
}

/// A fresh, empty folder under the build tree for one test's files.
inline std::string test_dir(const std::string& name) {
  const std::string d = std::string(GAZE_BINARY_DIR) + "/test-output/" + name;
  std::string cmd = "rm -rf '" + d + "' && mkdir -p '" + d + "'";
  if (std::system(cmd.c_str()) != 0) return "/tmp";
  return d;
}

/// The shipped config/gaze.yaml written to <dir>/gaze.yaml with the model path
/// made absolute (the copy is not next to the URDFs) and each (from, to) text
/// replaced; returns its path.
inline std::string config_copy(const std::string& dir, const std::vector<std::pair<std::string, std::string>>& edits) {
  std::string y = ProcessGroup::read_file(source_dir() + "/config/gaze.yaml");
  auto replace = [&y](const std::string& from, const std::string& to) {
    const auto pos = y.find(from);
    if (pos != std::string::npos) y.replace(pos, from.size(), to);
  };
  replace("urdf: armar3_head_6dof.urdf", "urdf: " + source_dir() + "/config/armar3_head_6dof.urdf");
  for (const auto& [from, to] : edits) replace(from, to);
  std::filesystem::create_directories(dir);
  const std::string path = dir + "/gaze.yaml";
  std::ofstream(path) << y;
  return path;
}

}  // namespace gaze::testing
