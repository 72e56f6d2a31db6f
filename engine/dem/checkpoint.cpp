// Writing and reading checkpoint files (checkpoint.hpp): the header, the payload, the
// checksum, and the checks a reader makes before it trusts any of it.
#include "engine/dem/checkpoint.hpp"

#include "engine/util/checksum.hpp"
#include "engine/util/file_io.hpp"

namespace ss {

namespace {

constexpr char kMagic[8] = {'S', 'S', 'C', 'K', 'P', 'T', '\r', '\n'};
constexpr size_t kChecksumBytes = sizeof(uint64_t);

std::string in_quotes(const std::string& s) { return "\"" + s + "\""; }

}  // namespace

const std::string& checkpoint_build_id() {
  static const std::string id = [] {
    const auto exe = read_file_if_readable("/proc/self/exe");
    return exe ? "exe-fnv1a64-" + hex64(fnv1a64(*exe)) : std::string("unknown");
  }();
  return id;
}

void write_checkpoint(const std::string& path, const CheckpointHeader& header,
                      const std::string& payload) {
  StateWriter head;
  head(kCheckpointFormatVersion, header.build_id, header.threads, header.scene_hash, header.step,
       static_cast<uint64_t>(payload.size()));
  std::string file(kMagic, sizeof kMagic);
  file.reserve(sizeof kMagic + head.bytes().size() + payload.size() + kChecksumBytes);
  file += head.bytes();
  file += payload;
  const uint64_t sum = fnv1a64(file);
  file.append(reinterpret_cast<const char*>(&sum), sizeof sum);
  write_file_atomic(path, file);
}

Checkpoint read_checkpoint(const std::string& path, const CheckpointHeader& expected) {
  const auto file = read_file_if_readable(path);
  StateReader in(file ? std::string_view(*file) : std::string_view(), path);
  if (!file) in.fail("cannot be read");
  if (file->size() < sizeof kMagic || file->compare(0, sizeof kMagic, kMagic, sizeof kMagic) != 0)
    in.fail("not a spreadsense checkpoint (wrong magic)");
  StateReader head(std::string_view(*file).substr(sizeof kMagic), path);
  uint32_t version = 0;
  head(version);
  if (version != kCheckpointFormatVersion)
    in.fail("format version " + std::to_string(version) + ", this binary reads version " +
            std::to_string(kCheckpointFormatVersion));
  Checkpoint c;
  uint64_t payload_bytes = 0;
  head(c.header.build_id, c.header.threads, c.header.scene_hash, c.header.step, payload_bytes);
  const size_t payload_at = sizeof kMagic + head.position();
  if (payload_bytes > file->size() || file->size() - payload_at != payload_bytes + kChecksumBytes)
    in.fail("truncated or padded: " + std::to_string(file->size()) + " bytes, the header says " +
            std::to_string(payload_at + payload_bytes + kChecksumBytes));
  uint64_t sum = 0;
  std::memcpy(&sum, file->data() + file->size() - kChecksumBytes, sizeof sum);
  if (fnv1a64(std::string_view(*file).substr(0, file->size() - kChecksumBytes)) != sum)
    in.fail("checksum mismatch (the file is corrupt)");
  if (c.header.build_id != expected.build_id)
    in.fail("written by another build (" + c.header.build_id + ", this binary is " +
            expected.build_id + "); only the same binary continues a run exactly");
  if (c.header.threads != expected.threads)
    in.fail("written by a run on " + std::to_string(c.header.threads) + " threads, this run uses " +
            std::to_string(expected.threads));
  if (c.header.scene_hash != expected.scene_hash)
    in.fail("belongs to scene " + in_quotes(c.header.scene_hash) + ", this run's scene is " +
            in_quotes(expected.scene_hash));
  c.payload = file->substr(payload_at, payload_bytes);
  return c;
}

}  // namespace ss
