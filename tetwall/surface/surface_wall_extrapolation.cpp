// Service-life extrapolation on the surface wall (see surface_wall.h): the per-vertex debris field
// of a flow window, and the jump that adds it, scaled, to the pending debris in sub-updates that
// keep the surface from folding.
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "surface_wall.h"

namespace tw {

void SurfaceWall::record_debris_field(bool on) {
  recording_ = on;
  if (on) {
    field_.volume_m3.assign(original_.size(), 0.0);
    field_.vector_m3.assign(original_.size(), Vec3::Zero());
  } else {
    field_ = DebrisField();
  }
}

SurfaceWall::DebrisField SurfaceWall::take_debris_field() {
  if (!recording_) throw std::logic_error("surface wall: take_debris_field() needs record_debris_field(true) first");
  DebrisField out = std::move(field_);
  record_debris_field(true);
  return out;
}

void SurfaceWall::vertex_sizes(const std::vector<int>& vertices, std::vector<double>& area,
                               std::vector<double>& edge) const {
  const std::vector<Vec3>& x = mesh_.vertices();
  area.assign(vertices.size(), 0.0);
  edge.assign(vertices.size(), 0.0);
  for (size_t i = 0; i < vertices.size(); ++i) {
    const int v = vertices[i];
    for (const int* t = adjacency_.begin(v); t != adjacency_.end(v); ++t) {
      const Vec3i& f = triangles_[*t];
      area[i] += 0.5 * (x[f[1]] - x[f[0]]).cross(x[f[2]] - x[f[0]]).norm() / 3.0;
    }
    edge[i] = std::sqrt(shortest_edge2(x, triangles_, adjacency_, v));
  }
}

namespace {
std::vector<int> vertices_with_debris(const SurfaceWall::DebrisField& f, size_t n, const char* what) {
  if (f.volume_m3.size() != n || f.vector_m3.size() != n)
    throw std::invalid_argument(std::string("surface wall: ") + what + " needs one value per vertex (" +
                                std::to_string(n) + "), got " + std::to_string(f.volume_m3.size()));
  std::vector<int> out;
  for (size_t v = 0; v < n; ++v) {
    const double q = f.volume_m3[v];
    if (!(q >= 0.0) || !std::isfinite(q) || !f.vector_m3[v].allFinite())
      throw std::invalid_argument(std::string("surface wall: ") + what + ": debris must be finite and >= 0, got " +
                                  std::to_string(q) + " at vertex " + std::to_string(v));
    if (q > 0.0 || f.vector_m3[v] != Vec3::Zero()) out.push_back(static_cast<int>(v));
  }
  return out;
}
}  // namespace

double SurfaceWall::extrapolation_scale_limit(const DebrisField& rate, double fraction, double length_cap_m) const {
  const std::vector<int> vs = vertices_with_debris(rate, original_.size(), "extrapolation_scale_limit()");
  std::vector<double> area, edge;
  vertex_sizes(vs, area, edge);
  double limit = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < vs.size(); ++i) {
    const double advance = rate.vector_m3[vs[i]].norm() / area[i];  // per unit factor
    if (advance > 0.0 && area[i] > 0.0) limit = std::min(limit, fraction * std::min(edge[i], length_cap_m) / advance);
  }
  return limit;
}

std::vector<double> SurfaceWall::extrapolation_allowed_volumes(const DebrisField& rate, double fraction,
                                                               double length_cap_m) const {
  const std::vector<int> vs = vertices_with_debris(rate, original_.size(), "extrapolation_allowed_volumes()");
  std::vector<double> area, edge;
  vertex_sizes(vs, area, edge);
  std::vector<double> out(original_.size(), 0.0);
  for (size_t i = 0; i < vs.size(); ++i)
    if (rate.vector_m3[vs[i]].norm() > 0.0 && area[i] > 0.0)
      out[vs[i]] = fraction * std::min(edge[i], length_cap_m) * area[i];
  return out;
}

int SurfaceWall::extrapolate(const DebrisField& jump, double time, int64_t step) {
  const std::vector<int> vs = vertices_with_debris(jump, original_.size(), "extrapolate()");
  if (vs.empty()) return 0;
  std::vector<double> area, edge;
  vertex_sizes(vs, area, edge);
  double worst = 0.0;  // largest advance in units of kSubUpdateFraction x shortest edge
  double total = 0.0;
  for (size_t i = 0; i < vs.size(); ++i) {
    total += jump.volume_m3[vs[i]];
    if (area[i] > 0.0) worst = std::max(worst, jump.vector_m3[vs[i]].norm() / area[i] / (kSubUpdateFraction * edge[i]));
  }
  const double need = std::ceil(worst);
  if (!(need <= kMaxSubUpdates))
    throw std::invalid_argument("surface wall: an extrapolation jump would move a vertex " + std::to_string(worst * kSubUpdateFraction) +
                                " times its shortest edge; more than " + std::to_string(kMaxSubUpdates) +
                                " sub-updates: shorten the jump");
  const int n = std::max(1, static_cast<int>(need));
  // Pending contact debris (update interval > 1) goes with the first sub-update.
  for (int k = 0; k < n; ++k) {
    for (int v : vs) add_pending(v, jump.vector_m3[v] / n);
    stats_.debris_pending_m3 += total / n;
    stats_.debris_extrapolated_m3 += total / n;
    update(time, step);
  }
  return n;
}

}  // namespace tw
