// The checkpoint files of a run (run_checkpoints.hpp): names, schedule, rotation, resume.
#include "engine/scenes/run_checkpoints.hpp"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <vector>

#include "engine/util/clock.hpp"
#include "engine/util/file_io.hpp"
#include "engine/util/sha256.hpp"

namespace ss {

namespace {

constexpr const char* kPrefix = "checkpoint-step-";
constexpr const char* kSuffix = ".ssckpt";

std::string file_name(int64_t step) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%s%015lld%s", kPrefix, static_cast<long long>(step), kSuffix);
  return buf;
}

// The checkpoint files in `dir` (by name), newest (highest step) first.
std::vector<std::string> checkpoint_files(const std::string& dir) {
  std::vector<std::string> names;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec)) {
    const std::string n = e.path().filename().string();
    if (n.size() == file_name(0).size() && n.starts_with(kPrefix) && n.ends_with(kSuffix))
      names.push_back(n);
  }
  std::sort(names.rbegin(), names.rend());  // zero-padded steps: by name is by step
  return names;
}

}  // namespace

std::string checkpoint_scene_hash(const nlohmann::json& scene) {
  return "sha256-" + sha256_hex(scene.dump());
}

RunCheckpoints::RunCheckpoints(const RunOptions& opts)
    : o_(opts.checkpoint),
      header_{"", std::max(1, opts.threads), opts.checkpoint.scene_hash, 0},
      cancel_(opts.cancel),
      on_resumed_(opts.resumed),
      last_time_(monotonic_seconds()) {
  if (!enabled()) return;  // nothing read or written (not even this binary's identity)
  header_.build_id = checkpoint_build_id();
  make_directories(o_.dir);
  // Temporary files of writes that a kill interrupted (write_file_atomic names them
  // NAME.tmp.PID) are never read; remove them.
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(o_.dir, ec)) {
    const std::string n = e.path().filename().string();
    if (n.starts_with(kPrefix) && n.find(std::string(kSuffix) + ".tmp.") != std::string::npos)
      std::filesystem::remove(e.path(), ec);
  }
}

std::optional<Checkpoint> RunCheckpoints::newest() const {
  if (!enabled()) return std::nullopt;
  read_started_ = monotonic_seconds();
  for (const std::string& name : checkpoint_files(o_.dir)) {
    try {
      Checkpoint c = read_checkpoint(o_.dir + "/" + name, header_);
      std::cerr << "spreadsense: resuming from " << o_.dir << "/" << name << " (step "
                << c.header.step << ")\n";
      return c;
    } catch (const CheckpointError& e) {
      std::cerr << "spreadsense: skipping " << e.what() << "\n";
    }
  }
  return std::nullopt;
}

bool RunCheckpoints::due(int64_t step) const {
  if (o_.every_steps > 0 && step - last_step_ >= o_.every_steps) return true;
  return o_.every_s > 0 && monotonic_seconds() - last_time_ >= o_.every_s;
}

void RunCheckpoints::resumed_at(int64_t step) {
  last_step_ = step;
  written_ = true;
  resumed_from_ = step;
  read_s_ = monotonic_seconds() - read_started_;
  if (on_resumed_) on_resumed_(step);
}

nlohmann::json RunCheckpoints::summary() const {
  nlohmann::json j = {{"written", written_count_},
                      {"write_s", write_s_},
                      {"last_bytes", last_bytes_},
                      {"every_s", o_.every_s},
                      {"every_steps", o_.every_steps}};
  j["resumed_from_step"] = resumed_from_ >= 0 ? nlohmann::json(resumed_from_) : nlohmann::json();
  j["read_s"] = resumed_from_ >= 0 ? nlohmann::json(read_s_) : nlohmann::json();
  return j;
}

double RunCheckpoints::now() { return monotonic_seconds(); }

void RunCheckpoints::write(int64_t step, const std::string& payload, double started) {
  CheckpointHeader h = header_;
  h.step = step;
  write_checkpoint(o_.dir + "/" + file_name(step), h, payload);
  // The new one is complete: keep it and the newest one before it (a fallback should the
  // new one be damaged later); remove the rest, including any of later steps (a resume skipped
  // them as invalid).
  const std::string mine = file_name(step);
  bool kept_previous = false;
  for (const std::string& name : checkpoint_files(o_.dir)) {
    if (name == mine) continue;
    if (name < mine && !kept_previous) {
      kept_previous = true;
      continue;
    }
    std::remove((o_.dir + "/" + name).c_str());
  }
  last_step_ = step;
  last_time_ = monotonic_seconds();
  written_ = true;
  ++written_count_;
  write_s_ += last_time_ - started;
  last_bytes_ = payload.size();
}

}  // namespace ss
