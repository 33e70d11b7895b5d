#include "mesh/mesh_io.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <sstream>
#include <vector>

namespace corrode {
namespace {

bool hostIsLittleEndian() {
    const uint32_t one = 1;
    unsigned char first;
    std::memcpy(&first, &one, 1);
    return first == 1;
}

// Appends the bytes of `value`, little-endian.
template <class T>
void putLittle(std::vector<char>* out, T value) {
    char bytes[sizeof(T)];
    std::memcpy(bytes, &value, sizeof(T));
    if (!hostIsLittleEndian())
        for (size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(bytes[i], bytes[sizeof(T) - 1 - i]);
    out->insert(out->end(), bytes, bytes + sizeof(T));
}

std::string checkMesh(const TriMesh& mesh, const std::string& path) {
    if (mesh.indices.size() % 3 != 0)
        return "cannot write '" + path + "': index count " + std::to_string(mesh.indices.size()) +
               " is not a multiple of 3";
    if (!mesh.normals.empty() && mesh.normals.size() != mesh.positions.size())
        return "cannot write '" + path + "': " + std::to_string(mesh.normals.size()) +
               " normals for " + std::to_string(mesh.positions.size()) + " vertices";
    for (uint32_t i : mesh.indices)
        if (i >= mesh.positions.size())
            return "cannot write '" + path + "': vertex index " + std::to_string(i) +
                   " out of range (" + std::to_string(mesh.positions.size()) + " vertices)";
    return {};
}

// Writes `bytes` to path + ".tmp", then renames it over `path`.
std::string writeAtomically(const std::vector<char>& bytes, const std::string& path) {
    const std::string tmp = path + ".tmp";
    std::FILE* file = std::fopen(tmp.c_str(), "wb");
    if (!file)
        return "cannot write '" + path + "': opening '" + tmp + "' failed: " + std::strerror(errno);
    const size_t written = bytes.empty() ? 0 : std::fwrite(bytes.data(), 1, bytes.size(), file);
    const int writeErrno = errno;
    const bool closed = std::fclose(file) == 0;
    if (written != bytes.size() || !closed) {
        std::remove(tmp.c_str());
        return "cannot write '" + path + "': writing '" + tmp +
               "' failed: " + std::strerror(written != bytes.size() ? writeErrno : errno);
    }
    if (std::rename(tmp.c_str(), path.c_str()) != 0) {
        // Some platforms refuse to rename over an existing file.
        std::remove(path.c_str());
        if (std::rename(tmp.c_str(), path.c_str()) != 0) {
            const int err = errno;
            std::remove(tmp.c_str());
            return "cannot write '" + path + "': renaming '" + tmp +
                   "' failed: " + std::strerror(err);
        }
    }
    return {};
}

// --- PLY reading --------------------------------------------------------------------------

enum class PlyType { Int8, UInt8, Int16, UInt16, Int32, UInt32, Float32, Float64, Invalid };

PlyType parseType(const std::string& s) {
    if (s == "char" || s == "int8") return PlyType::Int8;
    if (s == "uchar" || s == "uint8") return PlyType::UInt8;
    if (s == "short" || s == "int16") return PlyType::Int16;
    if (s == "ushort" || s == "uint16") return PlyType::UInt16;
    if (s == "int" || s == "int32") return PlyType::Int32;
    if (s == "uint" || s == "uint32") return PlyType::UInt32;
    if (s == "float" || s == "float32") return PlyType::Float32;
    if (s == "double" || s == "float64") return PlyType::Float64;
    return PlyType::Invalid;
}

size_t typeSize(PlyType t) {
    switch (t) {
        case PlyType::Int8:
        case PlyType::UInt8: return 1;
        case PlyType::Int16:
        case PlyType::UInt16: return 2;
        case PlyType::Int32:
        case PlyType::UInt32:
        case PlyType::Float32: return 4;
        case PlyType::Float64: return 8;
        default: return 0;
    }
}

struct PlyProperty {
    std::string name;
    PlyType type = PlyType::Invalid;       // value type, or list item type
    PlyType countType = PlyType::Invalid;  // list count type; Invalid for scalars
    bool isList() const { return countType != PlyType::Invalid; }
};

struct PlyElement {
    std::string name;
    int64_t count = 0;
    std::vector<PlyProperty> properties;
};

class ByteReader {
public:
    ByteReader(const char* data, size_t size, bool swap) : mData(data), mSize(size), mSwap(swap) {}
    bool ok() const { return mOk; }
    double read(PlyType t) {
        const size_t n = typeSize(t);
        if (mPos + n > mSize) {
            mOk = false;
            return 0.0;
        }
        char b[8];
        std::memcpy(b, mData + mPos, n);
        mPos += n;
        if (mSwap)
            for (size_t i = 0; i < n / 2; ++i) std::swap(b[i], b[n - 1 - i]);
        switch (t) {
            case PlyType::Int8: { int8_t v; std::memcpy(&v, b, 1); return v; }
            case PlyType::UInt8: { uint8_t v; std::memcpy(&v, b, 1); return v; }
            case PlyType::Int16: { int16_t v; std::memcpy(&v, b, 2); return v; }
            case PlyType::UInt16: { uint16_t v; std::memcpy(&v, b, 2); return v; }
            case PlyType::Int32: { int32_t v; std::memcpy(&v, b, 4); return v; }
            case PlyType::UInt32: { uint32_t v; std::memcpy(&v, b, 4); return v; }
            case PlyType::Float32: { float v; std::memcpy(&v, b, 4); return v; }
            case PlyType::Float64: { double v; std::memcpy(&v, b, 8); return v; }
            default: mOk = false; return 0.0;
        }
    }

private:
    const char* mData;
    size_t mSize;
    size_t mPos = 0;
    bool mSwap;
    bool mOk = true;
};

}  // namespace

std::string writePly(const TriMesh& mesh, const std::string& path) {
    if (std::string err = checkMesh(mesh, path); !err.empty()) return err;
    std::ostringstream header;
    header << "ply\nformat binary_little_endian 1.0\ncomment written by Corrode\n"
           << "element vertex " << mesh.positions.size() << "\n"
           << "property float x\nproperty float y\nproperty float z\n"
           << "property float nx\nproperty float ny\nproperty float nz\n"
           << "element face " << mesh.triangleCount() << "\n"
           << "property list uchar uint vertex_indices\nend_header\n";
    const std::string h = header.str();
    std::vector<char> bytes(h.begin(), h.end());
    bytes.reserve(bytes.size() + mesh.positions.size() * 24 + mesh.triangleCount() * 13);
    for (size_t v = 0; v < mesh.positions.size(); ++v) {
        const Vec3 p = mesh.positions[v];
        const Vec3 n = mesh.normals.empty() ? Vec3(0.0f) : mesh.normals[v];
        for (int a = 0; a < 3; ++a) putLittle(&bytes, p[a]);
        for (int a = 0; a < 3; ++a) putLittle(&bytes, n[a]);
    }
    for (size_t i = 0; i < mesh.indices.size(); i += 3) {
        putLittle(&bytes, uint8_t(3));
        for (int k = 0; k < 3; ++k) putLittle(&bytes, mesh.indices[i + size_t(k)]);
    }
    return writeAtomically(bytes, path);
}

std::string writeObj(const TriMesh& mesh, const std::string& path) {
    if (std::string err = checkMesh(mesh, path); !err.empty()) return err;
    std::vector<char> bytes;
    bytes.reserve(mesh.positions.size() * 80 + mesh.triangleCount() * 40 + 64);
    char line[160];
    auto put = [&](int n) { bytes.insert(bytes.end(), line, line + n); };
    put(std::snprintf(line, sizeof(line), "# written by Corrode\n"));
    for (const Vec3& p : mesh.positions)
        put(std::snprintf(line, sizeof(line), "v %.9g %.9g %.9g\n", p.x, p.y, p.z));
    const bool hasNormals = !mesh.normals.empty();
    for (const Vec3& n : mesh.normals)
        put(std::snprintf(line, sizeof(line), "vn %.9g %.9g %.9g\n", n.x, n.y, n.z));
    for (size_t i = 0; i < mesh.indices.size(); i += 3) {
        const unsigned a = mesh.indices[i] + 1, b = mesh.indices[i + 1] + 1,
                       c = mesh.indices[i + 2] + 1;
        if (hasNormals)
            put(std::snprintf(line, sizeof(line), "f %u//%u %u//%u %u//%u\n", a, a, b, b, c, c));
        else
            put(std::snprintf(line, sizeof(line), "f %u %u %u\n", a, b, c));
    }
    return writeAtomically(bytes, path);
}

std::string readPly(const std::string& path, TriMesh* mesh) {
    mesh->clear();
    std::ifstream in(path, std::ios::binary);
    if (!in) return "cannot read '" + path + "': " + std::strerror(errno);
    const std::vector<char> file((std::istreambuf_iterator<char>(in)),
                                 std::istreambuf_iterator<char>());
    auto fail = [&](const std::string& why) {
        mesh->clear();
        return "cannot read '" + path + "': " + why;
    };

    // Header: ASCII lines up to "end_header".
    size_t pos = 0;
    auto nextLine = [&](std::string* line) {
        if (pos >= file.size()) return false;
        size_t end = pos;
        while (end < file.size() && file[end] != '\n') ++end;
        line->assign(file.data() + pos, end - pos);
        if (!line->empty() && line->back() == '\r') line->pop_back();
        pos = end < file.size() ? end + 1 : end;
        return true;
    };
    std::string line;
    if (!nextLine(&line) || line != "ply") return fail("not a PLY file (no 'ply' magic)");
    std::vector<PlyElement> elements;
    bool swap = false, sawFormat = false, sawEnd = false;
    while (nextLine(&line)) {
        std::istringstream words(line);
        std::string key;
        words >> key;
        if (key == "end_header") {
            sawEnd = true;
            break;
        }
        if (key == "comment" || key == "obj_info" || key.empty()) continue;
        if (key == "format") {
            std::string format;
            words >> format;
            if (format == "binary_little_endian") swap = !hostIsLittleEndian();
            else if (format == "binary_big_endian") swap = hostIsLittleEndian();
            else return fail("unsupported PLY format '" + format + "' (binary only)");
            sawFormat = true;
        } else if (key == "element") {
            PlyElement e;
            words >> e.name >> e.count;
            if (!words || e.count < 0) return fail("bad element line '" + line + "'");
            elements.push_back(e);
        } else if (key == "property") {
            if (elements.empty()) return fail("property before any element");
            PlyProperty p;
            std::string type;
            words >> type;
            if (type == "list") {
                std::string countType, itemType;
                words >> countType >> itemType >> p.name;
                p.countType = parseType(countType);
                p.type = parseType(itemType);
                if (p.countType == PlyType::Invalid || p.type == PlyType::Invalid)
                    return fail("bad list property '" + line + "'");
            } else {
                p.type = parseType(type);
                words >> p.name;
                if (p.type == PlyType::Invalid) return fail("bad property type in '" + line + "'");
            }
            elements.back().properties.push_back(p);
        } else {
            return fail("unknown header line '" + line + "'");
        }
    }
    if (!sawEnd) return fail("header has no end_header");
    if (!sawFormat) return fail("header has no format line");

    ByteReader reader(file.data() + pos, file.size() - pos, swap);
    bool sawVertices = false;
    for (const PlyElement& e : elements) {
        if (e.name == "vertex") {
            int slot[6] = {-1, -1, -1, -1, -1, -1};
            static const char* kNames[6] = {"x", "y", "z", "nx", "ny", "nz"};
            for (size_t p = 0; p < e.properties.size(); ++p)
                for (int s = 0; s < 6; ++s)
                    if (e.properties[p].name == kNames[s] && !e.properties[p].isList())
                        slot[s] = int(p);
            if (slot[0] < 0 || slot[1] < 0 || slot[2] < 0)
                return fail("vertex element lacks x, y, z");
            const bool hasNormals = slot[3] >= 0 && slot[4] >= 0 && slot[5] >= 0;
            mesh->positions.resize(size_t(e.count));
            if (hasNormals) mesh->normals.resize(size_t(e.count));
            std::vector<double> values(e.properties.size());
            for (int64_t v = 0; v < e.count; ++v) {
                for (size_t p = 0; p < e.properties.size(); ++p) {
                    const PlyProperty& prop = e.properties[p];
                    if (prop.isList()) {
                        const int64_t n = int64_t(reader.read(prop.countType));
                        for (int64_t k = 0; k < n && reader.ok(); ++k) reader.read(prop.type);
                    } else {
                        values[p] = reader.read(prop.type);
                    }
                }
                if (!reader.ok()) return fail("file ends inside the vertex data");
                mesh->positions[size_t(v)] = Vec3(float(values[size_t(slot[0])]),
                                                  float(values[size_t(slot[1])]),
                                                  float(values[size_t(slot[2])]));
                if (hasNormals)
                    mesh->normals[size_t(v)] = Vec3(float(values[size_t(slot[3])]),
                                                    float(values[size_t(slot[4])]),
                                                    float(values[size_t(slot[5])]));
            }
            sawVertices = true;
        } else if (e.name == "face") {
            if (!sawVertices) return fail("face element before vertex element");
            int listSlot = -1;
            for (size_t p = 0; p < e.properties.size(); ++p)
                if (e.properties[p].isList() && (e.properties[p].name == "vertex_indices" ||
                                                 e.properties[p].name == "vertex_index"))
                    listSlot = int(p);
            if (listSlot < 0) return fail("face element lacks a vertex_indices list");
            mesh->indices.reserve(size_t(e.count) * 3);
            std::vector<uint32_t> polygon;
            for (int64_t f = 0; f < e.count; ++f) {
                for (size_t p = 0; p < e.properties.size(); ++p) {
                    const PlyProperty& prop = e.properties[p];
                    if (!prop.isList()) {
                        reader.read(prop.type);
                        continue;
                    }
                    const int64_t n = int64_t(reader.read(prop.countType));
                    if (int(p) != listSlot) {
                        for (int64_t k = 0; k < n && reader.ok(); ++k) reader.read(prop.type);
                        continue;
                    }
                    polygon.clear();
                    for (int64_t k = 0; k < n && reader.ok(); ++k) {
                        const double idx = reader.read(prop.type);
                        if (idx < 0 || idx >= double(mesh->positions.size()))
                            return fail("face " + std::to_string(f) + " has vertex index " +
                                        std::to_string(int64_t(idx)) + " out of range");
                        polygon.push_back(uint32_t(idx));
                    }
                    for (size_t k = 1; k + 1 < polygon.size(); ++k) {
                        mesh->indices.push_back(polygon[0]);
                        mesh->indices.push_back(polygon[k]);
                        mesh->indices.push_back(polygon[k + 1]);
                    }
                }
                if (!reader.ok()) return fail("file ends inside the face data");
            }
        } else {
            // Skip elements we do not use.
            for (int64_t i = 0; i < e.count && reader.ok(); ++i)
                for (const PlyProperty& prop : e.properties) {
                    if (prop.isList()) {
                        const int64_t n = int64_t(reader.read(prop.countType));
                        for (int64_t k = 0; k < n && reader.ok(); ++k) reader.read(prop.type);
                    } else {
                        reader.read(prop.type);
                    }
                }
            if (!reader.ok()) return fail("file ends inside element '" + e.name + "'");
        }
    }
    if (!sawVertices) return fail("no vertex element");
    return {};
}

}  // namespace corrode
