#version 330
// Gouraud (per-vertex) shading: the course's fragment shader, ported to GLSL 3.30.

in vec4 color;
in vec4 backColor;        // CHANGE: for two-sided lighting (see gouraud.vert)
// CHANGE: GLSL 3.30 core has no gl_FragColor; a declared output takes its place.
out vec4 fragColor;
// CHANGE: clamp to [0, 1] here for clamp = "lit" / "output" so that an RGBA32F target holds what
// an RGBA8 target would store before quantisation (an UNORM target clamps on write anyway).
uniform bool ClampOutput;

void main()
{
    // CHANGE: choose the colour by facing (gl_FrontFacing), as OpenGL does with two-sided lighting.
    fragColor = gl_FrontFacing ? color : backColor;
    if (ClampOutput) fragColor = clamp( fragColor, 0.0, 1.0 );
}
