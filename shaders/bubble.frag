#version 450 core
// A gas bubble in liquid, as a sphere impostor on a point sprite: clear in the middle, a bright
// Fresnel rim (total internal reflection at grazing angles), a dark refraction band just inside
// it (the background seen through the bubble is bent away), and a glint towards the light.
in float vPixels;
out vec4 fragColor;

uniform vec3 uLightDir;  // world, towards the light
uniform vec3 uTint;

void main() {
    vec2 d = gl_PointCoord * 2.0 - 1.0;
    d.y = -d.y;
    float r2 = dot(d, d);
    if (r2 > 1.0) discard;
    vec3 n = vec3(d, sqrt(1.0 - r2));           // view-space normal of the sphere
    float fresnel = pow(1.0 - n.z, 3.0);          // 0 facing the eye, 1 at the rim
    // The light's direction taken as if seen from the front (a sprite has no view matrix here):
    // enough for a glint in the upper part of the bubble.
    vec3 l = normalize(vec3(0.35 * uLightDir.x, 0.6 + 0.4 * uLightDir.y, 0.8));
    vec3 h = normalize(l + vec3(0.0, 0.0, 1.0));
    float spec = pow(max(dot(n, h), 0.0), 60.0);
    float band = smoothstep(0.45, 0.8, r2) * (1.0 - smoothstep(0.85, 1.0, r2));
    float edge = 1.0 - smoothstep(0.9, 1.0, r2);  // soft antialiased outline
    // Tiny sprites: mostly the rim colour, so a single pixel still reads as a bubble.
    float small = clamp((6.0 - vPixels) / 4.0, 0.0, 1.0);
    vec3 color = uTint * (0.9 * fresnel + 0.25 * small) + vec3(1.0) * spec * 1.2;
    float alpha = clamp(0.08 + 0.75 * fresnel + 0.35 * band + spec + 0.4 * small, 0.0, 1.0) * edge;
    // Premultiplied: the band darkens what lies behind (alpha without colour).
    fragColor = vec4(color * edge, alpha);
}
