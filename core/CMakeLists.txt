# The DEM engine. No CGAL here: it keeps compile times short (only tetwall/ needs it).
add_library(tetwear_core STATIC
  particles.cpp
  contact_params.cpp
  contact_laws.cpp
  contact_limits.cpp
  motion.cpp
  wear.cpp
  half_space_wall.cpp
  boundaries.cpp
  neighbor_list.cpp
  wall_candidates.cpp
  simulation.cpp
  triangle_geometry.cpp
  triangle_grid.cpp
  triangle_mesh.cpp
  mesh_wall.cpp
  stl_io.cpp
)
target_include_directories(tetwear_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(tetwear_core PUBLIC Eigen3::Eigen OpenMP::OpenMP_CXX PRIVATE tetwear_options)
