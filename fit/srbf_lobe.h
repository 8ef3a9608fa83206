#pragma once
// The one SRBF (spherical Gaussian) lobe type of the fitters and the renderer:
// rgb * exp(sharpness (dot(w, axis) - 1)). An env lobe's axis is a world (or map) direction; a
// BRDF lobe's is in the local shading frame of its theta_o bin (z = normal, wo at phi_o = 0).
#include <vector>

#include <glm/glm.hpp>

namespace srbf::fit {

struct SrbfLobe {
    glm::vec3 axis{0.0f, 0.0f, 1.0f};
    float sharpness = 1.0f;
    glm::vec3 rgb{0.0f};
};

// The lobes' sum at w (sgKernel of shaders/lib/sg.glsl, uncut: what every fit models).
glm::vec3 evalLobes(const std::vector<SrbfLobe>& lobes, glm::vec3 w);

}  // namespace srbf::fit
