#include "render/shader.h"

#include <glad/gl.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <vector>

#include <glm/gtc/type_ptr.hpp>

namespace corrode {
namespace {

bool readFile(const std::string& path, std::string* out) {
    std::ifstream f(path, std::ios::binary);
    if (!f) return false;
    std::stringstream ss;
    ss << f.rdbuf();
    *out = ss.str();
    return true;
}

std::string compile(GLenum type, const std::string& path, GLuint* shader) {
    std::string src;
    if (!readFile(path, &src)) return "cannot read shader file " + path;
    *shader = glCreateShader(type);
    const char* s = src.c_str();
    glShaderSource(*shader, 1, &s, nullptr);
    glCompileShader(*shader);
    GLint ok = 0;
    glGetShaderiv(*shader, GL_COMPILE_STATUS, &ok);
    if (ok) return {};
    GLint len = 0;
    glGetShaderiv(*shader, GL_INFO_LOG_LENGTH, &len);
    std::vector<char> log(size_t(len) + 1, '\0');
    glGetShaderInfoLog(*shader, len, nullptr, log.data());
    return path + ": " + log.data();
}

}  // namespace

std::string shaderDirectory() {
    if (const char* env = std::getenv("CORRODE_SHADER_DIR")) return env;
    return CORRODE_SHADER_DIR;
}

ShaderProgram::~ShaderProgram() {
    if (mProgram) glDeleteProgram(mProgram);
}

std::string ShaderProgram::load(const std::string& vertFile, const std::string& fragFile) {
    const std::string dir = shaderDirectory() + "/";
    GLuint vs = 0, fs = 0;
    std::string err = compile(GL_VERTEX_SHADER, dir + vertFile, &vs);
    if (err.empty()) err = compile(GL_FRAGMENT_SHADER, dir + fragFile, &fs);
    if (err.empty()) {
        mProgram = glCreateProgram();
        glAttachShader(mProgram, vs);
        glAttachShader(mProgram, fs);
        glLinkProgram(mProgram);
        GLint ok = 0;
        glGetProgramiv(mProgram, GL_LINK_STATUS, &ok);
        if (!ok) {
            char log[2048] = {0};
            glGetProgramInfoLog(mProgram, sizeof log - 1, nullptr, log);
            err = "linking " + vertFile + " + " + fragFile + ": " + log;
        }
    }
    if (vs) glDeleteShader(vs);
    if (fs) glDeleteShader(fs);
    return err;
}

void ShaderProgram::use() const { glUseProgram(mProgram); }
int ShaderProgram::location(const char* name) const { return glGetUniformLocation(mProgram, name); }
void ShaderProgram::set(const char* n, float v) const { glProgramUniform1f(mProgram, location(n), v); }
void ShaderProgram::set(const char* n, int v) const { glProgramUniform1i(mProgram, location(n), v); }
void ShaderProgram::set(const char* n, const glm::vec3& v) const {
    glProgramUniform3fv(mProgram, location(n), 1, glm::value_ptr(v));
}
void ShaderProgram::set(const char* n, const glm::vec4& v) const {
    glProgramUniform4fv(mProgram, location(n), 1, glm::value_ptr(v));
}
void ShaderProgram::set(const char* n, const glm::mat3& m) const {
    glProgramUniformMatrix3fv(mProgram, location(n), 1, GL_FALSE, glm::value_ptr(m));
}
void ShaderProgram::set(const char* n, const glm::mat4& m) const {
    glProgramUniformMatrix4fv(mProgram, location(n), 1, GL_FALSE, glm::value_ptr(m));
}

}  // namespace corrode
