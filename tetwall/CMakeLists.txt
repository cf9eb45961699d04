# Wearable walls, one folder each: tet/ is the tetrahedral volume wall (the product), surface/ the
# triangle-surface wall (the thesis baseline). They share nothing but the engine's Wall interface.
# CGAL stays in few files (each takes ~35 s to compile).
add_library(tetwear_tetwall STATIC
  surface/swept_volume.cpp
  surface/displacement_solvers.cpp
  surface/surface_wall.cpp
  surface/surface_wall_extrapolation.cpp
  tet/tet_mesh.cpp
  tet/tet_wall.cpp
  tet/tet_wall_topology.cpp
  tet/tet_wall_extrapolation.cpp
  tet/tet_wall_periodic.cpp
  tet/removal_strategy.cpp
  tet/collapse_strategy.cpp
  tet/validity_checks.cpp
  tet/clearance.cpp
)
target_include_directories(tetwear_tetwall PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(tetwear_tetwall PUBLIC tetwear_core PRIVATE tetwear_options CGAL::CGAL)
