#pragma once
// 64-bit FNV-1a: the input hashes of the lobe files, the keys of the render's fit cache, and a
// render's record of its inputs.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

namespace srbf::fit {

struct Fnv1a {
    std::uint64_t value = 1469598103934665603ull;

    void bytes(const void* data, std::size_t n) {
        const auto* p = static_cast<const unsigned char*>(data);
        for (std::size_t i = 0; i < n; ++i) {
            value ^= p[i];
            value *= 1099511628211ull;
        }
    }
    // Little-endian, so that a hash does not depend on the machine.
    void u32(std::uint32_t v) {
        for (int b = 0; b < 4; ++b) {
            value ^= (v >> (8 * b)) & 0xffu;
            value *= 1099511628211ull;
        }
    }
    void floatBits(std::span<const float> values) {
        for (float f : values) {
            std::uint32_t bits;
            std::memcpy(&bits, &f, 4);
            u32(bits);
        }
    }
};

// FNV-1a of the files' bytes, one after another (a fit cache key; a render's inputs).
inline std::uint64_t hashFiles(const std::vector<std::filesystem::path>& files) {
    Fnv1a h;
    std::vector<char> buffer(1 << 16);
    for (const std::filesystem::path& f : files) {
        std::ifstream in(f, std::ios::binary);
        if (!in) throw std::runtime_error(f.string() + ": cannot read");
        while (in.read(buffer.data(), std::streamsize(buffer.size())) || in.gcount() > 0)
            h.bytes(buffer.data(), std::size_t(in.gcount()));
        if (in.bad()) throw std::runtime_error(f.string() + ": error while reading it");
    }
    return h.value;
}

}  // namespace srbf::fit
