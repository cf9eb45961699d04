#include "boundaries.h"

#include <sstream>

namespace tw {

void BoxInserter::save_state(StateWriter& w) const {
  w.tag("inserter");
  std::ostringstream s;
  s << rng;  // the standard engines serialise their full state as text
  w.put_string(s.str());
  w.put(owed);
  w.put(inserted);
  w.put(started);
  if (max_failed >= 0) w.put(pending_radius);  // only in that mode: older checkpoints stay readable
}

void BoxInserter::load_state(StateReader& r) {
  r.expect_tag("inserter");
  std::istringstream s(r.get_string());
  s >> rng;
  owed = r.get<double>();
  inserted = r.get<int64_t>();
  started = r.get<bool>();
  if (max_failed >= 0) pending_radius = r.get<double>();
}

}  // namespace tw
