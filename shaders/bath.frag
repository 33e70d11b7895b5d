#version 450 core
// The bath's faces: a translucent acid green, more opaque at grazing angles (Schlick Fresnel,
// water's F0 = 0.02) and with the sun's highlight on the top face. Premultiplied alpha.
in vec3 vWorldPos;
in vec3 vNormal;
uniform vec3 uEye;
uniform vec3 uLightDir;
uniform vec3 uColor;
uniform float uOpacity;
out vec4 fragColor;
void main() {
    vec3 n = normalize(vNormal);
    vec3 v = normalize(uEye - vWorldPos);
    if (dot(n, v) < 0.0) n = -n;
    float fresnel = 0.02 + 0.98 * pow(1.0 - max(dot(n, v), 0.0), 5.0);
    vec3 h = normalize(normalize(uLightDir) + v);
    float spec = pow(max(dot(n, h), 0.0), 120.0) * (n.y > 0.5 ? 1.0 : 0.0);
    float alpha = clamp(uOpacity + 0.35 * fresnel, 0.0, 0.6);
    vec3 c = uColor * (0.55 + 0.45 * max(dot(n, normalize(uLightDir)), 0.0));
    fragColor = vec4(c * alpha + vec3(spec), alpha);
}
