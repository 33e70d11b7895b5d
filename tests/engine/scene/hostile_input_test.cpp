// Hostile but fair input (issue 28): every reader of user files (scenes with --set, OBJ meshes,
// replays, checkpoints) refuses what would crash, hang or exhaust memory, with a message that
// says what is wrong, and values inside the documented ranges are ones the engine honours.
// Each test covers a class of input, not only the example that was reported.
#include <gtest/gtest.h>

#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "core/file_check.h"
#include "model/obj_import.h"
#include "scene/checkpoint.h"
#include "scene/scene_json.h"
#include "scene/scene_load.h"
#include "scene/scene_registry.h"
#include "shoot/replay.h"

namespace corrode {
namespace {

namespace fs = std::filesystem;

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }
std::string tempPath(const std::string& name) { return (fs::path(::testing::TempDir()) / name).string(); }
double secondsSince(std::chrono::steady_clock::time_point t) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}
int64_t maxRssKiB() {
    rusage u{};
    getrusage(RUSAGE_SELF, &u);
    return int64_t(u.ru_maxrss);
}
std::string parse(const std::string& text, std::vector<std::string> overrides = {}, SceneDef* out = nullptr) {
    SceneLoadOptions o;
    o.overrides = std::move(overrides);
    SceneDef def;
    return parseSceneText(text, "hostile.json", ::testing::TempDir(), "hostile", o, out ? out : &def);
}
std::string sphereScene(const std::string& shape) {
    return R"({"description": "t", "solids": [{"name": "s", "resolution": 16, "shape": )" + shape + "}]}";
}
// A union of `depth` levels, each a union of the level below and a sphere.
std::string nestedUnion(int depth) {
    std::string s;
    for (int i = 0; i < depth; ++i) s += R"({"type": "union", "shapes": [)";
    s += R"({"type": "sphere", "radius": 0.1})";
    for (int i = 0; i < depth; ++i) s += R"(, {"type": "sphere", "radius": 0.1}]})";
    return s;
}

// ------------------------------------------------------------------------------ nesting

TEST(HostileInput, NestingIsLimitedWithThePathAndParsingStaysLinear) {
    // CSG: 32 levels load, 33 do not, and the message names the JSON path of the level.
    EXPECT_EQ(parse(sphereScene(nestedUnion(32))), "");
    const std::string e33 = parse(sphereScene(nestedUnion(33)));
    EXPECT_TRUE(contains(e33, "CSG shapes nest more than 32 levels deep")) << e33;
    EXPECT_TRUE(contains(e33, "hostile.json: solids[0].shape.shapes[0].shapes[0]")) << e33;
    // The reported 20,000 levels (a SIGSEGV before) and any other deep JSON: the parse stops at
    // 100 levels, in time linear in the file (the whole 1e6-level file in well under a second).
    for (int depth : {20000, 200000}) {
        const auto t = std::chrono::steady_clock::now();
        const std::string e = parse(sphereScene(nestedUnion(depth)));
        const double s = secondsSince(t);
        EXPECT_TRUE(contains(e, "nest more than 100 levels deep")) << e.substr(0, 200);
        EXPECT_LT(s, 2.0) << depth << " levels took " << s << " s";
    }
    for (const char* open : {"[", "{\"a\":"}) {
        std::string deep;
        for (int i = 0; i < 1000000; ++i) deep += open;
        const auto t = std::chrono::steady_clock::now();
        const std::string e = parse(deep);
        EXPECT_TRUE(contains(e, "nest more than 100 levels deep")) << e.substr(0, 200);
        EXPECT_LT(secondsSince(t), 2.0) << open;
        // Through --set too (its value is JSON).
        const std::string es = parse(sphereScene(nestedUnion(1)), {"description=" + deep.substr(0, 20000)});
        EXPECT_TRUE(contains(es, "nest more than 100 levels deep")) << es.substr(0, 200);
    }
    // Wide rather than deep: one union of 5000 spheres is a chain of 5000 CSG nodes (evaluated
    // recursively); a shape tree is limited to 4096 nodes.
    std::string wide = R"({"type": "union", "shapes": [)";
    for (int i = 0; i < 5000; ++i) wide += std::string(i ? "," : "") + R"({"type": "sphere", "radius": 0.1})";
    wide += "]}";
    const std::string ew = parse(sphereScene(wide));
    EXPECT_TRUE(contains(ew, "more than 4096 nodes")) << ew;
}

// ------------------------------------------------------------------------ --set defaults

TEST(HostileInput, SetIndexesIntoAVectorTheSceneLeavesAtItsDefault) {
    // The README's example on every bundled scene (none sets gravity).
    ASSERT_GE(listScenes().size(), 10u);
    for (const SceneInfo& info : listScenes()) {
        SceneLoadOptions o;
        o.overrides = {"gravity[1]=-3.7", "camera.eye[0]=1.5", "solids[0].velocity[2]=0.25"};
        o.loadMeshes = false;
        SceneDef def;
        const std::string err = loadSceneFile(info.path, o, &def);
        ASSERT_EQ(err, "") << info.name;
        EXPECT_EQ(def.gravity, Vec3(0.0f, -3.7f, 0.0f)) << info.name;
        EXPECT_EQ(def.camera.eye.x, 1.5f) << info.name;
        EXPECT_EQ(def.solids[0].body.velocity.z, 0.25f) << info.name;
    }
}

// --------------------------------------------------------------------- ranges the engine honours

TEST(HostileInput, TimeStepsThatWouldOverflowTheStepCountAreRejected) {
    // stepsPerFrame saturates instead of overflowing an int.
    EXPECT_EQ(stepsPerFrame(1.0 / 30.0, 1e-30), kMaxStepsPerFrame + 1);
    EXPECT_EQ(stepsPerFrame(100.0, 0.0), kMaxStepsPerFrame + 1);
    EXPECT_EQ(stepsPerFrame(1.0 / 30.0, 1.0 / 60.0), 2);
    for (const char* dt : {"1e-30", "1e-7", "5e-324", "1e-45"}) {
        const std::string e = parse(sphereScene(nestedUnion(0)), {std::string("time_step=") + dt});
        EXPECT_TRUE(contains(e, "time_step: ")) << dt << ": " << e;
        EXPECT_TRUE(contains(e, "steps; raise time_step or fps")) << dt << ": " << e;
    }
    // The slowest fps with the largest step count still allowed loads.
    EXPECT_EQ(parse(sphereScene(nestedUnion(0)), {"fps=0.01", "time_step=0.001"}), "");
}

TEST(HostileInput, DensitiesAndMassesAreOnesTheRigidSolverHonours) {
    const std::string solid = R"({"description": "t", "solids": [{"name": "s", "resolution": 16, "dynamic": true,
        "shape": {"type": "sphere", "radius": 0.3}, "material": {"density": %D}}]})";
    auto with = [&](const std::string& d) {
        std::string s = solid;
        s.replace(s.find("%D"), 2, d);
        return s;
    };
    for (const char* d : {"1e-45", "1e-30", "0.5", "{\"type\": \"noise\", \"base\": 10, \"amplitude\": 9.5}"}) {
        const std::string e = parse(with(d));
        EXPECT_TRUE(contains(e, "solids[0].material.density")) << d << ": " << e;
    }
    SceneDef def;
    ASSERT_EQ(parse(with("1"), {}, &def), "");
    // The lightest density on a tiny dynamic body: refused at build, not left to go non-finite.
    ASSERT_EQ(parse(with("1"), {"solids[0].shape.radius=0.001"}, &def), "");
    World world;
    const std::string e = loadScene(def, &world);
    EXPECT_TRUE(contains(e, "too light for the rigid solver")) << e;
    // And the heaviest: a 2e7 m box (scale 1e4 of 1 km) whose inertia overflows float.
    ASSERT_EQ(parse(with("1738"), {"solids[0].shape={\"type\":\"box\",\"half_extents\":[1000,1000,1000]}",
                                   "solids[0].scale=1e4"},
                    &def),
              "");
    World heavy;
    const std::string eh = loadScene(def, &heavy);
    EXPECT_TRUE(contains(eh, "too heavy for the rigid solver")) << eh;
}

// The memory estimate covers what a solid was measured to take: one 512^3 sphere peaked at
// 4503852 KiB (4.30 GiB, /usr/bin/time -v corrode run, one frame, this machine) and was
// estimated at 4.00 GiB before.
TEST(HostileInput, TheGridMemoryEstimateCoversTheMeasuredPeak) {
    SceneLoadOptions o;
    o.maxGridBytes = int64_t(64) << 30;
    SceneDef def;
    ASSERT_EQ(parseSceneText(sphereScene(nestedUnion(0)), "big.json", "", "big", o, &def), "");
    def.solids[0].gridShape.size = Vec3i(512);
    const int64_t measuredPeak = int64_t(4503852) * 1024;
    std::printf("512^3: estimated %.3f GiB, measured peak %.3f GiB\n", double(estimateGridBytes(def)) / (1 << 30),
                double(measuredPeak) / (1 << 30));
    EXPECT_GE(estimateGridBytes(def), measuredPeak);
}

// ---------------------------------------------------------------------- special files

// A folder, a FIFO (no writer: opening it to read would block) and a character device that
// never ends: each reader refuses each, at once, saying what it is.
TEST(HostileInput, EveryReaderRefusesPathsThatAreNotRegularFiles) {
    const std::string dir = tempPath("hostile_dir");
    const std::string fifo = tempPath("hostile_fifo");
    fs::create_directories(dir);
    fs::remove(fifo);
    ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
    const std::pair<std::string, std::string> paths[] = {
        {dir, "is a folder"}, {fifo, "is a FIFO"}, {"/dev/zero", "is a character device"}};
    for (const auto& [path, kind] : paths) {
        const auto t = std::chrono::steady_clock::now();
        SceneDef def;
        const std::string scene = loadSceneFile(path, SceneLoadOptions{}, &def);
        EXPECT_TRUE(contains(scene, kind + ", not a scene file")) << scene;
        ObjMesh mesh;
        const ObjResult obj = loadObj(path, &mesh);
        EXPECT_TRUE(contains(obj.error, kind + ", not an OBJ file")) << obj.error;
        Replay replay;
        const std::string rep = replay.load(path);
        EXPECT_TRUE(contains(rep, kind + ", not a replay file")) << rep;
        CheckpointMeta meta;
        std::vector<Body> bodies;
        World::State state;
        const std::string ck = readCheckpoint(path, &meta, &bodies, &state);
        EXPECT_TRUE(contains(ck, kind + ", not a checkpoint file")) << ck;
        EXPECT_LT(secondsSince(t), 1.0) << path;
        // And a scene whose mesh is such a path.
        const std::string withMesh = R"({"description": "t", "solids": [{"name": "m", "mesh": ")" + path + R"("}]})";
        const std::string em = parse(withMesh);
        EXPECT_TRUE(contains(em, "solids[0].mesh: cannot open OBJ file '" + path + "': " + kind)) << em;
    }
    // Size limits before reading: a sparse file over a replay's 64 MiB.
    const std::string big = tempPath("hostile_big.replay");
    { std::ofstream(big) << "corrode-replay 1\n"; }
    fs::resize_file(big, uint64_t(65) << 20);
    Replay replay;
    const std::string eb = replay.load(big);
    EXPECT_TRUE(contains(eb, "is larger than a replay file may be (64 MiB)")) << eb;
    EXPECT_EQ(describePathKind(dir), "a folder");
    EXPECT_EQ(describePathKind(tempPath("hostile_absent")), "");
    fs::remove(fifo);
    fs::remove(big);
}

// ------------------------------------------------------------------------------- OBJ

std::string writeTemp(const std::string& name, const std::string& text) {
    const std::string p = tempPath(name);
    std::ofstream(p, std::ios::binary) << text;
    return p;
}
const char* kTetra = "f 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4\n";

TEST(HostileInput, ObjCoordinatesVolumesAndBytesAreChecked) {
    ObjMesh mesh;
    // Coordinates: +-1e4 m load, beyond (up to the reported 1e29 and FLT_MAX) do not.
    for (const char* c : {"1e4", "-1e4"}) {
        const std::string p = writeTemp("hostile_c.obj", std::string("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 ") + c + "\n" + kTetra);
        const ObjResult r = loadObj(p, &mesh);
        EXPECT_TRUE(r.ok) << c << ": " << r.error;
    }
    for (const char* c : {"1.0001e4", "1e29", "-3.4e38"}) {
        const std::string p = writeTemp("hostile_c.obj", std::string("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 ") + c + "\n" + kTetra);
        const ObjResult r = loadObj(p, &mesh);
        EXPECT_TRUE(contains(r.error, ":4: vertex coordinate beyond +-1e4 m")) << c << ": " << r.error;
    }
    // Closed meshes of zero volume: a triangle and its reverse, and a tetrahedron flattened
    // into a plane. Either would be a body with a band but no inside.
    const std::string flat[] = {"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 3 2\n",
                                std::string("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0.2 0.2 0\n") + kTetra};
    for (const std::string& text : flat) {
        const ObjResult r = loadObj(writeTemp("hostile_flat.obj", text), &mesh);
        EXPECT_TRUE(contains(r.error, "encloses no volume")) << r.error;
    }
    // A binary file: the message shows its bytes escaped, never raw.
    std::string bin = "\x7f" "ELF\x02\x01\x01";
    for (int i = 0; i < 64; ++i) bin += char(i * 37 % 256);
    const ObjResult rb = loadObj(writeTemp("hostile_bin.obj", bin), &mesh);
    ASSERT_FALSE(rb.ok);
    for (unsigned char ch : rb.error) EXPECT_TRUE(ch >= 0x20 && ch < 0x7f) << "raw byte " << int(ch) << " in " << rb.error;
    EXPECT_TRUE(contains(rb.error, "\\x7f")) << rb.error;
}

// ----------------------------------------------------------------------------- replays

TEST(HostileInput, ReplayShotsPassTheSceneShotLimits) {
    const std::string ok = "1 0 1 2 0 0 -1 8 0.03 0.02";
    const std::string bad[] = {
        "1 0 1 2 0 0 -1 8 0.03 3e38",   // acid beyond 100 mol (the reported one)
        "1 0 1 2 0 0 -1 8 1e30 0.02",   // radius beyond 1 m
        "1 0 1 2 0 0 -1 8 0.03 0",      // no acid
        "1 0 1 2 0 0 -1 1e9 0.03 0.02", // speed beyond 100 m/s
        "1e30 0 1 2 0 0 -1 8 0.03 0.02",  // time beyond 1e7 s
        "1 1e30 1 2 0 0 -1 8 0.03 0.02",  // origin beyond 1e4 m
        "1 0 1 2 0 0 3e38 8 0.03 0.02",   // direction beyond 1e3
        "1 0 1 2 0 0 -1 8 nan 0.02"};
    Replay r;
    ASSERT_EQ(r.load(writeTemp("hostile.replay", "corrode-replay 1\n" + ok + "\n")), "");
    for (const std::string& line : bad) {
        const std::string e = r.load(writeTemp("hostile.replay", "corrode-replay 1\n" + ok + "\n" + line + "\n"));
        EXPECT_TRUE(contains(e, "hostile.replay:3: ")) << line << ": " << e;
        Shot s;
        std::istringstream is(line);
        is >> s.time >> s.origin.x >> s.origin.y >> s.origin.z >> s.direction.x >> s.direction.y >> s.direction.z >>
            s.params.speed >> s.params.radius >> s.params.acid;
        EXPECT_NE(validateShot(s), "") << line;
    }
}

// -------------------------------------------------------------------------- checkpoints

constexpr size_t kHeader = 8 + 4 + 4 + 8 + 8;
uint64_t fnv(const std::string& bytes, size_t from, size_t to) {
    uint64_t h = 1469598103934665603ull;
    for (size_t i = from; i < to; ++i) h = (h ^ static_cast<unsigned char>(bytes[i])) * 1099511628211ull;
    return h;
}
// Re-signs a damaged payload so that the checksum passes and only validation can refuse it.
void resign(std::string* file) {
    const uint64_t h = fnv(*file, kHeader, file->size() - 4);
    std::memcpy(&(*file)[24], &h, 8);
}
std::string readBack(const std::string& path, const std::string& bytes) {
    std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
    CheckpointMeta m;
    std::vector<Body> b;
    World::State s;
    return readCheckpoint(path, &m, &b, &s);
}

World smallWorld() {
    SceneDef def;
    EXPECT_EQ(parse(R"({"description": "t", "solids": [{"name": "ball", "resolution": 12, "dynamic": true,
        "position": [0, 1, 0], "shape": {"type": "sphere", "radius": 0.2}}],
        "acid": [{"type": "shot", "time": 0.5, "position": [0, 1, 2], "velocity": [0, 0, -8]}]})",
                    {}, &def),
              "");
    World w;
    EXPECT_EQ(loadScene(def, &w), "");
    for (int i = 0; i < 3; ++i) w.step(1.0f / 60.0f);
    return w;
}

// Every 4 bytes of the checkpoint's structure (all but the bulk of the grids) set to a huge or a
// negative value, the checksum fixed: each load fails cleanly or succeeds, and none
// allocates more than a little beyond the file's size.
TEST(HostileInput, DamagedCheckpointSizesAreCheckedBeforeAllocating) {
    World w = smallWorld();
    const std::string path = tempPath("hostile.ckpt");
    CheckpointMeta meta;
    meta.sceneName = "t";
    meta.sceneJson = "{}";
    ASSERT_EQ(writeCheckpoint(path, meta, w), "");
    std::string good;
    {
        std::ifstream in(path, std::ios::binary);
        good.assign(std::istreambuf_iterator<char>(in), {});
    }
    ASSERT_EQ(readBack(path, good), "");
    // Every byte offset of the run header and the body's header (before its grids), and of the
    // tail: the body's material, rigid state, mass properties and erosion, and the world state.
    std::vector<size_t> offsets;
    for (size_t o = kHeader; o < kHeader + 300; ++o) offsets.push_back(o);
    for (size_t o = good.size() - 4 - 700; o + 4 <= good.size() - 4; ++o) offsets.push_back(o);
    const int64_t rssBefore = maxRssKiB();
    int refused = 0, loaded = 0;
    for (size_t o : offsets)
        // Huge, -1 (or NaN), or just under the loader's own caps (2^20 bodies, 2^31 cells).
        for (uint32_t v : {o % 3 == 0 ? 0x7fffffffu : o % 3 == 1 ? 0xffffffffu : 0x000fffffu}) {
            std::string bad = good;
            std::memcpy(&bad[o], &v, 4);
            resign(&bad);
            const std::string e = readBack(path, bad);
            (e.empty() ? loaded : refused) += 1;
            if (!e.empty()) {
                EXPECT_TRUE(contains(e, "checkpoint " + path + ": ")) << e;
            }
        }
    const int64_t grewMiB = (maxRssKiB() - rssBefore) / 1024;
    std::printf("%zu offsets: %d refused, %d loaded; peak RSS grew %lld MiB (file %zu bytes)\n",
                offsets.size(), refused, loaded, static_cast<long long>(grewMiB), good.size());
    // AddressSanitizer keeps freed blocks in its quarantine (256 MiB by default), so there the
    // peak grows by what ~1000 loads allocated and freed (observed 97 MiB); a damaged size that
    // allocates before checking costs gigabytes, which both bounds catch.
#if defined(__has_feature)
#if __has_feature(address_sanitizer)  // clang's spelling (clang 14 has no __SANITIZE_ADDRESS__)
#define CORRODE_TEST_ASAN 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__) || defined(CORRODE_TEST_ASAN)
    const int64_t allowedMiB = 512;
#else
    const int64_t allowedMiB = 64;
#endif
    EXPECT_LT(grewMiB, allowedMiB) << "a damaged field made the loader allocate before checking";
    EXPECT_GT(refused, int(offsets.size()) / 2);
    fs::remove(path);
}

// Found by the checkpoint fuzzer (tests/fuzz/corpus/checkpoint/grid_dims_overflow.ckpt): three
// grid dimensions near 2^31 overflowed the cell count's int64 product (undefined behaviour;
// wrapped, it could pass the check). Each combination of huge dimensions is refused as such.
TEST(HostileInput, HugeGridDimensionsInACheckpointAreRefusedWithoutOverflow) {
    World w = smallWorld();
    const std::string path = tempPath("hostile_dims.ckpt");
    CheckpointMeta meta;
    meta.sceneName = "t";
    meta.sceneJson = "{}";
    ASSERT_EQ(writeCheckpoint(path, meta, w), "");
    std::string good;
    {
        std::ifstream in(path, std::ios::binary);
        good.assign(std::istreambuf_iterator<char>(in), {});
    }
    const Vec3i n = w.bodies()[0].levelSet.shape().size;
    const int32_t dims[3] = {n.x, n.y, n.z};
    const size_t at = good.find(std::string(reinterpret_cast<const char*>(dims), 12));
    ASSERT_NE(at, std::string::npos);
    const int32_t huge = 0x7fffffff, big = 1 << 16;
    const int32_t cases[][3] = {{huge, huge, huge}, {huge, huge, 1}, {1, huge, huge}, {big, big, big}, {huge, 2, 2}};
    for (const auto& c : cases) {
        std::string bad = good;
        std::memcpy(&bad[at], c, 12);
        resign(&bad);
        const std::string e = readBack(path, bad);
        EXPECT_TRUE(contains(e, "is not a valid grid (1 to 2^31 cells)")) << c[0] << "x" << c[1] << "x" << c[2] << ": " << e;
    }
    fs::remove(path);
}

// Values that pass the checksum (written by this build, from a world put into that state) but
// cannot be a state: refused with what is wrong.
TEST(HostileInput, CheckpointValuesAreRangeCheckedOnLoad) {
    const std::string path = tempPath("hostile_values.ckpt");
    CheckpointMeta meta;
    meta.sceneName = "t";
    meta.sceneJson = "{}";
    const float nan = std::numeric_limits<float>::quiet_NaN();
    const std::pair<const char*, std::function<void(World*)>> damage[] = {
        {"velocity", [&](World* w) { w->bodies()[0].rigid.linearVelocity.y = nan; }},
        {"velocity", [&](World* w) { w->bodies()[0].rigid.angularVelocity.x = 1e30f; }},
        {"pose", [&](World* w) { w->bodies()[0].rigid.pose.translation.x = 1e20f; }},
        {"pose", [&](World* w) { w->bodies()[0].rigid.pose.rotation = Quat(2, 0, 0, 0); }},
        {"phi", [&](World* w) { w->bodies()[0].levelSet.phi.data()[5] = nan; }},
        {"phi", [&](World* w) { w->bodies()[0].levelSet.phi.data()[5] = 1e6f; }},
        {"density", [&](World* w) { w->bodies()[0].density.data()[7] = -1.0f; }},
        {"temperature", [&](World* w) { w->bodies()[0].chem.temperature.data()[7] = nan; }},
        {"mass properties", [&](World* w) { w->bodies()[0].mass.volume = -1.0; }},
    };
    for (const auto& [what, hurt] : damage) {
        World w = smallWorld();
        hurt(&w);
        ASSERT_EQ(writeCheckpoint(path, meta, w), "");
        CheckpointMeta m;
        std::vector<Body> b;
        World::State s;
        const std::string e = readCheckpoint(path, &m, &b, &s);
        EXPECT_TRUE(contains(e, what)) << what << ": " << e;
    }
    fs::remove(path);
}

}  // namespace
}  // namespace corrode
