#pragma once
// glTF 2.0 (.gltf with external or data-URI buffers, and .glb) geometry via tinygltf:
// every triangle primitive of every node the default scene reaches, in world space.
#include "scene/geometry.h"

#include <glm/glm.hpp>

#include <cstddef>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

namespace srbf::scene {

// What is wrong with a glTF file (the message does not repeat the file's name).
class GltfError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

struct GltfStats {
    std::size_t primitives = 0;          // triangle primitives read (one per node instance)
    std::size_t skippedPrimitives = 0;   // points and lines: not surfaces, skipped
    std::vector<std::filesystem::path> files;  // the external files the glTF named and we read
};

// Extensions a file may list in extensionsRequired: they change nothing we read
// (materials and textures are ignored; the scene file assigns materials).
bool gltfExtensionSupported(const std::string& name);

// Appends the file's triangles to `out`, each vertex mapped by objectToWorld * (the node's
// world transform). Throws GltfError on anything it cannot read faithfully.
void loadGltf(const std::filesystem::path& file, const glm::dmat4& objectToWorld,
              ObjectGeometry& out, GltfStats& stats);

}  // namespace srbf::scene
