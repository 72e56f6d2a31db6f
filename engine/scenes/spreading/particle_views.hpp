#pragma once
// Particle views for the analysis functions (which take structure-of-arrays views): of the
// whole system, and of a subset copied into arrays of its own.
#include <cstddef>
#include <vector>

#include "engine/analysis/bed_metrics.hpp"
#include "engine/dem/system.hpp"

namespace ss {

inline analysis::ParticleView view_of(const ParticleStore& p) {
  return {p.x.data(),  p.y.data(),  p.z.data(),  p.r.data(),  p.size(),   p.vx.data(),
          p.vy.data(), p.vz.data(), p.wx.data(), p.wy.data(), p.wz.data()};
}

// A particle subset with its own arrays.
struct OwnedParticles {
  std::vector<double> x, y, z, r, vx, vy, vz, wx, wy, wz;
  void add(const ParticleStore& p, size_t i) {
    x.push_back(p.x[i]), y.push_back(p.y[i]), z.push_back(p.z[i]), r.push_back(p.r[i]);
    vx.push_back(p.vx[i]), vy.push_back(p.vy[i]), vz.push_back(p.vz[i]);
    wx.push_back(p.wx[i]), wy.push_back(p.wy[i]), wz.push_back(p.wz[i]);
  }
  size_t size() const { return x.size(); }
  analysis::ParticleView view() const {
    return {x.data(),  y.data(),  z.data(),  r.data(),  x.size(), vx.data(),
            vy.data(), vz.data(), wx.data(), wy.data(), wz.data()};
  }
};

}  // namespace ss
