#version 330
// Coverage pass: which object and which triangle covers each pixel centre.
// gl_PrimitiveID counts the triangles of one draw call from 0 in index order; render.py draws
// each object with one call in the order of mesh.indices, so it is the triangle's index there.
// Both are stored plus one, so that 0 (the cleared value) means background.
uniform uint ObjectId;
out uvec2 ids;   // R32UI-style integer target with two channels (RG32UI)

void main()
{
    ids = uvec2(ObjectId + 1u, uint(gl_PrimitiveID) + 1u);
}
