#include "scene/gltf.h"

#include "io/files.h"

#include <tiny_gltf.h>
#include <nlohmann/json.hpp>

#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>
#include <glm/gtc/type_ptr.hpp>

#include <cstdint>
#include <cstring>
#include <functional>
#include <sstream>
#include <string>
#include <vector>

namespace srbf::scene {
namespace {

[[noreturn]] void fail(const std::string& msg) { throw GltfError(msg); }

// tinygltf's FileExists and ReadWholeFile, for the files a glTF names (its own FileExists
// opens the file, which blocks on a FIFO).
bool externalExists(const std::string& path, void*) {
    std::error_code ec;
    return std::filesystem::exists(path, ec);
}

bool readExternal(std::vector<unsigned char>* out, std::string* err, const std::string& path, void* files) {
    if (std::string problem = io::readInputFile(path, 0xFFFFFFFFu, *out); !problem.empty()) {
        *err = std::move(problem);
        return false;
    }
    static_cast<std::vector<std::filesystem::path>*>(files)->push_back(path);
    return true;
}

std::uint32_t u32At(const std::vector<unsigned char>& b, std::size_t at) {
    std::uint32_t v;
    std::memcpy(&v, b.data() + at, 4);
    return v;  // GLB is little-endian, as is every machine this runs on
}

bool isGlb(const std::vector<unsigned char>& bytes) {
    return bytes.size() >= 4 && std::memcmp(bytes.data(), "glTF", 4) == 0;
}

// The JSON part of a .gltf or .glb, read before tinygltf so that a required extension we lack
// is reported as such, whatever tinygltf would make of the data it cannot decode, and values
// tinygltf would replace by defaults are refused.
std::string jsonText(const std::vector<unsigned char>& bytes) {
    if (!isGlb(bytes)) return std::string(bytes.begin(), bytes.end());
    if (bytes.size() < 20) fail("GLB file shorter than its header");
    const std::uint32_t version = u32At(bytes, 4), chunkLength = u32At(bytes, 12), chunkType = u32At(bytes, 16);
    if (version != 2) fail("GLB version " + std::to_string(version) + " (only glTF 2.0 is supported)");
    if (chunkType != 0x4E4F534Au) fail("GLB's first chunk is not JSON");
    if (std::size_t(chunkLength) > bytes.size() - 20) fail("GLB's JSON chunk runs past the end of the file");
    return std::string(bytes.begin() + 20, bytes.begin() + 20 + chunkLength);
}

// Values tinygltf would silently replace by defaults, checked on the raw JSON: the asset
// version, negative offsets and counts, primitive modes, transform sizes.
void checkValues(const nlohmann::json& j) {
    using nlohmann::json;
    auto at = [](const json& o, const char* key) -> const json* {
        auto it = o.find(key);
        return it == o.end() ? nullptr : &*it;
    };
    auto array = [&](const json& o, const char* key) -> const json& {
        static const json empty = json::array();
        const json* a = at(o, key);
        if (a && !a->is_array()) fail(std::string(key) + " is not an array");
        return a ? *a : empty;
    };
    auto integer = [&](const json& o, const char* key, const std::string& what, std::int64_t lo, std::int64_t hi) {
        const json* v = at(o, key);
        if (!v) return;
        if (!v->is_number_integer() || v->get<std::int64_t>() < lo || v->get<std::int64_t>() > hi)
            fail(what + "." + key + " must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    };
    const json* asset = at(j, "asset");
    const json* version = asset && asset->is_object() ? at(*asset, "version") : nullptr;
    if (!version || !version->is_string() || version->get<std::string>().rfind("2.", 0) != 0)
        fail("asset.version must be \"2.x\" (only glTF 2.0 is supported)");
    const std::int64_t kMaxU32 = 0xFFFFFFFFll;
    const json& accessors = array(j, "accessors");
    for (std::size_t i = 0; i < accessors.size(); ++i) {
        const std::string what = "accessors[" + std::to_string(i) + "]";
        if (!accessors[i].is_object()) fail(what + " is not an object");
        integer(accessors[i], "byteOffset", what, 0, kMaxU32);
        integer(accessors[i], "count", what, 1, kMaxU32);
        if (const json* sparse = at(accessors[i], "sparse"); sparse && sparse->is_object()) {
            integer(*sparse, "count", what + ".sparse", 1, kMaxU32);
            const json* count = at(accessors[i], "count");
            const json* n = at(*sparse, "count");
            if (count && n && n->is_number_integer() && count->is_number_integer() &&
                n->get<std::int64_t>() > count->get<std::int64_t>())
                fail(what + ".sparse.count exceeds the accessor's count");
        }
    }
    const json& views = array(j, "bufferViews");
    for (std::size_t i = 0; i < views.size(); ++i) {
        const std::string what = "bufferViews[" + std::to_string(i) + "]";
        if (!views[i].is_object()) fail(what + " is not an object");
        integer(views[i], "byteOffset", what, 0, kMaxU32);
        integer(views[i], "byteLength", what, 1, kMaxU32);
        integer(views[i], "byteStride", what, 4, 252);
    }
    const json& meshes = array(j, "meshes");
    for (std::size_t m = 0; m < meshes.size(); ++m) {
        if (!meshes[m].is_object()) fail("meshes[" + std::to_string(m) + "] is not an object");
        const json& prims = array(meshes[m], "primitives");
        for (std::size_t p = 0; p < prims.size(); ++p)
            if (prims[p].is_object())
                integer(prims[p], "mode", "meshes[" + std::to_string(m) + "].primitives[" + std::to_string(p) + "]", 0, 6);
    }
    const json& nodes = array(j, "nodes");
    for (std::size_t n = 0; n < nodes.size(); ++n) {
        const std::string what = "nodes[" + std::to_string(n) + "]";
        if (!nodes[n].is_object()) fail(what + " is not an object");
        for (const auto& [key, size] : {std::pair<const char*, std::size_t>{"matrix", 16}, {"translation", 3},
                                        {"rotation", 4}, {"scale", 3}}) {
            const json* v = at(nodes[n], key);
            if (!v) continue;
            bool ok = v->is_array() && v->size() == size;
            if (ok)
                for (const json& x : *v) ok = ok && x.is_number() && std::isfinite(x.get<double>());
            if (!ok) fail(what + "." + key + " must be " + std::to_string(size) + " finite numbers");
        }
    }
}

void checkJson(const std::string& text) {
    const nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
    if (j.is_discarded()) fail("not a glTF file (its JSON does not parse)");
    if (!j.is_object()) fail("not a glTF file (its JSON is not an object)");
    checkValues(j);
    auto it = j.find("extensionsRequired");
    if (it == j.end()) return;
    if (!it->is_array()) fail("extensionsRequired is not an array");
    for (const auto& e : *it) {
        if (!e.is_string()) fail("extensionsRequired holds a non-string");
        const std::string name = e.get<std::string>();
        if (!gltfExtensionSupported(name))
            fail("the file requires the glTF extension " + name + ", which srbf does not support" +
                 (name == "KHR_draco_mesh_compression" || name == "EXT_meshopt_compression"
                      ? " (re-export the file without compression)"
                      : ""));
    }
}

// Images are never used: skip decoding them (and their failures).
bool skipImage(tinygltf::Image*, const int, std::string*, std::string*, int, int, const unsigned char*, int, void*) {
    return true;
}

std::string accessorName(int index) { return "accessor " + std::to_string(index); }

constexpr std::size_t kMaxSparseOnlyElements = std::size_t(1) << 26;
// Node instances (a node reached along several paths is instanced once per path): a small file
// can list a child twice per level and ask for 2^40 of them.
constexpr std::size_t kMaxNodeInstances = std::size_t(1) << 20;

// The bytes of view `viewIndex` from `offset`, checked to hold `needed` bytes.
const unsigned char* viewData(const tinygltf::Model& model, int viewIndex, std::size_t offset,
                              std::size_t needed, const std::string& what) {
    if (viewIndex < 0 || std::size_t(viewIndex) >= model.bufferViews.size())
        fail(what + ": bufferView " + std::to_string(viewIndex) + " does not exist");
    const tinygltf::BufferView& view = model.bufferViews[std::size_t(viewIndex)];
    if (view.buffer < 0 || std::size_t(view.buffer) >= model.buffers.size())
        fail(what + ": buffer " + std::to_string(view.buffer) + " does not exist");
    const tinygltf::Buffer& buffer = model.buffers[std::size_t(view.buffer)];
    if (view.byteOffset > buffer.data.size() || view.byteLength > buffer.data.size() - view.byteOffset)
        fail(what + ": bufferView " + std::to_string(viewIndex) + " runs past the end of its buffer");
    if (offset > view.byteLength || needed > view.byteLength - offset)
        fail(what + ": data runs past the end of bufferView " + std::to_string(viewIndex));
    return buffer.data.data() + view.byteOffset + offset;
}

std::size_t componentSize(int componentType) {
    switch (componentType) {
        case TINYGLTF_COMPONENT_TYPE_BYTE:
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return 1;
        case TINYGLTF_COMPONENT_TYPE_SHORT:
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: return 2;
        case TINYGLTF_COMPONENT_TYPE_INT:
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
        case TINYGLTF_COMPONENT_TYPE_FLOAT: return 4;
        default: return 0;
    }
}

std::uint32_t readIndex(const unsigned char* p, int componentType) {
    switch (componentType) {
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return *p;
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
            std::uint16_t v;
            std::memcpy(&v, p, 2);
            return v;
        }
        default: {
            std::uint32_t v;
            std::memcpy(&v, p, 4);
            return v;
        }
    }
}

// Decodes every element of an accessor, honouring byteStride, a missing bufferView (zeros)
// and sparse substitution (glTF 2.0 3.6.2.3). `decode` turns one element's bytes into a T.
template <class T>
std::vector<T> readAccessor(const tinygltf::Model& model, int index, std::size_t elementSize,
                            const std::function<T(const unsigned char*)>& decode) {
    const std::string what = accessorName(index);
    const tinygltf::Accessor& acc = model.accessors[std::size_t(index)];
    // Every count is checked against the data before anything is allocated.
    std::vector<T> out;
    if (acc.bufferView >= 0) {
        if (std::size_t(acc.bufferView) >= model.bufferViews.size())
            fail(what + ": bufferView " + std::to_string(acc.bufferView) + " does not exist");
        const int stride = acc.ByteStride(model.bufferViews[std::size_t(acc.bufferView)]);
        if (stride <= 0) fail(what + ": invalid byteStride");
        if (std::size_t(stride) < elementSize) fail(what + ": byteStride smaller than an element");
        if (acc.count > 0) {
            const std::size_t needed = std::size_t(stride) * (acc.count - 1) + elementSize;
            const unsigned char* base = viewData(model, acc.bufferView, acc.byteOffset, needed, what);
            out.resize(acc.count);
            for (std::size_t i = 0; i < acc.count; ++i) out[i] = decode(base + i * std::size_t(stride));
        }
    } else if (!acc.sparse.isSparse) {
        fail(what + ": no bufferView and not sparse (compressed data this loader cannot decode?)");
    } else {
        // Zeros with sparse substitutions: no data bounds the count, so a limit does.
        if (acc.count > kMaxSparseOnlyElements)
            fail(what + ": " + std::to_string(acc.count) + " elements with no bufferView (at most " +
                 std::to_string(kMaxSparseOnlyElements) + ")");
        out.assign(acc.count, T{});
    }
    if (acc.sparse.isSparse && acc.sparse.count > 0) {
        const auto n = std::size_t(acc.sparse.count);
        const int indexType = acc.sparse.indices.componentType;
        if (indexType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE && indexType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
            indexType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT)
            fail(what + ": sparse indices of component type " + std::to_string(indexType));
        const std::size_t isz = componentSize(indexType);
        const unsigned char* idx = viewData(model, acc.sparse.indices.bufferView,
                                            std::size_t(acc.sparse.indices.byteOffset), isz * n, what + " (sparse indices)");
        const unsigned char* val = viewData(model, acc.sparse.values.bufferView,
                                            std::size_t(acc.sparse.values.byteOffset), elementSize * n, what + " (sparse values)");
        for (std::size_t i = 0; i < n; ++i) {
            const std::uint32_t target = readIndex(idx + i * isz, indexType);
            if (target >= acc.count)
                fail(what + ": sparse index " + std::to_string(target) + " out of range (count " +
                     std::to_string(acc.count) + ")");
            out[target] = decode(val + i * elementSize);
        }
    }
    return out;
}

const tinygltf::Accessor& accessorAt(const tinygltf::Model& model, int index, const std::string& role) {
    if (index < 0 || std::size_t(index) >= model.accessors.size())
        fail(role + ": accessor " + std::to_string(index) + " does not exist");
    return model.accessors[std::size_t(index)];
}

std::vector<glm::vec3> readVec3(const tinygltf::Model& model, int index, const std::string& role) {
    const tinygltf::Accessor& acc = accessorAt(model, index, role);
    if (acc.type != TINYGLTF_TYPE_VEC3 || acc.componentType != TINYGLTF_COMPONENT_TYPE_FLOAT || acc.normalized)
        fail(role + " (" + accessorName(index) + ") is not float VEC3 (quantized attributes are not supported)");
    return readAccessor<glm::vec3>(model, index, 12, [](const unsigned char* p) {
        glm::vec3 v;
        std::memcpy(&v[0], p, 12);
        return v;
    });
}

std::vector<std::uint32_t> readIndices(const tinygltf::Model& model, int index) {
    const tinygltf::Accessor& acc = accessorAt(model, index, "indices");
    const int ct = acc.componentType;
    if (acc.type != TINYGLTF_TYPE_SCALAR ||
        (ct != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE && ct != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
         ct != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT))
        fail("indices (" + accessorName(index) + ") are not unsigned 8/16/32-bit scalars");
    return readAccessor<std::uint32_t>(model, index, componentSize(ct),
                                       [ct](const unsigned char* p) { return readIndex(p, ct); });
}

glm::dmat4 localTransform(const tinygltf::Node& node) {
    if (node.matrix.size() == 16) return glm::make_mat4(node.matrix.data());  // column-major, as glTF
    glm::dmat4 t(1.0), r(1.0), s(1.0);
    if (node.translation.size() == 3)
        t[3] = glm::dvec4(node.translation[0], node.translation[1], node.translation[2], 1.0);
    if (node.rotation.size() == 4)  // glTF: (x, y, z, w); glm::dquat's constructor: (w, x, y, z)
        r = glm::mat4_cast(glm::normalize(
            glm::dquat(node.rotation[3], node.rotation[0], node.rotation[1], node.rotation[2])));
    if (node.scale.size() == 3) s = glm::scale(glm::dmat4(1.0), glm::dvec3(node.scale[0], node.scale[1], node.scale[2]));
    return t * r * s;
}

// Triangles of one primitive, as vertex indices; strips and fans are unrolled.
std::vector<glm::uvec3> assemble(int mode, const std::vector<std::uint32_t>& idx, const std::string& what) {
    std::vector<glm::uvec3> tris;
    const std::size_t n = idx.size();
    if (mode == TINYGLTF_MODE_TRIANGLES) {
        if (n % 3 != 0) fail(what + ": " + std::to_string(n) + " vertices/indices is not a multiple of 3");
        tris.reserve(n / 3);
        for (std::size_t i = 0; i + 2 < n; i += 3) tris.push_back({idx[i], idx[i + 1], idx[i + 2]});
    } else if (mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
        for (std::size_t i = 0; i + 2 < n; ++i)
            tris.push_back(i % 2 == 0 ? glm::uvec3(idx[i], idx[i + 1], idx[i + 2])
                                      : glm::uvec3(idx[i], idx[i + 2], idx[i + 1]));
    } else {  // fan
        for (std::size_t i = 1; i + 1 < n; ++i) tris.push_back({idx[i], idx[i + 1], idx[0]});
    }
    return tris;
}

void loadPrimitive(const tinygltf::Model& model, const tinygltf::Primitive& prim, const glm::dmat4& world,
                   const std::string& what, ObjectGeometry& out, GltfStats& stats) {
    const int mode = prim.mode < 0 ? TINYGLTF_MODE_TRIANGLES : prim.mode;
    if (mode == TINYGLTF_MODE_POINTS || mode == TINYGLTF_MODE_LINE || mode == TINYGLTF_MODE_LINE_LOOP ||
        mode == TINYGLTF_MODE_LINE_STRIP) {
        ++stats.skippedPrimitives;
        return;
    }
    if (mode != TINYGLTF_MODE_TRIANGLES && mode != TINYGLTF_MODE_TRIANGLE_STRIP && mode != TINYGLTF_MODE_TRIANGLE_FAN)
        fail(what + ": unknown primitive mode " + std::to_string(mode));
    auto pos = prim.attributes.find("POSITION");
    if (pos == prim.attributes.end()) fail(what + ": no POSITION attribute");
    ObjectGeometry local;
    local.positions = readVec3(model, pos->second, what + ": POSITION");
    const std::size_t nv = local.positions.size();
    auto nrm = prim.attributes.find("NORMAL");
    if (nrm != prim.attributes.end()) {
        local.normals = readVec3(model, nrm->second, what + ": NORMAL");
        if (local.normals.size() != nv)
            fail(what + ": NORMAL has " + std::to_string(local.normals.size()) + " elements, POSITION " +
                 std::to_string(nv));
        local.hasNormal.assign(nv, 1);
    } else {
        local.normals.assign(nv, glm::vec3(0.0f));
        local.hasNormal.assign(nv, 0);
    }
    std::vector<std::uint32_t> idx;
    if (prim.indices >= 0) {
        idx = readIndices(model, prim.indices);
        for (std::uint32_t i : idx)
            if (i >= nv)
                fail(what + ": index " + std::to_string(i) + " out of range (" + std::to_string(nv) + " vertices)");
    } else {
        idx.resize(nv);
        for (std::size_t i = 0; i < nv; ++i) idx[i] = static_cast<std::uint32_t>(i);
    }
    local.triangles = assemble(mode, idx, what);
    appendTransformed(out, local, world);
    ++stats.primitives;
}

}  // namespace

bool gltfExtensionSupported(const std::string& name) {
    // Material and texture extensions: the scene file's material replaces the glTF one.
    return name.rfind("KHR_materials_", 0) == 0 || name == "KHR_texture_transform" ||
           name == "KHR_texture_basisu" || name == "EXT_texture_webp";
}

void loadGltf(const std::vector<unsigned char>& bytes, const std::filesystem::path& baseDirectory,
              const glm::dmat4& objectToWorld, ObjectGeometry& out, GltfStats& stats) {
    if (bytes.size() > 0xFFFFFFFFu) fail("file larger than 4 GiB");
    checkJson(jsonText(bytes));

    tinygltf::TinyGLTF loader;
    loader.SetImageLoader(&skipImage, nullptr);
    // External buffers and images through a reader that refuses anything but a regular file (a
    // FIFO would block the run) and records what it read. tinygltf reads images before handing
    // them to skipImage; one it cannot read is only a warning.
    tinygltf::FsCallbacks fs{&externalExists, &tinygltf::ExpandFilePath, &readExternal, &tinygltf::WriteWholeFile,
                             &stats.files};
    loader.SetFsCallbacks(fs);
    tinygltf::Model model;
    std::string err, warn;
    const std::string baseDir = baseDirectory.string();
    const bool ok = isGlb(bytes)
                        ? loader.LoadBinaryFromMemory(&model, &err, &warn, bytes.data(),
                                                      static_cast<unsigned int>(bytes.size()), baseDir)
                        : loader.LoadASCIIFromString(&model, &err, &warn, reinterpret_cast<const char*>(bytes.data()),
                                                     static_cast<unsigned int>(bytes.size()), baseDir);
    if (!ok) {
        while (!err.empty() && (err.back() == '\n' || err.back() == ' ')) err.pop_back();
        fail("tinygltf cannot read it: " + (err.empty() ? std::string("unknown error") : err));
    }

    std::vector<int> roots;
    if (model.defaultScene >= 0 && std::size_t(model.defaultScene) < model.scenes.size()) {
        roots = model.scenes[std::size_t(model.defaultScene)].nodes;
    } else {
        // No default scene: every node that is nobody's child.
        std::vector<char> isChild(model.nodes.size(), 0);
        for (const auto& n : model.nodes)
            for (int c : n.children)
                if (c >= 0 && std::size_t(c) < model.nodes.size()) isChild[std::size_t(c)] = 1;
        for (std::size_t i = 0; i < model.nodes.size(); ++i)
            if (!isChild[i]) roots.push_back(static_cast<int>(i));
    }

    // Depth first, with an explicit stack (a chain of 10,000 nodes overflowed the call stack).
    struct Frame {
        int node;
        glm::dmat4 world;
        std::size_t nextChild;
    };
    std::vector<char> onPath(model.nodes.size(), 0);
    std::vector<Frame> stack;
    std::size_t instances = 0;
    auto enter = [&](int index, const glm::dmat4& parent) {
        if (index < 0 || std::size_t(index) >= model.nodes.size())
            fail("node " + std::to_string(index) + " does not exist");
        if (onPath[std::size_t(index)]) fail("node " + std::to_string(index) + " is its own ancestor");
        if (++instances > kMaxNodeInstances)
            fail("the node hierarchy instances more than " + std::to_string(kMaxNodeInstances) +
                 " nodes (children listed repeatedly?)");
        onPath[std::size_t(index)] = 1;
        const tinygltf::Node& node = model.nodes[std::size_t(index)];
        const glm::dmat4 world = parent * localTransform(node);
        if (node.mesh >= 0) {
            if (std::size_t(node.mesh) >= model.meshes.size())
                fail("node " + std::to_string(index) + ": mesh " + std::to_string(node.mesh) + " does not exist");
            const tinygltf::Mesh& mesh = model.meshes[std::size_t(node.mesh)];
            for (std::size_t p = 0; p < mesh.primitives.size(); ++p)
                loadPrimitive(model, mesh.primitives[p], world,
                              "mesh " + std::to_string(node.mesh) + " primitive " + std::to_string(p), out, stats);
        }
        stack.push_back({index, world, 0});
    };
    for (int r : roots) {
        enter(r, objectToWorld);
        while (!stack.empty()) {
            Frame& top = stack.back();
            const std::vector<int>& children = model.nodes[std::size_t(top.node)].children;
            if (top.nextChild < children.size()) {
                const int child = children[top.nextChild++];
                const glm::dmat4 world = top.world;  // enter() may reallocate the stack
                enter(child, world);
            } else {
                onPath[std::size_t(top.node)] = 0;
                stack.pop_back();
            }
        }
    }
}

}  // namespace srbf::scene
