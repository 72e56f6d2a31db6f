#pragma once
// Particle storage: one structure of arrays. The per-particle arrays are listed once, in
// SS_PARTICLE_ARRAYS, and every operation over all of them (append, reorder, remove, memory)
// is generated from that list, so a new field is one line here.
#include <cstddef>
#include <cstdint>
#include <vector>

// The load accumulators: force, torque and the rolling-torque capacity
// sum_contacts mu_ro |F_n| R_i of the step. Each thread of the pair pass has its own copy.
#define SS_PARTICLE_LOADS(X) \
  X(double, fx)              \
  X(double, fy)              \
  X(double, fz)              \
  X(double, tx)              \
  X(double, ty)              \
  X(double, tz)              \
  X(double, roll)

// Every per-particle array: X(element type, name).
#define SS_PARTICLE_ARRAYS(X) \
  X(double, x)                \
  X(double, y)                \
  X(double, z)                \
  X(double, vx)               \
  X(double, vy)               \
  X(double, vz)               \
  X(double, wx)               \
  X(double, wy)               \
  X(double, wz)               \
  SS_PARTICLE_LOADS(X)        \
  X(double, r)                \
  X(double, m)                \
  X(double, inv_m)            \
  X(double, inv_I)            \
  X(int64_t, id)              \
  X(uint8_t, kinematic) /* 1: prescribed motion (see System::set_kinematic) */

namespace ss {

#define SS_DECLARE_ARRAY(type, name) std::vector<type> name;
#define SS_VISIT_ARRAY(type, name) f(name);

namespace detail {
// Sum of capacity x element size over the arrays visited by `for_each`.
template <class Arrays>
size_t capacity_bytes(const Arrays& a) {
  size_t b = 0;
  a.for_each([&](const auto& v) { b += v.capacity() * sizeof(v[0]); });
  return b;
}
}  // namespace detail

struct ParticleStore {
  SS_PARTICLE_ARRAYS(SS_DECLARE_ARRAY)

  size_t size() const { return x.size(); }

  // Calls f(array) for every per-particle array.
  template <class F>
  void for_each(F&& f) {
    SS_PARTICLE_ARRAYS(SS_VISIT_ARRAY)
  }
  template <class F>
  void for_each(F&& f) const {SS_PARTICLE_ARRAYS(SS_VISIT_ARRAY)}

  // Appends one particle with every field zero; the caller fills it in.
  size_t append_zeroed() {
    for_each([](auto& v) { v.emplace_back(); });
    return size() - 1;
  }
  // Reorders every array: element k becomes the old element order[k].
  void permute(const std::vector<size_t>& order) {
    for_each([&](auto& v) {
      const auto old = v;
      for (size_t k = 0; k < order.size(); ++k) v[k] = old[order[k]];
    });
  }
  // Keeps the particles i with new_index[i] >= 0, at that index (increasing in i); `kept`
  // of them. Capacities are kept.
  void compact(const std::vector<int64_t>& new_index, size_t kept) {
    for_each([&](auto& v) {
      for (size_t i = 0; i < new_index.size(); ++i)
        if (new_index[i] >= 0) v[static_cast<size_t>(new_index[i])] = v[i];
      v.resize(kept);
    });
  }
  size_t bytes() const { return detail::capacity_bytes(*this); }
};

// One thread's private load accumulators (the pair pass, see pair_forces.hpp).
struct LoadBuffer {
  SS_PARTICLE_LOADS(SS_DECLARE_ARRAY)

  template <class F>
  void for_each(F&& f) {
    SS_PARTICLE_LOADS(SS_VISIT_ARRAY)
  }
  template <class F>
  void for_each(F&& f) const {
    SS_PARTICLE_LOADS(SS_VISIT_ARRAY)
  }
  // n zeros in every array.
  void assign_zeros(size_t n) {
    for_each([&](auto& v) { v.assign(n, 0.0); });
  }
  size_t bytes() const { return detail::capacity_bytes(*this); }
};

// Raw pointers to the load arrays of a ParticleStore or a LoadBuffer, for the kernels.
struct LoadPointers {
#define SS_DECLARE_POINTER(type, name) type* name;
  SS_PARTICLE_LOADS(SS_DECLARE_POINTER)
#undef SS_DECLARE_POINTER
  template <class Loads>
  static LoadPointers of(Loads& a) {
#define SS_POINTER_OF(type, name) a.name.data(),
    return {SS_PARTICLE_LOADS(SS_POINTER_OF)};
#undef SS_POINTER_OF
  }
};

// Whether a kernel compiled with or without rolling friction uses a load array: the rolling
// capacity is accumulated only with it.
template <bool kRolling>
constexpr bool load_in_use(double* LoadPointers::*array) {
  return kRolling || array != &LoadPointers::roll;
}

#undef SS_DECLARE_ARRAY
#undef SS_VISIT_ARRAY

}  // namespace ss
