#include "render/renderer.h"

#include <glad/gl.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "mesh/primitive_mesh.h"

namespace corrode {

struct Renderer::GpuMesh {
    GLuint vao = 0, vbo = 0, ebo = 0, fieldVbo = 0;
    GLsizei indexCount = 0;
    uint64_t version = ~uint64_t(0);
    ~GpuMesh() {
        if (vao) glDeleteVertexArrays(1, &vao);
        if (vbo) glDeleteBuffers(1, &vbo);
        if (ebo) glDeleteBuffers(1, &ebo);
        if (fieldVbo) glDeleteBuffers(1, &fieldVbo);
    }
    void set(const TriMesh& m) {
        if (!vao) {
            glCreateVertexArrays(1, &vao);
            glCreateBuffers(1, &vbo);
            glCreateBuffers(1, &ebo);
            glVertexArrayVertexBuffer(vao, 0, vbo, 0, sizeof(float) * 6);
            glVertexArrayElementBuffer(vao, ebo);
            for (GLuint a = 0; a < 2; ++a) {
                glEnableVertexArrayAttrib(vao, a);
                glVertexArrayAttribFormat(vao, a, 3, GL_FLOAT, GL_FALSE, a * 3 * sizeof(float));
                glVertexArrayAttribBinding(vao, a, 0);
            }
            // Attribute 2: per-vertex surface fields (acid stain, heat glow) in [0, 1].
            glCreateBuffers(1, &fieldVbo);
            glVertexArrayVertexBuffer(vao, 1, fieldVbo, 0, sizeof(float) * 2);
            glEnableVertexArrayAttrib(vao, 2);
            glVertexArrayAttribFormat(vao, 2, 2, GL_FLOAT, GL_FALSE, 0);
            glVertexArrayAttribBinding(vao, 2, 1);
        }
        std::vector<float> interleaved(m.positions.size() * 6);
        for (size_t i = 0; i < m.positions.size(); ++i) {
            const Vec3 n = i < m.normals.size() ? m.normals[i] : Vec3(0, 1, 0);
            float* v = &interleaved[i * 6];
            v[0] = m.positions[i].x; v[1] = m.positions[i].y; v[2] = m.positions[i].z;
            v[3] = n.x; v[4] = n.y; v[5] = n.z;
        }
        // glNamedBufferData re-specifies storage; sizes change every frame as surfaces move.
        glNamedBufferData(vbo, GLsizeiptr(interleaved.size() * sizeof(float)),
                          interleaved.empty() ? nullptr : interleaved.data(), GL_DYNAMIC_DRAW);
        glNamedBufferData(ebo, GLsizeiptr(m.indices.size() * sizeof(uint32_t)),
                          m.indices.empty() ? nullptr : m.indices.data(), GL_DYNAMIC_DRAW);
        indexCount = GLsizei(m.indices.size());
        vertexCount = m.positions.size();
        setFields(nullptr);
    }
    // fields: 2 floats per vertex, or null for none (zeros).
    void setFields(const float* fields) {
        std::vector<float> zeros;
        if (!fields) {
            zeros.assign(vertexCount * 2, 0.0f);
            fields = zeros.data();
        }
        glNamedBufferData(fieldVbo, GLsizeiptr(vertexCount * 2 * sizeof(float)),
                          vertexCount ? fields : nullptr, GL_DYNAMIC_DRAW);
    }
    size_t vertexCount = 0;
};

Renderer::Renderer() = default;
Renderer::~Renderer() = default;

std::string Renderer::init() {
    if (std::string err = mMeshShader.load("mesh.vert", "mesh.frag"); !err.empty()) return err;
    mGround = std::make_unique<GpuMesh>();
    TriMesh ground;
    const float s = 1.0f;  // unit quad, scaled by the model matrix
    ground.positions = {Vec3(-s, 0, -s), Vec3(s, 0, -s), Vec3(s, 0, s), Vec3(-s, 0, s)};
    ground.normals.assign(4, Vec3(0, 1, 0));
    ground.indices = {0, 2, 1, 0, 3, 2};  // CCW seen from above
    mGround->set(ground);
    mDroplet = std::make_unique<GpuMesh>();
    mDroplet->set(makeSphereMesh(1.0f, 16, 8));  // unit sphere, scaled per ball
    return fumes.init();
}

void Renderer::forgetWorld() {
    mBodies.clear();
    fumes.clear();
    mLastTime = -1.0;
}

void Renderer::upload(const Body& body, GpuMesh* gpu) {
    // The vertex count check also keeps setFields() below within the mesh it fills.
    if (gpu->version != body.meshVersion || gpu->vertexCount != body.mesh().positions.size()) {
        gpu->set(body.mesh());
        gpu->version = body.meshVersion;
    }
    // Surface colour from the chemical grids: acid stain and heat glow at each vertex.
    if (!receivedAcid(body.ledger.total) || body.chem.acid.cellCount() == 0) return;
    const TriMesh& m = body.mesh();
    mFieldScratch.resize(m.positions.size() * 2);
    const float ambient = settings.ambientTemperature;
    for (size_t i = 0; i < m.positions.size(); ++i) {
        // Acid lives in the film just outside the surface: sample half a cell out.
        const Vec3 p = m.positions[i] + m.normals[i] * (0.5f * body.levelSet.spacing());
        const float acid = body.chem.acid.sample(p);
        const float temp = body.chem.temperature.sample(m.positions[i]);
        mFieldScratch[i * 2] = std::min(1.0f, acid / settings.acidStainConcentration);
        mFieldScratch[i * 2 + 1] = std::clamp((temp - ambient) / settings.glowTemperatureRise, 0.0f, 1.0f);
    }
    gpu->setFields(mFieldScratch.data());
}

void Renderer::drawMesh(const GpuMesh& mesh, const glm::mat4& model, const glm::vec3& color,
                        int checker, const glm::vec3& emissive) {
    if (mesh.indexCount == 0) return;
    mMeshShader.set("uEmissive", emissive);
    mMeshShader.set("uModel", model);
    mMeshShader.set("uNormalMatrix", glm::mat3(glm::transpose(glm::inverse(model))));
    mMeshShader.set("uColor", color);
    mMeshShader.set("uChecker", checker);
    glBindVertexArray(mesh.vao);
    glDrawElements(GL_TRIANGLES, mesh.indexCount, GL_UNSIGNED_INT, nullptr);
}

void Renderer::render(const World& world, const OrbitCamera& camera, int width, int height) {
    glViewport(0, 0, width, height);
    glClearColor(settings.background.x, settings.background.y, settings.background.z, 1.0f);
    glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
    glEnable(GL_DEPTH_TEST);
    glDisable(GL_CULL_FACE);
    glPolygonMode(GL_FRONT_AND_BACK, settings.wireframe ? GL_LINE : GL_FILL);

    const float aspect = height > 0 ? float(width) / float(height) : 1.0f;
    mMeshShader.use();
    mMeshShader.set("uViewProj", camera.projection(aspect) * camera.view());
    mMeshShader.set("uEye", camera.eye());
    mMeshShader.set("uLightDir", glm::normalize(settings.lightDir));
    mMeshShader.set("uBackground", settings.background);

    if (settings.drawGround) {
        const glm::mat4 model = glm::scale(glm::mat4(1.0f), glm::vec3(settings.groundHalfSize, 1, settings.groundHalfSize));
        drawMesh(*mGround, model, glm::vec3(0.42f, 0.40f, 0.37f), 1);
    }

    // Drop GPU meshes of bodies that no longer exist, upload changed ones, draw.
    for (auto it = mBodies.begin(); it != mBodies.end();) {
        bool alive = false;
        for (const Body& b : world.bodies()) alive |= (b.id == it->first);
        it = alive ? std::next(it) : mBodies.erase(it);
    }
    for (const Body& b : world.bodies()) {
        auto& gpu = mBodies[b.id];
        if (!gpu) gpu = std::make_unique<GpuMesh>();
        upload(b, gpu.get());
        drawMesh(*gpu, b.pose().matrix(), b.color, 0);
    }
    // Acid balls in flight: small glowing droplets.
    for (const Projectile& p : world.projectiles().projectiles()) {
        const glm::mat4 model = glm::scale(glm::translate(glm::mat4(1.0f), p.position), glm::vec3(p.radius));
        drawMesh(*mDroplet, model, glm::vec3(0.25f, 0.6f, 0.1f), 0, settings.acidGlow);
    }
    glBindVertexArray(0);
    // Fumes and sparks: advanced by the simulated time since the last frame, drawn last.
    const double now = world.time();
    if (now < mLastTime) fumes.clear();
    const double gap = mLastTime < 0.0 || now < mLastTime ? 0.0 : std::min(now - mLastTime, 1.0);
    mLastTime = now;
    if (settings.drawFumes) {
        fumes.settings.puffsPerMol = settings.fumesPerMol;
        const int steps = gap > 0.0 ? std::max(1, int(std::ceil(gap * 60.0 - 1e-6))) : 0;
        for (int s = 0; s < steps; ++s) fumes.update(world, float(gap / steps), settings.ambientTemperature);
        fumes.draw(camera.projection(aspect) * camera.view(), camera.eye(), float(height), camera.fovY);
    } else {
        fumes.clear();
    }
    glPolygonMode(GL_FRONT_AND_BACK, GL_FILL);
}

}  // namespace corrode
