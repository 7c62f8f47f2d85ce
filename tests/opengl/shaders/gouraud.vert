#version 330
// Gouraud (per-vertex) shading: the course's vertex shader ("Gouraud Shading Code"), ported to
// GLSL 3.30 and extended to refshade's lighting model (tests/bridge/README.md). Changes from the
// course are marked "CHANGE:" with the reason.
//
// CHANGE: the course computes one light; refshade has many. The light loop runs over uniform
// arrays of NumLights entries. render.py replaces the MAX_LIGHTS line with the scene's count.
#define MAX_LIGHTS 8

// vertex shader
in vec4 vPosition;   // world space; render.py supplies x, y, z and GL fills in w = 1
in vec3 vNormal;     // world space, unit
out vec4 color;      // vertex shade
// CHANGE: added for back_faces = "two_sided" (OpenGL 2.1 spec 2.14.1: back faces are lit with
// the back material and the negated normal; the rasterizer picks the colour by facing).
out vec4 backColor;

// light and material properties
// All products are computed in the application, as in the course:
// AmbientProduct[i] = ka * Ia_i, DiffuseProduct[i] = kd * Id_i, SpecularProduct[i] = ks * Is_i.
uniform vec4 AmbientProduct[MAX_LIGHTS], DiffuseProduct[MAX_LIGHTS], SpecularProduct[MAX_LIGHTS];
uniform vec4 BackAmbientProduct[MAX_LIGHTS], BackDiffuseProduct[MAX_LIGHTS], BackSpecularProduct[MAX_LIGHTS];
// CHANGE: emission + global_ambient * ka (OpenGL's "scene colour"), which the course omits;
// its alpha is the diffuse alpha (the course sets color.a = 1.0).
uniform vec4 SceneColor, BackSceneColor;
uniform mat4 ModelView;      // = the view matrix: the JSON's geometry is already in world space
uniform mat4 Projection;
// CHANGE: normals are transformed by the inverse transpose of ModelView's upper 3x3 (the course's
// ModelView * vec4(vNormal, 0.0) is only right for rotations and uniform scales).
uniform mat3 NormalMatrix;
uniform int NumLights;
uniform vec4 LightPosition[MAX_LIGHTS];   // in eye coordinates, as in the course
// CHANGE: attenuation and spot terms, as in the OpenGL 2.1 spec 2.14.1 (not in the course).
uniform vec3 Attenuation[MAX_LIGHTS];     // a, b, c of 1 / (a + b d + c d^2)
uniform vec3 SpotDirection[MAX_LIGHTS];   // eye coordinates, unit
uniform float SpotCutoff[MAX_LIGHTS];     // degrees; exactly 180 means no spot
uniform float SpotCosCutoff[MAX_LIGHTS];  // cos(SpotCutoff)
uniform float SpotExponent[MAX_LIGHTS];
uniform float Shininess, BackShininess;
uniform bool PhongSpecular;   // CHANGE: render.specular = "phong" uses max(r.v, 0)^s instead of n.h
uniform bool TwoSided;
uniform bool ClampLit;        // CHANGE: render.clamp = "lit": clamp each vertex colour to [0, 1]

invariant gl_Position;  // CHANGE: the same coverage as the triangle-id pass (ids.vert)

// CHANGE: the course's body of main, made a function of the surface point and normal so that it
// can run once per light and once per side.
vec4 shade( vec3 pos, vec3 N, bool back )
{
    vec3 V = normalize( -pos ); // since the camera is at 0,0,0
    float shininess = back ? BackShininess : Shininess;
    vec4 color = back ? BackSceneColor : SceneColor;

    for (int i = 0; i < NumLights; ++i) {
        // CHANGE: the course's L = LightPosition.xyz - pos is for a point light; for a
        // directional light (w = 0) LightPosition.xyz is already the direction to the light.
        vec3 Lv = LightPosition[i].w == 0.0 ? LightPosition[i].xyz : LightPosition[i].xyz - pos;
        vec3 L = normalize( Lv );
        vec3 H = normalize( L + V ); // the half-way vector

        // Compute terms in the illumination equation
        vec4 ambient = back ? BackAmbientProduct[i] : AmbientProduct[i];

        float Kd = max( dot(L, N), 0.0 );
        vec4 diffuse = Kd * (back ? BackDiffuseProduct[i] : DiffuseProduct[i]);

        // CHANGE: GLSL's pow(0.0, 0.0) is undefined; refshade defines x^0 = 1.
        float base = PhongSpecular ? max( dot(reflect(-L, N), V), 0.0 ) : max( dot(N, H), 0.0 );
        float Ks = shininess == 0.0 ? 1.0 : pow( base, shininess );
        vec4 specular = Ks * (back ? BackSpecularProduct[i] : SpecularProduct[i]);

        // CHANGE: "<=" instead of the course's "<": refshade (and the GL spec's f_i) give no
        // specular when n.l = 0 exactly.
        if( dot(L, N) <= 0.0 ) specular = vec4(0.0, 0.0, 0.0, 1.0);

        // CHANGE: distance attenuation and spotlight factor (OpenGL 2.1 spec 2.14.1).
        float att = 1.0;
        float spot = 1.0;
        if (LightPosition[i].w != 0.0) {
            float d = length( Lv );
            att = 1.0 / ( Attenuation[i].x + Attenuation[i].y * d + Attenuation[i].z * d * d );
        }
        if (SpotCutoff[i] != 180.0) {
            float cosPhi = dot( -L, SpotDirection[i] );
            spot = cosPhi >= SpotCosCutoff[i]
                 ? (SpotExponent[i] == 0.0 ? 1.0 : pow( max(cosPhi, 0.0), SpotExponent[i] ))
                 : 0.0;
        }

        color.rgb += att * spot * ( ambient + diffuse + specular ).rgb;
    }
    // CHANGE: the alpha stays SceneColor.a = the diffuse alpha (the course sets color.a = 1.0).
    return color;
}

void main()
{
    // Transform vertex position into eye coordinates
    vec3 pos = (ModelView * vPosition).xyz;

    // Transform vertex normal into eye coordinates
    vec3 N = normalize( NormalMatrix * vNormal );

    color = shade( pos, N, false );
    backColor = TwoSided ? shade( pos, -N, true ) : color;
    if (ClampLit) {
        color = clamp( color, 0.0, 1.0 );
        backColor = clamp( backColor, 0.0, 1.0 );
    }

    gl_Position = Projection * ModelView * vPosition;
}
