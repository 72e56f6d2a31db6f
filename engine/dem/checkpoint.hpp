#pragma once
// Checkpoint files: the bytes a run writes so that it can stop and later continue exactly
// where it was. The file is a header (magic, format version, the identity of the binary,
// thread count, scene hash, step, payload length), the payload (System::save_state, then
// whatever the scene adds) and a 64-bit FNV-1a checksum of everything before it. Values are
// stored in native byte order: a checkpoint is read back by the binary that wrote it (the
// header's build id says which), since only that binary continues it bit for bit.
//
// StateWriter and StateReader are the two directions of one archive interface, so that a
// class lists the fields of its state once, in one template (see NeighbourList::state_fields).
#include <cstdint>
#include <cstring>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace ss {

// A checkpoint that cannot be used; the message names the file and the reason.
class CheckpointError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Appends values to a byte string.
class StateWriter {
 public:
  static constexpr bool kLoading = false;

  template <class... T>
  void operator()(const T&... v) {
    (put(v), ...);
  }
  // A vector's size and capacity only (scratch buffers: the reader gets zeros, so that
  // memory figures and later reallocations match the run that wrote it).
  template <class T>
  void shape(const std::vector<T>& v) {
    put(static_cast<uint64_t>(v.size()));
    put(static_cast<uint64_t>(v.capacity()));
  }
  // The size of a vector whose elements the caller then archives one by one.
  template <class T>
  void size_of(const std::vector<T>& v) {
    put(static_cast<uint64_t>(v.size()));
  }
  [[noreturn]] void fail(const std::string& why) const { throw CheckpointError(why); }

  const std::string& bytes() const { return out_; }

 private:
  template <class T>
  void put(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    out_.append(reinterpret_cast<const char*>(&v), sizeof(T));
  }
  void put(const std::string& s) {
    put(static_cast<uint64_t>(s.size()));
    out_.append(s);
  }
  // As MessagePack (doubles exact).
  void put(const nlohmann::json& j) { put(nlohmann::json::to_msgpack(j)); }
  // Size, capacity, then the elements.
  template <class T>
  void put(const std::vector<T>& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    shape(v);
    out_.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }

  std::string out_;
};

// Reads values back in the order they were written; refuses to read past the end.
class StateReader {
 public:
  static constexpr bool kLoading = true;
  // `source` names the file in messages.
  StateReader(std::string_view bytes, std::string source)
      : data_(bytes), source_(std::move(source)) {}

  template <class... T>
  void operator()(T&... v) {
    (get(v), ...);
  }
  template <class T>
  void shape(std::vector<T>& v) {
    read_shape(v, 0);
  }
  template <class T>
  void size_of(std::vector<T>& v) {
    v.resize(count(1));
  }
  [[noreturn]] void fail(const std::string& why) const {
    throw CheckpointError("checkpoint " + source_ + ": " + why);
  }

  size_t position() const { return pos_; }
  size_t remaining() const { return data_.size() - pos_; }
  // Refuses bytes left over (the payload was written by another layout).
  void expect_end() const {
    if (remaining()) fail(std::to_string(remaining()) + " bytes left over after the state");
  }

 private:
  void need(size_t n) const {
    if (n > remaining()) fail("truncated (ends inside the data)");
  }
  uint64_t get_u64() {
    uint64_t v;
    get(v);
    return v;
  }
  // A count of items of at least `min_bytes` each that must fit in what is left.
  uint64_t count(size_t min_bytes) {
    const uint64_t n = get_u64();
    if (min_bytes && n > remaining() / min_bytes) fail("truncated (a count exceeds the data)");
    if (n > (uint64_t{1} << 40)) fail("bad count");
    return n;
  }
  template <class T>
  void get(T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    need(sizeof(T));
    std::memcpy(&v, data_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
  }
  void get(std::string& s) {
    const uint64_t n = count(1);
    s.assign(data_.data() + pos_, n);
    pos_ += n;
  }
  void get(nlohmann::json& j) {
    std::vector<uint8_t> bytes;
    get(bytes);
    try {
      j = nlohmann::json::from_msgpack(bytes);
    } catch (const nlohmann::json::exception& e) {
      fail(std::string("bad JSON value: ") + e.what());
    }
  }
  template <class T>
  void get(std::vector<T>& v) {
    read_shape(v, sizeof(T));
    const size_t bytes = v.size() * sizeof(T);
    if (bytes) std::memcpy(v.data(), data_.data() + pos_, bytes);
    pos_ += bytes;
  }
  // Size and capacity into a fresh vector of that capacity; `bytes_each`: the elements follow
  // and must fit in what is left.
  template <class T>
  void read_shape(std::vector<T>& v, size_t bytes_each) {
    const uint64_t size = get_u64(), capacity = get_u64();
    if (capacity < size || capacity > (uint64_t{1} << 40) / sizeof(T)) fail("bad vector shape");
    if (bytes_each && size > remaining() / bytes_each)
      fail("truncated (a vector exceeds the data)");
    std::vector<T> fresh;
    fresh.reserve(capacity);
    fresh.resize(size);
    v = std::move(fresh);
  }

  std::string_view data_;
  size_t pos_ = 0;
  std::string source_;
};

// What a checkpoint belongs to. A reader compares every field but `step` with the run's.
struct CheckpointHeader {
  std::string build_id;    // checkpoint_build_id() of the binary that wrote it
  int32_t threads = 1;     // the run's thread count (sums depend on it)
  std::string scene_hash;  // of the resolved scene
  int64_t step = 0;        // the System's step counter when written
};

inline constexpr uint32_t kCheckpointFormatVersion = 1;

// The identity of this binary: an FNV-1a of its own executable file, computed once.
const std::string& checkpoint_build_id();

// Writes header, payload and checksum atomically (temporary file, fsync, rename) to `path`.
void write_checkpoint(const std::string& path, const CheckpointHeader& header,
                      const std::string& payload);

struct Checkpoint {
  CheckpointHeader header;
  std::string payload;
};
// Reads `path` and checks it against `expected` (build id, threads, scene hash). Throws
// CheckpointError "checkpoint PATH: REASON" for a missing file, a wrong magic or format
// version, a truncated file, a bad checksum, or a header that does not match.
Checkpoint read_checkpoint(const std::string& path, const CheckpointHeader& expected);

}  // namespace ss
