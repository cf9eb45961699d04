#pragma once
// Small fixed-size linear algebra used everywhere: Eigen's 3-vectors (three packed doubles, so a
// std::vector<Vec3> is an (N,3) C-contiguous array that numpy can view without a copy).
#include <Eigen/Core>
#include <Eigen/Geometry>

namespace tw {
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Vec3i = Eigen::Vector3i;
static_assert(sizeof(Vec3) == 3 * sizeof(double), "Vec3 must be three packed doubles");

// u x v written out. GCC 12 keeps Eigen's cross() of two expressions (`(b - a).cross(c - a)`) out of
// line, a call with spilled operands in the innermost loops (the thesis measure, record refreshes).
// The same products and differences in the same order as Eigen's MatrixBase::cross, so the result
// is bit for bit Eigen's (the build never contracts into FMA).
[[gnu::always_inline]] inline Vec3 cross(const Vec3& u, const Vec3& v) {
  return Vec3(u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]);
}
}  // namespace tw
