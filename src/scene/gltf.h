#pragma once
// glTF 2.0 (.gltf with external or data-URI buffers, and .glb) geometry via tinygltf:
// every triangle primitive of every node the default scene reaches, in world space.
#include "scene/geometry.h"
#include "scene/mesh_file.h"

#include <glm/glm.hpp>

#include <cstddef>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

namespace srbf::scene {

// What is wrong with a glTF file (the message does not repeat the file's name).
class GltfError : public MeshError {
public:
    using MeshError::MeshError;
};

using GltfStats = MeshStats;

// Extensions a file may list in extensionsRequired: they change nothing we read
// (materials and textures are ignored; the scene file assigns materials).
bool gltfExtensionSupported(const std::string& name);

// Appends the triangles of the .gltf or .glb file `bytes` (external files resolved against
// baseDirectory) to `out`, each vertex mapped by objectToWorld * (the node's world transform).
// Throws GltfError on anything it cannot read faithfully. (loadMesh reads files of any format.)
void loadGltf(const std::vector<unsigned char>& bytes, const std::filesystem::path& baseDirectory,
              const glm::dmat4& objectToWorld, ObjectGeometry& out, GltfStats& stats);

}  // namespace srbf::scene
