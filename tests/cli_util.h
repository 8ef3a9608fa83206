#pragma once
// For tests: a scratch folder per test, and running the srbf command (SRBF_EXE) as a subprocess:
// shell quoting, and the exit status with stdout and stderr captured.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "file_util.h"

namespace srbf::test {

// SRBF_TMP/<suite>.<test>, emptied.
inline std::filesystem::path scratch() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::filesystem::path dir =
        std::filesystem::path(SRBF_TMP) / (std::string(info->test_suite_name()) + "." + info->name());
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    return dir;
}

inline std::string readText(const std::filesystem::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
}

inline std::string quote(const std::string& s) {
    std::string q = "'";
    for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return q + "'";
}

struct Result {
    int rc = -1;
    std::string out, err;
};

// Runs `srbf <args>` with stdout and stderr captured to files in `dir`. `prefix` (shell words,
// unquoted) goes in front of the command, e.g. "env -u DISPLAY" or "xvfb-run -a".
inline Result runSrbf(const std::vector<std::string>& args, const std::filesystem::path& dir,
                      const std::string& prefix = "") {
    std::string cmd = prefix.empty() ? quote(SRBF_EXE) : prefix + " " + quote(SRBF_EXE);
    for (const auto& a : args) cmd += " " + quote(a);
    const std::filesystem::path out = dir / "stdout.txt", err = dir / "stderr.txt";
    // Appended piece by piece: `" >" + std::string` trips GCC 12's false -Wrestrict.
    cmd.append(" >").append(quote(out.string())).append(" 2>").append(quote(err.string())).append(" </dev/null");
    const int status = std::system(cmd.c_str());
    Result r;
    r.rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    r.out = readText(out);
    r.err = readText(err);
    return r;
}

}  // namespace srbf::test
