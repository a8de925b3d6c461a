#version 330 core
// Octahedral bone, instanced: the unit mesh runs along +y from the head (y=0) to the tail
// (y=1) with its widest square cross-section (half-width 1) at y=0.1. Each instance places
// it between in_start and in_end, in_side giving the roll and in_radius the half-width.

in vec3 in_position;    // unit mesh vertex (x across, y along, z across)
in vec3 in_normal;      // unit mesh face normal
in vec3 in_start;       // per instance: head, world
in vec3 in_end;         // per instance: tail, world
in vec3 in_side;        // per instance: unit vector across the bone, world
in float in_radius;     // per instance: widest half-width, world units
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
    vec3 along = in_end - in_start;
    float len = max(length(along), 1e-20);
    vec3 axis = along / len;
    vec3 side = normalize(in_side - dot(in_side, axis) * axis);
    vec3 other = cross(side, axis);
    vec3 world = in_start + side * (in_position.x * in_radius) + along * in_position.y
               + other * (in_position.z * in_radius);
    // Normals transform with the inverse transpose of [r*side, len*axis, r*other].
    vec3 normal = side * (in_normal.x / in_radius) + axis * (in_normal.y / len)
                + other * (in_normal.z / in_radius);
    if (u_flatten > 0.5) {
        world -= u_light_dir * ((dot(world, u_up) - u_floor_height) / dot(u_light_dir, u_up));
    }
    vec4 view_pos = u_view * vec4(world, 1.0);
    v_view_pos = view_pos.xyz;
    v_normal = mat3(u_view) * normalize(normal);
    v_colour = in_colour;
    gl_Position = u_proj * view_pos;
}
