// Scene file loading and validation (format: docs/scene_format.md).
#include "scene/scene.h"

#include "scene/geometry.h"
#include "scene/mesh_file.h"
#include "io/files.h"
#include "lib/bvh.glsl"

#include <nlohmann/json.hpp>

#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <limits>
#include <set>
#include <sstream>
#include <string>
#include <unordered_set>
#include <utility>
#include <vector>

namespace srbf::scene {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr int kMaxImageSize = 16384;
// Cameras and vertices alike: the BVH's slab distances stay finite within these (bvh.glsl).
const double kMaxCoordinate = kBvhMaxCoordinate;
constexpr int kMaxSphereSubdivisions = 8;  // 1.3 M triangles
constexpr int kDefaultSphereSubdivisions = 4;

// At most `limit` characters of a string from the file for a message: control and non-ASCII
// bytes escaped (a NUL no longer cuts the message), the rest elided with its length.
std::string excerpt(const std::string& s, std::size_t limit = 64) {
    std::string out;
    for (std::size_t i = 0; i < s.size(); ++i) {
        if (out.size() >= limit) return out + "... (" + std::to_string(s.size()) + " bytes)";
        const unsigned char c = static_cast<unsigned char>(s[i]);
        if (c >= 0x20 && c < 0x7f) {
            out += char(c);
        } else {
            char hex[8];
            std::snprintf(hex, sizeof(hex), "\\x%02x", c);
            out += hex;
        }
    }
    return out;
}

std::string keyPath(const std::string& parent, const std::string& key) {
    return parent.empty() ? excerpt(key) : parent + "." + excerpt(key);
}
std::string indexPath(const std::string& parent, std::size_t i) {
    return parent + "[" + std::to_string(i) + "]";
}

std::string fmt(double v) {
    std::ostringstream s;
    s.precision(9);
    s << v;
    return s.str();
}

// A first pass over the text with a SAX parser: JSON syntax errors and duplicate keys (which
// nlohmann::json would silently collapse to the last one), both reported with a key path.
class SyntaxChecker : public json::json_sax_t {
public:
    explicit SyntaxChecker(const std::string& text) : text_(text) {}

    bool null() override { return value(); }
    bool boolean(bool) override { return value(); }
    bool number_integer(number_integer_t) override { return value(); }
    bool number_unsigned(number_unsigned_t) override { return value(); }
    bool number_float(number_float_t, const string_t&) override { return value(); }
    bool string(string_t&) override { return value(); }
    bool binary(binary_t&) override { return value(); }
    bool start_object(std::size_t) override {
        value();
        frames_.push_back({false, {}, -1, {}});
        return depthOk();
    }
    bool key(string_t& k) override {
        Frame& f = frames_.back();
        if (!f.keys.insert(k).second) {
            f.key = k;
            error_ = path() + ": key \"" + excerpt(k) + "\" appears twice in the same object";
            return false;
        }
        f.key = k;
        return true;
    }
    bool end_object() override {
        frames_.pop_back();
        return true;
    }
    bool start_array(std::size_t) override {
        value();
        frames_.push_back({true, {}, -1, {}});
        return depthOk();
    }
    bool end_array() override {
        frames_.pop_back();
        return true;
    }
    bool parse_error(std::size_t position, const std::string&, const nlohmann::detail::exception& ex) override {
        std::string what = ex.what();
        if (what.rfind("[json.exception.", 0) == 0) what = what.substr(what.find(']') + 2);
        const std::size_t end = std::min(position, text_.size());
        const auto line = 1 + std::count(text_.begin(), text_.begin() + static_cast<std::ptrdiff_t>(end), '\n');
        // The failing token starts the array's next element, not yet counted.
        if (!frames_.empty() && frames_.back().isArray) ++frames_.back().index;
        const std::string p = path();
        error_ = (p.empty() ? std::string() : p + ": ") + "invalid JSON near line " + std::to_string(line) + ": " +
                 excerpt(what, 160);
        return false;
    }

    const std::string& error() const { return error_; }

private:
    struct Frame {
        bool isArray;
        std::string key;
        long index;
        std::set<std::string> keys;
    };
    bool value() {
        if (!frames_.empty() && frames_.back().isArray) ++frames_.back().index;
        return true;
    }
    // A scene is a few levels deep; a limit keeps the key paths short and the work linear
    // (a megabyte of '[' once took minutes to report).
    static constexpr std::size_t kMaxDepth = 32;
    bool depthOk() {
        if (frames_.size() <= kMaxDepth) return true;
        frames_.pop_back();
        error_ = path() + ": nested deeper than " + std::to_string(kMaxDepth) + " levels";
        return false;
    }
    std::string path() const {
        std::string p;
        for (const Frame& f : frames_) {
            if (f.isArray) {
                if (f.index >= 0) p = indexPath(p, std::size_t(f.index));
            } else if (!f.key.empty()) {
                p = keyPath(p, f.key);
            }
        }
        return p;
    }

    const std::string& text_;
    std::vector<Frame> frames_;
    std::string error_;
};

class Loader {
public:
    explicit Loader(const fs::path& file) : file_(file), dir_(file.parent_path()) {}
    static constexpr std::uintmax_t kMaxSceneBytes = 64u << 20;  // a scene file is a few KB of JSON

    Scene load() {
        Scene scene;
        scene.file = file_;
        const json root = parse();
        const std::string top;
        requireType(root, top, json::value_t::object, "an object");
        checkKeys(root, top, {"camera", "envmaps", "materials", "objects"});
        scene.camera = camera(required(root, top, "camera"), "camera");
        envmaps(required(root, top, "envmaps"), "envmaps", scene);
        if (const json* m = optional(root, "materials")) materials(*m, "materials", scene);
        if (const json* o = optional(root, "objects")) objects(*o, "objects", scene);
        scene.inputs.push_back(file_);
        scene.inputs.insert(scene.inputs.end(), inputs_.begin(), inputs_.end());
        return scene;
    }

private:
    [[noreturn]] void fail(const std::string& path, const std::string& msg) const {
        throw SceneError(file_.string() + ": " + (path.empty() ? std::string() : path + ": ") + msg);
    }

    json parse() const {
        if (const std::string problem = io::inputFileProblem(file_, kMaxSceneBytes); !problem.empty()) fail("", problem);
        std::ifstream in(file_, std::ios::binary);
        if (!in) fail("", "cannot open the scene file");
        const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
        SyntaxChecker checker(text);
        if (!json::sax_parse(text, &checker)) fail("", checker.error());
        return json::parse(text);
    }

    static std::string typeName(const json& j) {
        if (j.is_number_integer()) return "an integer";
        if (j.is_number_float()) return "a number";
        if (j.is_object()) return "an object";
        if (j.is_array()) return "an array";
        if (j.is_string()) return "a string";
        if (j.is_boolean()) return "a boolean";
        if (j.is_null()) return "null";
        return j.type_name();
    }

    void wrongType(const json& j, const std::string& path, const std::string& expected) const {
        fail(path, "expected " + expected + ", got " + typeName(j));
    }

    void requireType(const json& j, const std::string& path, json::value_t type, const std::string& name) const {
        if (j.type() != type) wrongType(j, path, name);
    }

    void checkKeys(const json& obj, const std::string& path, std::initializer_list<const char*> allowed) const {
        for (const auto& item : obj.items()) {
            const std::string& k = item.key();  // (clang 14 cannot capture a structured binding)
            if (std::none_of(allowed.begin(), allowed.end(), [&](const char* a) { return k == a; })) {
                std::string list;
                for (const char* a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
                fail(keyPath(path, k), "unknown key (allowed here: " + list + ")");
            }
        }
    }

    const json& required(const json& obj, const std::string& path, const char* key) const {
        auto it = obj.find(key);
        if (it == obj.end()) fail(keyPath(path, key), "required key is missing");
        return *it;
    }
    static const json* optional(const json& obj, const char* key) {
        auto it = obj.find(key);
        return it == obj.end() ? nullptr : &*it;
    }

    double number(const json& j, const std::string& path) const {
        if (!j.is_number()) wrongType(j, path, "a number");
        const double d = j.get<double>();
        // Everything ends up in 32-bit floats: a value that overflows one is not finite.
        if (!std::isfinite(d) || std::abs(d) > double(std::numeric_limits<float>::max()))
            fail(path, "number " + fmt(d) + " is not finite as a 32-bit float");
        return d;
    }
    double positive(const json& j, const std::string& path) const {
        const double d = number(j, path);
        if (!(d > 0.0)) fail(path, "must be > 0, got " + fmt(d));
        return d;
    }
    int integer(const json& j, const std::string& path, long lo, long hi) const {
        if (!j.is_number_integer()) wrongType(j, path, "an integer");
        // Non-negative literals parse as unsigned, negative ones as signed.
        const bool inRange = j.is_number_unsigned()
                                 ? j.get<std::uint64_t>() <= std::uint64_t(hi) && std::int64_t(j.get<std::uint64_t>()) >= lo
                                 : j.get<std::int64_t>() >= lo && j.get<std::int64_t>() <= hi;
        if (!inRange)
            fail(path, "must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " + j.dump());
        return static_cast<int>(j.get<std::int64_t>());
    }
    std::string string(const json& j, const std::string& path) const {
        if (!j.is_string()) wrongType(j, path, "a string");
        return j.get<std::string>();
    }
    glm::dvec3 vec3(const json& j, const std::string& path) const {
        if (!j.is_array() || j.size() != 3) {
            if (j.is_array()) fail(path, "expected an array of 3 numbers, got " + std::to_string(j.size()) + " elements");
            wrongType(j, path, "an array of 3 numbers");
        }
        glm::dvec3 v;
        for (std::size_t i = 0; i < 3; ++i) v[int(i)] = number(j[i], indexPath(path, i));
        return v;
    }
    fs::path file(const json& j, const std::string& path) const {
        const std::string s = string(j, path);
        if (s.empty()) fail(path, "empty file name");
        if (s.find('\0') != std::string::npos) fail(path, "file name with a NUL character");
        const fs::path p = fs::path(s).is_absolute() ? fs::path(s) : (dir_ / s).lexically_normal();
        if (const std::string problem = io::inputFileProblem(p); !problem.empty()) {
            // RGL files cannot be bundled with scenes (their licence): say where they come from.
            const bool rgl = problem == "no such file" && p.extension() == ".bsdf";
            fail(path, p.string() + ": " + problem + (rgl ? " (RGL material database files: https://rgl.epfl.ch/materials)" : ""));
        }
        inputs_.push_back(p);
        return p;
    }

    Camera camera(const json& j, const std::string& path) const {
        requireType(j, path, json::value_t::object, "an object");
        checkKeys(j, path, {"eye", "target", "up", "fov_y", "width", "height"});
        Camera c;
        c.eye = vec3(required(j, path, "eye"), keyPath(path, "eye"));
        c.target = vec3(required(j, path, "target"), keyPath(path, "target"));
        if (const json* u = optional(j, "up")) c.up = vec3(*u, keyPath(path, "up"));
        if (const json* f = optional(j, "fov_y")) {
            const std::string p = keyPath(path, "fov_y");
            const double fov = number(*f, p);
            if (!(fov > 0.0 && fov < 180.0)) fail(p, "must be in (0, 180) degrees, got " + fmt(fov));
            c.fovYDegrees = float(fov);
        }
        if (const json* w = optional(j, "width")) c.width = integer(*w, keyPath(path, "width"), 1, kMaxImageSize);
        if (const json* h = optional(j, "height")) c.height = integer(*h, keyPath(path, "height"), 1, kMaxImageSize);
        // Ray origins and the differences the camera and the ray tests form must stay finite
        // and meaningful in fp32.
        for (const auto& [key, v] : {std::pair<const char*, glm::vec3>{"eye", c.eye}, {"target", c.target}})
            for (int i = 0; i < 3; ++i)
                if (std::abs(v[i]) > kMaxCoordinate)
                    fail(indexPath(keyPath(path, key), std::size_t(i)),
                         fmt(v[i]) + " is beyond the coordinates a camera may have (|x| <= 1e15)");
        const glm::dvec3 view = glm::dvec3(c.target) - glm::dvec3(c.eye);
        if (!(glm::length(view) > 0.0)) fail(keyPath(path, "target"), "equals camera.eye (no view direction)");
        const glm::dvec3 up(c.up);
        if (!(glm::length(up) > 0.0)) fail(keyPath(path, "up"), "is the zero vector");
        if (glm::length(glm::cross(glm::normalize(view), glm::normalize(up))) < 1e-6)
            fail(keyPath(path, "up"), "is parallel to the view direction (target - eye)");
        return c;
    }

    // Euler angles in degrees, applied about x, then y, then z: R = Rz * Ry * Rx.
    static glm::dmat4 euler(const glm::dvec3& deg) {
        const glm::dmat4 id(1.0);
        return glm::rotate(id, glm::radians(deg.z), glm::dvec3(0, 0, 1)) *
               glm::rotate(id, glm::radians(deg.y), glm::dvec3(0, 1, 0)) *
               glm::rotate(id, glm::radians(deg.x), glm::dvec3(1, 0, 0));
    }

    void envmaps(const json& j, const std::string& path, Scene& scene) const {
        requireType(j, path, json::value_t::array, "an array");
        if (j.empty()) fail(path, "a scene needs at least one environment map");
        for (std::size_t i = 0; i < j.size(); ++i) {
            const std::string p = indexPath(path, i);
            const json& e = j[i];
            requireType(e, p, json::value_t::object, "an object");
            checkKeys(e, p, {"file", "rotation", "scale", "lobes"});
            EnvMap env;
            env.file = file(required(e, p, "file"), keyPath(p, "file"));
            if (const json* l = optional(e, "lobes")) env.lobes = file(*l, keyPath(p, "lobes"));
            if (const json* r = optional(e, "rotation")) {
                const std::string rp = keyPath(p, "rotation");
                glm::dvec3 deg(0.0);
                if (r->is_number()) deg.y = number(*r, rp);
                else if (r->is_array()) deg = vec3(*r, rp);
                else wrongType(*r, rp, "a number (degrees about +y) or [rx, ry, rz] degrees");
                env.rotation = glm::mat3(glm::dmat3(euler(deg)));
            }
            if (const json* s = optional(e, "scale")) env.scale = float(positive(*s, keyPath(p, "scale")));
            scene.envmaps.push_back(std::move(env));
        }
    }

    void materials(const json& j, const std::string& path, Scene& scene) const {
        requireType(j, path, json::value_t::object, "an object (name -> material)");
        for (const auto& [name, m] : j.items()) {
            const std::string p = keyPath(path, name);
            if (name.empty()) fail(p, "empty material name");
            requireType(m, p, json::value_t::object, "an object");
            Material mat;
            mat.name = name;
            const std::string tp = keyPath(p, "type");
            const std::string type = string(required(m, p, "type"), tp);
            if (type == "lambert") {
                checkKeys(m, p, {"type", "albedo"});
                mat.type = Material::Type::Lambert;
                if (const json* a = optional(m, "albedo")) {
                    const std::string ap = keyPath(p, "albedo");
                    const glm::dvec3 albedo = vec3(*a, ap);
                    for (int c = 0; c < 3; ++c)
                        if (albedo[c] < 0.0 || albedo[c] > 1.0)
                            fail(indexPath(ap, std::size_t(c)), "albedo must be in [0, 1], got " + fmt(albedo[c]));
                    mat.albedo = glm::vec3(albedo);
                }
            } else if (type == "measured") {
                checkKeys(m, p, {"type", "file", "lobes", "spectrum_to_rgb"});
                mat.type = Material::Type::Measured;
                mat.file = file(required(m, p, "file"), keyPath(p, "file"));
                if (const json* l = optional(m, "lobes")) mat.lobes = file(*l, keyPath(p, "lobes"));
                if (const json* c = optional(m, "spectrum_to_rgb")) {
                    const std::string cp = keyPath(p, "spectrum_to_rgb");
                    const std::string conversion = string(*c, cp);
                    if (conversion == "pbrt-v2")
                        mat.spectrumToRgb = io::SpectrumToRgb::PbrtV2;
                    else if (conversion != "balanced")
                        fail(cp, "unknown conversion \"" + excerpt(conversion) + "\" (known: balanced, pbrt-v2)");
                    if (io::measuredExtension(mat.file) != ".brdf")
                        fail(cp, "applies to spectral Cornell .brdf files only, not " + mat.file.filename().string());
                }
            } else {
                fail(tp, "unknown material type \"" + excerpt(type) + "\" (known: lambert, measured)");
            }
            scene.materials.push_back(std::move(mat));
        }
    }

    glm::dmat4 transform(const json& j, const std::string& path) const {
        requireType(j, path, json::value_t::object, "an object");
        checkKeys(j, path, {"matrix", "translate", "rotate", "scale"});
        glm::dmat4 m(1.0);
        if (const json* mat = optional(j, "matrix")) {
            const std::string mp = keyPath(path, "matrix");
            if (j.size() != 1) fail(mp, "\"matrix\" cannot be combined with translate/rotate/scale");
            if (!mat->is_array() || mat->size() != 4) wrongType(*mat, mp, "4 rows of 4 numbers");
            for (std::size_t r = 0; r < 4; ++r) {
                const json& row = (*mat)[r];
                const std::string rp = indexPath(mp, r);
                if (!row.is_array() || row.size() != 4) wrongType(row, rp, "a row of 4 numbers");
                for (std::size_t c = 0; c < 4; ++c) m[int(c)][int(r)] = number(row[c], indexPath(rp, c));
            }
            if (m[0][3] != 0.0 || m[1][3] != 0.0 || m[2][3] != 0.0 || m[3][3] != 1.0)
                fail(indexPath(mp, 3), "the last row must be [0, 0, 0, 1] (affine transforms only)");
        } else {
            glm::dvec3 t(0.0), r(0.0), s(1.0);
            if (const json* tj = optional(j, "translate")) t = vec3(*tj, keyPath(path, "translate"));
            if (const json* rj = optional(j, "rotate")) r = vec3(*rj, keyPath(path, "rotate"));
            if (const json* sj = optional(j, "scale")) {
                const std::string sp = keyPath(path, "scale");
                if (sj->is_number()) s = glm::dvec3(number(*sj, sp));
                else if (sj->is_array()) s = vec3(*sj, sp);
                else wrongType(*sj, sp, "a number or [sx, sy, sz]");
            }
            m = glm::translate(glm::dmat4(1.0), t) * euler(r) * glm::scale(glm::dmat4(1.0), s);
        }
        const double det = glm::determinant(glm::dmat3(m));
        if (!(std::abs(det) > 1e-12) || !std::isfinite(det))
            fail(path, "the transform is singular (determinant " + fmt(det) + ")");
        return m;
    }

    ObjectGeometry plane(const json& j, const std::string& path) const {
        requireType(j, path, json::value_t::object, "an object");
        checkKeys(j, path, {"center", "normal", "size"});
        glm::dvec3 center(0.0), normal(0, 1, 0);
        if (const json* c = optional(j, "center")) center = vec3(*c, keyPath(path, "center"));
        if (const json* n = optional(j, "normal")) {
            normal = vec3(*n, keyPath(path, "normal"));
            if (!(glm::length(normal) > 0.0)) fail(keyPath(path, "normal"), "is the zero vector");
        }
        const std::string sp = keyPath(path, "size");
        const json& sj = required(j, path, "size");
        glm::dvec2 size;
        if (sj.is_number()) {
            size = glm::dvec2(positive(sj, sp));
        } else if (sj.is_array() && sj.size() == 2) {
            size = {positive(sj[0], indexPath(sp, 0)), positive(sj[1], indexPath(sp, 1))};
        } else {
            wrongType(sj, sp, "a number or [width, height]");
        }
        return makePlane(center, normal, size);
    }

    ObjectGeometry sphere(const json& j, const std::string& path) const {
        requireType(j, path, json::value_t::object, "an object");
        checkKeys(j, path, {"center", "radius", "subdivisions"});
        glm::dvec3 center(0.0);
        if (const json* c = optional(j, "center")) center = vec3(*c, keyPath(path, "center"));
        const double radius = positive(required(j, path, "radius"), keyPath(path, "radius"));
        int subdivisions = kDefaultSphereSubdivisions;
        if (const json* s = optional(j, "subdivisions"))
            subdivisions = integer(*s, keyPath(path, "subdivisions"), 0, kMaxSphereSubdivisions);
        return makeSphere(center, radius, subdivisions);
    }

    void objects(const json& j, const std::string& path, Scene& scene) const {
        requireType(j, path, json::value_t::array, "an array");
        for (std::size_t i = 0; i < j.size(); ++i) {
            const std::string p = indexPath(path, i);
            const json& o = j[i];
            requireType(o, p, json::value_t::object, "an object");
            checkKeys(o, p, {"mesh", "plane", "sphere", "transform", "material"});
            const int kinds = int(o.contains("mesh")) + int(o.contains("plane")) + int(o.contains("sphere"));
            if (kinds != 1) fail(p, "needs exactly one of \"mesh\", \"plane\", \"sphere\"");

            // The material first: a typo there is cheaper to report than after loading a mesh.
            const std::string mp = keyPath(p, "material");
            const std::string matName = string(required(o, p, "material"), mp);
            auto mat = std::find_if(scene.materials.begin(), scene.materials.end(),
                                    [&](const Material& m) { return m.name == matName; });
            if (mat == scene.materials.end()) {
                std::string defined;
                for (const Material& m : scene.materials) defined += (defined.empty() ? "" : ", ") + m.name;
                fail(mp, "material \"" + excerpt(matName) + "\" is not defined (defined: " +
                             (defined.empty() ? std::string("none") : defined) + ")");
            }
            const auto matIndex = static_cast<std::uint32_t>(mat - scene.materials.begin());

            glm::dmat4 m(1.0);
            if (const json* t = optional(o, "transform")) m = transform(*t, keyPath(p, "transform"));

            ObjectGeometry geo;
            std::string geoPath;
            if (const json* mesh = optional(o, "mesh")) {
                geoPath = keyPath(p, "mesh");
                const fs::path f = file(*mesh, geoPath);
                MeshStats stats;
                try {
                    loadMesh(f, m, geo, stats);
                } catch (const MeshError& e) {
                    fail(geoPath, f.string() + ": " + e.what());
                }
                scene.skippedPrimitives += stats.skippedPrimitives;
                inputs_.insert(inputs_.end(), stats.files.begin(), stats.files.end());
                if (geo.triangles.empty())
                    fail(geoPath, f.string() + ": no triangles in the file's scene (" +
                                      std::to_string(stats.skippedPrimitives) + " point/line primitives skipped)");
            } else if (const json* pl = optional(o, "plane")) {
                geoPath = keyPath(p, "plane");
                appendTransformed(geo, plane(*pl, geoPath), m);
            } else {
                geoPath = keyPath(p, "sphere");
                appendTransformed(geo, sphere(*optional(o, "sphere"), geoPath), m);
            }
            // Vertices within kMaxCoordinate (non-finite ones are dropped with their triangles, by
            // finishObject): the BVH builders would refuse them without naming the scene's object.
            for (const glm::uvec3& t : geo.triangles)
                for (int k = 0; k < 3; ++k) {
                    const glm::vec3 v = geo.positions[t[k]];
                    const float m = std::max({std::abs(v.x), std::abs(v.y), std::abs(v.z)});
                    if (std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z) && m > kMaxCoordinate)
                        fail(geoPath, "a vertex lies at (" + fmt(v.x) + ", " + fmt(v.y) + ", " + fmt(v.z) +
                                          ") after the object's transform, beyond the coordinates the renderer "
                                          "takes (|x| <= 1e15)");
                }
            const FinishStats fs = finishObject(scene.mesh, geo, matIndex);
            scene.degenerateTriangles += fs.degenerate;
            if (fs.kept == 0)
                fail(geoPath, "all " + std::to_string(fs.degenerate) + " triangles are degenerate");
        }
    }

    fs::path file_;
    fs::path dir_;
    mutable std::vector<fs::path> inputs_;  // every file the scene names, as read (file())
};

}  // namespace

Scene loadScene(const std::filesystem::path& file) { return Loader(file).load(); }

}  // namespace srbf::scene
