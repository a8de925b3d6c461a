#version 330 core
// Lines fade out with distance from u_fade_centre (the grid's middle: the grid lies in the floor
// plane with it, so this is the distance along the floor, whichever axis is up).

in vec4 v_colour;
in vec3 v_world;

uniform vec3 u_fade_centre;
uniform float u_fade_radius;

out vec4 frag_colour;

void main() {
    float dist = length(v_world - u_fade_centre);
    float fade = 1.0 - smoothstep(0.25 * u_fade_radius, u_fade_radius, dist);
    frag_colour = vec4(v_colour.rgb, v_colour.a * fade);
}
