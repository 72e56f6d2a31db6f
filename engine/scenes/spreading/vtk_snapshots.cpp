// Scheduling and writing of the spreading scene's VTK snapshots; see vtk_snapshots.hpp.
#include "engine/scenes/spreading/vtk_snapshots.hpp"

#include <cmath>
#include <cstdio>

#include "engine/util/file_io.hpp"

namespace ss {

VtkSnapshotSchedule::VtkSnapshotSchedule(const std::vector<double>& times_s, double dt,
                                         std::string out_dir)
    : out_dir_(std::move(out_dir)) {
  for (double t : times_s) steps_.push_back(std::llround(t / dt));
  if (!steps_.empty() && !out_dir_.empty())
    make_directories(out_dir_ + "/snapshots");
}

void VtkSnapshotSchedule::take_due(const System& sys) {
  while (next_ < steps_.size() && sys.steps() >= steps_[next_]) {
    if (!out_dir_.empty()) {
      char name[64];
      std::snprintf(name, sizeof name, "particles_%04zu.vtp", next_);
      write_vtp(out_dir_ + "/snapshots/" + name, sys.particles(), sys.time());
      written_.push_back({sys.time(), name});
      write_pvd(out_dir_ + "/snapshots/particles.pvd", written_);
    }
    ++next_;
  }
}

std::optional<int64_t> VtkSnapshotSchedule::next_step_after(int64_t step) const {
  if (next_ >= steps_.size() || steps_[next_] <= step) return std::nullopt;
  return steps_[next_];
}

void VtkSnapshotSchedule::write(Result& res) const {
  if (steps_.empty()) return;
  json snaps = json::array();
  for (const auto& s : written_)
    snaps.push_back({{"t_ms", s.time_s * 1e3}, {"file", "snapshots/" + s.file}});
  res.series["vtk_snapshots"] = snaps;
  if (written_.size() < steps_.size())
    res.series["vtk_snapshots_skipped"] =
        out_dir_.empty() ? "no output directory: snapshots are written only with --out"
                         : "the run ended before the later snapshot times";
}

}  // namespace ss
