#version 450 core
// The liquid's surface, already in world coordinates (the fluid's pose applied on the CPU).
layout(location = 0) in vec3 aPosition;
layout(location = 1) in vec3 aNormal;
layout(location = 2) in vec2 aFields;  // x: acid tint, y: sediment tint, both in [0, 1]

uniform mat4 uViewProj;

out vec3 vWorldPos;
out vec3 vNormal;
out vec2 vFields;

void main() {
    vWorldPos = aPosition;
    vNormal = aNormal;
    vFields = aFields;
    gl_Position = uViewProj * vec4(aPosition, 1.0);
}
