// Scene files (strict validation, paths, transforms, shapes) and mesh loading (glTF, PLY, OBJ, gzip).
#include "scene/mesh_file.h"
#include "scene/scene.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <glm/glm.hpp>
#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <limits>
#include <set>
#include <string>
#include <vector>

#include "file_util.h"

namespace fs = std::filesystem;
using nlohmann::json;
using srbf::scene::loadScene;
using srbf::scene::Scene;
using srbf::scene::SceneError;

namespace {

using srbf::test::tmpDir;
using srbf::test::writeText;

std::vector<unsigned char> readBytes(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// Builds small glTF files: one binary buffer, views, accessors, and JSON the test supplies.
class GltfBuilder {
public:
    GltfBuilder() { doc_ = {{"asset", {{"version", "2.0"}}}}; }

    template <class T>
    int view(const std::vector<T>& data, int byteStride = 0) {
        while (bin_.size() % 4) bin_.push_back(0);
        const std::size_t offset = bin_.size();
        const auto* p = reinterpret_cast<const unsigned char*>(data.data());
        bin_.insert(bin_.end(), p, p + data.size() * sizeof(T));
        json v = {{"buffer", 0}, {"byteOffset", offset}, {"byteLength", data.size() * sizeof(T)}};
        if (byteStride) v["byteStride"] = byteStride;
        doc_["bufferViews"].push_back(v);
        return int(doc_["bufferViews"].size() - 1);
    }
    int accessor(int view, int componentType, std::size_t count, const char* type, std::size_t byteOffset = 0) {
        json a = {{"componentType", componentType}, {"count", count}, {"type", type}, {"byteOffset", byteOffset}};
        if (view >= 0) a["bufferView"] = view;
        doc_["accessors"].push_back(a);
        return int(doc_["accessors"].size() - 1);
    }
    int positions(const std::vector<glm::vec3>& p) {
        std::vector<float> f;
        for (const auto& v : p) f.insert(f.end(), {v.x, v.y, v.z});
        return accessor(view(f), 5126, p.size(), "VEC3");
    }
    template <class T>
    int indices(const std::vector<T>& idx) {
        const int ct = sizeof(T) == 1 ? 5121 : sizeof(T) == 2 ? 5123 : 5125;
        return accessor(view(idx), ct, idx.size(), "SCALAR");
    }
    int mesh(const json& primitives) {
        doc_["meshes"].push_back({{"primitives", primitives}});
        return int(doc_["meshes"].size() - 1);
    }
    int node(const json& n) {
        doc_["nodes"].push_back(n);
        return int(doc_["nodes"].size() - 1);
    }
    json& doc() { return doc_; }

    // A .gltf with the buffer in a .bin beside it.
    fs::path writeGltf(const fs::path& file) {
        json d = doc_;
        const fs::path bin = fs::path(file).replace_extension(".bin");
        d["buffers"] = json::array({{{"byteLength", bin_.size()}, {"uri", bin.filename().string()}}});
        writeText(file, d.dump(2));
        writeText(bin, std::string(bin_.begin(), bin_.end()));
        return file;
    }
    fs::path writeGlb(const fs::path& file) {
        json d = doc_;
        d["buffers"] = json::array({{{"byteLength", bin_.size()}}});
        std::string js = d.dump();
        while (js.size() % 4) js.push_back(' ');
        std::vector<unsigned char> bin = bin_;
        while (bin.size() % 4) bin.push_back(0);
        std::string out;
        auto u32 = [&](std::uint32_t v) { out.append(reinterpret_cast<const char*>(&v), 4); };
        out += "glTF";
        u32(2);
        u32(std::uint32_t(12 + 8 + js.size() + 8 + bin.size()));
        u32(std::uint32_t(js.size()));
        u32(0x4E4F534Au);
        out += js;
        u32(std::uint32_t(bin.size()));
        u32(0x004E4942u);
        out.append(bin.begin(), bin.end());
        writeText(file, out);
        return file;
    }

private:
    json doc_;
    std::vector<unsigned char> bin_;
};

// A scene around one mesh file, with a placeholder env map (loadScene only checks it exists).
json sceneAround(const std::string& mesh, const json& transform = nullptr) {
    json obj = {{"mesh", mesh}, {"material", "white"}};
    if (!transform.is_null()) obj["transform"] = transform;
    return {{"camera", {{"eye", {0, 0, 5}}, {"target", {0, 0, 0}}}},
            {"envmaps", {{{"file", "env.hdr"}}}},
            {"materials", {{"white", {{"type", "lambert"}}}}},
            {"objects", {obj}}};
}

fs::path writeScene(const std::string& name, const json& scene) {
    const fs::path dir = tmpDir() / "scenes";
    writeText(dir / "env.hdr", "placeholder");
    const fs::path file = dir / (name + ".json");
    writeText(file, scene.dump(2));
    return file;
}

Scene loadSceneJson(const std::string& name, const json& scene) { return loadScene(writeScene(name, scene)); }

// One triangle's geometric normal (from its winding), unit.
glm::dvec3 faceNormal(const srbf::scene::Mesh& m, std::size_t t) {
    const glm::dvec3 a(m.positions[m.triangles[t].x]), b(m.positions[m.triangles[t].y]), c(m.positions[m.triangles[t].z]);
    return glm::normalize(glm::cross(b - a, c - a));
}

void expectNear(const glm::vec3& got, const glm::dvec3& want, double tol, const std::string& what) {
    EXPECT_NEAR(got.x, want.x, tol) << what;
    EXPECT_NEAR(got.y, want.y, tol) << what;
    EXPECT_NEAR(got.z, want.z, tol) << what;
}

// Does the scene hold a vertex at p?
bool hasVertex(const Scene& s, const glm::dvec3& p, double tol = 1e-5) {
    return std::any_of(s.mesh.positions.begin(), s.mesh.positions.end(),
                       [&](const glm::vec3& q) { return glm::length(glm::dvec3(q) - p) < tol; });
}

// A valid scene the mistake tests each break in one place.
json validScene() {
    GltfBuilder b;
    const int pos = b.positions({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}});
    const int idx = b.indices(std::vector<std::uint16_t>{0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3});
    b.node({{"mesh", b.mesh({{{"attributes", {{"POSITION", pos}}}, {"indices", idx}}})}});
    b.writeGltf(tmpDir() / "scenes" / "tetra.gltf");
    writeText(tmpDir() / "scenes" / "paint.brdf", "placeholder");
    return json::parse(R"({
      "camera": {"eye": [0, 1, 4], "target": [0, 0, 0], "up": [0, 1, 0], "fov_y": 40, "width": 64, "height": 48},
      "envmaps": [{"file": "env.hdr", "rotation": 90, "scale": 2}],
      "materials": {"white": {"type": "lambert", "albedo": [0.8, 0.8, 0.8]},
                    "paint": {"type": "measured", "file": "paint.brdf"}},
      "objects": [
        {"mesh": "tetra.gltf", "material": "paint", "transform": {"translate": [0, 1, 0], "rotate": [0, 30, 0], "scale": 0.5}},
        {"plane": {"center": [0, 0, 0], "normal": [0, 1, 0], "size": [4, 4]}, "material": "white"},
        {"sphere": {"center": [1, 0.5, 0], "radius": 0.5, "subdivisions": 2}, "material": "white"}
      ]
    })");
}

// Loads `scene` and expects a SceneError naming the file and `keyPath` (and `detail`).
void expectError(const std::string& name, const json& scene, const std::string& keyPath, const std::string& detail = "") {
    const fs::path file = writeScene(name, scene);
    try {
        loadScene(file);
        ADD_FAILURE() << name << ": loaded without an error";
    } catch (const SceneError& e) {
        const std::string msg = e.what();
        EXPECT_NE(msg.find(file.filename().string()), std::string::npos) << name << ": " << msg;
        EXPECT_NE(msg.find(keyPath + ": "), std::string::npos) << name << ": no key path " << keyPath << " in: " << msg;
        if (!detail.empty()) {
            EXPECT_NE(msg.find(detail), std::string::npos) << name << ": " << msg;
        }
    }
}

void expectErrorText(const std::string& name, const std::string& text, const std::string& keyPath, const std::string& detail) {
    const fs::path file = tmpDir() / "scenes" / (name + ".json");
    writeText(file, text);
    try {
        loadScene(file);
        ADD_FAILURE() << name << ": loaded without an error";
    } catch (const SceneError& e) {
        const std::string msg = e.what();
        EXPECT_NE(msg.find(file.filename().string()), std::string::npos) << msg;
        EXPECT_NE(msg.find(keyPath), std::string::npos) << msg;
        EXPECT_NE(msg.find(detail), std::string::npos) << msg;
    }
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// The scene file

TEST(SceneFile, ValidSceneLoadsEveryField) {
    const Scene s = loadSceneJson("valid", validScene());
    EXPECT_EQ(s.camera.width, 64);
    EXPECT_EQ(s.camera.height, 48);
    EXPECT_FLOAT_EQ(s.camera.fovYDegrees, 40.0f);
    expectNear(s.camera.eye, {0, 1, 4}, 0, "eye");
    ASSERT_EQ(s.envmaps.size(), 1u);
    EXPECT_FLOAT_EQ(s.envmaps[0].scale, 2.0f);
    EXPECT_TRUE(fs::equivalent(s.envmaps[0].file, tmpDir() / "scenes" / "env.hdr"));
    ASSERT_EQ(s.materials.size(), 2u);
    std::set<std::string> names;
    for (const auto& m : s.materials) names.insert(m.name);
    EXPECT_EQ(names, (std::set<std::string>{"white", "paint"}));
    // Triangles: the tetra (4), the plane (2), the icosphere at level 2 (20 * 16).
    EXPECT_EQ(s.mesh.triangles.size(), 4u + 2u + 320u);
    EXPECT_EQ(s.mesh.material.size(), s.mesh.triangles.size());
    EXPECT_EQ(s.mesh.normals.size(), s.mesh.positions.size());
    EXPECT_EQ(s.degenerateTriangles, 0u);
    // The first 4 triangles are the tetra's, with the measured material and its file resolved.
    for (std::size_t t = 0; t < s.mesh.triangles.size(); ++t) {
        const auto& m = s.materials[s.mesh.material[t]];
        EXPECT_EQ(m.name, t < 4 ? "paint" : "white") << t;
    }
    const auto& paint = s.materials[s.mesh.material[0]];
    EXPECT_EQ(paint.type, srbf::scene::Material::Type::Measured);
    EXPECT_EQ(paint.spectrumToRgb, srbf::io::SpectrumToRgb::Balanced);
    json pbrt = validScene();
    pbrt["materials"]["paint"]["spectrum_to_rgb"] = "pbrt-v2";
    for (const auto& m : loadSceneJson("pbrt_rgb", pbrt).materials)
        if (m.name == "paint") {
            EXPECT_EQ(m.spectrumToRgb, srbf::io::SpectrumToRgb::PbrtV2);
        }
    EXPECT_TRUE(fs::equivalent(paint.file, tmpDir() / "scenes" / "paint.brdf"));
    // The tetra's apex (0,1,0) -> scale 0.5, rotate about y (no effect on it), translate +y.
    EXPECT_TRUE(hasVertex(s, {0, 1.5, 0}));
    // (1,0,0) -> (0.5,0,0) -> rotated 30 degrees about +y: (0.5 cos30, 0, -0.5 sin30) -> +y.
    EXPECT_TRUE(hasVertex(s, {0.5 * std::cos(glm::radians(30.0)), 1.0, -0.5 * std::sin(glm::radians(30.0))}));
}

TEST(SceneFile, PathsResolveRelativeToTheSceneFile) {
    json scene = validScene();
    scene["envmaps"][0]["file"] = "../env.hdr";
    scene["objects"][0]["mesh"] = "../tetra.gltf";
    scene["materials"]["paint"]["file"] = "../paint.brdf";
    const fs::path file = tmpDir() / "scenes" / "sub" / "relative.json";
    writeText(file, scene.dump());
    // Load it from another working directory, through a relative path.
    const fs::path cwd = fs::current_path();
    fs::current_path(tmpDir());
    Scene s;
    try {
        s = loadScene(fs::path("scenes") / "sub" / "relative.json");
    } catch (...) {
        fs::current_path(cwd);
        throw;
    }
    fs::current_path(cwd);
    EXPECT_TRUE(fs::equivalent(tmpDir() / s.envmaps[0].file, tmpDir() / "scenes" / "env.hdr"));
    EXPECT_EQ(s.mesh.triangles.size(), 326u);
}

TEST(SceneFile, EnvRotationAboutYAndEulerOrder) {
    json scene = validScene();
    scene["envmaps"] = json::array({{{"file", "env.hdr"}, {"rotation", 90}},
                                    {{"file", "env.hdr"}, {"rotation", {90, 0, 0}}},
                                    {{"file", "env.hdr"}, {"rotation", {90, 90, 0}}},
                                    {{"file", "env.hdr"}}});
    const Scene s = loadSceneJson("env_rotation", scene);
    ASSERT_EQ(s.envmaps.size(), 4u);
    // 90 degrees about +y, right-handed: +x -> -z, +z -> +x.
    expectNear(s.envmaps[0].rotation * glm::vec3(1, 0, 0), {0, 0, -1}, 1e-6, "y90 x");
    expectNear(s.envmaps[0].rotation * glm::vec3(0, 0, 1), {1, 0, 0}, 1e-6, "y90 z");
    // 90 about +x: +y -> +z.
    expectNear(s.envmaps[1].rotation * glm::vec3(0, 1, 0), {0, 0, 1}, 1e-6, "x90");
    // x first, then y: +y -(x90)-> +z -(y90)-> +x. (The other order would give +z.)
    expectNear(s.envmaps[2].rotation * glm::vec3(0, 1, 0), {1, 0, 0}, 1e-6, "x90 then y90");
    expectNear(s.envmaps[3].rotation * glm::vec3(0.3f, 0.4f, 0.5f), {0.3, 0.4, 0.5}, 1e-7, "default");
    EXPECT_FLOAT_EQ(s.envmaps[3].scale, 1.0f);
}

TEST(SceneFile, MatrixTransformAndMirroring) {
    json scene = validScene();
    // Row-major rows: x' = 2x + 3, y' = y, z' = -z (a mirror: det < 0).
    scene["objects"] = json::array({{{"plane", {{"normal", {0, 0, 1}}, {"size", 2}}},
                                     {"material", "white"},
                                     {"transform", {{"matrix", {{2, 0, 0, 3}, {0, 1, 0, 0}, {0, 0, -1, 0}, {0, 0, 0, 1}}}}}}});
    const Scene s = loadSceneJson("matrix", scene);
    ASSERT_EQ(s.mesh.triangles.size(), 2u);
    for (const auto& p : s.mesh.positions) {
        EXPECT_NEAR(std::abs(p.x - 3.0f), 2.0f, 1e-6);
        EXPECT_NEAR(std::abs(p.y), 1.0f, 1e-6);
        EXPECT_EQ(p.z, 0.0f);
    }
    for (const auto& n : s.mesh.normals) expectNear(n, {0, 0, -1}, 1e-7, "mirrored normal");
    // The winding flips with the mirror, so it still agrees with the shading normal.
    for (std::size_t t = 0; t < 2; ++t) EXPECT_GT(glm::dot(faceNormal(s.mesh, t), glm::dvec3(0, 0, -1)), 0.999);
}

TEST(SceneFile, PlaneShape) {
    json scene = validScene();
    scene["objects"] = json::array({{{"plane", {{"center", {1, 2, 0}}, {"size", {2, 4}}}}, {"material", "white"}},
                                    {{"plane", {{"center", {0, 0, 0}}, {"normal", {1, 1, 1}}, {"size", 3}}}, {"material", "white"}}});
    const Scene s = loadSceneJson("planes", scene);
    ASSERT_EQ(s.mesh.triangles.size(), 4u);
    ASSERT_EQ(s.mesh.positions.size(), 8u);
    // Normal +y: first size along x, second along z.
    for (int i = 0; i < 4; ++i) {
        const glm::vec3 p = s.mesh.positions[i];
        EXPECT_NEAR(std::abs(p.x - 1.0f), 1.0f, 1e-6);
        EXPECT_EQ(p.y, 2.0f);
        EXPECT_NEAR(std::abs(p.z), 2.0f, 1e-6);
        expectNear(s.mesh.normals[i], {0, 1, 0}, 0, "plane normal");
    }
    const glm::dvec3 n = glm::normalize(glm::dvec3(1, 1, 1));
    for (int i = 4; i < 8; ++i) {
        const glm::dvec3 p(s.mesh.positions[i]);
        EXPECT_NEAR(glm::dot(p, n), 0.0, 1e-6);                    // in the plane
        EXPECT_NEAR(glm::length(p), 1.5 * std::sqrt(2.0), 1e-5);   // a corner of a 3x3 square
        expectNear(s.mesh.normals[i], n, 1e-6, "tilted normal");
    }
    for (std::size_t t = 0; t < 4; ++t)
        EXPECT_GT(glm::dot(faceNormal(s.mesh, t), glm::dvec3(s.mesh.normals[s.mesh.triangles[t].x])), 0.999999);
}

TEST(SceneFile, SphereShape) {
    for (int level = 0; level <= 3; ++level) {
        json scene = validScene();
        scene["objects"] = json::array(
            {{{"sphere", {{"center", {1, 2, 3}}, {"radius", 0.5}, {"subdivisions", level}}}, {"material", "white"}}});
        const Scene s = loadSceneJson("sphere" + std::to_string(level), scene);
        EXPECT_EQ(s.mesh.triangles.size(), 20u << (2 * level)) << level;
        EXPECT_EQ(s.mesh.positions.size(), 10u * (1u << (2 * level)) + 2u) << level;  // Euler: V = F/2 + 2
        const glm::dvec3 c(1, 2, 3);
        for (std::size_t i = 0; i < s.mesh.positions.size(); ++i) {
            const glm::dvec3 d = glm::dvec3(s.mesh.positions[i]) - c;
            EXPECT_NEAR(glm::length(d), 0.5, 1e-6);
            expectNear(s.mesh.normals[i], d / glm::length(d), 1e-6, "exact normal");
        }
        for (std::size_t t = 0; t < s.mesh.triangles.size(); ++t) {  // wound outward
            const glm::dvec3 centroid = (glm::dvec3(s.mesh.positions[s.mesh.triangles[t].x]) +
                                         glm::dvec3(s.mesh.positions[s.mesh.triangles[t].y]) +
                                         glm::dvec3(s.mesh.positions[s.mesh.triangles[t].z])) / 3.0;
            EXPECT_GT(glm::dot(faceNormal(s.mesh, t), centroid - c), 0.0) << t;
        }
    }
    // Default level: 4.
    json scene = validScene();
    scene["objects"] = json::array({{{"sphere", {{"radius", 1}}}, {"material", "white"}}});
    EXPECT_EQ(loadSceneJson("sphere_default", scene).mesh.triangles.size(), 20u * 256u);
}

TEST(SceneFile, NormalsUseTheInverseTranspose) {
    // A unit sphere scaled to an ellipsoid (a, b, c): the normal is (x/a^2, y/b^2, z/c^2), normalised.
    json scene = validScene();
    scene["objects"] = json::array({{{"sphere", {{"radius", 1}, {"subdivisions", 2}}},
                                     {"material", "white"},
                                     {"transform", {{"scale", {2, 1, 0.5}}}}}});
    const Scene s = loadSceneJson("ellipsoid", scene);
    const glm::dvec3 abc(2, 1, 0.5);
    for (std::size_t i = 0; i < s.mesh.positions.size(); ++i) {
        const glm::dvec3 p(s.mesh.positions[i]);
        const glm::dvec3 want = glm::normalize(p / (abc * abc));
        expectNear(s.mesh.normals[i], want, 1e-5, "ellipsoid normal");
    }
}

TEST(SceneFile, BundledScenesLoad) {
    std::size_t count = 0;
    for (const auto& entry : fs::directory_iterator(SRBF_SCENES)) {
        if (entry.path().extension() != ".json") continue;
        ++count;
        SCOPED_TRACE(entry.path().string());
        Scene s;
        ASSERT_NO_THROW(s = loadScene(entry.path()));
        EXPECT_FALSE(s.envmaps.empty());
        EXPECT_FALSE(s.mesh.triangles.empty());
        for (const auto& n : s.mesh.normals) ASSERT_NEAR(glm::length(n), 1.0f, 1e-5f);
    }
    EXPECT_GE(count, 2u);
    const Scene small = loadScene(fs::path(SRBF_SCENES) / "test_small.json");
    EXPECT_EQ(small.camera.width, 64);
    EXPECT_EQ(small.camera.height, 64);
    EXPECT_EQ(small.mesh.triangles.size(), 20u * 64u + 2u);  // icosphere level 3 + plane
    // The main scene: the bunny (69,666 triangles per the data README) and a ground plane.
    const Scene main = loadScene(fs::path(SRBF_SCENES) / "bunny_grace.json");
    EXPECT_EQ(main.camera.width, 256);
    EXPECT_EQ(main.camera.height, 256);
    EXPECT_EQ(main.mesh.triangles.size() + main.degenerateTriangles, 69666u + 2u);
    // Two instances of the dragon (11,102 triangles each) and a plane.
    const Scene dragons = loadScene(fs::path(SRBF_SCENES) / "example_transforms.json");
    EXPECT_EQ(dragons.mesh.triangles.size() + dragons.degenerateTriangles, 2u * 11102u + 2u);
}

// ---------------------------------------------------------------------------------------------
// Mistakes in a scene file: each names the file and the key path.

TEST(SceneErrors, UnknownKey) {
    json s = validScene();
    s["objets"] = json::array();
    expectError("unknown_top", s, "objets", "unknown key");
    s = validScene();
    s["camera"]["fov"] = 40;
    expectError("unknown_camera", s, "camera.fov", "unknown key");
    s = validScene();
    s["objects"][2]["colour"] = "red";
    expectError("unknown_object", s, "objects[2].colour", "unknown key");
    s = validScene();
    s["objects"][1]["plane"]["width"] = 3;
    expectError("unknown_plane", s, "objects[1].plane.width", "unknown key");
    s = validScene();
    s["materials"]["white"]["file"] = "paint.brdf";  // a measured-only key on a Lambert material
    expectError("unknown_material_key", s, "materials.white.file", "unknown key");
    s = validScene();
    s["envmaps"][0]["rotate"] = 30;
    expectError("unknown_env", s, "envmaps[0].rotate", "unknown key");
    s = validScene();
    s["objects"][0]["transform"]["rotation"] = {0, 0, 0};
    expectError("unknown_transform", s, "objects[0].transform.rotation", "unknown key");
}

TEST(SceneErrors, WrongType) {
    json s = validScene();
    s["camera"]["width"] = "64";
    expectError("type_width", s, "camera.width", "expected an integer, got a string");
    s = validScene();
    s["camera"]["width"] = 64.5;
    expectError("type_width_float", s, "camera.width", "expected an integer");
    s = validScene();
    s["envmaps"][0]["scale"] = json::array({1});
    expectError("type_scale", s, "envmaps[0].scale", "expected a number");
    s = validScene();
    s["objects"][0]["transform"]["translate"] = {1, "a", 3};
    expectError("type_translate", s, "objects[0].transform.translate[1]", "expected a number");
    s = validScene();
    s["camera"]["eye"] = {1, 2};
    expectError("type_eye", s, "camera.eye", "3 numbers");
    s = validScene();
    s["objects"][2]["material"] = 3;
    expectError("type_material", s, "objects[2].material", "expected a string");
    s = validScene();
    s["envmaps"] = {{"file", "env.hdr"}};  // an object, not an array of them
    expectError("type_envmaps", s, "envmaps", "expected an array");
    s = validScene();
    s["materials"]["white"]["type"] = "phong";
    expectError("type_material_type", s, "materials.white.type", "unknown material type");
}

TEST(SceneErrors, MissingFile) {
    json s = validScene();
    s["envmaps"][0]["file"] = "nowhere.hdr";
    expectError("missing_env", s, "envmaps[0].file", "nowhere.hdr");
    s = validScene();
    s["objects"][0]["mesh"] = "meshes/missing.glb";
    expectError("missing_mesh", s, "objects[0].mesh", "missing.glb");
    s = validScene();
    s["materials"]["paint"]["file"] = "gone.brdf";
    expectError("missing_brdf", s, "materials.paint.file", "gone.brdf");
    s["materials"]["paint"]["file"] = "felt_rgb.bsdf";  // and where RGL files come from
    expectError("missing_rgl", s, "materials.paint.file", "felt_rgb.bsdf: no such file (RGL material database files: https://rgl.epfl.ch/materials)");
    s = validScene();
    s["envmaps"][0]["file"] = ".";  // a directory is not a file
    expectError("env_directory", s, "envmaps[0].file", "a directory, not a file");
}

TEST(SceneErrors, HostileTextGivesShortErrorsQuickly) {
    // A megabyte of '[' (once minutes to report, quadratic in the depth).
    expectErrorText("deep", std::string(1 << 20, '['), "", "nested deeper than 32 levels");
    // A 1 MB unknown key with a NUL in it: quoted in short, escaped.
    json s = validScene();
    s["camera"][std::string("x\0y", 3) + std::string(1 << 20, 'k')] = 1;
    const fs::path file = writeScene("long_key", s);
    try {
        loadScene(file);
        ADD_FAILURE() << "loaded";
    } catch (const SceneError& e) {
        const std::string msg = e.what();
        EXPECT_LT(msg.size(), 600u) << msg.substr(0, 600);
        EXPECT_NE(msg.find("camera.x\\x00ykkk"), std::string::npos) << msg.substr(0, 600);
        EXPECT_NE(msg.find("unknown key"), std::string::npos) << msg.substr(0, 600);
    }
    s = validScene();
    s["envmaps"][0]["file"] = std::string("env.hdr\0.exr", 12);
    expectError("nul_name", s, "envmaps[0].file", "NUL");
    s = validScene();
    s["camera"]["eye"] = {3e38, 3e38, 3e38};
    expectError("far_eye", s, "camera.eye[0]", "beyond the coordinates");
    // Geometry too: the BVH's slab distances stay finite only within |x| <= 1e15 (bvh.glsl).
    s = validScene();
    s["objects"][0]["transform"]["translate"] = {2e15, 0, 0};
    expectError("far_mesh", s, "objects[0].mesh", "beyond the coordinates the renderer takes");
    s = validScene();
    s["objects"][1]["plane"]["size"] = {4e15, 4};
    expectError("huge_plane", s, "objects[1].plane", "beyond the coordinates the renderer takes");
}

TEST(SceneErrors, UndefinedMaterial) {
    json s = validScene();
    s["objects"][2]["material"] = "gold";
    expectError("undefined_material", s, "objects[2].material", "\"gold\" is not defined");
    s = validScene();
    s["objects"][0].erase("material");
    expectError("missing_material", s, "objects[0].material", "required");
}

TEST(SceneErrors, NonFiniteNumber) {
    json s = validScene();
    s["objects"][2]["sphere"]["radius"] = 1e39;  // a double, but infinite as a float
    expectError("float_overflow", s, "objects[2].sphere.radius", "not finite");
    // JSON has no NaN/Inf literals; an overflowing literal is caught while parsing, with its path.
    std::string text = validScene().dump();
    const std::string eye = "\"eye\":[0,1,4]";
    ASSERT_NE(text.find(eye), std::string::npos);
    text.replace(text.find(eye), eye.size(), "\"eye\":[0,1e999,4]");
    expectErrorText("double_overflow", text, "camera.eye[1]", "overflow");
    text = validScene().dump();
    text.replace(text.find(eye), eye.size(), "\"eye\":[0,NaN,4]");
    expectErrorText("nan_literal", text, "camera.eye[1]", "invalid JSON");
}

TEST(SceneErrors, BadCamera) {
    const std::vector<std::pair<std::string, json>> bad = {
        {"width", 0}, {"width", 16385}, {"height", -3}, {"fov_y", 0}, {"fov_y", 180}, {"fov_y", -10}};
    int i = 0;
    for (const auto& [key, value] : bad) {
        json s = validScene();
        s["camera"][key] = value;
        expectError("camera" + std::to_string(i++), s, "camera." + key);
    }
    json s = validScene();
    s["camera"]["target"] = s["camera"]["eye"];
    expectError("camera_eye_target", s, "camera.target", "equals");
    s = validScene();
    s["camera"]["up"] = {0, 1, 4};  // along eye - target
    expectError("camera_up", s, "camera.up", "parallel");
    s = validScene();
    s["camera"].erase("eye");
    expectError("camera_no_eye", s, "camera.eye", "required");
    s = validScene();
    s.erase("camera");
    expectError("no_camera", s, "camera", "required");
    // At the bound itself it is fine.
    s = validScene();
    s["camera"]["width"] = 16384;
    EXPECT_EQ(loadSceneJson("camera_max", s).camera.width, 16384);
}

TEST(SceneErrors, OtherMistakes) {
    json s = validScene();
    s["envmaps"] = json::array();
    expectError("no_envmap", s, "envmaps", "at least one");
    s = validScene();
    s["objects"][2]["plane"] = {{"size", 1}};  // two kinds of geometry in one object
    expectError("two_shapes", s, "objects[2]", "exactly one");
    s = validScene();
    s["objects"][1]["plane"]["size"] = {1, 0};
    expectError("plane_zero", s, "objects[1].plane.size[1]", "> 0");
    s = validScene();
    s["objects"][1]["plane"]["normal"] = {0, 0, 0};
    expectError("plane_normal", s, "objects[1].plane.normal", "zero");
    s = validScene();
    s["objects"][2]["sphere"]["subdivisions"] = 9;
    expectError("sphere_level", s, "objects[2].sphere.subdivisions");
    s = validScene();
    s["objects"][0]["transform"]["scale"] = {1, 0, 1};
    expectError("singular", s, "objects[0].transform", "singular");
    s = validScene();
    s["objects"][0]["transform"] = {{"matrix", {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 1, 1}}}};
    expectError("projective", s, "objects[0].transform.matrix[3]", "last row");
    s = validScene();
    s["materials"]["white"]["albedo"] = {0.5, 1.5, 0.5};
    expectError("albedo", s, "materials.white.albedo[1]", "[0, 1]");
    s = validScene();
    s["materials"]["paint"]["spectrum_to_rgb"] = "pbrt-v3";
    expectError("spectrum_unknown", s, "materials.paint.spectrum_to_rgb", "known: balanced, pbrt-v2");
    s = validScene();
    writeText(tmpDir() / "scenes" / "paint.binary", "placeholder");
    s["materials"]["paint"]["file"] = "paint.binary";
    s["materials"]["paint"]["spectrum_to_rgb"] = "pbrt-v2";
    expectError("spectrum_merl", s, "materials.paint.spectrum_to_rgb", "Cornell .brdf files only");
    // A duplicate key, which a plain JSON parser would silently collapse.
    std::string text = validScene().dump();
    text.replace(text.find("\"fov_y\":40"), 10, "\"fov_y\":40,\"fov_y\":50");
    expectErrorText("duplicate_key", text, "camera.fov_y", "twice");
    expectErrorText("syntax", "{\"camera\": {\"eye\": [0, 0, 1],}", "", "line 1");
}

// ---------------------------------------------------------------------------------------------
// glTF

TEST(Gltf, BunnyMatchesAnIndependentReading) {
    const fs::path bunny = fs::path(SRBF_SCENES) / "meshes" / "bunny.glb";
    // Read the GLB by hand: JSON chunk, then the positions and u32 indices in the BIN chunk.
    const std::vector<unsigned char> bytes = readBytes(bunny);
    ASSERT_GT(bytes.size(), 20u);
    std::uint32_t jsonLen;
    std::memcpy(&jsonLen, bytes.data() + 12, 4);
    const json doc = json::parse(std::string(bytes.begin() + 20, bytes.begin() + 20 + jsonLen));
    const unsigned char* bin = bytes.data() + 20 + jsonLen + 8;
    const json& posAcc = doc["accessors"][doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"].get<int>()];
    const json& idxAcc = doc["accessors"][doc["meshes"][0]["primitives"][0]["indices"].get<int>()];
    ASSERT_EQ(idxAcc["componentType"], 5125);
    const json& posView = doc["bufferViews"][posAcc["bufferView"].get<int>()];
    const json& idxView = doc["bufferViews"][idxAcc["bufferView"].get<int>()];
    const std::size_t nIdx = idxAcc["count"];
    EXPECT_EQ(nIdx / 3, 69666u);  // the data README's count
    auto position = [&](std::uint32_t i) {
        float f[3];
        std::memcpy(f, bin + posView["byteOffset"].get<std::size_t>() + posAcc.value("byteOffset", 0) + 12 * i, 12);
        return glm::vec3(f[0], f[1], f[2]);
    };
    glm::vec3 lo(std::numeric_limits<float>::max()), hi(-std::numeric_limits<float>::max());
    std::size_t degenerate = 0;
    for (std::size_t t = 0; t < nIdx / 3; ++t) {
        std::uint32_t idx[3];
        std::memcpy(idx, bin + idxView["byteOffset"].get<std::size_t>() + idxAcc.value("byteOffset", 0) + 12 * t, 12);
        const glm::dvec3 a(position(idx[0])), b(position(idx[1])), c(position(idx[2]));
        if (glm::length(glm::cross(b - a, c - a)) == 0.0) {
            ++degenerate;
            continue;
        }
        for (auto i : idx) {
            lo = glm::min(lo, position(i));
            hi = glm::max(hi, position(i));
        }
    }

    json scene = sceneAround(fs::absolute(bunny).string());
    const Scene s = loadSceneJson("bunny", scene);
    EXPECT_EQ(s.degenerateTriangles, degenerate);
    EXPECT_EQ(s.mesh.triangles.size(), 69666u - degenerate);
    glm::vec3 slo(std::numeric_limits<float>::max()), shi(-std::numeric_limits<float>::max());
    for (const auto& p : s.mesh.positions) {
        slo = glm::min(slo, p);
        shi = glm::max(shi, p);
    }
    for (int k = 0; k < 3; ++k) {
        EXPECT_EQ(slo[k], lo[k]) << k;
        EXPECT_EQ(shi[k], hi[k]) << k;
        // and within the accessor's declared bounds
        EXPECT_GE(slo[k], posAcc["min"][k].get<float>());
        EXPECT_LE(shi[k], posAcc["max"][k].get<float>());
    }
    // Computed normals: unit, and on the side of the winding for nearly every triangle.
    std::size_t agree = 0;
    for (const auto& n : s.mesh.normals) ASSERT_NEAR(glm::length(n), 1.0f, 1e-5f);
    for (std::size_t t = 0; t < s.mesh.triangles.size(); ++t) {
        const glm::uvec3 tri = s.mesh.triangles[t];
        const glm::dvec3 avg = glm::dvec3(s.mesh.normals[tri.x]) + glm::dvec3(s.mesh.normals[tri.y]) +
                               glm::dvec3(s.mesh.normals[tri.z]);
        agree += glm::dot(avg, faceNormal(s.mesh, t)) > 0.0;
    }
    EXPECT_GT(double(agree), 0.99 * double(s.mesh.triangles.size()));
}

TEST(Gltf, TransformHierarchy) {
    GltfBuilder b;
    const int pos = b.positions({{1, 0, 0}, {0, 1, 0}, {0, 0, 1}});
    const int mesh = b.mesh({{{"attributes", {{"POSITION", pos}}}}});
    // child: rotate 90 degrees about +z (quaternion x,y,z,w), then translate (0,1,0)
    const double h = std::sqrt(0.5);
    const int child = b.node({{"mesh", mesh}, {"rotation", {0, 0, h, h}}, {"translation", {0, 1, 0}}});
    // parent: scale 2, then translate (10,0,0)
    const int parent = b.node({{"children", {child}}, {"scale", {2, 2, 2}}, {"translation", {10, 0, 0}}});
    // a second root given as a column-major matrix: translate (0,0,-7)
    const int other = b.node({{"mesh", mesh}, {"matrix", {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, -7, 1}}});
    b.doc()["scenes"] = {{{"nodes", {parent, other}}}};
    b.doc()["scene"] = 0;
    b.writeGltf(tmpDir() / "scenes" / "hierarchy.gltf");
    // The scene file's transform applies on top: translate (0,0,5).
    const Scene s = loadSceneJson("hierarchy", sceneAround("hierarchy.gltf", {{"translate", {0, 0, 5}}}));
    ASSERT_EQ(s.mesh.triangles.size(), 2u);
    // (1,0,0): rot -> (0,1,0), +(0,1,0) -> (0,2,0), x2 -> (0,4,0), +(10,0,0) -> (10,4,0), +z5.
    EXPECT_TRUE(hasVertex(s, {10, 4, 5}));
    // (0,1,0): rot -> (-1,0,0) -> (-1,1,0) -> (-2,2,0) -> (8,2,0) -> (8,2,5)
    EXPECT_TRUE(hasVertex(s, {8, 2, 5}));
    // (0,0,1): -> (0,0,1) -> (0,1,1) -> (0,2,2) -> (10,2,2) -> (10,2,7)
    EXPECT_TRUE(hasVertex(s, {10, 2, 7}));
    // Matrix node: (1,0,-2), (0,1,-2), (0,0,-1).
    EXPECT_TRUE(hasVertex(s, {1, 0, -2}));
    EXPECT_TRUE(hasVertex(s, {0, 1, -2}));
    EXPECT_TRUE(hasVertex(s, {0, 0, -1}));
}

TEST(Gltf, DefaultSceneOrAllRoots) {
    GltfBuilder b;
    const int pos = b.positions({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}});
    const int mesh = b.mesh({{{"attributes", {{"POSITION", pos}}}}});
    const int a = b.node({{"mesh", mesh}, {"translation", {100, 0, 0}}});
    const int child = b.node({{"mesh", mesh}, {"translation", {0, 0, 1}}});
    const int c = b.node({{"mesh", mesh}, {"translation", {200, 0, 0}}, {"children", {child}}});
    // Instancing: the same mesh under three nodes.
    b.doc()["scenes"] = {{{"nodes", {a}}}, {{"nodes", {c}}}};
    b.doc()["scene"] = 1;
    b.writeGltf(tmpDir() / "scenes" / "scenes_default.gltf");
    Scene s = loadSceneJson("default_scene", sceneAround("scenes_default.gltf"));
    EXPECT_EQ(s.mesh.triangles.size(), 2u);  // c and its child, not a
    EXPECT_TRUE(hasVertex(s, {200, 0, 0}));
    EXPECT_TRUE(hasVertex(s, {200, 0, 1}));
    EXPECT_FALSE(hasVertex(s, {100, 0, 0}));

    b.doc().erase("scene");
    b.doc().erase("scenes");
    b.writeGltf(tmpDir() / "scenes" / "scenes_none.gltf");
    s = loadSceneJson("no_scene", sceneAround("scenes_none.gltf"));
    EXPECT_EQ(s.mesh.triangles.size(), 3u);  // roots a and c, and c's child once
    EXPECT_TRUE(hasVertex(s, {100, 0, 0}));
    EXPECT_TRUE(hasVertex(s, {200, 0, 1}));
}

TEST(Gltf, IndexTypesStridesAndNonIndexed) {
    // One quad (z = 0, normal +z), four ways, each shifted along x by its primitive's index.
    GltfBuilder b;
    json prims = json::array();
    for (int k = 0; k < 4; ++k) {
        const float x = float(10 * k);
        const std::vector<glm::vec3> quad = {{x, 0, 0}, {x + 1, 0, 0}, {x + 1, 1, 0}, {x, 1, 0}};
        if (k == 3) {  // non-indexed, interleaved with padding: byteStride 24
            const std::vector<int> order = {0, 1, 2, 0, 2, 3};
            std::vector<float> inter;
            for (int i : order) inter.insert(inter.end(), {quad[i].x, quad[i].y, quad[i].z, -1.f, -1.f, -1.f});
            const int acc = b.accessor(b.view(inter, 24), 5126, 6, "VEC3");
            prims.push_back({{"attributes", {{"POSITION", acc}}}, {"mode", 4}});
            continue;
        }
        const int pos = b.positions(quad);
        int idx;
        if (k == 0) idx = b.indices(std::vector<std::uint8_t>{0, 1, 2, 0, 2, 3});
        else if (k == 1) idx = b.indices(std::vector<std::uint16_t>{0, 1, 2, 0, 2, 3});
        else idx = b.indices(std::vector<std::uint32_t>{0, 1, 2, 0, 2, 3});
        prims.push_back({{"attributes", {{"POSITION", pos}}}, {"indices", idx}});
    }
    b.node({{"mesh", b.mesh(prims)}});
    for (const bool glb : {false, true}) {
        const std::string name = glb ? "index_types.glb" : "index_types.gltf";
        glb ? b.writeGlb(tmpDir() / "scenes" / name) : b.writeGltf(tmpDir() / "scenes" / name);
        const Scene s = loadSceneJson(glb ? "index_types_glb" : "index_types_gltf", sceneAround(name));
        ASSERT_EQ(s.mesh.triangles.size(), 8u) << name;
        for (std::size_t t = 0; t < 8; ++t) {
            const int k = int(t / 2);
            const double x0 = 10.0 * k;
            EXPECT_NEAR(glm::dot(faceNormal(s.mesh, t), glm::dvec3(0, 0, 1)), 1.0, 1e-9) << name << " " << t;
            for (int c = 0; c < 3; ++c) {
                const glm::vec3 p = s.mesh.positions[s.mesh.triangles[t][c]];
                EXPECT_TRUE(p.x == x0 || p.x == x0 + 1) << name << " " << t << " x " << p.x;
                EXPECT_TRUE(p.y == 0 || p.y == 1) << name;
                EXPECT_EQ(p.z, 0.0f) << name;
            }
            expectNear(s.mesh.normals[s.mesh.triangles[t].x], {0, 0, 1}, 1e-6, "flat quad normal");
        }
        // Each quad's two triangles cover its four corners.
        for (int k = 0; k < 4; ++k)
            for (const glm::dvec3 corner : {glm::dvec3(0, 0, 0), glm::dvec3(1, 0, 0), glm::dvec3(1, 1, 0), glm::dvec3(0, 1, 0)})
                EXPECT_TRUE(hasVertex(s, corner + glm::dvec3(10.0 * k, 0, 0))) << name << " quad " << k;
    }
}

TEST(Gltf, StripsFansSparseAndSkippedLines) {
    GltfBuilder b;
    const std::vector<glm::vec3> quad = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}};  // strip order
    const int strip = b.positions(quad);
    const int fan = b.positions({{0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}});
    // Sparse: base positions of a triangle at z = 2, vertex 1 replaced by (5, 0, 2).
    const int base = b.positions({{0, 0, 2}, {1, 0, 2}, {0, 1, 2}});
    const int sIdx = b.view(std::vector<std::uint16_t>{1, 0});  // padded to 4 bytes
    const int sVal = b.view(std::vector<float>{5, 0, 2});
    b.doc()["accessors"][base]["sparse"] = {{"count", 1},
                                            {"indices", {{"bufferView", sIdx}, {"componentType", 5123}}},
                                            {"values", {{"bufferView", sVal}}}};
    const int lines = b.positions({{0, 0, 9}, {1, 0, 9}});
    b.node({{"mesh", b.mesh({{{"attributes", {{"POSITION", strip}}}, {"mode", 5}},
                             {{"attributes", {{"POSITION", fan}}}, {"mode", 6}},
                             {{"attributes", {{"POSITION", base}}}},
                             {{"attributes", {{"POSITION", lines}}}, {"mode", 1}}})}});
    b.writeGltf(tmpDir() / "scenes" / "modes.gltf");
    const Scene s = loadSceneJson("modes", sceneAround("modes.gltf"));
    ASSERT_EQ(s.mesh.triangles.size(), 5u);
    EXPECT_EQ(s.skippedPrimitives, 1u);
    for (std::size_t t = 0; t < 5; ++t)  // strips and fans keep a consistent winding
        EXPECT_NEAR(glm::dot(faceNormal(s.mesh, t), glm::dvec3(0, 0, 1)), 1.0, 1e-9) << t;
    for (const glm::dvec3 p : {glm::dvec3(1, 1, 0), glm::dvec3(1, 1, 1), glm::dvec3(0, 1, 1), glm::dvec3(5, 0, 2)})
        EXPECT_TRUE(hasVertex(s, p)) << p.x << " " << p.y << " " << p.z;
    EXPECT_FALSE(hasVertex(s, {1, 0, 2}));  // replaced by the sparse value
    EXPECT_FALSE(hasVertex(s, {0, 0, 9}));  // the line is not geometry
}

TEST(Gltf, AngleWeightedSmoothNormals) {
    // A unit cube, 8 shared corners, two triangles per face with diagonals that differ from face
    // to face: a corner touches 1 or 2 triangles of each of its faces, but its angle there always
    // sums to 90 degrees, so only angle weighting gives exactly (+-1, +-1, +-1)/sqrt(3).
    std::vector<glm::vec3> corners;
    for (int i = 0; i < 8; ++i) corners.emplace_back(i & 1, (i >> 1) & 1, (i >> 2) & 1);
    const std::vector<std::uint32_t> idx = {
        0, 2, 3, 0, 3, 1,   // z = 0, outward -z
        4, 5, 7, 4, 7, 6,   // z = 1
        0, 1, 5, 0, 5, 4,   // y = 0
        2, 6, 7, 2, 7, 3,   // y = 1
        0, 4, 6, 0, 6, 2,   // x = 0
        1, 3, 7, 1, 7, 5};  // x = 1
    GltfBuilder b;
    const int shared = b.positions(corners);
    const int sharedIdx = b.indices(idx);
    // The same cube with 24 split vertices (4 per face), non-indexed: welding must restore it.
    std::vector<glm::vec3> split;
    for (std::uint32_t i : idx) split.push_back(corners[i] + glm::vec3(5, 0, 0));
    const int splitPos = b.positions(split);
    b.node({{"mesh", b.mesh({{{"attributes", {{"POSITION", shared}}}, {"indices", sharedIdx}},
                             {{"attributes", {{"POSITION", splitPos}}}}})}});
    b.writeGltf(tmpDir() / "scenes" / "cube.gltf");
    const Scene s = loadSceneJson("cube", sceneAround("cube.gltf"));
    ASSERT_EQ(s.mesh.triangles.size(), 24u);
    for (std::size_t i = 0; i < s.mesh.positions.size(); ++i) {
        glm::dvec3 p(s.mesh.positions[i]);
        if (p.x >= 4.0) p.x -= 5.0;
        const glm::dvec3 want = glm::normalize(p * 2.0 - 1.0);
        expectNear(s.mesh.normals[i], want, 1e-6, "cube corner normal");
        EXPECT_NEAR(glm::length(s.mesh.normals[i]), 1.0f, 1e-6f);
    }
    for (std::size_t t = 0; t < 24; ++t) {  // outward winding preserved
        const glm::uvec3 tri = s.mesh.triangles[t];
        glm::dvec3 c = (glm::dvec3(s.mesh.positions[tri.x]) + glm::dvec3(s.mesh.positions[tri.y]) +
                        glm::dvec3(s.mesh.positions[tri.z])) / 3.0;
        c -= t < 12 ? glm::dvec3(0.5) : glm::dvec3(5.5, 0.5, 0.5);
        EXPECT_GT(glm::dot(faceNormal(s.mesh, t), c), 0.0) << t;
    }

    // A tetra corner with unequal angles: (0,0,0) of the tetra (0,0,0),(1,0,0),(0,1,0),(0,0,1)
    // has 90 degrees in each of its three faces: normal -(1,1,1)/sqrt(3). Vertex (1,0,0) has
    // 45 degrees in faces y=0 and z=0 and 60 in the slanted one: -45*(y) -45*(z) + 60*(1,1,1)/sqrt3.
    GltfBuilder t;
    const int tp = t.positions({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}});
    const int ti = t.indices(std::vector<std::uint8_t>{0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3});
    t.node({{"mesh", t.mesh({{{"attributes", {{"POSITION", tp}}}, {"indices", ti}}})}});
    t.writeGltf(tmpDir() / "scenes" / "tetra_normals.gltf");
    const Scene ts = loadSceneJson("tetra_normals", sceneAround("tetra_normals.gltf"));
    const double q = glm::radians(45.0), sx = glm::radians(60.0);
    const glm::dvec3 diag = glm::normalize(glm::dvec3(1, 1, 1));
    for (std::size_t i = 0; i < ts.mesh.positions.size(); ++i) {
        const glm::dvec3 p(ts.mesh.positions[i]);
        glm::dvec3 want;
        if (p == glm::dvec3(0)) want = -diag;
        else if (p == glm::dvec3(1, 0, 0)) want = glm::normalize(q * glm::dvec3(0, -1, 0) + q * glm::dvec3(0, 0, -1) + sx * diag);
        else continue;
        expectNear(ts.mesh.normals[i], want, 1e-6, "tetra normal");
    }
}

TEST(Gltf, FileNormalsAreUsedAndTransformed) {
    GltfBuilder b;
    const int pos = b.positions({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}});
    const glm::vec3 n = glm::normalize(glm::vec3(1, 1, 1));
    const int nrm = b.positions({n, n, n});  // same layout: float VEC3
    b.node({{"mesh", b.mesh({{{"attributes", {{"POSITION", pos}, {"NORMAL", nrm}}}}})}});
    b.writeGltf(tmpDir() / "scenes" / "with_normals.gltf");
    const Scene s = loadSceneJson("with_normals", sceneAround("with_normals.gltf", {{"scale", {2, 1, 1}}}));
    ASSERT_EQ(s.mesh.normals.size(), 3u);
    const glm::dvec3 want = glm::normalize(glm::dvec3(0.5, 1, 1));  // inverse transpose of diag(2,1,1)
    for (const auto& got : s.mesh.normals) expectNear(got, want, 1e-6, "file normal");
}

TEST(Gltf, DegenerateTrianglesAreDroppedAndCounted) {
    GltfBuilder b;
    const float nan = std::numeric_limits<float>::quiet_NaN();
    const int pos = b.positions({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {2, 0, 0}, {nan, 0, 0}, {0, 0, 1}});
    const int idx = b.indices(std::vector<std::uint16_t>{
        0, 1, 2,    // fine
        0, 0, 2,    // repeated index
        0, 1, 3,    // collinear
        0, 4, 2,    // NaN corner
        0, 2, 5});  // fine
    b.node({{"mesh", b.mesh({{{"attributes", {{"POSITION", pos}}}, {"indices", idx}}})}});
    b.writeGltf(tmpDir() / "scenes" / "degenerate.gltf");
    const Scene s = loadSceneJson("degenerate", sceneAround("degenerate.gltf"));
    EXPECT_EQ(s.degenerateTriangles, 3u);
    ASSERT_EQ(s.mesh.triangles.size(), 2u);
    EXPECT_EQ(s.mesh.positions.size(), 4u);  // (2,0,0) and the NaN vertex are unused, not kept
    for (const auto& p : s.mesh.positions) EXPECT_TRUE(std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z));
    for (const auto& n : s.mesh.normals) EXPECT_NEAR(glm::length(n), 1.0f, 1e-6f);

    // Nothing but degenerates is an error, not an empty object.
    GltfBuilder d;
    const int dp = d.positions({{0, 0, 0}, {1, 0, 0}, {2, 0, 0}});
    d.node({{"mesh", d.mesh({{{"attributes", {{"POSITION", dp}}}}})}});
    d.writeGltf(tmpDir() / "scenes" / "all_degenerate.gltf");
    expectError("all_degenerate", sceneAround("all_degenerate.gltf"), "objects[0].mesh", "degenerate");
}

TEST(Gltf, RequiredUnsupportedExtensionIsAnError) {
    for (const bool glb : {false, true}) {
        GltfBuilder b;
        const int pos = b.accessor(-1, 5126, 3, "VEC3");  // data only in the Draco stream
        const int idx = b.accessor(-1, 5123, 3, "SCALAR");
        const int view = b.view(std::vector<std::uint8_t>{1, 2, 3, 4});
        b.node({{"mesh", b.mesh({{{"attributes", {{"POSITION", pos}}},
                                  {"indices", idx},
                                  {"extensions", {{"KHR_draco_mesh_compression",
                                                   {{"bufferView", view}, {"attributes", {{"POSITION", 0}}}}}}}}})}});
        b.doc()["extensionsUsed"] = {"KHR_draco_mesh_compression"};
        b.doc()["extensionsRequired"] = {"KHR_draco_mesh_compression"};
        const std::string name = glb ? "draco.glb" : "draco.gltf";
        glb ? b.writeGlb(tmpDir() / "scenes" / name) : b.writeGltf(tmpDir() / "scenes" / name);
        expectError(glb ? "draco_glb" : "draco_gltf", sceneAround(name), "objects[0].mesh", "KHR_draco_mesh_compression");
    }
    // A required extension that changes nothing we read is accepted.
    GltfBuilder b;
    const int pos = b.positions({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}});
    b.node({{"mesh", b.mesh({{{"attributes", {{"POSITION", pos}}}}})}});
    b.doc()["extensionsUsed"] = {"KHR_materials_emissive_strength"};
    b.doc()["extensionsRequired"] = {"KHR_materials_emissive_strength"};
    b.writeGltf(tmpDir() / "scenes" / "materials_ext.gltf");
    EXPECT_EQ(loadSceneJson("materials_ext", sceneAround("materials_ext.gltf")).mesh.triangles.size(), 1u);
}

TEST(Gltf, DeepChainsLoadAndExplodingHierarchiesAreRefused) {
    // 10,000 nodes, each the only child of the one before (once a stack overflow), each
    // translating by (0, 0, 1e-3): the triangle ends up at z = 10.
    GltfBuilder b;
    const int mesh = b.mesh({{{"attributes", {{"POSITION", b.positions({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}})}}}}});
    const int depth = 10000;
    for (int i = 0; i < depth; ++i) {
        json n = {{"translation", {0, 0, 1e-3}}};
        if (i + 1 < depth) n["children"] = {i + 1};
        else n["mesh"] = mesh;
        b.node(n);
    }
    b.doc()["scenes"] = {{{"nodes", {0}}}};
    b.writeGltf(tmpDir() / "scenes" / "chain.gltf");
    const Scene s = loadSceneJson("chain", sceneAround("chain.gltf"));
    ASSERT_EQ(s.mesh.triangles.size(), 1u);
    EXPECT_TRUE(hasVertex(s, {0, 0, 10}, 1e-3));
    // 40 levels, each listing the next twice: 2^40 instances in 2 KB.
    GltfBuilder e;
    const int m = e.mesh({{{"attributes", {{"POSITION", e.positions({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}})}}}}});
    for (int i = 0; i < 40; ++i) e.node(i + 1 < 40 ? json{{"children", {i + 1, i + 1}}} : json{{"mesh", m}});
    e.doc()["scenes"] = {{{"nodes", {0}}}};
    e.writeGltf(tmpDir() / "scenes" / "explode.gltf");
    expectError("explode", sceneAround("explode.gltf"), "objects[0].mesh", "instances more than");
}

TEST(Gltf, ValuesTinygltfWouldReplaceAreRefused) {
    auto broken = [](const std::string& name, const std::function<void(json&)>& edit, const std::string& mentions) {
        GltfBuilder b;
        const int pos = b.positions({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}});
        b.node({{"mesh", b.mesh({{{"attributes", {{"POSITION", pos}}}}})}});
        edit(b.doc());
        b.writeGltf(tmpDir() / "scenes" / (name + ".gltf"));
        expectError(name, sceneAround(name + ".gltf"), "objects[0].mesh", mentions);
    };
    broken("neg_offset", [](json& d) { d["accessors"][0]["byteOffset"] = -4; }, "accessors[0].byteOffset");
    broken("huge_count", [](json& d) { d["accessors"][0]["count"] = 2147483648ll; }, "past the end");
    broken("bad_mode", [](json& d) { d["meshes"][0]["primitives"][0]["mode"] = -1; }, "mode");
    broken("short_matrix", [](json& d) { d["nodes"][0]["matrix"] = {1, 0, 0}; }, "nodes[0].matrix");
    broken("old_version", [](json& d) { d["asset"]["version"] = "1.0"; }, "asset.version");
    broken("sparse_count", [](json& d) {
        d["accessors"][0]["sparse"] = {{"count", 2147483648ll},
                                       {"indices", {{"bufferView", 0}, {"componentType", 5125}}},
                                       {"values", {{"bufferView", 0}}}};
    }, "sparse.count");
}

TEST(Gltf, BrokenFilesAreErrors) {
    // An index past the vertex count.
    GltfBuilder b;
    const int pos = b.positions({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}});
    const int idx = b.indices(std::vector<std::uint8_t>{0, 1, 3});
    b.node({{"mesh", b.mesh({{{"attributes", {{"POSITION", pos}}}, {"indices", idx}}})}});
    b.writeGltf(tmpDir() / "scenes" / "bad_index.gltf");
    expectError("bad_index", sceneAround("bad_index.gltf"), "objects[0].mesh", "out of range");
    // An accessor that runs past its view.
    GltfBuilder c;
    const int v = c.view(std::vector<float>{0, 0, 0, 1, 0, 0});
    const int a = c.accessor(v, 5126, 3, "VEC3");
    c.node({{"mesh", c.mesh({{{"attributes", {{"POSITION", a}}}}})}});
    c.writeGltf(tmpDir() / "scenes" / "short_view.gltf");
    expectError("short_view", sceneAround("short_view.gltf"), "objects[0].mesh", "past the end");
    // Quantized positions.
    GltfBuilder q;
    const int qv = q.view(std::vector<std::uint16_t>{0, 0, 0, 1, 0, 0, 0, 1, 0, 0});
    const int qa = q.accessor(qv, 5123, 3, "VEC3");
    q.node({{"mesh", q.mesh({{{"attributes", {{"POSITION", qa}}}}})}});
    q.writeGltf(tmpDir() / "scenes" / "quantized.gltf");
    expectError("quantized", sceneAround("quantized.gltf"), "objects[0].mesh", "float VEC3");
    // Not glTF at all, and only points.
    writeText(tmpDir() / "scenes" / "garbage.glb", "this is not a mesh");
    expectError("garbage", sceneAround("garbage.glb"), "objects[0].mesh", "garbage.glb");
    GltfBuilder p;
    const int pp = p.positions({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}});
    p.node({{"mesh", p.mesh({{{"attributes", {{"POSITION", pp}}}, {"mode", 0}}})}});
    p.writeGltf(tmpDir() / "scenes" / "points.gltf");
    expectError("points", sceneAround("points.gltf"), "objects[0].mesh", "no triangles");
}

// ---------------------------------------------------------------------------------------------
// PLY, OBJ and gzip-compressed meshes

namespace {

using srbf::scene::MeshStats;
using srbf::scene::ObjectGeometry;

std::string gzip(const std::string& data) {
    z_stream z{};
    EXPECT_EQ(deflateInit2(&z, 6, Z_DEFLATED, 16 + MAX_WBITS, 8, Z_DEFAULT_STRATEGY), Z_OK);
    std::string out(deflateBound(&z, uLong(data.size())) + 32, '\0');
    z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(data.data()));
    z.avail_in = uInt(data.size());
    z.next_out = reinterpret_cast<Bytef*>(out.data());
    z.avail_out = uInt(out.size());
    EXPECT_EQ(deflate(&z, Z_FINISH), Z_STREAM_END);
    out.resize(z.total_out);
    deflateEnd(&z);
    return out;
}

ObjectGeometry readMesh(const fs::path& file, MeshStats* statsOut = nullptr) {
    ObjectGeometry g;
    MeshStats stats;
    srbf::scene::loadMesh(file, glm::dmat4(1.0), g, stats);
    if (statsOut) *statsOut = stats;
    return g;
}

// The corners of every triangle, in order: equal for two readings of the same surface however
// each file shares its vertices.
std::vector<glm::vec3> corners(const ObjectGeometry& g) {
    std::vector<glm::vec3> out;
    for (const glm::uvec3& t : g.triangles)
        for (int k = 0; k < 3; ++k) out.push_back(g.positions[t[k]]);
    return out;
}

template <class T>
void appendBig(std::string& s, T v) {
    unsigned char b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));
    for (std::size_t i = sizeof(T); i-- > 0;) s.push_back(char(b[i]));
}

template <class T>
void appendLittle(std::string& s, T v) {
    s.append(reinterpret_cast<const char*>(&v), sizeof(T));
}

std::string plyHeader(const std::string& format, const std::string& vertexProps, std::size_t vertices,
                      const std::string& faceProps, std::size_t faces) {
    return "ply\nformat " + format + " 1.0\ncomment written by test_scene\nelement vertex " + std::to_string(vertices) +
           "\n" + vertexProps + "element face " + std::to_string(faces) + "\n" + faceProps + "end_header\n";
}

}  // namespace

TEST(MeshFiles, DragonAsPlyObjAndGzipReadsAsTheGlb) {
    const ObjectGeometry glb = readMesh(fs::path(SRBF_SCENES) / "meshes" / "dragon_res4.glb");
    const std::size_t nv = glb.positions.size(), nf = glb.triangles.size();
    ASSERT_EQ(nf, 11102u);
    char buf[96];
    // ASCII as the Stanford repository writes its scans (confidence and intensity per vertex).
    std::string ascii = plyHeader("ascii", "property float x\nproperty float y\nproperty float z\nproperty float confidence\n"
                                           "property float intensity\n", nv, "property list uchar int vertex_indices\n", nf);
    for (const glm::vec3& p : glb.positions) {
        std::snprintf(buf, sizeof buf, "%.9g %.9g %.9g 1 0.5\n", p.x, p.y, p.z);
        ascii += buf;
    }
    for (const glm::uvec3& t : glb.triangles) ascii += "3 " + std::to_string(t.x) + " " + std::to_string(t.y) + " " + std::to_string(t.z) + "\n";
    // Binary big endian: double coordinates, the other name for the corner list, a property
    // after it and an element the reader must skip.
    std::string big = "ply\nformat binary_big_endian 1.0\nelement vertex " + std::to_string(nv) +
                      "\nproperty double x\nproperty double y\nproperty double z\nelement material 2\nproperty list uchar "
                      "float rgb\nelement face " + std::to_string(nf) +
                      "\nproperty list uchar uint vertex_index\nproperty short flags\nend_header\n";
    for (const glm::vec3& p : glb.positions)
        for (int k = 0; k < 3; ++k) appendBig(big, double(p[k]));
    for (int m = 0; m < 2; ++m) {
        big.push_back(char(3));
        for (int k = 0; k < 3; ++k) appendBig(big, 0.25f * float(k));
    }
    for (const glm::uvec3& t : glb.triangles) {
        big.push_back(char(3));
        for (int k = 0; k < 3; ++k) appendBig(big, std::uint32_t(t[k]));
        appendBig(big, std::int16_t(-7));
    }
    // Binary little endian: float coordinates, ushort count and int corners.
    std::string little = plyHeader("binary_little_endian", "property float x\nproperty float y\nproperty float z\n", nv,
                                   "property list ushort int vertex_indices\n", nf);
    for (const glm::vec3& p : glb.positions)
        for (int k = 0; k < 3; ++k) appendLittle(little, p[k]);
    for (const glm::uvec3& t : glb.triangles) {
        appendLittle(little, std::uint16_t(3));
        for (int k = 0; k < 3; ++k) appendLittle(little, std::int32_t(t[k]));
    }
    // OBJ, some faces with relative (negative) indices.
    std::string obj = "# written by test_scene\no dragon\n";
    for (const glm::vec3& p : glb.positions) {
        std::snprintf(buf, sizeof buf, "v %.9g %.9g %.9g\n", p.x, p.y, p.z);
        obj += buf;
    }
    for (std::size_t i = 0; i < nf; ++i) {
        const glm::uvec3 t = glb.triangles[i];
        auto ref = [&](std::uint32_t v) {
            return i % 2 ? std::to_string(std::int64_t(v) - std::int64_t(nv)) : std::to_string(v + 1);
        };
        obj += "f " + ref(t.x) + " " + ref(t.y) + " " + ref(t.z) + "\n";
    }
    const fs::path dir = tmpDir() / "scenes";
    writeText(dir / "dragon_ascii.ply", ascii);
    writeText(dir / "dragon_big.ply", big);
    writeText(dir / "dragon_little.ply", little);
    writeText(dir / "dragon.obj", obj);
    writeText(dir / "dragon.ply.gz", gzip(ascii));
    // Two gzip members, as `cat a.gz b.gz` makes; and a name that says nothing of the format.
    writeText(dir / "dragon_members.obj.gz", gzip(obj.substr(0, obj.size() / 2)) + gzip(obj.substr(obj.size() / 2)));
    writeText(dir / "dragon_mesh.dat", little);

    const std::vector<glm::vec3> want = corners(glb);
    for (const char* name : {"dragon_ascii.ply", "dragon_big.ply", "dragon_little.ply", "dragon.obj", "dragon.ply.gz",
                             "dragon_members.obj.gz", "dragon_mesh.dat"}) {
        MeshStats stats;
        const ObjectGeometry g = readMesh(dir / name, &stats);
        EXPECT_EQ(corners(g) == want, true) << name;
        EXPECT_EQ(stats.skippedPrimitives, 0u) << name;
        EXPECT_EQ(std::count(g.hasNormal.begin(), g.hasNormal.end(), 1), 0) << name;
    }
    // Through a scene: the same triangles as the glb's scene.
    const Scene fromGlb = loadSceneJson("dragon_glb", sceneAround(fs::absolute(fs::path(SRBF_SCENES) / "meshes" / "dragon_res4.glb").string()));
    const Scene fromPly = loadSceneJson("dragon_plygz", sceneAround("dragon.ply.gz"));
    EXPECT_EQ(fromPly.mesh.triangles.size(), fromGlb.mesh.triangles.size());
    EXPECT_EQ(fromPly.degenerateTriangles, fromGlb.degenerateTriangles);
}

TEST(MeshFiles, PolygonsAreFansLinesAreSkippedNormalsAreRead) {
    // A quad, a pentagon and a two-corner face, with per-vertex normals.
    std::string ply = plyHeader("ascii", "property float x\nproperty float y\nproperty float z\nproperty float nx\n"
                                         "property float ny\nproperty float nz\n", 6, "property list uchar int vertex_indices\n", 3);
    ply += "0 0 0 0 0 1\n1 0 0 0 0 1\n1 1 0 0 0 1\n0 1 0 0 0 1\n0.5 1.5 0 0 0 1\n2 2 0 0 0 1\n";
    ply += "4 0 1 2 3\n5 0 1 2 4 3\n2 0 5\n";
    writeText(tmpDir() / "scenes" / "polygons.ply", ply);
    MeshStats stats;
    const ObjectGeometry g = readMesh(tmpDir() / "scenes" / "polygons.ply", &stats);
    const std::vector<glm::uvec3> want = {{0, 1, 2}, {0, 2, 3}, {0, 1, 2}, {0, 2, 4}, {0, 4, 3}};
    EXPECT_EQ(g.triangles, want);
    EXPECT_EQ(stats.skippedPrimitives, 1u);
    ASSERT_EQ(g.normals.size(), 6u);
    EXPECT_EQ(std::count(g.hasNormal.begin(), g.hasNormal.end(), 1), 6);
    EXPECT_EQ(g.normals[4], glm::vec3(0, 0, 1));

    // OBJ: the same polygons; corners with a normal become vertices of their own.
    writeText(tmpDir() / "scenes" / "polygons.obj",
              "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 1.5 0\nvn 0 0 1\nvt 0 0\n"
              "f 1//1 2//1 3//1 4//1\nf 1/1 2/1 3/1 5/1 4/1\nl 1 5\n");
    const ObjectGeometry o = readMesh(tmpDir() / "scenes" / "polygons.obj", &stats);
    ASSERT_EQ(o.triangles.size(), 5u);
    EXPECT_EQ(stats.skippedPrimitives, 1u);  // the line
    EXPECT_EQ(o.positions.size(), 9u);       // 4 corners with a normal, 5 without
    EXPECT_EQ(std::count(o.hasNormal.begin(), o.hasNormal.end(), 1), 4);
    EXPECT_EQ(corners(o), corners(g));
}

TEST(MeshFiles, BrokenFilesAreClearErrors) {
    const std::string xyz = "property float x\nproperty float y\nproperty float z\n";
    const std::string list = "property list uchar int vertex_indices\n";
    const std::string tri = plyHeader("ascii", xyz, 3, list, 1);
    auto broken = [&](const std::string& name, const std::string& bytes, const std::string& detail) {
        writeText(tmpDir() / "scenes" / name, bytes);
        expectError(name, sceneAround(name), "objects[0].mesh", detail);
    };
    broken("index.ply", tri + "0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", "vertex index 3 out of range (3 vertices)");
    broken("negative.ply", tri + "0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n", "vertex index -1 out of range");
    broken("short.ply", tri + "0 0 0\n1 0 0\n0 1 0\n3 0 1\n", "the file ends");
    broken("word.ply", tri + "0 0 zero\n1 0 0\n0 1 0\n3 0 1 2\n", "\"zero\" is not a number");
    broken("huge.ply", tri + "0 0 1e300\n1 0 0\n0 1 0\n3 0 1 2\n", "is not a finite float");
    broken("count.ply", plyHeader("binary_little_endian", xyz, 1000000, list, 1) + std::string(100, '\0'),
           "declares 1000000 entries");
    std::string cut = plyHeader("binary_little_endian", xyz, 3, list, 1) + std::string(36, '\0');
    cut += std::string("\x03\x00\x00\x00\x00\x01\x00\x00", 8);
    broken("cut.ply", cut, "PLY face 0: a list of 3 runs past the end of the file");
    broken("noend.ply", "ply\nformat ascii 1.0\nelement vertex 3\n", "no end_header");
    broken("keyword.ply", "ply\nformat ascii 1.0\nelements vertex 3\nend_header\n", "unknown keyword \"elements\"");
    broken("points.ply", "ply\nformat ascii 1.0\nelement vertex 1\n" + xyz + "end_header\n0 0 0\n", "no face element");
    broken("noz.ply", plyHeader("ascii", "property float x\nproperty float y\n", 1, list, 0) + "0 0\n", "x, y and z");
    broken("bigcount.ply", plyHeader("ascii", xyz, 3, "property list uchar int vertex_indices\n", 1) +
                               "0 0 0\n1 0 0\n0 1 0\n300 0 1 2\n", "out of its type's range");
    const std::string gz = gzip(tri + "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
    broken("truncated.ply.gz", gz.substr(0, gz.size() / 2), "gzip data is truncated");
    broken("obj_index.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "out of range (3 vertices)");
    broken("unknown.mesh", std::string("\x89PNG\r\n\x1a\n", 8) + "IHDR", "it starts with \"\\x89PNG");
    // And one that is fine after all of these: the triangle itself.
    writeText(tmpDir() / "scenes" / "tri.ply", tri + "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
    EXPECT_EQ(loadSceneJson("tri_ply", sceneAround("tri.ply")).mesh.triangles.size(), 1u);
}
