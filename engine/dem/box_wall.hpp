#pragma once
// Box walls (plates, the blade, side and end walls) and the closest-point geometry of a
// sphere against one.
#include <algorithm>
#include <cmath>
#include <string>

#include "engine/material.hpp"
#include "engine/vec3.hpp"

namespace ss {

// An axis-aligned box with prescribed translation: plates, the blade, side and end walls.
// Faces, edges and corners contact through the closest point of the box to the sphere.
struct BoxWall {
  std::string name;
  Vec3 lo, hi;
  Vec3 velocity;
  ContactType type = ContactType::PoPl;
  bool has_material = false;  // false: the powder's material
  Material material;
  bool active = true;  // an inactive wall costs nothing (e.g. a blade at rest, far away)
};

// Closest point of an axis-aligned box to p; for a centre inside the box, the nearest face.
// Returns the distance from p to the box surface along n (n points from p into the wall).
inline double box_contact(const Vec3& lo, const Vec3& hi, const Vec3& p, Vec3& n) {
  const Vec3 c{std::clamp(p.x, lo.x, hi.x), std::clamp(p.y, lo.y, hi.y),
               std::clamp(p.z, lo.z, hi.z)};
  const Vec3 d = c - p;
  const double d2 = dot(d, d);
  if (d2 > 0) {
    const double dist = std::sqrt(d2);
    n = d * (1.0 / dist);
    return dist;
  }
  // Centre inside the box: push out through the nearest face (negative distance).
  const double depth[6] = {p.x - lo.x, hi.x - p.x, p.y - lo.y, hi.y - p.y, p.z - lo.z, hi.z - p.z};
  int best = 0;
  for (int k = 1; k < 6; ++k)
    if (depth[k] < depth[best]) best = k;
  const double s = (best % 2 == 0) ? 1.0 : -1.0;  // into the wall
  n = best / 2 == 0 ? Vec3{s, 0, 0} : best / 2 == 1 ? Vec3{0, s, 0} : Vec3{0, 0, s};
  return -depth[best];
}

}  // namespace ss
