#version 450 core
// Depth only: no colour attachment, the fixed-function depth is all that is written.
void main() {}
