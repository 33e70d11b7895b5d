#version 450 core
// Blinn-Phong with a hemispheric ambient term; the ground gets a checker pattern that fades
// into the background with distance.
in vec3 vWorldPos;
in vec3 vNormal;
in vec2 vFields;

uniform vec3 uColor;
uniform vec3 uEye;
uniform vec3 uLightDir;   // unit, towards the light
uniform vec3 uBackground;
uniform int uChecker;
uniform vec3 uEmissive;  // light the surface gives off (acid droplets, heat glow)
uniform int uOverlay;    // 1: vFields.x is tau_c on a log ramp (blue erodes easily, red resists)

out vec4 fragColor;

void main() {
    vec3 n = normalize(vNormal);
    vec3 v = normalize(uEye - vWorldPos);
    if (dot(n, v) < 0.0) n = -n;  // two-sided lighting for open or inverted surfaces
    // Fresh metal -> dark green-brown acid stain -> orange-white heat glow.
    vec3 base = mix(uColor, vec3(0.16, 0.22, 0.08), 0.85 * vFields.x);
    if (uOverlay == 1) {
        float t = clamp(vFields.x, 0.0, 1.0);
        base = t < 0.5 ? mix(vec3(0.05, 0.2, 0.9), vec3(0.1, 0.8, 0.2), t * 2.0)
                       : mix(vec3(0.1, 0.8, 0.2), vec3(0.9, 0.1, 0.05), t * 2.0 - 1.0);
    }
    if (uChecker == 1) {
        vec2 cell = floor(vWorldPos.xz / 0.5);
        float c = mod(cell.x + cell.y, 2.0);
        base *= mix(0.85, 1.1, c);
    }
    vec3 h = normalize(uLightDir + v);
    float diffuse = max(dot(n, uLightDir), 0.0);
    float spec = pow(max(dot(n, h), 0.0), 64.0) * (uChecker == 1 ? 0.05 : 0.5);
    float hemi = 0.5 + 0.5 * n.y;
    vec3 ambient = base * mix(vec3(0.10, 0.09, 0.08), vec3(0.22, 0.25, 0.30), hemi);
    vec3 color = ambient + base * diffuse * vec3(1.0, 0.97, 0.92) + vec3(spec);
    color += uEmissive;
    if (uOverlay == 0) color += vec3(1.0, 0.35, 0.08) * 2.0 * vFields.y * vFields.y;  // heat glow
    vec3 display = pow(color, vec3(1.0 / 2.2));
    if (uChecker == 1) {  // fade into the clear colour, which is already a display value
        float fade = smoothstep(3.0, 6.0, length(vWorldPos.xz));
        display = mix(display, uBackground, fade);
    }
    fragColor = vec4(display, 1.0);
}
