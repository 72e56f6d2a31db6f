// The thin C++ layer over SQLite: connections, statements, transactions and errors.
#include "db/sqlite.hpp"

#include <cmath>
#include <limits>
#include <utility>

namespace ss::db {

namespace {

std::string sql_excerpt(std::string_view sql) {
  constexpr size_t kMax = 80;
  std::string s(sql.substr(0, kMax));
  for (char& c : s) {
    if (c == '\n') c = ' ';
  }
  if (sql.size() > kMax) s += "...";
  return s;
}

}  // namespace

// ---------------------------------------------------------------- Connection

Connection::Connection(const std::string& path) : path_(path) {
  const int rc =
      sqlite3_open_v2(path.c_str(), &db_, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, nullptr);
  if (rc != SQLITE_OK) {
    // sqlite3_open_v2 may allocate a handle even on failure; it holds the message.
    std::string message =
        "cannot open database '" + path + "': " + (db_ ? sqlite3_errmsg(db_) : sqlite3_errstr(rc));
    close();
    throw DbError(message, rc);
  }
  sqlite3_extended_result_codes(db_, 1);
}

Connection::~Connection() { close(); }

Connection::Connection(Connection&& other) noexcept
    : db_(std::exchange(other.db_, nullptr)), path_(std::move(other.path_)) {}

Connection& Connection::operator=(Connection&& other) noexcept {
  if (this != &other) {
    close();
    db_ = std::exchange(other.db_, nullptr);
    path_ = std::move(other.path_);
  }
  return *this;
}

void Connection::close() noexcept {
  // close_v2 defers the close if a statement is still alive instead of failing.
  if (db_) sqlite3_close_v2(db_);
  db_ = nullptr;
}

void Connection::fail(std::string_view context, int rc) const {
  const int code = db_ ? sqlite3_extended_errcode(db_) : rc;
  std::string message(context);
  message += ": ";
  message += db_ ? sqlite3_errmsg(db_) : sqlite3_errstr(rc);
  throw DbError(message, code != SQLITE_OK ? code : rc);
}

void Connection::exec(const char* sql) {
  char* err = nullptr;
  const int rc = sqlite3_exec(db_, sql, nullptr, nullptr, &err);
  if (rc != SQLITE_OK) {
    std::string message = "'" + sql_excerpt(sql) + "': " + (err ? err : sqlite3_errstr(rc));
    sqlite3_free(err);
    throw DbError(message, sqlite3_extended_errcode(db_));
  }
}

Statement Connection::prepare(std::string_view sql) { return Statement(*this, sql); }

void Connection::set_busy_timeout(int milliseconds) {
  const int rc = sqlite3_busy_timeout(db_, milliseconds);
  if (rc != SQLITE_OK) fail("busy_timeout", rc);
}

std::int64_t Connection::last_insert_rowid() const { return sqlite3_last_insert_rowid(db_); }

std::int64_t Connection::changes() const { return sqlite3_changes64(db_); }

bool Connection::in_transaction() const { return sqlite3_get_autocommit(db_) == 0; }

// ---------------------------------------------------------------- Statement

Statement::Statement(const Connection& conn, std::string_view sql) : conn_(&conn) {
  const int rc =
      sqlite3_prepare_v2(conn.handle(), sql.data(), static_cast<int>(sql.size()), &stmt_, nullptr);
  if (rc != SQLITE_OK) conn.fail("prepare '" + sql_excerpt(sql) + "'", rc);
}

Statement::~Statement() { sqlite3_finalize(stmt_); }

Statement::Statement(Statement&& other) noexcept
    : stmt_(std::exchange(other.stmt_, nullptr)), conn_(other.conn_) {}

Statement& Statement::operator=(Statement&& other) noexcept {
  if (this != &other) {
    sqlite3_finalize(stmt_);
    stmt_ = std::exchange(other.stmt_, nullptr);
    conn_ = other.conn_;
  }
  return *this;
}

void Statement::check_bind(int rc, int index) {
  if (rc != SQLITE_OK) {
    conn_->fail(
        "bind parameter " + std::to_string(index) + " of '" + sql_excerpt(sqlite3_sql(stmt_)) + "'",
        rc);
  }
}

Statement& Statement::bind(int index, double value) {
  // SQLite turns NaN into NULL on its own; doing it here makes the round trip explicit.
  const int rc = std::isnan(value) ? sqlite3_bind_null(stmt_, index)
                                   : sqlite3_bind_double(stmt_, index, value);
  check_bind(rc, index);
  return *this;
}

Statement& Statement::bind(int index, std::string_view text) {
  check_bind(
      sqlite3_bind_text64(stmt_, index, text.data(), text.size(), SQLITE_TRANSIENT, SQLITE_UTF8),
      index);
  return *this;
}

Statement& Statement::bind(int index, std::nullopt_t) {
  check_bind(sqlite3_bind_null(stmt_, index), index);
  return *this;
}

Statement& Statement::bind_int64(int index, std::int64_t value) {
  check_bind(sqlite3_bind_int64(stmt_, index, value), index);
  return *this;
}

bool Statement::step() {
  const int rc = sqlite3_step(stmt_);
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  conn_->fail("'" + sql_excerpt(sqlite3_sql(stmt_)) + "'", rc);
}

void Statement::run() {
  while (step()) {
  }
}

void Statement::reset() {
  // The result of reset repeats the last step's error, already reported by step().
  sqlite3_reset(stmt_);
  sqlite3_clear_bindings(stmt_);
}

bool Statement::is_null(int column) const {
  return sqlite3_column_type(stmt_, column) == SQLITE_NULL;
}

std::int64_t Statement::int64_at(int column) const { return sqlite3_column_int64(stmt_, column); }

double Statement::double_at(int column) const {
  if (is_null(column)) return std::numeric_limits<double>::quiet_NaN();
  return sqlite3_column_double(stmt_, column);
}

std::string Statement::text_at(int column) const {
  const auto* text = sqlite3_column_text(stmt_, column);
  const int size = sqlite3_column_bytes(stmt_, column);
  return text ? std::string(reinterpret_cast<const char*>(text), static_cast<size_t>(size))
              : std::string();
}

std::optional<std::int64_t> Statement::optional_int64_at(int column) const {
  if (is_null(column)) return std::nullopt;
  return int64_at(column);
}

std::optional<double> Statement::optional_double_at(int column) const {
  if (is_null(column)) return std::nullopt;
  return double_at(column);
}

std::optional<std::string> Statement::optional_text_at(int column) const {
  if (is_null(column)) return std::nullopt;
  return text_at(column);
}

// ---------------------------------------------------------------- Transaction

Transaction::Transaction(Connection& conn, Kind kind) : conn_(conn) {
  conn_.exec(kind == Kind::immediate ? "BEGIN IMMEDIATE" : "BEGIN DEFERRED");
}

Transaction::~Transaction() {
  // Some errors (SQLITE_FULL, IOERR, ...) roll back on their own; then there is nothing to do.
  if (open_ && conn_.in_transaction()) {
    sqlite3_exec(conn_.handle(), "ROLLBACK", nullptr, nullptr, nullptr);
  }
}

void Transaction::commit() {
  conn_.exec("COMMIT");
  open_ = false;
}

}  // namespace ss::db
