#include "neighbor_list.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace tw {

void NeighborList::set_springs(bool sliding_law, bool rolling_law, bool torsion_law) {
  has_sliding_ = sliding_law;
  has_rolling_ = rolling_law;
  has_torsion_ = torsion_law;
  size_springs(partner.size());
}

void NeighborList::size_springs(size_t n) {
  sliding.assign(has_sliding_ ? n : 0, Vec3::Zero());
  rolling.assign(has_rolling_ ? n : 0, Vec3::Zero());
  torsion.assign(has_torsion_ ? n : 0, 0.0);
}

bool NeighborList::needs_rebuild(const Particles& p, const PeriodicAxes& periodic) const {
  if (!valid_ || p.size() != ref_position_.size()) return true;
  const double limit2 = 0.25 * skin * skin;
  const size_t n = p.size();
  int rebuild = 0;
#pragma omp parallel for schedule(static) reduction(| : rebuild)
  for (size_t i = 0; i < n; ++i) {
    const Vec3 d = periodic.any() ? periodic.wrap_delta(p.position[i] - ref_position_[i])
                                  : Vec3(p.position[i] - ref_position_[i]);
    if (d.squaredNorm() > limit2) rebuild |= 1;
  }
  return rebuild != 0;
}

namespace {

struct CellGrid {
  Vec3 lo;
  Vec3 inv_size;
  std::array<int, 3> dims{1, 1, 1};
  std::array<bool, 3> wrap{false, false, false};

  int coord(double x, int a) const {
    int c = static_cast<int>(std::floor((x - lo[a]) * inv_size[a]));
    if (wrap[a]) {
      c %= dims[a];
      if (c < 0) c += dims[a];
    }
    return std::clamp(c, 0, dims[a] - 1);
  }
  size_t index(int cx, int cy, int cz) const {
    return (static_cast<size_t>(cz) * dims[1] + cy) * dims[0] + cx;
  }
};

CellGrid make_grid(const Particles& p, const PeriodicAxes& periodic, double cell_min) {
  CellGrid g;
  Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity());
  Vec3 hi = -lo;
  for (const auto& x : p.position) {
    lo = lo.cwiseMin(x);
    hi = hi.cwiseMax(x);
  }
  // Cap the number of cells near a few per particle so one stray particle far away cannot blow up
  // memory: cells then simply grow.
  const double max_cells = std::max<double>(64.0, 4.0 * static_cast<double>(p.size()));
  Vec3 size;
  for (int a = 0; a < 3; ++a) {
    if (periodic.periodic[a]) {
      lo[a] = periodic.lo[a];
      hi[a] = periodic.hi[a];
      const double L = hi[a] - lo[a];
      g.dims[a] = std::max(1, static_cast<int>(std::floor(L / cell_min)));
      g.wrap[a] = true;
      size[a] = L / g.dims[a];
    } else {
      const double L = std::max(hi[a] - lo[a], cell_min);
      g.dims[a] = std::max(1, static_cast<int>(std::floor(L / cell_min)));
      size[a] = L / g.dims[a];
    }
  }
  while (static_cast<double>(g.dims[0]) * g.dims[1] * g.dims[2] > max_cells) {
    // Coarsen the axis with the most cells (only non-periodic axes: periodic ones may need their
    // exact cell count for wrapping, but coarsening them too keeps correctness).
    int a = 0;
    for (int b = 1; b < 3; ++b)
      if (g.dims[b] > g.dims[a]) a = b;
    const double L = size[a] * g.dims[a];
    g.dims[a] = std::max(1, g.dims[a] / 2);
    size[a] = L / g.dims[a];
  }
  g.lo = lo;
  for (int a = 0; a < 3; ++a) g.inv_size[a] = 1.0 / size[a];
  return g;
}

}  // namespace

void NeighborList::build(const Particles& p, const PeriodicAxes& periodic) {
  const size_t n = p.size();
  if (n >= std::numeric_limits<uint32_t>::max()) throw std::length_error("too many particles");
  double rmax = 0.0;
  for (double r : p.radius) rmax = std::max(rmax, r);
  const double cutoff = 2.0 * rmax + skin;
  const CellGrid g = make_grid(p, periodic, std::max(cutoff, 1e-12));

  // Counting sort of particles into cells (items of a cell in increasing particle index).
  const size_t ncells = static_cast<size_t>(g.dims[0]) * g.dims[1] * g.dims[2];
  std::vector<uint32_t> cell_of(n);
  cell_start_.assign(ncells + 1, 0);
  for (size_t i = 0; i < n; ++i) {
    const Vec3& x = p.position[i];
    cell_of[i] = static_cast<uint32_t>(g.index(g.coord(x[0], 0), g.coord(x[1], 1), g.coord(x[2], 2)));
    ++cell_start_[cell_of[i] + 1];
  }
  for (size_t c = 0; c < ncells; ++c) cell_start_[c + 1] += cell_start_[c];
  cell_items_.resize(n);
  {
    std::vector<uint32_t> fill(cell_start_.begin(), cell_start_.end() - 1);
    for (size_t i = 0; i < n; ++i) cell_items_[fill[cell_of[i]]++] = static_cast<uint32_t>(i);
  }

  // Neighbour cell offsets per axis, deduplicated when a periodic axis has fewer than 3 cells.
  auto offsets = [&](int a, int c, int* out) {
    int k = 0;
    for (int d = -1; d <= 1; ++d) {
      int cc = c + d;
      if (g.wrap[a]) cc = (cc % g.dims[a] + g.dims[a]) % g.dims[a];
      else if (cc < 0 || cc >= g.dims[a]) continue;
      bool seen = false;
      for (int m = 0; m < k; ++m) seen |= out[m] == cc;
      if (!seen) out[k++] = cc;
    }
    return k;
  };

  // One visit per particle: each block of consecutive particles collects its pairs in its own
  // buffer (sorted per particle), then the blocks are copied into place; no locks, and the list
  // does not depend on the thread count.
  auto visit = [&](size_t i, auto&& emit) {
    const Vec3& x = p.position[i];
    const double ri = p.radius[i];
    int cx[3], cy[3], cz[3];
    const int nx = offsets(0, g.coord(x[0], 0), cx);
    const int ny = offsets(1, g.coord(x[1], 1), cy);
    const int nz = offsets(2, g.coord(x[2], 2), cz);
    for (int a = 0; a < nz; ++a)
      for (int b = 0; b < ny; ++b)
        for (int c = 0; c < nx; ++c) {
          const size_t cell = g.index(cx[c], cy[b], cz[a]);
          for (uint32_t q = cell_start_[cell]; q < cell_start_[cell + 1]; ++q) {
            const uint32_t j = cell_items_[q];
            if (j <= i) continue;
            const Vec3 d = periodic.any() ? periodic.wrap_delta(x - p.position[j]) : Vec3(x - p.position[j]);
            const double reach = ri + p.radius[j] + skin;
            if (d.squaredNorm() < reach * reach) emit(j);
          }
        }
  };
  const int blocks = std::max(1, omp_get_max_threads());
  if (block_pairs_.size() < static_cast<size_t>(blocks)) block_pairs_.resize(blocks);
  auto block_begin = [&](int b) { return n * static_cast<size_t>(b) / static_cast<size_t>(blocks); };
  count_.assign(n, 0);
#pragma omp parallel for schedule(static, 1)
  for (int b = 0; b < blocks; ++b) {
    std::vector<uint32_t>& buf = block_pairs_[b];
    buf.clear();
    for (size_t i = block_begin(b); i < block_begin(b + 1); ++i) {
      const size_t first = buf.size();
      visit(i, [&](uint32_t j) { buf.push_back(j); });
      std::sort(buf.begin() + first, buf.end());
      count_[i] = static_cast<uint32_t>(buf.size() - first);
    }
  }
  std::vector<uint32_t> new_start(n + 1, 0);
  for (size_t i = 0; i < n; ++i) new_start[i + 1] = new_start[i] + count_[i];
  std::vector<uint32_t> new_partner(new_start[n]);
  std::vector<uint8_t> new_touching(new_start[n], 0);
  std::vector<Vec3> new_sliding(has_sliding_ ? new_start[n] : 0, Vec3::Zero());
  std::vector<Vec3> new_rolling(has_rolling_ ? new_start[n] : 0, Vec3::Zero());
  std::vector<double> new_torsion(has_torsion_ ? new_start[n] : 0, 0.0);
  const bool carry = start.size() == n + 1;  // old list refers to the same particles
#pragma omp parallel for schedule(static, 1)
  for (int b = 0; b < blocks; ++b) {
    const std::vector<uint32_t>& buf = block_pairs_[b];
    std::copy(buf.begin(), buf.end(), new_partner.begin() + new_start[block_begin(b)]);
    if (!carry) continue;
    for (size_t i = block_begin(b); i < block_begin(b + 1); ++i) {
      // Merge with the old sorted list of i to carry the springs of persisting pairs.
      uint32_t o = start[i];
      for (uint32_t q = new_start[i]; q < new_start[i + 1]; ++q) {
        while (o < start[i + 1] && partner[o] < new_partner[q]) ++o;
        if (o < start[i + 1] && partner[o] == new_partner[q]) {
          new_touching[q] = touching[o];
          if (has_sliding_) new_sliding[q] = sliding[o];
          if (has_rolling_) new_rolling[q] = rolling[o];
          if (has_torsion_) new_torsion[q] = torsion[o];
        }
      }
    }
  }
  start.swap(new_start);
  partner.swap(new_partner);
  touching.swap(new_touching);
  sliding.swap(new_sliding);
  rolling.swap(new_rolling);
  torsion.swap(new_torsion);

  // Reverse index (pairs where each particle is the partner), in increasing pair order.
  rstart.assign(n + 1, 0);
  for (uint32_t j : partner) ++rstart[j + 1];
  for (size_t i = 0; i < n; ++i) rstart[i + 1] += rstart[i];
  rpair.resize(partner.size());
  {
    std::vector<uint32_t> fill(rstart.begin(), rstart.end() - 1);
    for (uint32_t k = 0; k < partner.size(); ++k) rpair[fill[partner[k]]++] = k;
  }
  fill_reverse_slots();
  ref_position_ = p.position;
  valid_ = true;
  ++builds;
}

void NeighborList::remap(const std::vector<int64_t>& new_index) {
  const size_t n_old = new_index.size();
  if (start.size() != n_old + 1) { valid_ = false; return; }
  size_t n_new = 0;
  for (auto v : new_index) n_new += v >= 0;
  std::vector<uint32_t> ns(n_new + 1, 0), np;
  std::vector<uint8_t> nt;
  std::vector<Vec3> nsl, nro;
  std::vector<double> nto;
  np.reserve(partner.size());
  nt.reserve(partner.size());
  for (size_t i = 0; i < n_old; ++i) {
    if (new_index[i] < 0) continue;
    for (uint32_t k = start[i]; k < start[i + 1]; ++k) {
      const int64_t j = new_index[partner[k]];
      if (j < 0) continue;
      np.push_back(static_cast<uint32_t>(j));
      nt.push_back(touching[k]);
      if (has_sliding_) nsl.push_back(sliding[k]);
      if (has_rolling_) nro.push_back(rolling[k]);
      if (has_torsion_) nto.push_back(torsion[k]);
    }
    ns[new_index[i] + 1] = static_cast<uint32_t>(np.size());
  }
  for (size_t i = 0; i < n_new; ++i) ns[i + 1] = std::max(ns[i + 1], ns[i]);
  start.swap(ns);
  partner.swap(np);
  touching.swap(nt);
  sliding.swap(nsl);
  rolling.swap(nro);
  torsion.swap(nto);
  valid_ = false;  // rebuild (with these histories carried) before the next force evaluation
}

void NeighborList::save_state(StateWriter& w) const {
  w.tag("neighbors-v2");
  w.put(skin);
  w.put(builds);
  w.put(valid_);
  w.put_vector(start);
  w.put_vector(partner);
  w.put_vector(touching);
  w.put_vector(sliding);
  w.put_vector(rolling);
  w.put_vector(torsion);
  w.put_vector(rstart);
  w.put_vector(rpair);
  w.put_vector(ref_position_);
}

void NeighborList::load_state(StateReader& r) {
  r.expect_tag("neighbors-v2");
  skin = r.get<double>();
  builds = r.get<int64_t>();
  valid_ = r.get<bool>();
  r.get_vector(start);
  r.get_vector(partner);
  r.get_vector(touching);
  r.get_vector(sliding);
  r.get_vector(rolling);
  r.get_vector(torsion);
  const size_t np = partner.size();
  if (touching.size() != np || sliding.size() != (has_sliding_ ? np : 0) || rolling.size() != (has_rolling_ ? np : 0) ||
      torsion.size() != (has_torsion_ ? np : 0))
    throw std::runtime_error("checkpoint does not match the scene: its contact springs (sliding, rolling, torsion) "
                             "are not those of the scene's contact law");
  r.get_vector(rstart);
  r.get_vector(rpair);
  r.get_vector(ref_position_);
  if (rpair.size() != np || std::any_of(rpair.begin(), rpair.end(), [np](uint32_t k) { return k >= np; }))
    throw std::runtime_error("checkpoint is damaged: its neighbour list's reverse index does not match its pairs");
  fill_reverse_slots();
}

void NeighborList::fill_reverse_slots() {
  rslot.resize(rpair.size());
  for (uint32_t q = 0; q < rpair.size(); ++q) rslot[rpair[q]] = q;
}

}  // namespace tw
