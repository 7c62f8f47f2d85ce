#version 330
// Phong (per-fragment) shading: the course's fragment shader, ported to GLSL 3.30 and extended
// to refshade's lighting model (tests/bridge/README.md). Changes are marked "CHANGE:".
#define MAX_LIGHTS 8   // CHANGE: one light in the course; render.py sets the scene's count

// per-fragment interpolated values from the vertex shader
in vec3 fN;
in vec3 fL[MAX_LIGHTS];   // CHANGE: one vector per light
in vec3 fV;

// CHANGE: GLSL 3.30 core has no gl_FragColor; a declared output takes its place.
out vec4 fragColor;

// All products are computed in the application, as in the course:
// AmbientProduct[i] = ka * Ia_i, DiffuseProduct[i] = kd * Id_i, SpecularProduct[i] = ks * Is_i.
uniform vec4 AmbientProduct[MAX_LIGHTS], DiffuseProduct[MAX_LIGHTS], SpecularProduct[MAX_LIGHTS];
// CHANGE: back material, for back_faces = "two_sided" (OpenGL 2.1 spec 2.14.1).
uniform vec4 BackAmbientProduct[MAX_LIGHTS], BackDiffuseProduct[MAX_LIGHTS], BackSpecularProduct[MAX_LIGHTS];
// CHANGE: emission + global_ambient * ka (OpenGL's "scene colour"), which the course omits;
// its alpha is the diffuse alpha (the course sets the alpha to 1.0).
uniform vec4 SceneColor, BackSceneColor;
uniform int NumLights;
uniform vec4 LightPosition[MAX_LIGHTS];
// CHANGE: attenuation and spot terms, as in the OpenGL 2.1 spec 2.14.1 (not in the course).
uniform vec3 Attenuation[MAX_LIGHTS];     // a, b, c of 1 / (a + b d + c d^2)
uniform vec3 SpotDirection[MAX_LIGHTS];   // eye coordinates, unit
uniform float SpotCutoff[MAX_LIGHTS];     // degrees; exactly 180 means no spot
uniform float SpotCosCutoff[MAX_LIGHTS];  // cos(SpotCutoff)
uniform float SpotExponent[MAX_LIGHTS];
uniform float Shininess, BackShininess;
uniform bool PhongSpecular;   // CHANGE: render.specular = "phong" uses max(r.v, 0)^s instead of n.h
uniform bool TwoSided;
// CHANGE: clamp = "lit" and "output" both clamp the fragment's colour to [0, 1] here (for one
// evaluation per fragment they are the same), so that an RGBA32F target holds what an RGBA8
// target stores before quantisation; clamp = "none" leaves it.
uniform bool ClampOutput;

void main()
{
    // Normalize the input lighting vectors

    vec3 N = normalize(fN);
    vec3 V = normalize(fV);

    // CHANGE: two-sided lighting: back faces use the negated normal and the back material.
    bool back = TwoSided && !gl_FrontFacing;
    if (back) N = -N;
    float shininess = back ? BackShininess : Shininess;

    fragColor = back ? BackSceneColor : SceneColor;

    for (int i = 0; i < NumLights; ++i) {   // CHANGE: a loop over the lights
        vec3 L = normalize(fL[i]);

        vec3 H = normalize( L + V );
        vec4 ambient = back ? BackAmbientProduct[i] : AmbientProduct[i];

        float Kd = max(dot(L, N), 0.0);
        vec4 diffuse = Kd * (back ? BackDiffuseProduct[i] : DiffuseProduct[i]);

        // CHANGE: GLSL's pow(0.0, 0.0) is undefined; refshade defines x^0 = 1.
        float base = PhongSpecular ? max(dot(reflect(-L, N), V), 0.0) : max(dot(N, H), 0.0);
        float Ks = shininess == 0.0 ? 1.0 : pow(base, shininess);
        vec4 specular = Ks * (back ? BackSpecularProduct[i] : SpecularProduct[i]);

        // discard the specular highlight if the light's behind the vertex
        // CHANGE: "<=" instead of "<": no specular when n.l = 0 exactly (refshade's f_i).
        if( dot(L, N) <= 0.0 )
            specular = vec4(0.0, 0.0, 0.0, 1.0);

        // CHANGE: distance attenuation and spotlight factor (OpenGL 2.1 spec 2.14.1).
        float att = 1.0;
        float spot = 1.0;
        if (LightPosition[i].w != 0.0) {
            float d = length(fL[i]);
            att = 1.0 / ( Attenuation[i].x + Attenuation[i].y * d + Attenuation[i].z * d * d );
        }
        if (SpotCutoff[i] != 180.0) {
            float cosPhi = dot(-L, SpotDirection[i]);
            spot = cosPhi >= SpotCosCutoff[i]
                 ? (SpotExponent[i] == 0.0 ? 1.0 : pow(max(cosPhi, 0.0), SpotExponent[i]))
                 : 0.0;
        }

        fragColor.rgb += att * spot * (ambient + diffuse + specular).rgb;
    }
    // CHANGE: the alpha stays SceneColor.a = the diffuse alpha (the course sets it to 1.0).
    if (ClampOutput) fragColor = clamp(fragColor, 0.0, 1.0);
}
