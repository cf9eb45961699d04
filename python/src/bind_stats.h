#pragma once
// Binds a plain statistics struct as a typed, read-only Python object: one attribute per field
// under its C++ name (a misspelt name raises AttributeError), == field by field, as_dict() in
// declaration order, and a repr. The field list is written once, at the bind_stats call.
#include <nanobind/nanobind.h>

#include <string>

namespace twpy {

template <class S, class T>
struct StatsField {
  const char* name;
  T S::*member;
};
template <class S, class T>
StatsField<S, T> stats_field(const char* name, T S::*member) { return {name, member}; }
#define TWPY_STATS_FIELD(S, name) ::twpy::stats_field(#name, &S::name)

template <class S, class... T>
nanobind::class_<S> bind_stats(nanobind::handle scope, const char* name, const char* doc, StatsField<S, T>... f) {
  namespace nb = nanobind;
  nb::class_<S> c(scope, name, doc);
  (c.def_ro(f.name, f.member), ...);
  c.def("as_dict", [f...](const S& s) {
    nb::dict d;
    ((d[f.name] = nb::cast(s.*(f.member))), ...);
    return d;
  }, "field name -> value, in declaration order");
  c.def("__eq__", [f...](const S& a, const S& b) { return ((a.*(f.member) == b.*(f.member)) && ...); });
  c.def("__repr__", [name, f...](const S& s) {
    std::string out = std::string(name) + "(";
    bool first = true;
    ((out += (first ? "" : ", ") + std::string(f.name) + "=" +
             nb::cast<std::string>(nb::repr(nb::cast(s.*(f.member)))),
      first = false), ...);
    return out + ")";
  });
  return c;
}

}  // namespace twpy
