#pragma once
// Each `srbf` subcommand lives in its own cmd_*.cpp and registers itself here.
// A subcommand's callback throws std::exception on failure; main prints it and exits 1.
#include <CLI/CLI.hpp>

namespace srbf::cli {

// Thrown by a callback that has finished its work to exit with `code` (not an error): the stack
// unwinds first, so that the Vulkan device and every file are closed as on a normal return.
struct ExitStatus {
    int code;
};

void addInfo(CLI::App& app);
void addCompare(CLI::App& app);
void addRender(CLI::App& app);
void addMerge(CLI::App& app);  // `srbf merge` (cmd_merge.cpp)
void addPreview(CLI::App& app);  // `srbf preview` (cmd_preview.cpp; src/preview/)
void addFit(CLI::App& app);  // `srbf fit env` (cmd_fit.cpp)
void addFitBrdf(CLI::App& fitGroup);  // `srbf fit brdf` (cmd_fit_brdf.cpp), called by addFit
// `srbf bench` is a group: addBench adds it with `bench rays`. Another benchmark adds itself
// with `benchGroup(app).add_subcommand("fit", ...)` from its own addBenchX(app), called in main.
CLI::App& benchGroup(CLI::App& app);  // the `bench` group, created on first use
void addBench(CLI::App& app);
void addBenchMethods(CLI::App& app);  // `srbf bench methods` (cmd_bench_methods.cpp)

}  // namespace srbf::cli
