#version 460
// Renders one pass of samples per pixel with srbf's product warp (--srbf-technique warp).
#extension GL_GOOGLE_include_directive : require
#define SRBF_PRODUCTS 0
#define SRBF_WARP 1
#define SRBF_ONLY_METHOD kMethodSrbf  // only kMethodSrbf, no AOV (renderer.cpp): the other methods' code drops out
#include "render_body.glsl"
