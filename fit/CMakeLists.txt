# CPU-only fitting library: never includes Vulkan, so it builds and runs anywhere.
add_library(srbf_fit STATIC
  srbf_fit_core.cpp
  env_fit.cpp env_grid.cpp env_pursuit.cpp
  lobe_file.cpp text_io.cpp
  brdf_fit.cpp brdf_lobe_file.cpp lafortune.cpp
)
target_include_directories(srbf_fit PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/.. ${LBFGSPP_INCLUDE_DIR})
target_link_libraries(srbf_fit PUBLIC srbf_shared srbf_io Eigen3::Eigen Threads::Threads)
