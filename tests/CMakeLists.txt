find_package(GTest REQUIRED)

# srbf_test(<name> SOURCES ... LIBS ... LABELS ...): one GoogleTest binary per area, one CTest
# entry. Tests get SRBF_EXE (the command under test), SRBF_SCENES (the bundled data) and
# SRBF_TMP (a scratch folder inside the build tree). Labels (`ctest -L LABEL`): unit (CPU only),
# gpu (runs Vulkan kernels), cli (runs the srbf command), statistical (Monte Carlo
# tests with a stated false-failure probability).
function(srbf_test name)
  cmake_parse_arguments(T "" "TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE GTest::gtest GTest::gtest_main ${T_LIBS})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE
    SRBF_EXE="$<TARGET_FILE:srbf>"
    SRBF_SCENES="${CMAKE_SOURCE_DIR}/scenes"
    SRBF_TMP="${CMAKE_CURRENT_BINARY_DIR}/tmp_${name}")
  add_test(NAME ${name} COMMAND ${name})
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 600)
  endif()
  set_tests_properties(${name} PROPERTIES TIMEOUT ${T_TIMEOUT} LABELS "${T_LABELS}")
endfunction()

srbf_test(test_sg       SOURCES test_sg.cpp       LIBS srbf_shared LABELS unit)
srbf_test(test_gpu      SOURCES test_gpu.cpp      LIBS srbf_gpu LABELS gpu)
srbf_test(test_io       SOURCES test_io.cpp       LIBS srbf_io ${STB_LIBRARY} LABELS unit)
srbf_test(test_cli      SOURCES test_cli.cpp      LIBS srbf_io nlohmann_json::nlohmann_json LABELS cli gpu)
add_dependencies(test_cli srbf)
srbf_test(test_preview   SOURCES test_preview.cpp  LIBS srbf_preview TIMEOUT 300 LABELS gpu cli)
add_dependencies(test_preview srbf)
srbf_test(test_fit      SOURCES test_fit.cpp      LIBS srbf_fit LABELS unit)
srbf_test(test_brdf     SOURCES test_brdf.cpp     LIBS srbf_io srbf_fit LABELS unit)
srbf_test(test_rgl      SOURCES test_rgl.cpp      LIBS srbf_io LABELS unit statistical)
srbf_test(test_trace    SOURCES test_trace.cpp    LIBS srbf_gpu srbf_accel srbf_scene LABELS gpu)
srbf_test(test_scene    SOURCES test_scene.cpp    LIBS srbf_scene nlohmann_json::nlohmann_json ZLIB::ZLIB LABELS unit)
srbf_test(test_render   SOURCES test_render.cpp   LIBS srbf_render LABELS gpu)
srbf_test(test_estimators SOURCES test_estimators.cpp LIBS srbf_render LABELS gpu statistical)
srbf_test(test_brdf_sampling SOURCES test_brdf_sampling.cpp LIBS srbf_render LABELS unit statistical)
srbf_test(test_brdf_fit SOURCES test_brdf_fit.cpp LIBS srbf_fit srbf_io LABELS unit)
srbf_test(test_fuzz SOURCES test_fuzz.cpp LIBS srbf_scene srbf_io srbf_fit LABELS unit fuzz)

# -DSRBF_LIBFUZZER=ON (top-level CMakeLists.txt): one libFuzzer binary per target, fuzz_<target>;
# run e.g. `build-fuzz/tests/fuzz_scene -max_total_time=600 CORPUS_DIR`.
if(SRBF_LIBFUZZER)
  foreach(target scene gltf ply ply_ascii obj exr hdr cornell merl rgl brdf_lobes env_lobes)
    add_executable(fuzz_${target} test_fuzz.cpp)
    target_link_libraries(fuzz_${target} PRIVATE srbf_scene srbf_io srbf_fit)
    target_compile_definitions(fuzz_${target} PRIVATE SRBF_LIBFUZZER SRBF_FUZZ_TARGET="${target}"
      SRBF_SCENES="${CMAKE_SOURCE_DIR}/scenes" SRBF_TMP="${CMAKE_CURRENT_BINARY_DIR}/tmp_fuzz_${target}")
    target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  endforeach()
endif()
