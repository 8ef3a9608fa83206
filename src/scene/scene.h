#pragma once
// A scene as the renderer sees it: a camera, environment maps, named materials and all
// geometry flattened to one world-space triangle list. Loaded from a strict JSON file
// (format: docs/scene_format.md); every problem is a SceneError naming the file and the key path.
#include <glm/glm.hpp>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "io/brdf.h"

namespace srbf::scene {

class SceneError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

struct Camera {
    glm::vec3 eye{0.0f, 0.0f, 3.0f};
    glm::vec3 target{0.0f};
    glm::vec3 up{0.0f, 1.0f, 0.0f};
    float fovYDegrees = 40.0f;
    int width = 256;
    int height = 256;
};

struct EnvMap {
    std::filesystem::path file;       // resolved (absolute or relative to the working directory)
    glm::mat3 rotation{1.0f};         // world direction = rotation * map direction
    float scale = 1.0f;               // radiance multiplier
    std::filesystem::path lobes;      // optional: its SRBF lobes, a file of `srbf fit env` (resolved)
};

struct Material {
    enum class Type { Lambert, Measured };
    std::string name;
    Type type = Type::Lambert;
    glm::vec3 albedo{0.8f};           // Lambert
    std::filesystem::path file;       // Measured: a .brdf (Cornell) or .binary (MERL) file, resolved
    std::filesystem::path lobes;      // Measured, optional: its SRBF lobes, a file of `srbf fit brdf` (resolved)
    io::SpectrumToRgb spectrumToRgb = io::SpectrumToRgb::Balanced;  // Measured, Cornell: key spectrum_to_rgb
};

struct Mesh {
    std::vector<glm::vec3> positions;  // world space
    std::vector<glm::vec3> normals;    // world space, unit, one per position (smooth shading)
    std::vector<glm::uvec3> triangles; // indices into positions
    std::vector<std::uint32_t> material;  // per triangle, index into Scene::materials
};

struct Scene {
    std::filesystem::path file;
    Camera camera;
    std::vector<EnvMap> envmaps;
    std::vector<Material> materials;
    Mesh mesh;                          // every object and shape, flattened
    std::size_t degenerateTriangles = 0;  // dropped while loading
    std::size_t skippedPrimitives = 0;    // glTF points/lines primitives, not surfaces: skipped
    std::vector<std::filesystem::path> inputs;  // every file read: the scene, maps, BRDFs, meshes, glTF buffers
};

Scene loadScene(const std::filesystem::path& file);

}  // namespace srbf::scene
