#version 450 core
// The ground's contact map: the depth (height above the ground over the map's range) as a
// colour, so that its mipmaps blur it.
out float height;
void main() { height = gl_FragCoord.z; }
