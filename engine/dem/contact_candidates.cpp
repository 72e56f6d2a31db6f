// Filtering the contact candidates from the neighbour list and carrying their history
// across filters, rebuilds and removals (contact_candidates.hpp).
#include "engine/dem/contact_candidates.hpp"

#include <algorithm>

#include "engine/dem/thread_team.hpp"

namespace ss {

namespace {

// Candidates of one thread's block of rows: partners and history, in row order.
struct CandidateBlock {
  std::vector<int32_t> j;
  std::vector<double> hx, hy, hz;
};

}  // namespace

void ContactCandidates::clear() {
  offset_.clear();
  index_.clear();
  hx_.clear(), hy_.clear(), hz_.clear();
}

int64_t ContactCandidates::filter(const NeighbourList& list, const ParticleStore& p,
                                  const PeriodicBox& box, int threads) {
  const size_t n = p.size();
  const int nt = threads_for(n, threads);
  const bool have_old = offset_.size() == n + 1;
  const int64_t* const nb_off = list.offsets().data();
  const int32_t* const nb_idx = list.partners().data();
  std::vector<int64_t> counts(n, 0);
  std::vector<CandidateBlock> blocks(static_cast<size_t>(nt));
  const double margin = margin_;
  run_team(nt, [&]() {
    const int t = omp_get_thread_num();
    const RowBlock rows = row_block(n, t, nt);
    CandidateBlock& out = blocks[static_cast<size_t>(t)];
    for (size_t i = rows.begin; i < rows.end; ++i) {
      // Both rows are sorted by j: walk the old one alongside.
      int64_t a = have_old ? offset_[i] : 0;
      const int64_t ae = have_old ? offset_[i + 1] : 0;
      const size_t before = out.j.size();
      for (int64_t k = nb_off[i]; k < nb_off[i + 1]; ++k) {
        const int32_t j = nb_idx[static_cast<size_t>(k)];
        const Vec3 d = box.separation(p, i, static_cast<size_t>(j));
        const double cut = p.r[i] + p.r[static_cast<size_t>(j)] + margin;
        if (!(dot(d, d) < cut * cut)) continue;
        while (a < ae && index_[static_cast<size_t>(a)] < j) ++a;
        const bool keep = a < ae && index_[static_cast<size_t>(a)] == j;
        out.j.push_back(j);
        out.hx.push_back(keep ? hx_[static_cast<size_t>(a)] : 0.0);
        out.hy.push_back(keep ? hy_[static_cast<size_t>(a)] : 0.0);
        out.hz.push_back(keep ? hz_[static_cast<size_t>(a)] : 0.0);
      }
      counts[i] = static_cast<int64_t>(out.j.size() - before);
    }
  });
  std::vector<int64_t> off(n + 1, 0);
  int64_t longest_row = 0;
  for (size_t i = 0; i < n; ++i)
    off[i + 1] = off[i] + counts[i], longest_row = std::max(longest_row, counts[i]);
  const size_t total = static_cast<size_t>(off[n]);
  std::vector<int32_t> idx;
  std::vector<double> hx, hy, hz;
  idx.reserve(total);
  hx.reserve(total), hy.reserve(total), hz.reserve(total);
  for (const CandidateBlock& blk : blocks) {
    idx.insert(idx.end(), blk.j.begin(), blk.j.end());
    hx.insert(hx.end(), blk.hx.begin(), blk.hx.end());
    hy.insert(hy.end(), blk.hy.begin(), blk.hy.end());
    hz.insert(hz.end(), blk.hz.begin(), blk.hz.end());
  }
  offset_ = std::move(off);
  index_ = std::move(idx);
  hx_ = std::move(hx), hy_ = std::move(hy), hz_ = std::move(hz);
  moved_ = 0;
  ++filters_;
  return longest_row;
}

void ContactCandidates::remap(const std::vector<int64_t>& new_index, size_t kept) {
  std::vector<int64_t> off(kept + 1, 0);
  std::vector<int32_t> idx;
  std::vector<double> hx, hy, hz;
  for (size_t i = 0; i < new_index.size(); ++i) {
    if (new_index[i] < 0) continue;
    for (int64_t k = offset_[i]; k < offset_[i + 1]; ++k) {
      const int64_t j = new_index[static_cast<size_t>(index_[static_cast<size_t>(k)])];
      if (j < 0) continue;
      idx.push_back(static_cast<int32_t>(j));
      hx.push_back(hx_[static_cast<size_t>(k)]), hy.push_back(hy_[static_cast<size_t>(k)]),
          hz.push_back(hz_[static_cast<size_t>(k)]);
    }
    off[static_cast<size_t>(new_index[i]) + 1] = static_cast<int64_t>(idx.size());
  }
  offset_ = std::move(off), index_ = std::move(idx);
  hx_ = std::move(hx), hy_ = std::move(hy), hz_ = std::move(hz);
}

size_t ContactCandidates::bytes() const {
  size_t b = offset_.capacity() * sizeof(int64_t) + index_.capacity() * sizeof(int32_t);
  for (const auto* v : {&hx_, &hy_, &hz_}) b += v->capacity() * sizeof(double);
  return b;
}

}  // namespace ss
