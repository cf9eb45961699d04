// Bindings of the DEM engine: parameters, walls base class, half-space walls, motion, wear law,
// boundaries and the Simulation with zero-copy numpy views of the particle arrays.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/shared_ptr.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#include <stdexcept>

#include "bind_stats.h"
#include "bind_util.h"
#include "core/contact_limits.h"
#include "core/half_space_wall.h"
#include "core/simulation.h"

#include "bind_prelude.h"

namespace {

using Column = nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;

// Contact constants, collision times and time-step limits (core/contact_limits.h): numbers only;
// tetwear.model.stability turns them into messages.
void bind_contact_limits(nb::module_& m) {
  m.attr("DEFAULT_DT_FRACTION") = kDefaultDtFraction;
  m.attr("ENERGY_TOLERANCE") = kEnergyTolerance;
  m.attr("ONSET_PHASES") = kOnsetPhases;

  nb::class_<ContactConstants>(m, "ContactConstants", "per-scene constants of the contact laws")
      .def_ro("k_per_mass", &ContactConstants::k_per_mass)
      .def_ro("c_per_mass", &ContactConstants::c_per_mass)
      .def_ro("k_ref", &ContactConstants::k_ref)
      .def_ro("c_ref", &ContactConstants::c_ref)
      .def_ro("e_star", &ContactConstants::e_star)
      .def_ro("g_star", &ContactConstants::g_star)
      .def_ro("damping_factor", &ContactConstants::damping_factor);
  m.def("contact_constants", &contact_constants, "params"_a);
  m.def("hertz_effective_modulus", &hertz_effective_modulus, "params"_a, "E* (Pa) of two like spheres");
  m.def("mindlin_effective_shear_modulus", &mindlin_effective_shear_modulus, "params"_a,
        "G* (Pa) of two like spheres");
  m.def("linear_coefficients", [](double tc, double e, double m_eff) {
    double k, c;
    linear_coefficients(tc, e, m_eff, k, c);
    return std::make_pair(k, c);
  }, "collision_time_s"_a, "restitution"_a, "eff_mass_kg"_a, "(k N/m, c N s/m) of the linear law");

  nb::class_<SphereContact>(m, "SphereContact", "a sphere on a wall (pair False) or on an equal sphere")
      .def(nb::init<double, double, bool>(), "radius_m"_a, "density_kg_m3"_a, "pair"_a = false)
      .def_ro("radius_m", &SphereContact::radius_m)
      .def_ro("density_kg_m3", &SphereContact::density_kg_m3)
      .def_ro("pair", &SphereContact::pair)
      .def_prop_ro("mass_kg", &SphereContact::mass_kg)
      .def_prop_ro("inertia_kg_m2", &SphereContact::inertia_kg_m2)
      .def_prop_ro("eff_mass_kg", &SphereContact::eff_mass_kg)
      .def_prop_ro("eff_radius_m", &SphereContact::eff_radius_m)
      .def_prop_ro("crossing_overlap_m", &SphereContact::crossing_overlap_m);
  nb::enum_<LimitingSpring>(m, "LimitingSpring")
      .value("normal", LimitingSpring::Normal)
      .value("tangential_rolling", LimitingSpring::TangentialRolling)
      .value("torsion", LimitingSpring::Torsion);
  nb::class_<StabilityLimit>(m, "StabilityLimit")
      .def_ro("dt_s", &StabilityLimit::dt_s)
      .def_ro("spring", &StabilityLimit::spring);

  m.def("collision_time_at", &collision_time_at, "params"_a, "eff_mass_kg"_a, "eff_radius_m"_a, "speed_m_s"_a);
  m.def("impact_overlap", &impact_overlap, "params"_a, "eff_mass_kg"_a, "eff_radius_m"_a, "speed_m_s"_a);
  m.def("impact_overlaps", [](const ContactParams& p, Column m_eff, Column r_eff, Column v) {
    if (m_eff.shape(0) != r_eff.shape(0) || m_eff.shape(0) != v.shape(0))
      throw std::invalid_argument("impact_overlaps: the three arrays must have one length");
    std::vector<double> out(m_eff.shape(0));
    for (size_t i = 0; i < out.size(); ++i) out[i] = impact_overlap(p, m_eff(i), r_eff(i), v(i));
    return twpy::copy1(out);
  }, "params"_a, "eff_mass_kg"_a, "eff_radius_m"_a, "speed_m_s"_a, "impact_overlap elementwise");
  m.def("stability_limit", &stability_limit, "params"_a, "contact"_a, "speed_m_s"_a);
  m.def("is_stable", &is_stable, "params"_a, "contact"_a, "dt"_a, "speed_m_s"_a);
  m.def("replay_restitution", [](const ContactParams& p, const SphereContact& c, double dt, double v, int phases) {
    return twpy::copy1(replay_restitution(p, c, dt, v, phases));
  }, "params"_a, "contact"_a, "dt"_a, "speed_m_s"_a, "phases"_a = kOnsetPhases);
  m.def("energy_safe", &energy_safe, "params"_a, "contact"_a, "dt"_a, "speed_m_s"_a);
  m.def("energy_safe_limit", &energy_safe_limit, "params"_a, "contact"_a, "speed_m_s"_a);
}

}  // namespace

void bind_core(nb::module_& m) {
  using SS = StepStats;
  twpy::bind_stats(m, "StepStats", "statistics of the simulation after the last step",
      TWPY_STATS_FIELD(SS, time), TWPY_STATS_FIELD(SS, step), TWPY_STATS_FIELD(SS, particles),
      TWPY_STATS_FIELD(SS, kinetic_energy), TWPY_STATS_FIELD(SS, potential_energy),
      TWPY_STATS_FIELD(SS, elastic_energy), TWPY_STATS_FIELD(SS, particle_contacts),
      TWPY_STATS_FIELD(SS, wall_contacts), TWPY_STATS_FIELD(SS, total_debris_m3),
      TWPY_STATS_FIELD(SS, deleted_particles));

  nb::enum_<NormalModel>(m, "NormalModel")
      .value("linear", NormalModel::LinearSpringDashpot)
      .value("hertz_mindlin", NormalModel::HertzMindlin);
  nb::enum_<LinearScaling>(m, "LinearScaling")
      .value("reference", LinearScaling::Reference)
      .value("per_contact", LinearScaling::PerContact);

  nb::class_<ContactParams>(m, "ContactParams")
      .def(nb::init<>())
      .def_rw("normal_model", &ContactParams::normal_model)
      .def_rw("collision_time_s", &ContactParams::collision_time_s)
      .def_rw("restitution", &ContactParams::restitution)
      .def_rw("linear_scaling", &ContactParams::linear_scaling)
      .def_rw("reference_mass_kg", &ContactParams::reference_mass_kg)
      .def_rw("youngs_modulus_pa", &ContactParams::youngs_modulus_pa)
      .def_rw("poisson_ratio", &ContactParams::poisson_ratio)
      .def_rw("hertz_reference_speed_m_s", &ContactParams::hertz_reference_speed_m_s)
      .def_rw("sliding_friction", &ContactParams::sliding_friction)
      .def_rw("tangential_stiffness_ratio", &ContactParams::tangential_stiffness_ratio)
      .def_rw("tangential_damping_ratio", &ContactParams::tangential_damping_ratio)
      .def_rw("rolling_friction", &ContactParams::rolling_friction)
      .def_rw("rolling_stiffness_ratio", &ContactParams::rolling_stiffness_ratio)
      .def_rw("rolling_damping_ratio", &ContactParams::rolling_damping_ratio)
      .def_rw("torsion_friction", &ContactParams::torsion_friction)
      .def_rw("torsion_stiffness_ratio", &ContactParams::torsion_stiffness_ratio)
      .def_rw("torsion_damping_ratio", &ContactParams::torsion_damping_ratio)
      .def("validate", &ContactParams::validate)
      .def("collision_time", &ContactParams::collision_time, "eff_mass"_a, "eff_radius"_a);
  bind_contact_limits(m);

  nb::class_<SimulationParams>(m, "SimulationParams")
      .def(nb::init<>())
      .def_rw("dt_s", &SimulationParams::dt_s)
      .def_prop_rw("gravity", [](const SimulationParams& p) { return arr(p.gravity); },
                   [](SimulationParams& p, Arr3 g) { p.gravity = vec(g); })
      .def_rw("contact", &SimulationParams::contact)
      .def_rw("skin_m", &SimulationParams::skin_m)
      .def_rw("threads", &SimulationParams::threads);

  nb::class_<Motion>(m, "Motion")
      .def("__init__",
           [](Motion* self, Arr3 direction, const std::string& law, double amplitude_m, double frequency_hz,
              double speed_m_s, double return_phase_rad, Arr3 centre, Arr3 axis, double angular_speed_rad_s,
              double initial_angle_rad) {
             new (self) Motion();
             Vec3 d = vec(direction), a = vec(axis);
             if (!(d.norm() > 0)) throw std::invalid_argument("motion.direction: expected a non-zero vector");
             if (!(a.norm() > 0)) throw std::invalid_argument("motion.axis: expected a non-zero vector");
             self->direction = d.normalized();
             self->law = make_translation_law(law, amplitude_m, frequency_hz, speed_m_s, return_phase_rad);
             self->centre = vec(centre);
             self->axis = a.normalized();
             self->angular_speed_rad_s = angular_speed_rad_s;
             self->initial_angle_rad = initial_angle_rad;
           },
           "direction"_a = Arr3{1, 0, 0}, "law"_a = "none", "amplitude_m"_a = 0.0, "frequency_hz"_a = 0.0,
           "speed_m_s"_a = 0.0, "return_phase_rad"_a = 0.0, "centre"_a = Arr3{0, 0, 0},
           "axis"_a = Arr3{0, 0, 1}, "angular_speed_rad_s"_a = 0.0, "initial_angle_rad"_a = 0.0)
      .def("pose", [](const Motion& mo, double t) {
        const Pose p = mo.pose(t);
        return nb::make_tuple(arr(p.translation), arr(p.velocity));
      }, "t"_a, "translation and velocity at time t");

  nb::class_<Wall>(m, "Wall")
      .def_prop_ro("kind", &Wall::kind)
      .def("set_motion", &Wall::set_motion, "motion"_a)
      .def("set_body_frame",
           [](Wall& w, const std::array<Arr3, 3>& rotation, Arr3 centre) {
             BodyFrame f;
             for (int i = 0; i < 3; ++i)
               for (int j = 0; j < 3; ++j) f.rotation(i, j) = rotation[i][j];
             if (!((f.rotation.transpose() * f.rotation - Mat3::Identity()).norm() < 1e-12) ||
                 !(f.rotation.determinant() > 0.0))
               throw std::invalid_argument("body frame: the rotation must be a proper orthogonal 3x3 matrix");
             f.centre = vec(centre);
             w.set_body_frame(f);
           },
           "rotation"_a, "centre"_a,
           "the body frame in the rest frame: x_rest = centre + rotation (x_body - centre); rotation as 3 rows")
      .def("set_time", &Wall::set_time, "t"_a)
      .def_prop_ro("wearable", &Wall::wearable)
      .def("touches", [](const Wall& w, Arr3 x, double r) {
        std::vector<WallTouch> t;
        w.touches(vec(x), r, t);
        nb::list out;
        for (auto& c : t)
          out.append(twpy::make_dict({{"point", nb::cast(arr(c.point))}, {"normal", nb::cast(arr(c.normal))}, {"overlap", nb::cast(c.overlap)}, {"feature", nb::cast(c.feature)}}));
        return out;
      }, "x"_a, "r"_a, "contact patches of a sphere (world frame), one per patch")
      .def("surface", [](const Wall& w) {
        std::vector<Vec3> v;
        std::vector<Vec3i> t;
        w.surface(v, t);
        return nb::make_tuple(twpy::copy3(v), twpy::copy_tris(t));
      }, "the wall surface in its current pose: (vertices (V,3), triangles (T,3))")
      .def("surface_fields", [](const Wall& w) {
        nb::dict d;
        for (auto& f : w.surface_fields()) d[f.name.c_str()] = twpy::copy1(f.values);
        return d;
      }, "per-triangle fields of the surface, name -> (T,) array");

  nb::class_<HalfSpaceWall, Wall>(m, "HalfSpaceWall")
      .def("__init__", [](HalfSpaceWall* self, const std::vector<std::pair<Arr3, double>>& faces) {
        std::vector<HalfSpace> f;
        for (auto& [n, c] : faces) f.push_back({vec(n), c});
        new (self) HalfSpaceWall(std::move(f));
      }, "faces"_a, "solid = intersection of {x : n . x <= c} for (n, c) in faces (n outward)")
      .def("set_display_box", [](HalfSpaceWall& w, Arr3 lo, Arr3 hi) { w.set_display_box(vec(lo), vec(hi)); });

  nb::class_<WearLaw>(m, "WearLaw").def_prop_ro("name", &WearLaw::name);
  nb::class_<ArchardWear, WearLaw>(m, "ArchardWear")
      .def("__init__", [](ArchardWear* self, double k, double h, double a) {
        auto law = make_wear_law("archard", k, h, a);
        new (self) ArchardWear(*static_cast<ArchardWear*>(law.get()));
      }, "coefficient"_a = 1e-6, "hardness_pa"_a = 1.0, "acceleration"_a = 1.0)
      .def_rw("coefficient", &ArchardWear::coefficient)
      .def_rw("hardness_pa", &ArchardWear::hardness_pa)
      .def_rw("acceleration", &ArchardWear::acceleration);

  nb::class_<BoxInserter>(m, "BoxInserter")
      .def("__init__",
           [](BoxInserter* self, Arr3 lo, Arr3 hi, double rmin, double rmax, double density, double rate,
              int64_t max_particles, uint64_t seed, Arr3 v0, int attempts, int max_failed, bool centres_in_box) {
             new (self) BoxInserter();
             if (!(rmin > 0) || !(rmax >= rmin)) throw std::invalid_argument("insert radius range: expected 0 < radius_min_m <= radius_max_m");
             if (!(density > 0)) throw std::invalid_argument("insert density_kg_m3: expected > 0");
             if (rate < 0) throw std::invalid_argument("insert rate_per_s: expected >= 0");
             self->lo = vec(lo);
             self->hi = vec(hi);
             self->radius_min_m = rmin;
             self->radius_max_m = rmax;
             self->density_kg_m3 = density;
             self->rate_per_s = rate;
             self->max_particles = max_particles;
             self->seed = seed;
             self->initial_velocity = vec(v0);
             self->attempts_per_step = attempts;
             self->max_failed = max_failed;
             self->centres_in_box = centres_in_box;
           },
           "lo"_a, "hi"_a, "radius_min_m"_a, "radius_max_m"_a, "density_kg_m3"_a, "rate_per_s"_a = 0.0,
           "max_particles"_a = -1, "seed"_a = 1, "initial_velocity"_a = Arr3{0, 0, 0}, "attempts_per_step"_a = 100,
           "max_failed"_a = -1, "centres_in_box"_a = false)
      .def_ro("inserted", &BoxInserter::inserted);

  nb::class_<Particles>(m, "Particles")
      .def("__len__", &Particles::size)
      .def_prop_ro("position", [](nb::pointer_and_handle<Particles> p) { return twpy::view3(p.p->position, p.h); })
      .def_prop_ro("velocity", [](nb::pointer_and_handle<Particles> p) { return twpy::view3(p.p->velocity, p.h); })
      .def_prop_ro("omega", [](nb::pointer_and_handle<Particles> p) { return twpy::view3(p.p->omega, p.h); })
      .def_prop_ro("force", [](nb::pointer_and_handle<Particles> p) { return twpy::view3(p.p->force, p.h); })
      .def_prop_ro("torque", [](nb::pointer_and_handle<Particles> p) { return twpy::view3(p.p->torque, p.h); })
      .def_prop_ro("radius", [](nb::pointer_and_handle<Particles> p) { return twpy::view1(p.p->radius, p.h); })
      .def_prop_ro("mass", [](nb::pointer_and_handle<Particles> p) { return twpy::view1(p.p->mass, p.h); })
      .def_prop_ro("inertia", [](nb::pointer_and_handle<Particles> p) { return twpy::view1(p.p->inertia, p.h); })
      .def_prop_ro("id", [](nb::pointer_and_handle<Particles> p) { return twpy::view1(p.p->id, p.h); })
      .def_prop_ro("fixed", [](nb::pointer_and_handle<Particles> p) { return twpy::view1(p.p->fixed, p.h); });

  nb::class_<Simulation>(m, "Simulation")
      .def(nb::init<SimulationParams>(), "params"_a)
      .def_prop_ro("particles", [](Simulation& s) -> Particles& { return s.particles(); },
                   nb::rv_policy::reference_internal,
                   "particle arrays (numpy views, valid until the particle count changes)")
      .def("add_particle", [](Simulation& s, Arr3 x, double r, double rho, Arr3 v) {
        return s.add_particle(vec(x), r, rho, vec(v));
      }, "x"_a, "radius"_a, "density"_a, "v"_a = Arr3{0, 0, 0})
      .def("add_wall", &Simulation::add_wall, "wall"_a)
      .def_prop_ro("walls", &Simulation::walls)
      .def("add_inserter", &Simulation::add_inserter, "inserter"_a)
      .def("add_deletion", [](Simulation& s, Arr3 n, double c) {
        DeletionHalfSpace d;
        const Vec3 nn = vec(n);
        if (!(nn.norm() > 0)) throw std::invalid_argument("deletion normal: expected a non-zero vector");
        d.normal = nn / nn.norm();
        d.offset = c / nn.norm();
        s.add_deletion(d);
      }, "normal"_a, "offset"_a, "particles with normal . x > offset are removed")
      .def("set_periodic", &Simulation::set_periodic, "axis"_a, "lo"_a, "hi"_a)
      .def("set_wear_law", &Simulation::set_wear_law, "law"_a)
      .def("set_threads", &Simulation::set_threads, "threads"_a)
      .def("step", &Simulation::step, nb::call_guard<nb::gil_scoped_release>())
      .def("run_steps", &Simulation::run_steps, "count"_a, nb::call_guard<nb::gil_scoped_release>())
      .def("run_until", &Simulation::run_until, "t_end"_a, nb::call_guard<nb::gil_scoped_release>())
      .def_prop_ro("time", &Simulation::time)
      .def_prop_ro("step_count", &Simulation::step_count)
      .def_prop_ro("dt", &Simulation::dt)
      .def_prop_ro("total_debris", &Simulation::total_debris)
      .def_prop_ro("deleted_particles", &Simulation::deleted_particles)
      .def_prop_ro("neighbor_builds", &Simulation::neighbors_builds)
      .def_prop_ro("wall_candidate_builds", &Simulation::wall_candidate_builds)
      .def("collision_time_for", &Simulation::collision_time_for, "radius"_a, "density"_a)
      .def("wall_force", [](const Simulation& s, int w) { return arr(s.wall_force(w)); }, "wall"_a)
      .def("wall_torque", [](const Simulation& s, int w) { return arr(s.wall_torque(w)); }, "wall"_a,
           "torque of the particles on wall w about the world origin (N m) at the last force evaluation")
      .def("stats", &Simulation::stats, "the step's statistics (StepStats; tetwear.run.output names its stats.csv columns)")
      .def("wall_contacts", [](const Simulation& s) {
        const auto& r = s.wall_contacts();
        std::vector<int64_t> wall, feature, pid;
        std::vector<Vec3> point, normal;
        std::vector<double> fn, vt, dt;
        for (auto& c : r) {
          wall.push_back(c.wall);
          feature.push_back(c.feature);
          pid.push_back(c.particle_id);
          point.push_back(c.point_body);
          normal.push_back(c.normal_body);
          fn.push_back(c.normal_force);
          vt.push_back(c.tangential_speed);
          dt.push_back(c.dt);
        }
        return twpy::make_dict({{"wall", nb::cast(twpy::copy1(wall))}, {"feature", nb::cast(twpy::copy1(feature))}, {"particle_id", nb::cast(twpy::copy1(pid))}, {"point_body", nb::cast(twpy::copy3(point))}, {"normal_body", nb::cast(twpy::copy3(normal))}, {"normal_force", nb::cast(twpy::copy1(fn))}, {"tangential_speed", nb::cast(twpy::copy1(vt))}, {"dt", nb::cast(twpy::copy1(dt))}});
      }, "wall contacts of the last step that a wear law saw (recorded only for wearable walls)")
      .def("save_state", [](const Simulation& s) {
        const auto b = s.save_state();
        return nb::bytes(b.data(), b.size());
      })
      .def("load_state", [](Simulation& s, nb::bytes b) {
        std::vector<char> v(b.c_str(), b.c_str() + b.size());
        s.load_state(v);
      }, "state"_a);
}
