#version 450 core
// A scene's acid bath (AcidSources::baths): a box from the ground to the bath's level, world
// coordinates. Drawn by app/render/bath.cpp over the opaque scene, translucent.
layout(location = 0) in vec3 aPosition;
layout(location = 1) in vec3 aNormal;
uniform mat4 uViewProj;
out vec3 vWorldPos;
out vec3 vNormal;
void main() {
    vWorldPos = aPosition;
    vNormal = aNormal;
    gl_Position = uViewProj * vec4(aPosition, 1.0);
}
