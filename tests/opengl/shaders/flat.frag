#version 330
// Flat shading: the course's Gouraud fragment shader with `flat` inputs.

flat in vec4 color;       // CHANGE: `flat`, one value per triangle
flat in vec4 backColor;   // CHANGE: for two-sided lighting (see gouraud.vert)
// CHANGE: GLSL 3.30 core has no gl_FragColor; a declared output takes its place.
out vec4 fragColor;
uniform bool ClampOutput; // CHANGE: see gouraud.frag

void main()
{
    fragColor = gl_FrontFacing ? color : backColor;
    if (ClampOutput) fragColor = clamp( fragColor, 0.0, 1.0 );
}
