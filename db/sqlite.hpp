#pragma once
// Thin RAII layer over the SQLite C API: one owner per sqlite3* and sqlite3_stmt*, every
// failure turned into a DbError carrying SQLite's own message.
#include <sqlite3.h>

#include <concepts>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

namespace ss::db {

// Any failure of the database layer. `code()` is SQLite's extended result code, or
// SQLITE_ERROR for failures the layer itself detects (unknown id, wrong state, ...).
class DbError : public std::runtime_error {
 public:
  explicit DbError(const std::string& message, int code = SQLITE_ERROR)
      : std::runtime_error(message), code_(code) {}
  int code() const { return code_; }
  bool is_constraint() const { return (code_ & 0xff) == SQLITE_CONSTRAINT; }
  bool is_busy() const { return (code_ & 0xff) == SQLITE_BUSY; }
  // The disk under the database is full (SQLITE_FULL): a condition of the machine, not of the
  // data; the transaction was rolled back and the same write can succeed once space is freed.
  bool is_full() const { return (code_ & 0xff) == SQLITE_FULL; }

 private:
  int code_;
};

class Statement;

// One open database connection. Not safe to share between threads without a lock (Store
// holds one); never carry one across fork().
class Connection {
 public:
  explicit Connection(const std::string& path);
  ~Connection();
  Connection(Connection&& other) noexcept;
  Connection& operator=(Connection&& other) noexcept;
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;

  sqlite3* handle() const { return db_; }
  const std::string& path() const { return path_; }

  // Runs SQL text that holds no values (schema, pragmas, BEGIN/COMMIT); may hold several
  // statements. Anything that carries data goes through prepare() and bind().
  void exec(const char* sql);
  Statement prepare(std::string_view sql);
  void set_busy_timeout(int milliseconds);
  std::int64_t last_insert_rowid() const;
  std::int64_t changes() const;  // rows changed by the last INSERT/UPDATE/DELETE
  bool in_transaction() const;

  // Builds a DbError from the connection's current error state, prefixed with `context`.
  [[noreturn]] void fail(std::string_view context, int rc) const;

 private:
  void close() noexcept;
  sqlite3* db_ = nullptr;
  std::string path_;
};

// A prepared statement. Parameters are 1-based; columns are 0-based (as in SQLite).
class Statement {
 public:
  Statement(const Connection& conn, std::string_view sql);
  ~Statement();
  Statement(Statement&& other) noexcept;
  Statement& operator=(Statement&& other) noexcept;
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;

  Statement& bind(int index, double value);
  Statement& bind(int index, std::string_view text);  // copied: the view may die before step()
  Statement& bind(int index, const std::string& text) {
    return bind(index, std::string_view(text));
  }
  Statement& bind(int index, const char* text) { return bind(index, std::string_view(text)); }
  Statement& bind(int index, std::nullopt_t);
  template <std::integral T>
  Statement& bind(int index, T value) {
    return bind_int64(index, static_cast<std::int64_t>(value));
  }
  template <class T>
  Statement& bind(int index, const std::optional<T>& value) {
    return value ? bind(index, *value) : bind(index, std::nullopt);
  }
  // Binds the arguments to parameters 1..n in order.
  template <class... Args>
  Statement& bind_all(const Args&... args) {
    int index = 1;
    (bind(index++, args), ...);
    return *this;
  }

  bool step();   // true while a row is available
  void run();    // steps to completion, ignoring any rows
  void reset();  // ready to run again with new bindings
  bool is_null(int column) const;
  std::int64_t int64_at(int column) const;
  double double_at(int column) const;  // NULL reads as NaN (SQLite stores NaN as NULL)
  std::string text_at(int column) const;
  std::optional<std::int64_t> optional_int64_at(int column) const;
  std::optional<double> optional_double_at(int column) const;
  std::optional<std::string> optional_text_at(int column) const;

 private:
  Statement& bind_int64(int index, std::int64_t value);
  void check_bind(int rc, int index);
  sqlite3_stmt* stmt_ = nullptr;
  const Connection* conn_ = nullptr;
};

// BEGIN on construction, ROLLBACK on destruction unless commit() was reached. Write
// transactions are IMMEDIATE: they take the write lock up front (waiting through the busy
// timeout) instead of failing with SQLITE_BUSY when a read later upgrades to a write.
class Transaction {
 public:
  enum class Kind { immediate, deferred };
  explicit Transaction(Connection& conn, Kind kind = Kind::immediate);
  ~Transaction();
  Transaction(const Transaction&) = delete;
  Transaction& operator=(const Transaction&) = delete;
  void commit();

 private:
  Connection& conn_;
  bool open_ = true;
};

}  // namespace ss::db
