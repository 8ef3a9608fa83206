// srbf: fit SRBF lobes, render with SRBF product importance sampling, compare images.
#include <cstdio>
#include <exception>
#include <new>
#include <string>

#include "commands.h"

int main(int argc, char** argv) {
    // Line by line even into a file or pipe, so that a log shows a long run's progress.
    std::setvbuf(stdout, nullptr, _IOLBF, 0);
    CLI::App app{"srbf: importance sampling of products of HDR environment maps and measured BRDFs "
                 "with spherical radial basis functions (Tsai et al. 2008)"};
    app.require_subcommand(1);
    srbf::cli::addInfo(app);
    srbf::cli::addCompare(app);
    srbf::cli::addRender(app);
    srbf::cli::addMerge(app);
    srbf::cli::addPreview(app);
    srbf::cli::addFit(app);
    srbf::cli::addBench(app);
    srbf::cli::addBenchMethods(app);
    // CLI11 reports an unknown first word as "A subcommand is required".
    if (argc > 1 && argv[1][0] != '-') {
        std::string known;
        bool found = false;
        for (const CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) {
            found |= sub->get_name() == argv[1];
            known += (known.empty() ? "" : ", ") + sub->get_name();
        }
        if (!found) {
            std::fprintf(stderr, "srbf: error: unknown subcommand '%s' (known: %s)\n", argv[1], known.c_str());
            return 1;
        }
    }
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return app.exit(e);
    } catch (const srbf::cli::ExitStatus& e) {
        return e.code;
    } catch (const std::bad_alloc&) {
        std::fprintf(stderr, "srbf: error: out of memory (the scene, the image size or the sample counts need more "
                             "than this machine has)\n");
        return 1;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "srbf: error: %s\n", e.what());
        return 1;
    }
    return 0;
}
