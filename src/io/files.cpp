#include "io/files.h"

#include <fstream>
#include <iterator>
#include <stdexcept>
#include <system_error>

#include <sys/stat.h>

namespace srbf::io {

std::string inputFileProblem(const std::filesystem::path& path, std::uintmax_t maxBytes) {
    struct stat st;
    if (::stat(path.c_str(), &st) != 0) {
        const int e = errno;
        if (e == ENOENT || e == ENOTDIR) return "no such file";
        return std::error_code(e, std::generic_category()).message();
    }
    if (S_ISDIR(st.st_mode)) return "a directory, not a file";
    if (!S_ISREG(st.st_mode)) return "not a regular file (a FIFO, socket or device)";
    if (std::uintmax_t(st.st_size) > maxBytes)
        return "too large (" + std::to_string(st.st_size) + " bytes; at most " + std::to_string(maxBytes) + ")";
    return "";
}

bool sameFile(const std::filesystem::path& a, const std::filesystem::path& b) {
    std::error_code ec;
    const bool same = std::filesystem::equivalent(a, b, ec);
    return !ec && same;
}

void checkOutputs(const std::vector<std::pair<std::string, std::filesystem::path>>& outputs,
                  const std::vector<std::filesystem::path>& inputs) {
    for (std::size_t i = 0; i < outputs.size(); ++i) {
        const auto& [option, path] = outputs[i];
        for (const std::filesystem::path& in : inputs)
            if (sameFile(path, in))
                throw std::runtime_error(option + " " + path.string() + ": is an input of this run (" + in.string() +
                                         "); choose another output");
        for (std::size_t j = 0; j < i; ++j)
            if (path.lexically_normal() == outputs[j].second.lexically_normal() || sameFile(path, outputs[j].second))
                throw std::runtime_error(option + " " + path.string() + ": is also the " + outputs[j].first +
                                         " output; choose another");
    }
}

std::string readInputFile(const std::filesystem::path& path, std::uintmax_t maxBytes, std::vector<unsigned char>& bytes) {
    if (std::string problem = inputFileProblem(path, maxBytes); !problem.empty()) return problem;
    std::ifstream in(path, std::ios::binary);
    if (!in) return "cannot open it";
    bytes.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    if (in.bad()) return "error while reading it";
    return "";
}

}  // namespace srbf::io
