// libFuzzer harness: the OBJ importer (model/obj_import.h loadObj), and for a mesh it accepts,
// meshToLevelSet on a small grid fitted to it. The input is written to a file first (loadObj
// reads files).
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>

#include "model/build.h"
#include "model/obj_import.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    static const std::string path = "/tmp/corrode_fuzz_obj_" + std::to_string(::getpid()) + ".obj";
    FILE* f = std::fopen(path.c_str(), "wb");
    if (!f) return 0;
    std::fwrite(data, 1, size, f);
    std::fclose(f);
    corrode::ObjMesh mesh;
    const corrode::ObjResult r = corrode::loadObj(path, &mesh);
    if (r.ok && mesh.triangles.size() < 2000) {
        const corrode::GridShape shape = corrode::fitGridShape(mesh.bounds, 12, 3.0f);
        corrode::LevelSet ls;
        corrode::meshToLevelSet(mesh, shape, 3.0f, &ls);
    }
    return 0;
}
