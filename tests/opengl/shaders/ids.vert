#version 330
// Coverage pass: the same vertex transform as the shading passes (not from the course).
in vec4 vPosition;   // world space
uniform mat4 ModelView;
uniform mat4 Projection;

// `invariant` in every vertex shader of this folder, so that the shading passes and this pass
// compute bit-identical gl_Position and therefore cover exactly the same pixels.
invariant gl_Position;

void main()
{
    gl_Position = Projection * ModelView * vPosition;
}
