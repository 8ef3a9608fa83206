#version 460
// Renders one pass of samples per pixel with srbf's ris technique where no measured material's
// point is broad (renderer.cpp): render_ris.comp with the fitted lobes as the only BRDF proposal
// (at a Lambert, which has none, they are its cosine, as the table is), so that the table
// sampler's code, which lavapipe would run under a mask, drops out. The same images.
#extension GL_GOOGLE_include_directive : require
#extension GL_KHR_shader_subgroup_vote : require
#define SRBF_PRODUCTS 0
#define SRBF_ONLY_METHOD kMethodRis
#define SRBF_RIS_TARGET kRisTargetTrue
#define SRBF_RIS_PROPOSAL kRisProposalSrbf
#include "render_body.glsl"
