#version 460
// Renders one pass of samples per pixel with one method, no AOV (renderer.cpp): the other methods' code drops out.
#extension GL_GOOGLE_include_directive : require
#extension GL_KHR_shader_subgroup_vote : require
#define SRBF_PRODUCTS 0
#define SRBF_ONLY_METHOD kMethodRis
#define SRBF_RIS_TARGET kRisTargetTrue  // the default target; the others run in render.comp
#include "render_body.glsl"
