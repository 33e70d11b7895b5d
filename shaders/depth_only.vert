#version 450 core
// Depth-only passes (the sun's shadow map, the ground's contact map): position only.
layout(location = 0) in vec3 aPosition;
uniform mat4 uModel;
uniform mat4 uViewProj;
void main() { gl_Position = uViewProj * (uModel * vec4(aPosition, 1.0)); }
