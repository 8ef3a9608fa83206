cmake_minimum_required(VERSION 3.25)
project(srbf VERSION 0.1 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
# -Wno-missing-field-initializers: Vulkan structs are zero-filled with the `VkX x{sType}` idiom.
add_compile_options(-Wall -Wextra -Wno-missing-field-initializers)
# GCC 12 warns -Wrestrict inside libstdc++'s std::string operator+ (GCC bug 105329, a false
# positive fixed in GCC 13).
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  add_compile_options(-Wno-restrict)
endif()

# -DSRBF_SANITIZE=ON: AddressSanitizer and UndefinedBehaviorSanitizer in every target
# (tools/test_sanitized.sh builds and runs the tests so).
option(SRBF_SANITIZE "Build with -fsanitize=address,undefined" OFF)
if(SRBF_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
# -DSRBF_LIBFUZZER=ON (clang only: CXX=clang++): the readers' fuzz targets (tests/test_fuzz.cpp)
# as libFuzzer binaries, everything instrumented for coverage and with ASan and UBSan.
option(SRBF_LIBFUZZER "Build tests/test_fuzz.cpp's targets as libFuzzer binaries (clang)" OFF)
if(SRBF_LIBFUZZER)
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# Every dependency is a Debian package; tools/setup.sh installs them.
find_package(Vulkan REQUIRED COMPONENTS glslangValidator)
find_package(glm REQUIRED)
find_package(OpenEXR REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(TinyGLTF REQUIRED)       # libtinygltf-dev (prebuilt; needs nlohmann-json3-dev, libstb-dev)
find_package(tinyobjloader REQUIRED)  # libtinyobjloader-dev: OBJ meshes
find_package(ZLIB REQUIRED)           # zlib1g-dev: .ply.gz and .obj.gz meshes
find_package(Threads REQUIRED)
find_package(embree 3 REQUIRED)        # libembree-dev: the yardstick of `srbf bench rays` only, never the renderer
find_library(STB_LIBRARY stb REQUIRED)   # libstb-dev ships the implementations prebuilt
find_path(STB_INCLUDE_DIR stb_image.h PATH_SUFFIXES stb REQUIRED)
find_path(LBFGSPP_INCLUDE_DIR LBFGSB.h REQUIRED)   # liblbfgspp-dev, header-only
# libglfw3-dev: optional, for `srbf preview` only; without it the command says so and fails.
find_package(glfw3 3.3 QUIET)
if(NOT glfw3_FOUND)
  message(STATUS "GLFW 3 not found: srbf preview will be unavailable (install libglfw3-dev)")
endif()

include(cmake/shaders.cmake)

# The math shared by GLSL and C++ (shaders/lib/*.glsl), as a header-only target.
add_library(srbf_shared INTERFACE)
target_include_directories(srbf_shared INTERFACE ${CMAKE_SOURCE_DIR}/shaders)
target_link_libraries(srbf_shared INTERFACE glm::glm)
target_compile_definitions(srbf_shared INTERFACE GLM_FORCE_XYZW_ONLY)

add_subdirectory(fit)
add_subdirectory(shaders)
add_subdirectory(src)
add_subdirectory(tools)

include(CTest)
if(BUILD_TESTING)
  add_subdirectory(tests)
endif()
