#version 460
// Renders one pass of samples per pixel with the SRBF product sampler (--method srbf).
#extension GL_GOOGLE_include_directive : require
#extension GL_KHR_shader_subgroup_vote : require
#define SRBF_PRODUCTS 1
#define SRBF_ONLY_METHOD kMethodSrbf  // only kMethodSrbf, no AOV (renderer.cpp): the other methods' code drops out
#include "render_body.glsl"
