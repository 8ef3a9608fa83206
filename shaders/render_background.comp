#version 460
// A pass's samples of each pixel up to its first that hits the scene (backgroundPixelPass): the
// method's kernel resumes each pixel there (Renderer::renderPass).
#extension GL_GOOGLE_include_directive : require
#extension GL_KHR_shader_subgroup_vote : require
#define SRBF_PRODUCTS 0
#define SRBF_BACKGROUND 1
#include "render_body.glsl"
