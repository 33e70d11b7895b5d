#pragma once
// The command line of every subcommand (`play`, `run`, `list`) in one place, on CLI11: the
// options with their help, values checked at the boundary (typed ranges), repeatable options,
// and errors that name the option and what was expected (exit code 2).

#include <string>

#include "play.h"
#include "run.h"

namespace corrode {

// Exit codes shared by every subcommand.
constexpr int kExitOk = 0;
constexpr int kExitInternal = 1;
constexpr int kExitBadInput = 2;

enum class Subcommand { Play, Run, List };

// What the command line asked for.
struct CommandLine {
    Subcommand command = Subcommand::Play;
    PlayArgs play;    // command == Play
    RunOptions run;   // command == Run
    int threads = 2;  // simulation threads (results do not depend on it)
};

// Parses `corrode [SUBCOMMAND] [options]` (argv[0] is the program). With no subcommand, or
// options first, it is `play`. Returns -1 with *out filled when the command is to run; else the
// exit code, having printed the help (kExitOk, on stdout) or the problem (kExitBadInput, on stderr).
int parseCommandLine(int argc, const char* const* argv, CommandLine* out);

}  // namespace corrode
