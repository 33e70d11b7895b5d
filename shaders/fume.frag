#version 450 core
// A soft round sprite: opacity falls off towards the rim.
in vec4 vColor;
out vec4 fragColor;

void main() {
    vec2 d = gl_PointCoord * 2.0 - 1.0;
    float r2 = dot(d, d);
    if (r2 > 1.0) discard;
    float falloff = (1.0 - r2) * (1.0 - r2);
    fragColor = vec4(vColor.rgb * vColor.a * falloff, vColor.a * falloff);  // premultiplied
}
