// PeriodicBox: the simulation domain, periodic in x and y with edges length x width,
// open at the top; the bottom is a fixed grain layer or a flat wall at z = 0.
#pragma once

#include <cmath>

#include "solver/vec3.hpp"

namespace saltus::solver {

struct PeriodicBox {
  double length = 0.0;  // x edge (m)
  double width = 0.0;   // y edge (m)
  bool wall_at_bottom = false;  // flat frictional wall at z = 0

  // Wraps a coordinate into [0, edge) and returns the number of edges crossed.
  static int wrap(double& coordinate, double edge) {
    const double shifts = std::floor(coordinate / edge);
    coordinate -= shifts * edge;
    if (coordinate >= edge) coordinate -= edge;  // guards the rounding of -tiny + edge
    return static_cast<int>(shifts);
  }
  // Minimum-image horizontal separation b - a.
  Vec3 separation(const Vec3& a, const Vec3& b) const {
    Vec3 d = b - a;
    d.x -= length * std::round(d.x / length);
    d.y -= width * std::round(d.y / width);
    return d;
  }
};

}  // namespace saltus::solver
