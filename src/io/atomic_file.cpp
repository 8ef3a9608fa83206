#include "io/atomic_file.h"

#include <atomic>
#include <cerrno>
#include <stdexcept>
#include <string>
#include <system_error>

#include <csignal>
#include <cstdlib>
#include <cstring>

#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

namespace srbf::io {

namespace {

// A name beside the target (same directory, hence same file system, so rename() is atomic),
// hidden, and unique per process and call so that concurrent writers never share one.
std::filesystem::path temporaryPathFor(const std::filesystem::path& path) {
    static std::atomic<unsigned> counter{0};
    std::string name = "." + path.filename().string() + ".tmp." + std::to_string(::getpid()) + "." +
                       std::to_string(counter.fetch_add(1));
    return path.parent_path() / name;
}

// Flush the temporary's data to disk before the rename: otherwise a crash right after the
// rename can leave an empty file under the real name on file systems with delayed allocation.
// A full disk can first show here.
void syncFile(const std::filesystem::path& p) {
    int fd = ::open(p.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) return;  // the rename below reports a missing file
    const int rc = ::fsync(fd);
    const int e = errno;
    ::close(fd);
    if (rc != 0 && e != EINVAL) throw std::system_error(e, std::generic_category(), "cannot write " + p.string());
}

// The temporaries being written, for the SIGINT/SIGTERM handler to remove (async-signal-safe:
// fixed storage, unlink only); a stack, since a writer may write through another (an EXR of a
// set written together). The commands write from one thread.
constexpr int kMaxPending = 8;
char pendingTmp[kMaxPending][4096];
volatile std::sig_atomic_t pendingCount = 0;

extern "C" void removePendingAndDie(int sig) {
    for (int i = 0; i < pendingCount; ++i) ::unlink(pendingTmp[i]);
    std::signal(sig, SIG_DFL);
    std::raise(sig);
}

struct PendingTemporaries {
    explicit PendingTemporaries(const std::vector<std::filesystem::path>& tmps) : base_(pendingCount) {
        for (const auto& t : tmps) {
            const std::string s = t.string();
            if (pendingCount >= kMaxPending || s.size() >= sizeof(pendingTmp[0])) continue;
            std::memcpy(pendingTmp[pendingCount], s.c_str(), s.size() + 1);
            pendingCount = pendingCount + 1;
        }
        oldInt_ = std::signal(SIGINT, removePendingAndDie);
        oldTerm_ = std::signal(SIGTERM, removePendingAndDie);
    }
    ~PendingTemporaries() {
        std::signal(SIGINT, oldInt_);
        std::signal(SIGTERM, oldTerm_);
        pendingCount = base_;
    }
    std::sig_atomic_t base_;
    void (*oldInt_)(int);
    void (*oldTerm_)(int);
};

// Removes the temporaries of `path` that processes which no longer exist left behind (killed
// while writing, e.g. by SIGKILL, which no handler sees).
void removeStaleTemporaries(const std::filesystem::path& path) {
    const std::string prefix = "." + path.filename().string() + ".tmp.";
    std::error_code ec;
    const std::filesystem::path dir = path.parent_path().empty() ? std::filesystem::path(".") : path.parent_path();
    for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
        const std::string name = entry.path().filename().string();
        if (name.rfind(prefix, 0) != 0) continue;
        const std::string rest = name.substr(prefix.size());
        const std::size_t dot = rest.find('.');
        if (dot == 0 || dot == std::string::npos || rest.find_first_not_of("0123456789") != dot) continue;
        const long pid = std::strtol(rest.substr(0, dot).c_str(), nullptr, 10);
        if (pid > 0 && ::kill(pid_t(pid), 0) != 0 && errno == ESRCH) std::filesystem::remove(entry.path(), ec);
    }
}

}  // namespace

void writeFileAtomically(const std::filesystem::path& path,
                         const std::function<void(const std::filesystem::path& tmp)>& write) {
    writeFilesTogether({{path, write}});
}

void writeFilesTogether(const std::vector<std::pair<std::filesystem::path, Writer>>& files) {
    std::vector<std::filesystem::path> tmps;
    for (const auto& f : files) {
        std::error_code ec;
        if (std::filesystem::is_directory(f.first, ec))
            throw std::runtime_error(f.first.string() + ": is a directory; cannot write a file there");
        removeStaleTemporaries(f.first);
        tmps.push_back(temporaryPathFor(f.first));
    }
    const PendingTemporaries pending(tmps);
    try {
        for (std::size_t i = 0; i < files.size(); ++i) {
            files[i].second(tmps[i]);
            syncFile(tmps[i]);
        }
        for (std::size_t i = 0; i < files.size(); ++i) {
            try {
                std::filesystem::rename(tmps[i], files[i].first);  // throws filesystem_error naming both paths
            } catch (...) {
                std::error_code ignored;
                for (std::size_t j = 0; j < i; ++j) std::filesystem::remove(files[j].first, ignored);  // neither
                throw;
            }
        }
    } catch (...) {
        std::error_code ignored;
        for (const auto& tmp : tmps) std::filesystem::remove(tmp, ignored);
        throw;
    }
}

}  // namespace srbf::io
