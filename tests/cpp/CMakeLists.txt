find_package(GTest REQUIRED)
include(GoogleTest)

# One executable per area keeps rebuilds short; each is registered with ctest test by test.
function(tetwear_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE tetwear_core tetwear_tetwall tetwear_options GTest::gtest_main)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

tetwear_test(test_core test_contact_laws.cpp test_engine.cpp)
tetwear_test(test_surface test_surface_wall.cpp)
tetwear_test(test_mesh test_triangle_mesh.cpp test_mesh_wall.cpp)
tetwear_test(test_tetwall test_tet_wall.cpp test_clearance.cpp)
tetwear_test(test_candidates test_wall_candidates.cpp)
tetwear_test(test_extrapolation test_extrapolation.cpp)
