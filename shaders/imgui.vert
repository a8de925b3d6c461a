#version 330 core
// Dear ImGui's triangles: window-pixel positions, the font atlas's UV, a colour per vertex.

in vec2 in_position;
in vec2 in_uv;
in vec4 in_colour;

uniform mat4 u_proj;

out vec2 v_uv;
out vec4 v_colour;

void main() {
    v_uv = in_uv;
    v_colour = in_colour;
    gl_Position = u_proj * vec4(in_position, 0.0, 1.0);
}
