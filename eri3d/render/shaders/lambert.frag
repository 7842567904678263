#version 330 core
// eri3d: exact Lambert shading, linear and unclamped, plus geometry passes (one draw,
// four RGBA32F colour attachments):
//   0: rho * (ambient + sum_i I_i c_i max(n . l_i, 0)),  mesh label (1-based)
//   1: u, v, view depth (metres), triangle index
//   2: world unit normal, 0
//   3: barycentric coordinates, 0
// Point lights fall off with the inverse square of the distance: I_i / d^2.
// MAX_DIRECTIONAL_LIGHTS / MAX_POINT_LIGHTS are substituted textually by pyrender.
struct DirectionalLight {
    vec3 color;
    float intensity;
    vec3 direction;
};

struct PointLight {
    vec3 color;
    float intensity;
    vec3 position;
};

struct Material {
    vec4 base_color_factor;
#ifdef HAS_BASE_COLOR_TEX
    sampler2D base_color_texture;
#endif
};

uniform Material material;
uniform DirectionalLight directional_lights[MAX_DIRECTIONAL_LIGHTS];
uniform int n_directional_lights;
uniform PointLight point_lights[MAX_POINT_LIGHTS];
uniform int n_point_lights;
uniform vec3 ambient_light;
uniform mat4 V;
uniform float mesh_label;

in vec3 frag_position;
in vec3 frag_normal;
in vec2 frag_uv;
in vec3 frag_bary;

layout(location = 0) out vec4 out_color;
layout(location = 1) out vec4 out_uv_depth_face;
layout(location = 2) out vec4 out_normal;
layout(location = 3) out vec4 out_bary;

void main()
{
    vec3 n = normalize(frag_normal);
    vec3 irradiance = ambient_light;
    for (int i = 0; i < n_directional_lights; i++) {
        vec3 l = normalize(-directional_lights[i].direction);
        irradiance += directional_lights[i].intensity * directional_lights[i].color
                      * max(dot(n, l), 0.0);
    }
    for (int i = 0; i < n_point_lights; i++) {
        vec3 d = point_lights[i].position - frag_position;
        float d2 = dot(d, d);
        irradiance += point_lights[i].intensity * point_lights[i].color
                      * (max(dot(n, d * inversesqrt(d2)), 0.0) / d2);
    }
    vec3 rho = material.base_color_factor.rgb;
#ifdef HAS_BASE_COLOR_TEX
    rho *= texture(material.base_color_texture, frag_uv).rgb;
#endif
    float depth = -(V * vec4(frag_position, 1.0)).z;
    out_color = vec4(rho * irradiance, mesh_label);
    out_uv_depth_face = vec4(frag_uv, depth, float(gl_PrimitiveID));
    out_normal = vec4(n, 0.0);
    out_bary = vec4(frag_bary, 0.0);
}
