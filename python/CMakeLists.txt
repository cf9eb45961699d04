# The nanobind extension tetwear._core. Under scikit-build-core it is installed into the wheel;
# in a plain CMake build it lands in <build>/pkg/tetwear/, which python/tetwear/__init__.py adds to
# the package path (pkgutil.extend_path), so several build folders can coexist.
find_package(Python 3.11 COMPONENTS Interpreter Development.Module REQUIRED)
execute_process(COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT)
find_package(nanobind CONFIG REQUIRED)

# A Release build strips the extension; -DTETWEAR_NOSTRIP=ON keeps its symbols for profilers.
option(TETWEAR_NOSTRIP "Keep the extension's symbols (for perf)" OFF)
set(_nb_strip "")
if(TETWEAR_NOSTRIP)
  set(_nb_strip NOSTRIP)
endif()
nanobind_add_module(_core NB_STATIC ${_nb_strip}
  src/module.cpp
  src/bind_core.cpp
  src/bind_mesh.cpp
  src/bind_tetwall.cpp
  src/bind_surface_wall.cpp
)
target_link_libraries(_core PRIVATE tetwear_core tetwear_tetwall tetwear_options)

if(SKBUILD)
  install(TARGETS _core LIBRARY DESTINATION tetwear)
else()
  set_target_properties(_core PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/pkg/tetwear)
endif()
