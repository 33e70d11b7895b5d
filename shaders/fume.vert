#version 450 core
// Fume puffs and sparks as point sprites: size in metres turned into pixels by perspective.
layout(location = 0) in vec4 aPositionSize;  // xyz world (m), w radius (m)
layout(location = 1) in vec4 aColor;         // rgb, a opacity

uniform mat4 uViewProj;
uniform float uPixelsPerMetreAtUnit;  // viewport height / (2 tan(fovY / 2))

out vec4 vColor;

void main() {
    gl_Position = uViewProj * vec4(aPositionSize.xyz, 1.0);
    gl_PointSize = clamp(2.0 * aPositionSize.w * uPixelsPerMetreAtUnit / max(gl_Position.w, 1e-3), 1.0, 128.0);
    vColor = aColor;
}
