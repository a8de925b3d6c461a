#version 330 core
// Dear ImGui's triangles: the vertex colour times the texture (the font atlas or an image).

in vec2 v_uv;
in vec4 v_colour;

uniform sampler2D u_texture;

out vec4 f_colour;

void main() {
    f_colour = v_colour * texture(u_texture, v_uv);
}
