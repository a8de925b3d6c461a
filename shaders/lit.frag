#version 330 core
// Shading shared by bones and spheres: a key light, a headlight, a sky/ground ambient,
// a Blinn-Phong highlight and a soft rim so shapes read well against the background.

in vec3 v_normal;
in vec3 v_view_pos;
in vec4 v_colour;

uniform vec3 u_up_view;     // the world's up (+y or +z) in view space (for the sky/ground ambient)
uniform vec3 u_key_view;    // unit direction toward the key light, view space
uniform float u_alpha;      // opacity factor (1; less for the see-through marker pass)

out vec4 frag_colour;

void main() {
    vec3 n = normalize(v_normal);
    vec3 to_eye = normalize(-v_view_pos);
    if (dot(n, to_eye) < 0.0) {
        n = -n;
    }
    float key = max(dot(n, u_key_view), 0.0);
    float head = max(dot(n, to_eye), 0.0);
    float sky = dot(n, u_up_view) * 0.5 + 0.5;
    vec3 ambient = mix(vec3(0.24, 0.23, 0.22), vec3(0.46, 0.49, 0.56), sky);
    vec3 base = v_colour.rgb;
    vec3 colour = base * (ambient + 0.55 * key + 0.42 * head);
    vec3 halfway = normalize(u_key_view + to_eye);
    colour += vec3(0.28) * pow(max(dot(n, halfway), 0.0), 40.0) * key;
    colour += vec3(0.55, 0.65, 0.85) * 0.22 * pow(1.0 - head, 3.0);
    frag_colour = vec4(min(colour, vec3(1.0)), v_colour.a * u_alpha);
}
