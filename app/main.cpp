// corrode: the interactive acid-corrosion demo and headless runner.
#include <cstdio>
#include <cstring>
#include <string>

#include "cli.h"
#include "headless.h"
#include "play.h"

namespace {

void printUsage() {
    std::printf(
        "usage: corrode [SUBCOMMAND] [options]\n"
        "Animates acid corrosion, erosion and sedimentation of solids (Wojtan et al. 2007).\n\n"
        "subcommands:\n"
        "  play    the interactive demo (default); without a display, renders PNG frames\n"
        "  run     run a scene headlessly and write frames, meshes and statistics\n"
        "  list    list the bundled scenes\n\n"
        "'corrode SUBCOMMAND --help' describes each one.\n");
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 2) return corrode::playCommand(0, argv + 1);
    const std::string sub = argv[1];
    if (sub == "--help" || sub == "-h" || sub == "help") {
        printUsage();
        return corrode::kExitOk;
    }
    if (sub == "play") return corrode::playCommand(argc - 2, argv + 2);
    if (sub == "run") return corrode::runCommand(argc - 2, argv + 2);
    if (sub == "list") return corrode::listCommand(argc - 2, argv + 2);
    if (sub.rfind("--", 0) == 0) return corrode::playCommand(argc - 1, argv + 1);  // play's options
    std::fprintf(stderr, "corrode: unknown subcommand '%s' (see 'corrode --help')\n", sub.c_str());
    return corrode::kExitBadInput;
}
