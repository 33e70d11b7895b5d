#pragma once
// GLSL programs loaded from the shaders/ folder (found from any working directory through
// CORRODE_SHADER_DIR, overridable with the CORRODE_SHADER_DIR environment variable).

#include <string>

#include <glm/glm.hpp>

namespace corrode {

std::string shaderDirectory();

class ShaderProgram {
public:
    ShaderProgram() = default;
    ~ShaderProgram();
    ShaderProgram(const ShaderProgram&) = delete;
    ShaderProgram& operator=(const ShaderProgram&) = delete;

    // Compiles and links shaders/<vertFile> and shaders/<fragFile>. Returns an empty string on
    // success, else the file name and the compiler's log.
    std::string load(const std::string& vertFile, const std::string& fragFile);
    void use() const;
    unsigned id() const { return mProgram; }

    void set(const char* name, float v) const;
    void set(const char* name, int v) const;
    void set(const char* name, const glm::vec3& v) const;
    void set(const char* name, const glm::vec4& v) const;
    void set(const char* name, const glm::mat3& m) const;
    void set(const char* name, const glm::mat4& m) const;

private:
    int location(const char* name) const;
    unsigned mProgram = 0;
};

}  // namespace corrode
