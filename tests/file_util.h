#pragma once
// Scratch files for the tests: SRBF_TMP (a folder in the build tree, one per test binary).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

namespace srbf::test {

// SRBF_TMP, created on first use.
inline std::filesystem::path tmpDir() {
    std::filesystem::path p(SRBF_TMP);
    std::filesystem::create_directories(p);
    return p;
}

// Writes `text` (any bytes) to p, creating its folder; fails the test if it cannot.
inline void writeText(const std::filesystem::path& p, const std::string& text) {
    std::filesystem::create_directories(p.parent_path());
    std::ofstream out(p, std::ios::binary);
    out << text;
    ASSERT_TRUE(out.good()) << p;
}

}  // namespace srbf::test
