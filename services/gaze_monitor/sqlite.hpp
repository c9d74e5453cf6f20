#pragma once
// A minimal RAII layer over the SQLite C API: a database handle and prepared
// statements with a running bind index, so that an insert binds its values in
// column order and a missing or extra value is caught when it executes.
#include <sqlite3.h>

#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace gaze::monitor {

class SqliteError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Statement {
 public:
  Statement(sqlite3* db, const std::string& sql);
  ~Statement();
  Statement(Statement&& o) noexcept;
  Statement& operator=(Statement&&) = delete;
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;

  /// Binds the next parameter. NaN doubles are stored as NULL (missing value).
  Statement& i64(int64_t v);
  Statement& f64(double v);
  Statement& text(std::string_view v);
  Statement& null();
  /// f64(v) when has, else NULL.
  Statement& f64_if(bool has, double v) { return has ? f64(v) : null(); }
  Statement& i64_if(bool has, int64_t v) { return has ? i64(v) : null(); }

  /// Runs an insert/update: checks that every parameter was bound, then resets.
  void execute();
  /// Query: advances to the next row (false at the end).
  bool step();
  bool is_null(int col) const;
  int64_t column_i64(int col) const;
  double column_f64(int col) const;  ///< NULL reads as NaN
  std::string column_text(int col) const;
  void reset();

 private:
  void check_bind(int rc);
  sqlite3* db_;
  sqlite3_stmt* stmt_ = nullptr;
  int next_ = 1;
  std::string sql_;
};

class Database {
 public:
  enum class Mode { kCreate, kRead };
  Database(const std::string& path, Mode mode);
  ~Database();
  Database(const Database&) = delete;
  Database& operator=(const Database&) = delete;
  void exec(const std::string& sql);
  Statement prepare(const std::string& sql) { return Statement(db_, sql); }
  sqlite3* handle() { return db_; }
  const std::string& path() const { return path_; }

 private:
  sqlite3* db_ = nullptr;
  std::string path_;
};

/// One column of a table: name and SQL type (units are in the name).
struct Column {
  const char* name;
  const char* type;
};
/// "CREATE TABLE IF NOT EXISTS name (id INTEGER PRIMARY KEY, <columns>)".
std::string create_table_sql(const char* table, const std::vector<Column>& columns);
/// "INSERT INTO name (<columns>) VALUES (?, ...)".
std::string insert_sql(const char* table, const std::vector<Column>& columns);

}  // namespace gaze::monitor
