#pragma once
// The report of a recording: summary.json (the simulator's summary keys,
// computed by gaze::summarize_records on the recorded cycles of the owning
// controller, plus the distributed system's latencies and QoS counters) and
// the PNG plots of scripts/plot_recording.py. The monitor writes it on exit;
// `gaze_monitor report` rebuilds it from any recording with the same code.
#include "gaze/config.hpp"
#include "sqlite.hpp"

#include <nlohmann/json.hpp>

#include <map>
#include <string>

namespace gaze::monitor {

/// Attaches the closed segments of db_path (recording_segments) to db and
/// makes temporary views of every table over all of them; returns the
/// number of segments covered (1: no closed segment).
int attach_segments(Database& db, const std::string& db_path);

/// Whether a recording has a table / a column (recordings from before it do not).
bool has_table(Database& db, const char* table);
bool has_column(Database& db, const char* table, const char* column);

/// The meta table of a recording (key -> value).
std::map<std::string, std::string> read_meta(const std::string& db_path);

/// summary.json of a recording. Throws SqliteError for an unreadable file.
nlohmann::json summarize_recording(const std::string& db_path, const GazeConfig& config);

struct PlotOptions {
  std::string script;  ///< scripts/plot_recording.py; empty: no plots
  std::string python;  ///< interpreter
  double timeout_s = 120.0;
};
/// Runs the plot script; returns true when it made the plots, false (with a
/// warning logged) when python, matplotlib or the script is missing or fails.
bool make_plots(const PlotOptions& plot, const std::string& db_path, const std::string& out_dir);

/// summary.json and the plots into out_dir (created if needed). Returns the summary.
nlohmann::json write_report(const std::string& db_path, const std::string& out_dir, const GazeConfig& config,
                            const PlotOptions& plot);

}  // namespace gaze::monitor
