#pragma once
// The mesh files a scene's "mesh" key may name, told apart by their content (not their name):
// glTF 2.0 (.gltf, .glb), PLY (ASCII, binary little or big endian) and Wavefront OBJ; PLY and
// OBJ also gzip-compressed (.ply.gz, .obj.gz, as the Stanford repository ships its scans).
#include "scene/geometry.h"

#include <glm/glm.hpp>

#include <cstddef>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

namespace srbf::scene {

// What is wrong with a mesh file (the message does not repeat the file's name).
class MeshError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

struct MeshStats {
    std::size_t primitives = 0;          // glTF: triangle primitives read (one per node instance)
    std::size_t skippedPrimitives = 0;   // points and lines (glTF primitives, PLY/OBJ faces of < 3 corners)
    std::vector<std::filesystem::path> files;  // the external files a glTF named and we read
};

// The largest mesh file read, compressed or not (and the most a .gz may inflate to).
inline constexpr std::size_t kMaxMeshFileBytes = std::size_t(4) << 30;

// Appends the file's triangles to `out`, each vertex mapped by objectToWorld (and, for glTF,
// the node's world transform). Faces of more than three corners are split into fans. Throws
// MeshError on anything it cannot read faithfully; an unknown format's error says what the
// file starts with.
void loadMesh(const std::filesystem::path& file, const glm::dmat4& objectToWorld, ObjectGeometry& out,
              MeshStats& stats);

// The readers behind loadMesh, on the file's (decompressed) bytes.
void loadPly(const std::vector<unsigned char>& bytes, ObjectGeometry& local, MeshStats& stats);
void loadObj(const std::vector<unsigned char>& bytes, ObjectGeometry& local, MeshStats& stats);

// gzip's content (all members), refusing more than maxBytes of output.
std::vector<unsigned char> gunzip(const std::vector<unsigned char>& bytes, std::size_t maxBytes);

}  // namespace srbf::scene
