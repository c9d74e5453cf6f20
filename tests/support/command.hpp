#pragma once
// Runs a shell command to its end and captures what it printed: for the tests
// of an executable's command line (--help, a report, a short run).
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <string>

namespace gaze::testing {

struct CommandResult {
  int status;          ///< exit status; -1: killed by a signal, or not run
  std::string output;  ///< its standard output (add 2>&1 to the command for stderr)
};

/// popen(command), every line read, pclose.
inline CommandResult run_command(const std::string& command) {
  FILE* p = popen(command.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf{};
  while (p && fgets(buf.data(), buf.size(), p)) out += buf.data();
  const int st = p ? pclose(p) : -1;
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, out};
}

}  // namespace gaze::testing
