#pragma once
#include <filesystem>
#include <functional>
#include <utility>
#include <vector>

namespace srbf::io {

// Calls write(tmp) with a temporary path beside `path`, then renames tmp to path. If write
// throws, the temporary is removed and the exception propagates: a failed run never leaves
// a half-written file under the real name (nor replaces an older good one).
void writeFileAtomically(const std::filesystem::path& path,
                         const std::function<void(const std::filesystem::path& tmp)>& write);

// The same for several files as one unit: every file is written to its temporary first, and
// only when all succeeded are they renamed into place, so that a failure leaves none of them
// (a target that is a directory is refused before anything is written). Temporaries are
// removed on SIGINT/SIGTERM, and those of dead processes before writing.
using Writer = std::function<void(const std::filesystem::path& tmp)>;
void writeFilesTogether(const std::vector<std::pair<std::filesystem::path, Writer>>& files);

}  // namespace srbf::io
