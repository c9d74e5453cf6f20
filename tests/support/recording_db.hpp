#pragma once
// Read-only queries on a recording (the monitor's SQLite file), for the
// system tests: every column as a double (NULL -> NaN). Opened read-only, so
// that it can be read while the monitor writes (WAL).
#include <gtest/gtest.h>
#include <sqlite3.h>

#include <cmath>
#include <string>
#include <utility>
#include <vector>

namespace gaze::testing {

class RecordingDb {
 public:
  struct Options {
    /// How long a query waits for the writer's lock [ms]; 0: not at all.
    int busy_timeout_ms = 0;
    /// A query that does not compile is a test failure (ADD_FAILURE, with
    /// SQLite's message); false: it returns no rows (a table the monitor has
    /// not created yet).
    bool report_errors = true;
  };
  explicit RecordingDb(const std::string& path) : RecordingDb(path, Options{}) {}
  RecordingDb(const std::string& path, Options options) : options_(options) {
    if (sqlite3_open_v2(path.c_str(), &db_, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) {
      sqlite3_close(db_);
      db_ = nullptr;
    } else if (options_.busy_timeout_ms > 0) {
      sqlite3_busy_timeout(db_, options_.busy_timeout_ms);
    }
  }
  ~RecordingDb() {
    if (db_) sqlite3_close(db_);
  }
  RecordingDb(const RecordingDb&) = delete;
  RecordingDb& operator=(const RecordingDb&) = delete;
  bool ok() const { return db_ != nullptr; }

  /// Every row of a query, each column as a double (NULL -> NaN); empty on an error.
  std::vector<std::vector<double>> rows(const std::string& sql) const {
    std::vector<std::vector<double>> out;
    if (!db_) return out;
    sqlite3_stmt* st = nullptr;
    if (sqlite3_prepare_v2(db_, sql.c_str(), -1, &st, nullptr) != SQLITE_OK) {
      if (options_.report_errors) ADD_FAILURE() << "SQL error: " << sqlite3_errmsg(db_) << " in " << sql;
      sqlite3_finalize(st);
      return out;
    }
    while (sqlite3_step(st) == SQLITE_ROW) {
      std::vector<double> r;
      for (int i = 0; i < sqlite3_column_count(st); ++i) {
        r.push_back(sqlite3_column_type(st, i) == SQLITE_NULL ? std::nan("") : sqlite3_column_double(st, i));
      }
      out.push_back(std::move(r));
    }
    sqlite3_finalize(st);
    return out;
  }
  /// The first column of the first row (NaN: none, or NULL).
  double scalar(const std::string& sql) const {
    const auto r = rows(sql);
    return r.empty() || r[0].empty() ? std::nan("") : r[0][0];
  }

 private:
  Options options_;
  sqlite3* db_ = nullptr;
};

}  // namespace gaze::testing
