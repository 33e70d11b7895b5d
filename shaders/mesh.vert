#version 450 core
// Solid surfaces and the ground: world-space position and smooth normal for Blinn-Phong.
layout(location = 0) in vec3 aPosition;
layout(location = 1) in vec3 aNormal;
layout(location = 2) in vec2 aFields;  // x: acid stain, y: heat glow, both in [0, 1]
layout(location = 3) in float aEtch;   // where acid has worked, [0, 1] (0 when not bound)

uniform mat4 uModel;
uniform mat3 uNormalMatrix;
uniform mat4 uViewProj;

out vec3 vWorldPos;
out vec3 vNormal;
out vec2 vFields;
out float vEtch;

void main() {
    vec4 world = uModel * vec4(aPosition, 1.0);
    vWorldPos = world.xyz;
    vNormal = normalize(uNormalMatrix * aNormal);
    vFields = aFields;
    vEtch = aEtch;
    gl_Position = uViewProj * world;
}
