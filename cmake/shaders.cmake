# srbf_add_shaders(<target> <file.comp>...)
# Compiles each compute shader to SPIR-V with glslangValidator and wraps it as a C header
# (--vn) holding `const uint32_t kSpv_<name>[]`, so the binary carries its own kernels.
# --depfile records every #include, so editing a header under shaders/lib rebuilds exactly
# the kernels that include it. SPIR-V lives in the build tree only.
function(srbf_add_shaders target)
  set(outputs)
  set(out_dir ${CMAKE_BINARY_DIR}/generated/spv)
  file(MAKE_DIRECTORY ${out_dir})
  foreach(src IN LISTS ARGN)
    srbf_compile_shader(${src} "" "" out)
    list(APPEND outputs ${out})
  endforeach()
  add_custom_target(${target}_build DEPENDS ${outputs})
  add_library(${target} INTERFACE)
  target_include_directories(${target} INTERFACE ${CMAKE_BINARY_DIR}/generated)
  add_dependencies(${target} ${target}_build)
endfunction()

# srbf_add_shader_variants(<target> <suffix> <define> <file.comp>...): the same kernels compiled
# again with -D<define>, as kSpv_<name><suffix> in spv/<name><suffix>.spv.h, part of <target>.
function(srbf_add_shader_variants target suffix define)
  set(outputs)
  foreach(src IN LISTS ARGN)
    srbf_compile_shader(${src} ${suffix} -D${define} out)
    list(APPEND outputs ${out})
  endforeach()
  add_custom_target(${target}${suffix}_build DEPENDS ${outputs})
  add_dependencies(${target} ${target}${suffix}_build)
endfunction()

function(srbf_compile_shader src suffix define outvar)
  get_filename_component(abs ${src} ABSOLUTE)
  get_filename_component(name ${src} NAME_WE)
  set(name ${name}${suffix})
  set(out ${CMAKE_BINARY_DIR}/generated/spv/${name}.spv.h)
  add_custom_command(
    OUTPUT ${out}
    COMMAND ${Vulkan_GLSLANG_VALIDATOR_EXECUTABLE} --target-env vulkan1.2 -g0 ${define}
            -I${CMAKE_SOURCE_DIR}/shaders --vn kSpv_${name}
            --depfile ${out}.d -o ${out} ${abs}
    DEPENDS ${abs}
    DEPFILE ${out}.d
    COMMENT "glslang ${name}.comp"
    VERBATIM)
  set(${outvar} ${out} PARENT_SCOPE)
endfunction()
