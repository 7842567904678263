#version 330 core
// eri3d: vertex stage of the exact Lambert / geometry-pass program (see eri3d/render.py).
// NORMAL_LOC, TEXCOORD_0_LOC and INST_M_LOC are substituted textually by pyrender.
layout(location = 0) in vec3 position;
layout(location = NORMAL_LOC) in vec3 normal;
layout(location = TEXCOORD_0_LOC) in vec2 texcoord_0;
layout(location = INST_M_LOC) in mat4 inst_m;

uniform mat4 M;
uniform mat4 V;
uniform mat4 P;

out vec3 g_position;
out vec3 g_normal;
out vec2 g_uv;

void main()
{
    mat4 model = M * inst_m;
    gl_Position = P * V * model * vec4(position, 1.0);
    g_position = vec3(model * vec4(position, 1.0));
    // Not normalised here: the fragment stage renormalises the interpolated normal.
    g_normal = vec3(transpose(inverse(model)) * vec4(normal, 0.0));
    g_uv = texcoord_0;
}
