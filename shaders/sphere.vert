#version 330 core
// Spheres (joints, the end effector marker, the target ball), instanced from a unit sphere.

in vec3 in_position;    // unit sphere vertex (also its normal)
in vec3 in_centre;      // per instance: centre, world
in float in_radius;     // per instance: radius, world units
in vec4 in_colour;      // per instance: RGBA

uniform mat4 u_view;
uniform mat4 u_proj;
uniform float u_flatten;       // 1: squash onto the floor along u_light_dir (shadow pass)
uniform vec3 u_light_dir;      // direction the shadow light travels (down: dot with u_up < 0)
uniform vec3 u_up;             // the world's unit up vector (+y or +z)
uniform float u_floor_height;  // the floor's coordinate along u_up

out vec3 v_normal;      // view space
out vec3 v_view_pos;    // view space
out vec4 v_colour;

void main() {
    vec3 world = in_centre + in_position * in_radius;
    if (u_flatten > 0.5) {
        world -= u_light_dir * ((dot(world, u_up) - u_floor_height) / dot(u_light_dir, u_up));
    }
    vec4 view_pos = u_view * vec4(world, 1.0);
    v_view_pos = view_pos.xyz;
    v_normal = mat3(u_view) * in_position;
    v_colour = in_colour;
    gl_Position = u_proj * view_pos;
}
