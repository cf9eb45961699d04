#pragma once
// The short names every bind_<area>.cpp uses. Included by those files alone, after their own
// headers (a using-directive in a header is acceptable here: nothing else includes it).
#include "bind_util.h"

namespace nb = nanobind;
using namespace nb::literals;
using namespace tw;
using twpy::Arr3;
using twpy::arr;
using twpy::vec;
