#version 460
// Renders one pass of samples per pixel for any method and the AOVs (renderer.cpp runs the
// kernels of single methods instead where it can).
#extension GL_GOOGLE_include_directive : require
#extension GL_KHR_shader_subgroup_vote : require
#define SRBF_PRODUCTS 0
#include "render_body.glsl"
