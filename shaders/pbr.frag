#version 450 core
// Physically based shading of the solids, the ground and the acid balls: GGX microfacets with
// Smith visibility and Fresnel-Schlick for the sun, a sky/ground environment for reflections
// (split-sum with an analytic environment BRDF), the sun's shadow map with PCF, and contact
// darkening near the ground (the ground itself: ground.frag). Solids are metals (their colour is F0)
// unless uMetallic says otherwise; the acid stain turns the surface into a rough, dark dielectric
// corrosion product; the heat glow is emitted.
in vec3 vWorldPos;
in vec3 vNormal;
in vec2 vFields;  // x: acid stain (or the tau_c ramp with uOverlay), y: heat glow
in float vEtch;   // where acid has worked (kept after it is gone): darker, rougher, duller

uniform vec3 uColor;      // albedo (dielectric) or F0 (metal), linear
uniform vec3 uEye;
uniform vec3 uLightDir;   // unit, towards the light
uniform vec3 uBackground; // clear colour, a display value
uniform vec3 uEmissive;
uniform int uOverlay;
uniform float uMetallic;  // 0..1
uniform float uRoughness; // perceptual, 0..1
uniform float uAlpha;     // < 1: translucent (premultiplied output; Fresnel raises the opacity)

uniform int uShadows;                  // 0: no shadow map
uniform sampler2DShadow uShadowMap;
uniform mat4 uLightViewProj;
uniform float uShadowTexel;            // world size of one shadow texel (normal offset)
uniform float uShadowSoftness;         // PCF tap spread in texels
uniform float uGroundY;

uniform vec3 uSunColor;
uniform vec3 uSkyZenith;
uniform vec3 uSkyHorizon;
uniform vec3 uGroundBounce;

out vec4 fragColor;

const float PI = 3.14159265;

vec3 sky(vec3 dir, float rough) {
    // Sharp sky for polished metal, blurred towards its mean for rough.
    float up = clamp(dir.y, -1.0, 1.0);
    vec3 sharp = up >= 0.0 ? mix(uSkyHorizon, uSkyZenith, sqrt(up))
                           : mix(uSkyHorizon, uGroundBounce, smoothstep(0.0, 0.25, -up));
    vec3 blurred = mix(uGroundBounce, mix(uSkyHorizon, uSkyZenith, 0.5), 0.5 + 0.5 * up);
    return mix(sharp, blurred, rough * rough);
}

// Karis' fit of the split-sum environment BRDF (Lazarov): scale and bias of F0.
vec2 envBrdf(float nv, float rough) {
    const vec4 c0 = vec4(-1.0, -0.0275, -0.572, 0.022);
    const vec4 c1 = vec4(1.0, 0.0425, 1.04, -0.04);
    vec4 r = rough * c0 + c1;
    float a004 = min(r.x * r.x, exp2(-9.28 * nv)) * r.x + r.y;
    return vec2(-1.04, 1.04) * a004 + r.zw;
}

float sunShadow(vec3 n) {
    if (uShadows == 0) return 1.0;
    // Normal offset against acne, then a few bilinear PCF taps.
    vec3 p = vWorldPos + n * (1.5 * uShadowTexel);
    vec4 c = uLightViewProj * vec4(p, 1.0);
    vec3 s = c.xyz / c.w * 0.5 + 0.5;
    if (s.z >= 1.0) return 1.0;
    float t = 0.5 * uShadowSoftness / float(textureSize(uShadowMap, 0).x);
    return 0.25 * (texture(uShadowMap, vec3(s.xy + vec2(-t, -t), s.z)) +
                   texture(uShadowMap, vec3(s.xy + vec2(t, -t), s.z)) +
                   texture(uShadowMap, vec3(s.xy + vec2(-t, t), s.z)) +
                   texture(uShadowMap, vec3(s.xy + vec2(t, t), s.z)));
}

void main() {
    vec3 n = normalize(vNormal);
    vec3 v = normalize(uEye - vWorldPos);
    if (dot(n, v) < 0.0) n = -n;  // two-sided lighting for open or inverted surfaces
    float metallic = uMetallic;
    float rough = uRoughness;
    vec3 base = uColor;
    if (uOverlay == 1) {
        float t = clamp(vFields.x, 0.0, 1.0);
        base = t < 0.5 ? mix(vec3(0.05, 0.2, 0.9), vec3(0.1, 0.8, 0.2), t * 2.0)
                       : mix(vec3(0.1, 0.8, 0.2), vec3(0.9, 0.1, 0.05), t * 2.0 - 1.0);
        metallic = 0.0;
        rough = 0.7;
    } else {
        // Fresh metal -> dark green-brown, rough acid stain (a dielectric corrosion product).
        float etch = clamp(vEtch, 0.0, 1.0);
        base *= 1.0 - 0.45 * etch;
        rough = mix(rough, 0.75, etch);
        float stain = vFields.x;
        base = mix(base, vec3(0.16, 0.22, 0.08), 0.85 * stain);
        metallic *= 1.0 - 0.8 * stain;
        rough = mix(rough, 0.85, stain);
    }
    rough = clamp(rough, 0.04, 1.0);
    float a = rough * rough;
    vec3 f0 = mix(vec3(0.04), base, metallic);
    vec3 diffuseColor = base * (1.0 - metallic);

    vec3 l = uLightDir;
    vec3 h = normalize(l + v);
    float nl = max(dot(n, l), 0.0);
    float nv = max(dot(n, v), 1e-3);
    float nh = max(dot(n, h), 0.0);
    float vh = max(dot(v, h), 0.0);
    float a2 = a * a;
    float d = a2 / (PI * pow(nh * nh * (a2 - 1.0) + 1.0, 2.0));
    float k = a * 0.5;  // Smith-Schlick visibility, V = G / (4 nl nv)
    float vis = 0.25 / ((nl * (1.0 - k) + k) * (nv * (1.0 - k) + k));
    vec3 f = f0 + (1.0 - f0) * pow(1.0 - vh, 5.0);
    float shadow = sunShadow(n);
    // A little contact darkening close to the ground, most on faces that look down at it.
    float low = smoothstep(0.0, 0.12, vWorldPos.y - uGroundY);
    float ao = mix(0.55, 1.0, max(low, 0.5 + 0.5 * n.y));
    // uSunColor is the irradiance of a surface facing the sun (pi times the radiance).
    vec3 sun = uSunColor * nl * shadow * mix(1.0, ao, 0.3);
    vec3 irradiance = mix(uGroundBounce, mix(uSkyHorizon, uSkyZenith, 0.6), 0.5 + 0.5 * n.y);
    vec2 ab = envBrdf(nv, rough);
    vec3 specEnv = sky(reflect(-v, n), rough) * (f0 * ab.x + ab.y);
    // Reflections of the sky are partly shadowed too (what shadows the sun shadows the sky).
    vec3 specular = PI * d * vis * f * sun + specEnv * mix(0.6, 1.0, shadow) * ao;
    vec3 diffuse = diffuseColor * (sun + irradiance * ao) + uEmissive;
    if (uOverlay == 0) diffuse += vec3(1.0, 0.35, 0.08) * 2.0 * vFields.y * vFields.y;  // heat glow
    if (uAlpha >= 1.0) {
        fragColor = vec4(pow(max(diffuse + specular, vec3(0.0)), vec3(1.0 / 2.2)), 1.0);
        return;
    }
    // Translucent (acid balls; premultiplied): what is behind shows through the body, less at
    // grazing angles (Fresnel), and the surface reflection lies on top at full strength.
    float fv = 0.04 + 0.96 * pow(1.0 - nv, 5.0);
    float alpha = clamp(mix(uAlpha, 1.0, fv), 0.0, 1.0);
    vec3 display = pow(max(diffuse, vec3(0.0)), vec3(1.0 / 2.2)) * alpha +
                   pow(max(specular, vec3(0.0)), vec3(1.0 / 2.2));
    fragColor = vec4(min(display, vec3(1.0)), alpha);
}
