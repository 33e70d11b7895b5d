#pragma once
// The World's bubbles (engine/fluid/bubbles.h) drawn as small refracting-looking spheres: one
// point sprite per bubble (thousands in one draw call), shaded in the fragment shader as a sphere
// impostor: nearly clear in the middle, a bright Fresnel rim, a specular glint towards the light
// and a darker band inside the rim where a real bubble bends the background away
// (shaders/bubble.*). Positions come from the fluid frame through its pose; a bubble is drawn
// `sizeScale` times its physical radius (mm bubbles would be sub-pixel at the demo's zoom), at
// least `minPixels` across.

#include <vector>

#include <glm/glm.hpp>

#include "render/shader.h"
#include "world.h"

namespace corrode {

struct BubbleDrawSettings {
    bool enabled = true;
    float sizeScale = 2.5f;   // drawn radius / physical radius, [1, 20]
    float minPixels = 2.0f;   // px, the smallest sprite's diameter
    glm::vec3 tint{0.85f, 0.95f, 1.0f};  // rim colour (linear RGB)
};

class BubbleSprites {
public:
    BubbleSprites() = default;
    ~BubbleSprites();
    BubbleSprites(const BubbleSprites&) = delete;
    BubbleSprites& operator=(const BubbleSprites&) = delete;

    // GL: needs a current 4.5 context.
    std::string init();
    // Draws with premultiplied-alpha blending over what is drawn, depth-tested, not depth-written.
    void draw(const World& world, const glm::mat4& viewProj, const glm::vec3& lightDir, float viewportHeight,
              float fovY);

    BubbleDrawSettings settings;

private:
    ShaderProgram mShader;
    unsigned mVao = 0, mVbo = 0;
    std::vector<float> mUpload;
};

}  // namespace corrode
