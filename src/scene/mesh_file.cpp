#include "scene/mesh_file.h"

#include "io/files.h"
#include "scene/gltf.h"

#include <tiny_obj_loader.h>
#include <zlib.h>

#include <algorithm>
#include <array>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_map>

namespace srbf::scene {
namespace {

[[noreturn]] void fail(const std::string& msg) { throw MeshError(msg); }

std::vector<unsigned char> readBytes(const std::filesystem::path& file) {
    std::vector<unsigned char> bytes;
    if (const std::string problem = io::readInputFile(file, kMaxMeshFileBytes, bytes); !problem.empty()) fail(problem);
    return bytes;
}

bool startsWith(const std::vector<unsigned char>& b, std::string_view s) {
    return b.size() >= s.size() && std::memcmp(b.data(), s.data(), s.size()) == 0;
}

// The first bytes of a file, printable: for an error that says what was found.
std::string excerpt(const std::vector<unsigned char>& b) {
    std::string out;
    for (std::size_t i = 0; i < std::min<std::size_t>(b.size(), 16); ++i) {
        const unsigned char c = b[i];
        if (c >= 32 && c < 127 && c != '\\') {
            out += char(c);
        } else {
            static const char* hex = "0123456789abcdef";
            out += std::string("\\x") + hex[c >> 4] + hex[c & 15];
        }
    }
    return "\"" + out + (b.size() > 16 ? "...\"" : "\"");
}

// Whether text looks like OBJ: its first line that is neither blank nor a comment starts
// with an OBJ statement, and it has no NUL in its first 4 KiB.
bool looksLikeObj(const std::vector<unsigned char>& b) {
    const std::size_t head = std::min<std::size_t>(b.size(), 4096);
    if (std::find(b.begin(), b.begin() + std::ptrdiff_t(head), 0) != b.begin() + std::ptrdiff_t(head)) return false;
    static const std::array<std::string_view, 14> statements = {"v",  "vt", "vn", "vp",     "f",      "l",   "p",
                                                                "o",  "g",  "s",  "usemtl", "mtllib", "mg", "#"};
    std::size_t i = 0;
    while (i < head) {
        while (i < head && (b[i] == ' ' || b[i] == '\t' || b[i] == '\r' || b[i] == '\n')) ++i;
        if (i >= head) return false;
        std::size_t j = i;
        while (j < head && b[j] != ' ' && b[j] != '\t' && b[j] != '\r' && b[j] != '\n') ++j;
        const std::string_view word(reinterpret_cast<const char*>(b.data()) + i, j - i);
        if (word.starts_with("#")) {
            while (i < head && b[i] != '\n') ++i;
            continue;
        }
        return std::find(statements.begin(), statements.end(), word) != statements.end();
    }
    return false;
}

// ---- PLY (Turk 1994; the format as the Stanford repository and rply document it) ----

enum class PlyType { I8, U8, I16, U16, I32, U32, F32, F64 };

std::optional<PlyType> plyType(std::string_view s) {
    if (s == "char" || s == "int8") return PlyType::I8;
    if (s == "uchar" || s == "uint8") return PlyType::U8;
    if (s == "short" || s == "int16") return PlyType::I16;
    if (s == "ushort" || s == "uint16") return PlyType::U16;
    if (s == "int" || s == "int32") return PlyType::I32;
    if (s == "uint" || s == "uint32") return PlyType::U32;
    if (s == "float" || s == "float32") return PlyType::F32;
    if (s == "double" || s == "float64") return PlyType::F64;
    return std::nullopt;
}

std::size_t plySize(PlyType t) {
    switch (t) {
        case PlyType::I8: case PlyType::U8: return 1;
        case PlyType::I16: case PlyType::U16: return 2;
        case PlyType::I32: case PlyType::U32: case PlyType::F32: return 4;
        case PlyType::F64: return 8;
    }
    return 0;
}

bool plyIsFloat(PlyType t) { return t == PlyType::F32 || t == PlyType::F64; }

struct PlyProperty {
    std::string name;
    PlyType type = PlyType::F32;  // of the items, for a list
    bool list = false;
    PlyType countType = PlyType::U8;
};

struct PlyElement {
    std::string name;
    std::uint64_t count = 0;
    std::vector<PlyProperty> properties;
};

enum class PlyFormat { Ascii, BinaryLittle, BinaryBig };

// Reads the values of the data section in order, as text tokens or binary numbers.
class PlyReader {
public:
    PlyReader(const std::vector<unsigned char>& bytes, std::size_t at, PlyFormat format)
        : b_(bytes), at_(at), format_(format) {}

    std::size_t remaining() const { return b_.size() - at_; }
    bool ascii() const { return format_ == PlyFormat::Ascii; }

    // A number of type t, as a double (exact for every PLY type).
    double number(PlyType t, const std::string& where) {
        if (ascii()) {
            const std::string_view tok = token(where);
            if (plyIsFloat(t)) {
                double v = 0.0;
                const auto r = std::from_chars(tok.data(), tok.data() + tok.size(), v);
                if (r.ec != std::errc() || r.ptr != tok.data() + tok.size())
                    fail(where + ": \"" + std::string(tok.substr(0, 32)) + "\" is not a number");
                return v;
            }
            std::int64_t v = 0;
            const auto r = std::from_chars(tok.data(), tok.data() + tok.size(), v);
            if (r.ec != std::errc() || r.ptr != tok.data() + tok.size())
                fail(where + ": \"" + std::string(tok.substr(0, 32)) + "\" is not an integer");
            if (!fitsInteger(t, v)) fail(where + ": " + std::to_string(v) + " is out of its type's range");
            return double(v);
        }
        const std::size_t n = plySize(t);
        if (remaining() < n) fail(where + ": the file ends here");
        std::array<unsigned char, 8> raw{};
        std::memcpy(raw.data(), b_.data() + at_, n);
        at_ += n;
        if ((format_ == PlyFormat::BinaryBig) != (std::endian::native == std::endian::big))
            std::reverse(raw.begin(), raw.begin() + std::ptrdiff_t(n));
        switch (t) {
            case PlyType::I8: return double(std::int8_t(raw[0]));
            case PlyType::U8: return double(raw[0]);
            case PlyType::I16: { std::int16_t v; std::memcpy(&v, raw.data(), 2); return v; }
            case PlyType::U16: { std::uint16_t v; std::memcpy(&v, raw.data(), 2); return v; }
            case PlyType::I32: { std::int32_t v; std::memcpy(&v, raw.data(), 4); return v; }
            case PlyType::U32: { std::uint32_t v; std::memcpy(&v, raw.data(), 4); return v; }
            case PlyType::F32: { float v; std::memcpy(&v, raw.data(), 4); return v; }
            case PlyType::F64: { double v; std::memcpy(&v, raw.data(), 8); return v; }
        }
        return 0.0;
    }

    // A list length or an index: an integer-valued number of type t.
    std::int64_t integer(PlyType t, const std::string& where) {
        const double v = number(t, where);
        if (!(v == std::floor(v)) || std::abs(v) > 9e15) fail(where + ": " + std::to_string(v) + " is not an integer");
        return std::int64_t(v);
    }

private:
    static bool fitsInteger(PlyType t, std::int64_t v) {
        switch (t) {
            case PlyType::I8: return v >= INT8_MIN && v <= INT8_MAX;
            case PlyType::U8: return v >= 0 && v <= UINT8_MAX;
            case PlyType::I16: return v >= INT16_MIN && v <= INT16_MAX;
            case PlyType::U16: return v >= 0 && v <= UINT16_MAX;
            case PlyType::I32: return v >= INT32_MIN && v <= INT32_MAX;
            case PlyType::U32: return v >= 0 && v <= std::int64_t(UINT32_MAX);
            default: return true;
        }
    }

    std::string_view token(const std::string& where) {
        auto space = [](unsigned char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; };
        while (at_ < b_.size() && space(b_[at_])) ++at_;
        if (at_ >= b_.size()) fail(where + ": the file ends here");
        const std::size_t start = at_;
        while (at_ < b_.size() && !space(b_[at_])) ++at_;
        return std::string_view(reinterpret_cast<const char*>(b_.data()) + start, at_ - start);
    }

    const std::vector<unsigned char>& b_;
    std::size_t at_;
    PlyFormat format_;
};

std::vector<std::string_view> words(std::string_view line) {
    std::vector<std::string_view> out;
    std::size_t i = 0;
    while (i < line.size()) {
        while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r')) ++i;
        std::size_t j = i;
        while (j < line.size() && line[j] != ' ' && line[j] != '\t' && line[j] != '\r') ++j;
        if (j > i) out.push_back(line.substr(i, j - i));
        i = j;
    }
    return out;
}

}  // namespace

void loadPly(const std::vector<unsigned char>& bytes, ObjectGeometry& local, MeshStats& stats) {
    // The header: lines up to "end_header".
    constexpr std::size_t kMaxHeader = 1 << 20;
    const std::string_view text(reinterpret_cast<const char*>(bytes.data()), std::min(bytes.size(), kMaxHeader));
    std::optional<PlyFormat> format;
    std::vector<PlyElement> elements;
    std::size_t at = 0, lineNo = 0;
    bool ended = false;
    while (!ended) {
        const std::size_t eol = text.find('\n', at);
        if (eol == std::string_view::npos)
            fail(bytes.size() > kMaxHeader ? "PLY header longer than 1 MiB" : "PLY header has no end_header line");
        const std::string_view line = text.substr(at, eol - at);
        at = eol + 1;
        const std::string where = "PLY header line " + std::to_string(++lineNo);
        const std::vector<std::string_view> w = words(line);
        if (lineNo == 1) {
            if (w.size() != 1 || w[0] != "ply") fail("not a PLY file (no \"ply\" line)");
            continue;
        }
        if (w.empty() || w[0] == "comment" || w[0] == "obj_info") continue;
        if (w[0] == "end_header") {
            ended = true;
        } else if (w[0] == "format") {
            if (w.size() != 3 || w[2] != "1.0") fail(where + ": expected \"format <ascii|binary_little_endian|binary_big_endian> 1.0\"");
            if (w[1] == "ascii") format = PlyFormat::Ascii;
            else if (w[1] == "binary_little_endian") format = PlyFormat::BinaryLittle;
            else if (w[1] == "binary_big_endian") format = PlyFormat::BinaryBig;
            else fail(where + ": unknown format \"" + std::string(w[1].substr(0, 32)) + "\"");
        } else if (w[0] == "element") {
            std::uint64_t count = 0;
            if (w.size() != 3 || std::from_chars(w[2].data(), w[2].data() + w[2].size(), count).ptr != w[2].data() + w[2].size())
                fail(where + ": expected \"element <name> <count>\"");
            elements.push_back(PlyElement{std::string(w[1].substr(0, 64)), count, {}});
        } else if (w[0] == "property") {
            if (elements.empty()) fail(where + ": a property before any element");
            PlyProperty p;
            std::optional<PlyType> t, c;
            if (w.size() == 5 && w[1] == "list") {
                c = plyType(w[2]);
                t = plyType(w[3]);
                if (!c || plyIsFloat(*c) || !t) fail(where + ": expected \"property list <integer type> <type> <name>\"");
                p = PlyProperty{std::string(w[4].substr(0, 64)), *t, true, *c};
            } else if (w.size() == 3 && (t = plyType(w[1]))) {
                p = PlyProperty{std::string(w[2].substr(0, 64)), *t, false, PlyType::U8};
            } else {
                fail(where + ": expected \"property <type> <name>\" or \"property list <count type> <type> <name>\"");
            }
            elements.back().properties.push_back(p);
        } else {
            fail(where + ": unknown keyword \"" + std::string(w[0].substr(0, 32)) + "\"");
        }
    }
    if (!format) fail("PLY header has no format line");

    const auto vertexIt = std::find_if(elements.begin(), elements.end(), [](const PlyElement& e) { return e.name == "vertex"; });
    const auto faceIt = std::find_if(elements.begin(), elements.end(), [](const PlyElement& e) { return e.name == "face"; });
    if (vertexIt == elements.end()) fail("PLY file has no vertex element");
    if (faceIt == elements.end()) fail("PLY file has no face element (point clouds are not surfaces)");
    auto find = [](const PlyElement& e, const char* name) {
        for (std::size_t i = 0; i < e.properties.size(); ++i)
            if (e.properties[i].name == name) return int(i);
        return -1;
    };
    const std::array<int, 3> pos = {find(*vertexIt, "x"), find(*vertexIt, "y"), find(*vertexIt, "z")};
    const std::array<int, 3> nrm = {find(*vertexIt, "nx"), find(*vertexIt, "ny"), find(*vertexIt, "nz")};
    for (int k = 0; k < 3; ++k)
        if (pos[k] < 0 || vertexIt->properties[std::size_t(pos[k])].list) fail("PLY vertex element lacks scalar x, y and z");
    const bool hasNormals = nrm[0] >= 0 && nrm[1] >= 0 && nrm[2] >= 0;
    int corners = find(*faceIt, "vertex_indices");
    if (corners < 0) corners = find(*faceIt, "vertex_index");
    if (corners < 0 || !faceIt->properties[std::size_t(corners)].list || plyIsFloat(faceIt->properties[std::size_t(corners)].type))
        fail("PLY face element lacks an integer list vertex_indices");

    // Counts against the bytes left, before anything is allocated: every value takes at least
    // its size in binary, two bytes (a digit and a separator) in ASCII.
    PlyReader in(bytes, at, *format);
    std::uint64_t minBytes = 0;
    for (const PlyElement& e : elements) {
        std::uint64_t perEntry = 0;
        for (const PlyProperty& p : e.properties) perEntry += in.ascii() ? 2 : plySize(p.list ? p.countType : p.type);
        if (perEntry > 0 && e.count > (in.remaining() + 1) / perEntry)
            fail("PLY element \"" + e.name + "\" declares " + std::to_string(e.count) + " entries; the file has room for at most " +
                 std::to_string((in.remaining() + 1) / perEntry));
        minBytes += perEntry * e.count;
        if (minBytes > in.remaining() + 1) fail("PLY elements declare more entries than the file has room for");
    }

    const std::uint64_t vertexCount = vertexIt->count;
    if (vertexCount > 0xFFFFFFFFull) fail("PLY file has more than 2^32 vertices");
    local.positions.reserve(std::size_t(vertexCount));
    if (hasNormals) local.normals.reserve(std::size_t(vertexCount));
    std::vector<double> values;
    std::vector<std::int64_t> face;
    for (const PlyElement& e : elements) {
        const bool isVertex = &e == &*vertexIt, isFace = &e == &*faceIt;
        values.assign(e.properties.size(), 0.0);
        for (std::uint64_t i = 0; i < e.count; ++i) {
            const std::string where = "PLY " + e.name + " " + std::to_string(i);
            for (std::size_t k = 0; k < e.properties.size(); ++k) {
                const PlyProperty& p = e.properties[k];
                if (!p.list) {
                    values[k] = in.number(p.type, where);
                    continue;
                }
                const std::int64_t n = in.integer(p.countType, where + " list length");
                if (n < 0) fail(where + ": negative list length " + std::to_string(n));
                const std::uint64_t itemBytes = in.ascii() ? 2 : plySize(p.type);
                if (std::uint64_t(n) > (in.remaining() + 1) / itemBytes) fail(where + ": a list of " + std::to_string(n) + " runs past the end of the file");
                const bool keep = isFace && int(k) == corners;
                if (keep) face.resize(std::size_t(n));
                for (std::int64_t j = 0; j < n; ++j) {
                    const std::int64_t v = keep ? in.integer(p.type, where) : 0;
                    if (keep) face[std::size_t(j)] = v;
                    else in.number(p.type, where);
                }
            }
            if (isVertex) {
                glm::vec3 p;
                for (int c = 0; c < 3; ++c) {
                    const double v = values[std::size_t(pos[c])];
                    if (!(std::abs(v) <= double(std::numeric_limits<float>::max())))
                        fail(where + ": coordinate " + "xyz"[c] + " = " + std::to_string(v) + " is not a finite float");
                    p[c] = float(v);
                }
                local.positions.push_back(p);
                if (hasNormals)
                    local.normals.emplace_back(float(values[std::size_t(nrm[0])]), float(values[std::size_t(nrm[1])]),
                                               float(values[std::size_t(nrm[2])]));
            } else if (isFace) {
                if (face.size() < 3) {
                    ++stats.skippedPrimitives;
                    continue;
                }
                for (std::int64_t v : face)
                    if (v < 0 || std::uint64_t(v) >= vertexCount)
                        fail(where + ": vertex index " + std::to_string(v) + " out of range (" + std::to_string(vertexCount) + " vertices)");
                for (std::size_t j = 1; j + 1 < face.size(); ++j)
                    local.triangles.emplace_back(std::uint32_t(face[0]), std::uint32_t(face[j]), std::uint32_t(face[j + 1]));
            }
        }
    }
    local.hasNormal.assign(local.positions.size(), hasNormals ? 1 : 0);
    if (!hasNormals) local.normals.assign(local.positions.size(), glm::vec3(0.0f));
}

void loadObj(const std::vector<unsigned char>& bytes, ObjectGeometry& local, MeshStats& stats) {
    tinyobj::ObjReaderConfig config;
    config.triangulate = false;  // fans below, with every index checked first
    config.vertex_color = false;
    tinyobj::ObjReader reader;
    if (!reader.ParseFromString(std::string(bytes.begin(), bytes.end()), "", config)) {
        std::string err = reader.Error();
        while (!err.empty() && (err.back() == '\n' || err.back() == ' ')) err.pop_back();
        fail("tinyobjloader cannot read it: " + (err.empty() ? std::string("unknown error") : err.substr(0, 200)));
    }
    const tinyobj::attrib_t& a = reader.GetAttrib();
    const std::size_t vertexCount = a.vertices.size() / 3, normalCount = a.normals.size() / 3;
    // One vertex per (position, normal) pair the faces use.
    std::unordered_map<std::uint64_t, std::uint32_t> corners;
    auto vertex = [&](const tinyobj::index_t& i, const std::string& where) {
        if (i.vertex_index < 0 || std::size_t(i.vertex_index) >= vertexCount)
            fail(where + ": vertex index out of range (" + std::to_string(vertexCount) + " vertices)");
        if (i.normal_index >= 0 && std::size_t(i.normal_index) >= normalCount)
            fail(where + ": normal index out of range (" + std::to_string(normalCount) + " normals)");
        const std::uint64_t key = (std::uint64_t(std::uint32_t(i.vertex_index)) << 32) | std::uint32_t(i.normal_index);
        const auto [it, fresh] = corners.try_emplace(key, std::uint32_t(local.positions.size()));
        if (fresh) {
            const std::size_t v = 3 * std::size_t(i.vertex_index);
            const glm::vec3 p(a.vertices[v], a.vertices[v + 1], a.vertices[v + 2]);
            if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
                fail("OBJ vertex " + std::to_string(i.vertex_index + 1) + " is not finite");
            local.positions.push_back(p);
            const bool normal = i.normal_index >= 0;
            const std::size_t n = 3 * std::size_t(normal ? i.normal_index : 0);
            local.normals.push_back(normal ? glm::vec3(a.normals[n], a.normals[n + 1], a.normals[n + 2]) : glm::vec3(0.0f));
            local.hasNormal.push_back(normal ? 1 : 0);
        }
        return it->second;
    };
    for (const tinyobj::shape_t& shape : reader.GetShapes()) {
        stats.skippedPrimitives += shape.lines.num_line_vertices.size() + shape.points.indices.size();
        std::size_t next = 0;
        for (std::size_t f = 0; f < shape.mesh.num_face_vertices.size(); ++f) {
            const std::size_t n = shape.mesh.num_face_vertices[f];
            if (next + n > shape.mesh.indices.size()) fail("OBJ face list is inconsistent");
            const std::string where = "OBJ face " + std::to_string(f + 1) + (shape.name.empty() ? "" : " of " + shape.name.substr(0, 64));
            if (n < 3) {
                ++stats.skippedPrimitives;
            } else {
                const std::uint32_t first = vertex(shape.mesh.indices[next], where);
                for (std::size_t j = 1; j + 1 < n; ++j)
                    local.triangles.emplace_back(first, vertex(shape.mesh.indices[next + j], where),
                                                 vertex(shape.mesh.indices[next + j + 1], where));
            }
            next += n;
        }
    }
}

std::vector<unsigned char> gunzip(const std::vector<unsigned char>& bytes, std::size_t maxBytes) {
    std::vector<unsigned char> out;
    z_stream z{};
    if (inflateInit2(&z, 16 + MAX_WBITS) != Z_OK) fail("zlib cannot start");
    struct End {
        z_stream* z;
        ~End() { inflateEnd(z); }
    } end{&z};
    std::size_t in = 0;
    std::array<unsigned char, 1 << 16> chunk;
    while (true) {
        z.next_in = const_cast<Bytef*>(bytes.data() + in);
        const std::size_t avail = std::min<std::size_t>(bytes.size() - in, 1u << 30);
        z.avail_in = uInt(avail);
        z.next_out = chunk.data();
        z.avail_out = uInt(chunk.size());
        const int r = inflate(&z, Z_NO_FLUSH);
        in += avail - z.avail_in;
        const std::size_t produced = chunk.size() - z.avail_out;
        if (out.size() + produced > maxBytes) fail("gzip content larger than " + std::to_string(maxBytes >> 20) + " MiB");
        out.insert(out.end(), chunk.begin(), chunk.begin() + std::ptrdiff_t(produced));
        if (r == Z_STREAM_END) {
            if (in == bytes.size()) break;
            if (inflateReset(&z) != Z_OK) fail("zlib cannot read the next gzip member");  // concatenated members
            continue;
        }
        if (r == Z_BUF_ERROR && in == bytes.size()) fail("gzip data is truncated");
        if (r != Z_OK && r != Z_BUF_ERROR) fail(std::string("gzip data is corrupt (") + (z.msg ? z.msg : "zlib error") + ")");
    }
    return out;
}

void loadMesh(const std::filesystem::path& file, const glm::dmat4& objectToWorld, ObjectGeometry& out,
              MeshStats& stats) {
    std::vector<unsigned char> bytes = readBytes(file);
    if (startsWith(bytes, "\x1f\x8b")) bytes = gunzip(bytes, kMaxMeshFileBytes);
    const auto firstNonSpace = std::find_if_not(bytes.begin(), bytes.end(), [](unsigned char c) {
        return c == ' ' || c == '\t' || c == '\r' || c == '\n';
    });
    if (startsWith(bytes, "glTF") || (firstNonSpace != bytes.end() && *firstNonSpace == '{')) {
        loadGltf(bytes, file.parent_path(), objectToWorld, out, stats);
        return;
    }
    ObjectGeometry local;
    if (startsWith(bytes, "ply\n") || startsWith(bytes, "ply\r\n")) {
        loadPly(bytes, local, stats);
    } else if (looksLikeObj(bytes)) {
        loadObj(bytes, local, stats);
    } else {
        fail("not a mesh file this reads (glTF, GLB, PLY or OBJ, each optionally gzip-compressed): it starts with " +
             excerpt(bytes));
    }
    appendTransformed(out, local, objectToWorld);
}

}  // namespace srbf::scene
