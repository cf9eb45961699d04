// Bindings of the tetrahedral wall: built from numpy arrays (nodes (N,3) float64, tets (M,4)
// integer, optional anchor/nowear faces (F,3) integer), with its statistics, events, the live
// volume mesh for output, and inspection helpers for tests.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/shared_ptr.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#include <cstdio>
#include <optional>
#include <stdexcept>
#include <string>

#include "bind_stats.h"
#include "bind_util.h"
#include "tetwall/tet/tet_wall.h"

#include "bind_prelude.h"

namespace {

using twpy::Ints2;
using twpy::Points;


std::vector<Vec3> to_points(const Points& a) { return twpy::points_from(a, "TetWall nodes"); }
std::vector<Tet> to_tets(const Ints2& a) { return twpy::index_rows_from<Tet, 4>(a, "TetWall tets"); }
std::vector<Vec3i> to_faces(const std::optional<Ints2>& a, const char* what) {
  if (!a || a->shape(0) == 0) return {};
  return twpy::index_rows_from<Vec3i, 3>(*a, what);
}

nb::ndarray<nb::numpy, int64_t, nb::ndim<2>> copy_tets(const std::vector<Tet>& t) {
  auto* data = new int64_t[4 * t.size() + 1];
  for (size_t i = 0; i < t.size(); ++i)
    for (int k = 0; k < 4; ++k) data[4 * i + k] = t[i][k];
  nb::capsule owner(data, [](void* p) noexcept { delete[] static_cast<int64_t*>(p); });
  size_t shape[2] = {t.size(), 4};
  return nb::ndarray<nb::numpy, int64_t, nb::ndim<2>>(data, 2, shape, owner);
}

// The wall's statistics under their C++ names (bind_stats.h).
void bind_tet_wall_stats(nb::module_& m) {
  using S = TetWallStats;
  twpy::bind_stats(m, "TetWallStats", "statistics of a TetWall (totals since t = 0)",
      TWPY_STATS_FIELD(S, total_debris_m3), TWPY_STATS_FIELD(S, removed_volume_m3),
      TWPY_STATS_FIELD(S, held_debris_m3), TWPY_STATS_FIELD(S, lost_debris_m3),
      TWPY_STATS_FIELD(S, unwearable_debris_m3), TWPY_STATS_FIELD(S, fragment_volume_m3),
      TWPY_STATS_FIELD(S, fragment_debris_m3), TWPY_STATS_FIELD(S, initial_volume_m3),
      TWPY_STATS_FIELD(S, live_volume_m3), TWPY_STATS_FIELD(S, live_elements),
      TWPY_STATS_FIELD(S, removed_elements), TWPY_STATS_FIELD(S, fragment_elements),
      TWPY_STATS_FIELD(S, components), TWPY_STATS_FIELD(S, holes), TWPY_STATS_FIELD(S, cavities),
      TWPY_STATS_FIELD(S, euler_characteristic),
      TWPY_STATS_FIELD(S, updates), TWPY_STATS_FIELD(S, stale_features), TWPY_STATS_FIELD(S, carry_limit_hits),
      TWPY_STATS_FIELD(S, collapse_moves), TWPY_STATS_FIELD(S, collapse_clamps),
      TWPY_STATS_FIELD(S, collapse_rejected_moves), TWPY_STATS_FIELD(S, degenerate_removed),
      TWPY_STATS_FIELD(S, collapse_debt_m3), TWPY_STATS_FIELD(S, extrapolated_debris_m3),
      TWPY_STATS_FIELD(S, update_time_s))
      // Debris received minus every place it went: zero up to rounding (the volume balance).
      .def_prop_ro("balance_residual_m3", [](const S& s) {
        return s.total_debris_m3 - (s.removed_volume_m3 + s.held_debris_m3 + s.lost_debris_m3 +
                                    s.unwearable_debris_m3 + s.fragment_debris_m3);
      });
}

nb::dict timing_dict(const TetWall& w) {
  return twpy::make_dict({{"update_time_s", nb::cast(w.stats().update_time_s)}});
}

nb::dict fragment_dict(const TetFragmentEvent& f, const Pose& pose) {
  return twpy::make_dict({{"time_s", nb::cast(f.time_s)},
                          {"volume_m3", nb::cast(f.volume_m3)},
                          {"debris_m3", nb::cast(f.debris_m3)},
                          {"elements", nb::cast(f.elements)},
                          {"centroid_body", nb::cast(arr(f.centroid))},
                          {"centroid", nb::cast(arr(pose.to_world(f.centroid)))}});
}

nb::dict hole_dict(const TetHoleEvent& h, const Pose& pose) {
  return twpy::make_dict({{"time_s", nb::cast(h.time_s)},
                          {"position_body", nb::cast(arr(h.position))},
                          {"position", nb::cast(arr(pose.to_world(h.position)))},
                          {"holes_after", nb::cast(h.holes_after)},
                          {"number", nb::cast(h.number)},
                          {"elements", nb::cast(h.elements)},
                          {"through", nb::cast(h.through != 0)}});
}

}  // namespace

void bind_tetwall(nb::module_& m) {
  bind_tet_wall_stats(m);
  nb::class_<TetWall, Wall>(m, "TetWall",
                            "Tetrahedral volume wall: elements removed (or collapsed) as Archard debris "
                            "accumulates; exposed surface, fragments and through-holes kept up to date.")
      .def("__init__",
           [](TetWall* self, Points nodes, Ints2 tets, std::optional<Ints2> anchor_faces,
              std::optional<Ints2> nowear_faces, const std::string& mode, int update_interval_steps,
              double collapse_min_volume_fraction, double collapse_move_fraction, double cell_size_m, double patch_angle_rad) {
             TetWallParams p;
             if (mode == "remove") p.mode = TetWallMode::remove;
             else if (mode == "collapse") p.mode = TetWallMode::collapse;
             else throw std::invalid_argument("TetWall mode: expected \"remove\" or \"collapse\", got \"" + mode + "\"");
             p.update_interval_steps = update_interval_steps;
             p.collapse_min_volume_fraction = collapse_min_volume_fraction;
             p.collapse_move_fraction = collapse_move_fraction;
             p.surface.cell_size_m = cell_size_m;
             if (patch_angle_rad >= 0) p.surface.patch_angle_rad = patch_angle_rad;
             new (self) TetWall(to_points(nodes), to_tets(tets), to_faces(anchor_faces, "anchor_faces"),
                                to_faces(nowear_faces, "nowear_faces"), p);
           },
           "nodes"_a, "tets"_a, "anchor_faces"_a = nb::none(), "nowear_faces"_a = nb::none(), "mode"_a = "remove",
           "update_interval_steps"_a = 1, "collapse_min_volume_fraction"_a = 0.05,
           "collapse_move_fraction"_a = 1e-3, "cell_size_m"_a = 0.0,
           "patch_angle_rad"_a = -1.0,
           "nodes (N,3) m, tets (M,4); anchor/nowear faces (F,3) node triples on the boundary; mode "
           "\"remove\" or \"collapse\"; cell_size_m / patch_angle_rad: contact-surface options (0 / <0: defaults)")
      .def_prop_ro("mode", [](const TetWall& w) { return w.params().mode == TetWallMode::collapse ? "collapse" : "remove"; })
      .def_prop_ro("update_interval_steps", [](const TetWall& w) { return w.params().update_interval_steps; })
      .def_prop_ro("collapse_move_fraction", [](const TetWall& w) { return w.params().collapse_move_fraction; })
      .def("deposit",
           [](TetWall& w, int64_t feature, double debris_m3, Arr3 normal_body) {
             WallContactRecord r;
             r.feature = feature;
             r.normal_body = vec(normal_body).normalized();
             w.deposit(r, debris_m3);
           },
           "feature"_a, "debris_m3"_a, "normal_body"_a = Arr3{0, 0, 1},
           "books debris on exposed triangle `feature` (as a contact with that normal would)")
      .def("mark_periodic_cut_faces",
           [](TetWall& w, Arr3 shift, double tol) { return w.mark_periodic_cut_faces(vec(shift), tol); },
           "shift_m"_a, "tolerance_m"_a = 1e-9,
           "marks boundary faces whose translate by +-shift_m (body frame) is another boundary face: "
           "the cut ends of a periodic slice, no side of the real wall; returns how many")
      .def("join_periodic_ends",
           [](TetWall& w, Arr3 shift, double tol) { return w.join_periodic_ends(vec(shift), tol); },
           "shift_m"_a, "tolerance_m"_a = 1e-9,
           "joins the cut ends of a periodic slice (removal mode, before the first update): end faces "
           "exposed only where the tet across the seam is gone, carry across the seam, contacts with "
           "the mesh's images at +-shift_m (body frame); returns how many end faces were paired")
      .def_prop_ro("periodic_ends_joined", &TetWall::periodic_ends_joined,
                   "whether join_periodic_ends paired any end faces")
      .def_prop_ro("periodic_cut_faces", &TetWall::periodic_cut_faces,
                   "how many boundary faces are marked as the cut ends of a periodic slice")
      .def("end_step", &TetWall::end_step, "t"_a, "step"_a, "what the simulation calls after every step")
      .def("update", &TetWall::update, "t"_a, "applies the accumulated debris now")
      .def("stats", &TetWall::stats, "the wall's statistics (TetWallStats; tetwear.run.output names its stats.csv columns)")
      .def("timing", &timing_dict, "measured cost: update_time_s (wall-clock seconds in geometry updates)")
      .def("fragments", [](const TetWall& w) {
        nb::list out;
        for (const auto& f : w.fragments()) out.append(fragment_dict(f, w.pose()));
        return out;
      }, "fragments that fell off: time_s, volume_m3, debris_m3, elements, centroid (world), centroid_body")
      .def("hole_events", [](const TetWall& w) {
        nb::list out;
        for (const auto& h : w.hole_events()) out.append(hole_dict(h, w.pose()));
        return out;
      }, "holes as they opened: time_s, position (world), position_body, holes_after, number, elements, through "
         "(True: the removed space reaches opposite sides of the wall; False: a tunnel on one side)")
      .def("hole_closings", [](const TetWall& w) {
        nb::list out;
        for (const auto& h : w.hole_closings()) out.append(hole_dict(h, w.pose()));
        return out;
      }, "holes that closed again: time_s, position, position_body, holes_after, number (the hole), elements")
      .def("volume", [](const TetWall& w) {
        std::vector<Vec3> nodes;
        std::vector<Tet> tets;
        std::vector<double> frac;
        std::vector<int> ids;
        w.live_tets(nodes, tets, frac, ids);
        nb::dict fields;
        fields["debris_fraction"] = twpy::copy1(frac);
        std::vector<double> idd(ids.begin(), ids.end());
        fields["element"] = twpy::copy1(idd);
        return nb::make_tuple(twpy::copy3(nodes), copy_tets(tets), fields);
      }, "live volume mesh (world frame): (nodes (N,3), live tets (K,4), {debris_fraction, element: (K,)})")
      .def_prop_ro("node_count", &TetWall::node_count)
      .def_prop_ro("element_count", &TetWall::tet_count)
      .def_prop_ro("nodes", [](const TetWall& w) { return twpy::copy3(w.nodes()); }, nb::rv_policy::move, "(N,3) node positions, body frame")
      .def_prop_ro("tets", [](const TetWall& w) { return copy_tets(w.tets()); }, nb::rv_policy::move, "(M,4) all tets, positively numbered")
      .def_prop_ro("alive", [](const TetWall& w) {
        std::vector<uint8_t> a(w.tet_count());
        for (int t = 0; t < w.tet_count(); ++t) a[t] = w.alive(t);
        return twpy::copy1(a);
      }, nb::rv_policy::move, "(M,) 1 for live tets")
      .def_prop_ro("element_volumes", [](const TetWall& w) {
        std::vector<double> v(w.tet_count());
        for (int t = 0; t < w.tet_count(); ++t) v[t] = w.volume(t);
        return twpy::copy1(v);
      }, nb::rv_policy::move, "(M,) current volumes, m^3")
      .def_prop_ro("element_debris", [](const TetWall& w) {
        std::vector<double> v(w.tet_count());
        for (int t = 0; t < w.tet_count(); ++t) v[t] = w.debris(t);
        return twpy::copy1(v);
      }, nb::rv_policy::move, "(M,) debris held by each tet, m^3")
      .def("record_debris_field", &TetWall::record_debris_field, "on"_a,
           "keep per-face-slot sums of contact debris (service-life extrapolation); off by default")
      .def("take_debris_field", [](TetWall& w) {
        const TetWall::DebrisField f = w.take_debris_field();
        return twpy::make_dict({{"volume_m3", nb::cast(twpy::copy1(f.volume_m3))},
                                {"weighted_point", nb::cast(twpy::copy3(f.weighted_point))},
                                {"weighted_inward", nb::cast(twpy::copy3(f.weighted_inward))}});
      }, "the debris field since the last take, per face slot (4 * tet + local face): volume_m3 (4M,), "
         "weighted_point and weighted_inward (4M, 3) (sums of q * contact point and q * inward normal, body frame)")
      .def("extrapolate", [](TetWall& w, const twpy::Values& q, const twpy::Points& inward, double t) {
        w.extrapolate(twpy::values_from(q), twpy::points_from(inward, "inward"), t);
      }, "volume_m3"_a, "inward"_a, "t"_a,
         "books volume_m3[s] on face slot s (through removed tets onto what lies behind when it went) as "
         "extrapolated debris and applies it")
      .def("extrapolation_scale_limit", [](const TetWall& w, const twpy::Values& q, double fraction, double cap) {
        return w.extrapolation_scale_limit(twpy::values_from(q), fraction, cap);
      }, "volume_m3"_a, "fraction"_a, "length_cap_m"_a,
         "largest factor s so that s * volume_m3 advances no exposed face more than fraction * min(element height, cap)")
      .def("extrapolation_allowed_volumes", [](const TetWall& w, const twpy::Values& q, double fraction, double cap) {
        return twpy::copy1(w.extrapolation_allowed_volumes(twpy::values_from(q), fraction, cap));
      }, "volume_m3"_a, "fraction"_a, "length_cap_m"_a,
         "per face slot: fraction * min(element height, cap) * face area where the geometric bound applies, else 0")
      .def("face_of_triangle", [](const TetWall& w, int tri) {
        const int s = w.face_of_triangle(tri);
        return s < 0 ? nb::make_tuple(-1, -1) : nb::make_tuple(s / 4, s % 4);
      }, "tri"_a, "(tet, local face) of an exposed triangle, (-1, -1) if none")
      .def("triangle_of", &TetWall::triangle_of, "tet"_a, "local_face"_a, "exposed triangle id of a face, or -1")
      .def("verify", &TetWall::verify, "embedding"_a = true,
           "rebuilds surface and topology from scratch and compares; \"\" when consistent")
      .def("save_state", [](const TetWall& w) {
        StateWriter sw;
        w.save_state(sw);
        return nb::bytes(sw.data().data(), sw.data().size());
      })
      .def("load_state", [](TetWall& w, nb::bytes b) {
        StateReader r(static_cast<const char*>(b.data()), b.size());
        w.load_state(r);
      }, "state"_a);
}
