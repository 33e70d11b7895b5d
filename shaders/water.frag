#version 450 core
// Water: translucent, with Schlick-Fresnel reflection of a sky gradient, a sun highlight and
// Beer-Lambert absorption over the thickness of liquid in front of the opaque scene (read from
// the opaque pass's depth copy), so thick water is darker and bluer. Acid tints it green,
// suspended sediment muddy brown.
in vec3 vWorldPos;
in vec3 vNormal;
in vec2 vFields;

uniform vec3 uEye;
uniform vec3 uLightDir;       // unit, towards the light
uniform vec3 uBackground;     // sky colour near the horizon (display value)
uniform sampler2D uSceneDepth;  // depth of the opaque scene, [0, 1]
uniform vec4 uViewport;       // px (xy)
uniform float uNear;
uniform float uFar;
uniform vec3 uAbsorption;     // 1/m per channel of clean water (scaled for visibility)

out vec4 fragColor;

float linearDepth(float d) {  // window depth -> distance along the view axis
    float z = d * 2.0 - 1.0;
    return 2.0 * uNear * uFar / (uFar + uNear - z * (uFar - uNear));
}

void main() {
    vec3 n = normalize(vNormal);
    vec3 v = normalize(uEye - vWorldPos);
    bool inside = dot(n, v) < 0.0;  // the camera looks at the surface from below
    if (inside) n = -n;

    float sceneDist = linearDepth(texture(uSceneDepth, gl_FragCoord.xy / uViewport.xy).r);
    float waterDist = linearDepth(gl_FragCoord.z);
    float thickness = clamp(sceneDist - waterDist, 0.0, 4.0);

    vec3 absorption = uAbsorption;
    absorption += vFields.x * vec3(3.0, 0.3, 2.5);   // acid: absorbs red and blue, green stays
    absorption += vFields.y * vec3(2.0, 3.0, 5.0);   // sediment: murky brown
    vec3 transmit = exp(-absorption * thickness);
    // Light scattered back by the water body itself (its colour where it is thick).
    vec3 body = mix(vec3(0.02, 0.10, 0.14), vec3(0.05, 0.16, 0.05), vFields.x);
    body = mix(body, vec3(0.20, 0.15, 0.08), vFields.y);

    float cosv = max(dot(n, v), 0.0);
    float fresnel = 0.02 + 0.98 * pow(1.0 - cosv, 5.0);
    vec3 r = reflect(-v, n);
    vec3 skyLinear = pow(uBackground, vec3(2.2));
    vec3 sky = mix(skyLinear * 1.2, vec3(0.30, 0.42, 0.60), clamp(r.y, 0.0, 1.0));
    vec3 h = normalize(uLightDir + v);
    float sun = pow(max(dot(n, h), 0.0), 300.0) * 4.0;

    // Premultiplied: the scene behind shows through as transmit * (1 - fresnel).
    vec3 color = (1.0 - fresnel) * body * (vec3(1.0) - transmit) + fresnel * sky + vec3(sun);
    vec3 display = pow(max(color, vec3(0.0)), vec3(1.0 / 2.2));
    // Blend: dst * (1 - a) + src; a per pixel from the transmission's mean.
    float t = dot(transmit, vec3(1.0 / 3.0));
    float alpha = clamp(1.0 - (1.0 - fresnel) * t, 0.0, 1.0);
    fragColor = vec4(display, alpha);
}
