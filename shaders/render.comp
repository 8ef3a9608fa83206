#version 460
// Renders one pass of samples per pixel (every method but srbf and mis, and the AOVs).
#extension GL_GOOGLE_include_directive : require
#define SRBF_PRODUCTS 0
#define SRBF_WARP 0
#include "render_body.glsl"
