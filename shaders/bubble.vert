#version 450 core
// Bubbles as point sprites: radius in metres turned into pixels by perspective.
layout(location = 0) in vec4 aPositionRadius;  // xyz world (m), w drawn radius (m)

uniform mat4 uViewProj;
uniform float uPixelsPerMetreAtUnit;  // viewport height / (2 tan(fovY / 2))
uniform float uMinPixels;

out float vPixels;

void main() {
    gl_Position = uViewProj * vec4(aPositionRadius.xyz, 1.0);
    float px = 2.0 * aPositionRadius.w * uPixelsPerMetreAtUnit / max(gl_Position.w, 1e-3);
    gl_PointSize = clamp(px, uMinPixels, 64.0);
    vPixels = gl_PointSize;
}
