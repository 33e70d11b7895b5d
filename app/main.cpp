// corrode: the interactive acid-corrosion demo and headless runner.
#include <cstdio>

#include "cli.h"
#include "core/parallel.h"
#include "play.h"
#include "run.h"
#include "scene/scene_registry.h"

int main(int argc, char** argv) {
    using namespace corrode;
    CommandLine cl;
    if (const int rc = parseCommandLine(argc, argv, &cl); rc >= 0) return rc;
    setThreadCount(cl.threads);
    switch (cl.command) {
    case Subcommand::Play: return playCommand(cl.play);
    case Subcommand::Run: return runScene(cl.run);
    case Subcommand::List:
        for (const SceneInfo& s : listScenes()) std::printf("%-16s %s\n", s.name.c_str(), s.description.c_str());
        return kExitOk;
    }
    return kExitInternal;
}
