#include "sqlite.hpp"

#include <cmath>

namespace gaze::monitor {

namespace {
std::string file_of(sqlite3* db) {
  const char* f = sqlite3_db_filename(db, "main");
  return f && *f ? f : "(memory)";
}
}  // namespace

Statement::Statement(sqlite3* db, const std::string& sql) : db_(db), sql_(sql) {
  if (sqlite3_prepare_v2(db, sql.c_str(), -1, &stmt_, nullptr) != SQLITE_OK) {
    throw SqliteError(file_of(db) + ": " + sqlite3_errmsg(db) + " (preparing '" + sql + "')");
  }
}

Statement::~Statement() {
  if (stmt_) sqlite3_finalize(stmt_);
}

Statement::Statement(Statement&& o) noexcept : db_(o.db_), stmt_(o.stmt_), next_(o.next_), sql_(std::move(o.sql_)) {
  o.stmt_ = nullptr;
}

void Statement::check_bind(int rc) {
  if (rc != SQLITE_OK) throw SqliteError(file_of(db_) + ": binding parameter " + std::to_string(next_) + " of '" + sql_ + "': " + sqlite3_errmsg(db_));
  ++next_;
}

Statement& Statement::i64(int64_t v) {
  check_bind(sqlite3_bind_int64(stmt_, next_, v));
  return *this;
}

Statement& Statement::f64(double v) {
  if (std::isnan(v)) return null();
  check_bind(sqlite3_bind_double(stmt_, next_, v));
  return *this;
}

Statement& Statement::text(std::string_view v) {
  check_bind(sqlite3_bind_text(stmt_, next_, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT));
  return *this;
}

Statement& Statement::null() {
  check_bind(sqlite3_bind_null(stmt_, next_));
  return *this;
}

void Statement::execute() {
  const int expected = sqlite3_bind_parameter_count(stmt_);
  if (next_ - 1 != expected) {
    const int got = next_ - 1;
    reset();
    throw SqliteError("'" + sql_ + "': expected " + std::to_string(expected) + " values, got " + std::to_string(got));
  }
  const int rc = sqlite3_step(stmt_);
  reset();
  if (rc != SQLITE_DONE) throw SqliteError(file_of(db_) + ": " + sqlite3_errmsg(db_) + " (executing '" + sql_ + "')");
}

bool Statement::step() {
  const int rc = sqlite3_step(stmt_);
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  throw SqliteError(file_of(db_) + ": " + sqlite3_errmsg(db_) + " (query '" + sql_ + "')");
}

bool Statement::is_null(int col) const { return sqlite3_column_type(stmt_, col) == SQLITE_NULL; }
int64_t Statement::column_i64(int col) const { return sqlite3_column_int64(stmt_, col); }
double Statement::column_f64(int col) const { return is_null(col) ? std::nan("") : sqlite3_column_double(stmt_, col); }
std::string Statement::column_text(int col) const {
  const unsigned char* t = sqlite3_column_text(stmt_, col);
  return t ? reinterpret_cast<const char*>(t) : "";
}

void Statement::reset() {
  sqlite3_reset(stmt_);
  sqlite3_clear_bindings(stmt_);
  next_ = 1;
}

Database::Database(const std::string& path, Mode mode) : path_(path) {
  // Reading opens read-write when it can (never creating the file): the last
  // connection to close then checkpoints and removes the -wal/-shm files, and a
  // recording left by a killed monitor is made whole. Read-only media still work.
  const int flags = mode == Mode::kCreate ? SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE : SQLITE_OPEN_READWRITE;
  int rc = sqlite3_open_v2(path.c_str(), &db_, flags, nullptr);
  if (rc != SQLITE_OK && mode == Mode::kRead) {
    sqlite3_close(db_);
    db_ = nullptr;
    rc = sqlite3_open_v2(path.c_str(), &db_, SQLITE_OPEN_READONLY, nullptr);
  }
  if (rc != SQLITE_OK) {
    const std::string msg = db_ ? sqlite3_errmsg(db_) : sqlite3_errstr(rc);
    sqlite3_close(db_);
    db_ = nullptr;
    throw SqliteError(path + ": cannot open the recording: " + msg);
  }
  sqlite3_busy_timeout(db_, 2000);
}

Database::~Database() {
  if (db_) sqlite3_close_v2(db_);
}

void Database::exec(const std::string& sql) {
  char* err = nullptr;
  if (sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &err) != SQLITE_OK) {
    const std::string msg = err ? err : "unknown error";
    sqlite3_free(err);
    throw SqliteError(path_ + ": '" + sql + "': " + msg);
  }
}

std::string create_table_sql(const char* table, const std::vector<Column>& columns) {
  std::string s = std::string("CREATE TABLE IF NOT EXISTS ") + table + " (id INTEGER PRIMARY KEY";
  for (const Column& c : columns) s += std::string(", ") + c.name + " " + c.type;
  return s + ")";
}

std::string insert_sql(const char* table, const std::vector<Column>& columns) {
  std::string names, values;
  for (const Column& c : columns) {
    names += (names.empty() ? "" : ", ") + std::string(c.name);
    values += values.empty() ? "?" : ", ?";
  }
  return std::string("INSERT INTO ") + table + " (" + names + ") VALUES (" + values + ")";
}

}  // namespace gaze::monitor
