add_library(srbf_io STATIC
  io/image.cpp
  io/atomic_file.cpp
  io/files.cpp
  io/image_compare.cpp
  io/brdf.cpp
  io/rgl_bsdf.cpp
)
target_include_directories(srbf_io PUBLIC ${CMAKE_SOURCE_DIR}/src)
target_include_directories(srbf_io PRIVATE ${STB_INCLUDE_DIR})
target_link_libraries(srbf_io PUBLIC OpenEXR::OpenEXR srbf_shared PRIVATE ${STB_LIBRARY})

add_library(srbf_accel STATIC
  accel/bvh.cpp
)
target_include_directories(srbf_accel PUBLIC ${CMAKE_SOURCE_DIR}/src)
target_link_libraries(srbf_accel PUBLIC srbf_shared)

add_library(srbf_scene STATIC
  scene/scene.cpp
  scene/gltf.cpp
  scene/mesh_file.cpp
  scene/geometry.cpp
)
target_include_directories(srbf_scene PUBLIC ${CMAKE_SOURCE_DIR}/src)
target_link_libraries(srbf_scene PUBLIC glm::glm srbf_io
  PRIVATE TinyGLTF::TinyGLTF tinyobjloader::tinyobjloader ZLIB::ZLIB nlohmann_json::nlohmann_json)

add_library(srbf_gpu STATIC
  gpu/check.cpp
  gpu/context.cpp
  gpu/buffer.cpp
  gpu/kernel.cpp
)
target_include_directories(srbf_gpu PUBLIC ${CMAKE_SOURCE_DIR}/src)
target_link_libraries(srbf_gpu PUBLIC Vulkan::Vulkan srbf_shared srbf_kernels)

add_executable(srbf
  main.cpp
  cmd_info.cpp
  cmd_compare.cpp
  cmd_render.cpp
  cmd_merge.cpp
  cmd_preview.cpp
  render_args.cpp
  cmd_bench_methods.cpp
  cmd_bench.cpp
  cmd_fit.cpp
  cmd_fit_brdf.cpp
  bench/embree_trace.cpp
)
target_link_libraries(srbf PRIVATE srbf_render srbf_gpu srbf_io srbf_fit CLI11::CLI11 nlohmann_json::nlohmann_json)
target_link_libraries(srbf PRIVATE srbf_preview)
target_link_libraries(srbf PRIVATE embree)  # bench/embree_trace.cpp only
set_target_properties(srbf PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
target_compile_definitions(srbf PRIVATE SRBF_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
target_compile_definitions(srbf PRIVATE SRBF_VERSION="${PROJECT_VERSION}" SRBF_BUILD_TYPE="$<IF:$<CONFIG:>,none,$<CONFIG>>")

add_library(srbf_render STATIC
  render/prepared_scene.cpp
  render/renderer.cpp
  render/accumulation.cpp
  render/distribution.cpp
  render/brdf_sampling.cpp
  render/srbf_lobes.cpp
)
target_include_directories(srbf_render PUBLIC ${CMAKE_SOURCE_DIR}/src)
target_link_libraries(srbf_render PUBLIC srbf_gpu srbf_accel srbf_io srbf_scene srbf_fit)

# The preview's display kernel needs no window (tested anywhere); the window needs GLFW.
add_library(srbf_preview STATIC preview/display.cpp)
target_include_directories(srbf_preview PUBLIC ${CMAKE_SOURCE_DIR}/src)
target_link_libraries(srbf_preview PUBLIC srbf_render srbf_gpu)
if(glfw3_FOUND)
  target_sources(srbf_preview PRIVATE preview/preview.cpp)
  target_link_libraries(srbf_preview PRIVATE glfw)
  target_compile_definitions(srbf_preview PUBLIC SRBF_HAVE_GLFW=1)
else()
  target_compile_definitions(srbf_preview PUBLIC SRBF_HAVE_GLFW=0)
endif()
