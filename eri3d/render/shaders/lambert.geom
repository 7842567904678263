#version 330 core
// eri3d: passes each triangle through unchanged and adds barycentric coordinates
// (1,0,0), (0,1,0), (0,0,1) at its three corners, plus the triangle index.
layout(triangles) in;
layout(triangle_strip, max_vertices = 3) out;

in vec3 g_position[];
in vec3 g_normal[];
in vec2 g_uv[];

out vec3 frag_position;
out vec3 frag_normal;
out vec2 frag_uv;
out vec3 frag_bary;

void main()
{
    for (int i = 0; i < 3; i++) {
        gl_Position = gl_in[i].gl_Position;
        frag_position = g_position[i];
        frag_normal = g_normal[i];
        frag_uv = g_uv[i];
        frag_bary = vec3(i == 0, i == 1, i == 2);
        gl_PrimitiveID = gl_PrimitiveIDIn;
        EmitVertex();
    }
    EndPrimitive();
}
