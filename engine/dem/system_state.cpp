// The System's checkpoint state (system.hpp save_state / load_state). Everything a step reads
// is saved as it is, lists and history included, so that a restored System's next step does
// the same arithmetic in the same order as the run that wrote it: no list is rebuilt and no
// force is recomputed on restore. Only what follows from the scene (contact constants, the
// kernels) and the pair pass's row plan (made again from the candidates) are derived anew.
#include <algorithm>

#include "engine/dem/checkpoint.hpp"
#include "engine/dem/system.hpp"

namespace ss {

namespace {

// Every particle array with its element size, in order: a payload written with other arrays
// is refused instead of misread.
std::string particle_layout() {
  std::string s;
#define SS_LAYOUT_OF(type, name) s += #name ":" + std::to_string(sizeof(type)) + ",";
  SS_PARTICLE_ARRAYS(SS_LAYOUT_OF)
#undef SS_LAYOUT_OF
  return s;
}

int64_t longest_row(const ContactCandidates& c) {
  int64_t longest = 0;
  const auto& off = c.offsets();
  for (size_t i = 0; i + 1 < off.size(); ++i) longest = std::max(longest, off[i + 1] - off[i]);
  return longest;
}

}  // namespace

template <class Archive, class Self>
void System::state_fields(Archive& a, Self& s) {
  std::string layout = particle_layout();
  a(layout);
  if (layout != particle_layout()) a.fail("particle arrays differ: " + layout);
  s.p_.for_each([&](auto& v) { a(v); });
  uint64_t walls = s.walls_.size();
  a(walls);
  if (walls != s.walls_.size())
    a.fail(std::to_string(walls) + " walls saved, the scene has " +
           std::to_string(s.walls_.size()));
  for (auto& w : s.walls_) {
    std::string name = w.name;
    a(name);
    if (name != w.name)
      a.fail("wall \"" + name + "\" saved where the scene has \"" + w.name + "\"");
    a(w.lo, w.hi, w.velocity, w.active);
  }
  a(s.cfg_.dt, s.cfg_.skin, s.box_, s.time_, s.steps_, s.status_, s.reason_);
  NeighbourList::state_fields(a, s.list_);
  ContactCandidates::state_fields(a, s.candidates_);
  WallCandidates::state_fields(a, s.wall_candidates_);
  ContactMonitor::state_fields(a, s.monitor_);
  PairForces::state_fields(a, s.pair_forces_);
}

void System::save_state(StateWriter& out) const {
  if (!initialized_) out.fail("save_state before the System was initialized");
  state_fields(out, *this);
}

void System::load_state(StateReader& in) {
  if (cfg_.threads < 1) cfg_.threads = 1;
  state_fields(in, *this);
  if (list_.offsets().size() != p_.size() + 1 || candidates_.offsets().size() != p_.size() + 1 ||
      wall_candidates_.size() != walls_.size())
    in.fail("lists do not match the particles and walls saved");
  resolve_effects();
  initialized_ = true;
  pair_forces_.plan(candidates_, longest_row(candidates_), threads_now(), cfg_.threads);
}

}  // namespace ss
