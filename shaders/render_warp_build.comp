#version 460
// Builds the product warp's grid of every pixel (--srbf-technique warp), before its first pass.
#extension GL_GOOGLE_include_directive : require
#define SRBF_PRODUCTS 0
#define SRBF_WARP 0
#define SRBF_WARP_BUILD 1
#include "render_body.glsl"
