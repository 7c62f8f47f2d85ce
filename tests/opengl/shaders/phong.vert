#version 330
// Phong (per-fragment) shading: the course's vertex shader ("Phong Shading Code"), ported to
// GLSL 3.30. Changes from the course are marked "CHANGE:" with the reason.
// Also used for refshade's "faceted" mode, with every corner's vNormal set to the face normal.
#define MAX_LIGHTS 8   // CHANGE: one light in the course; render.py sets the scene's count

// vertex shader
in vec4 vPosition;   // world space; render.py supplies x, y, z and GL fills in w = 1
in vec3 vNormal;     // world space, unit

// output values that will be interpolated per-fragment
out vec3 fN;
out vec3 fV;
out vec3 fL[MAX_LIGHTS];   // CHANGE: one vector per light

uniform mat4 ModelView;      // = the view matrix: the JSON's geometry is already in world space
uniform int NumLights;
uniform vec4 LightPosition[MAX_LIGHTS];   // in eye coordinates, as in the course
uniform mat4 Projection;
// CHANGE: inverse transpose of ModelView's upper 3x3, for normals (see below).
uniform mat3 NormalMatrix;

invariant gl_Position;  // CHANGE: the same coverage as the triangle-id pass (ids.vert)

void main()
{
    // CHANGE: the course's fN = (ModelView * vNormal).xyz does not compile (mat4 * vec3); the
    // normal is a direction (vec4(vNormal, 0.0)), and under a non-uniform scale it must be
    // transformed by the inverse transpose, which NormalMatrix is.
    fN = NormalMatrix * vNormal;
    fV = - (ModelView * vPosition).xyz;
    for (int i = 0; i < NumLights; ++i) {
        // CHANGE: for a directional light (w = 0) the direction is LightPosition.xyz itself.
        fL[i] = LightPosition[i].w == 0.0 ? LightPosition[i].xyz
                                          : LightPosition[i].xyz - (ModelView * vPosition).xyz;
    }

    gl_Position = Projection * ModelView * vPosition;
}
