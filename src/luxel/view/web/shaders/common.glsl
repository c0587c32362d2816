// common.glsl — shared by the sphere and depth fragment shaders (inserted by viewer.js at
// the line `//#include common.glsl`).
//
// Ray-sphere intersection of a pixel's ray with the particle drawn by this impostor, in
// the numerically stable form used by the CPU renderer (src/luxel/_sphere.py): the
// discriminant from the perpendicular distance, the near root as c / (-b + sqrt(disc)).
// Also the depth of a world point for gl_FragDepth, so impostors intersect correctly.

uniform mat4 u_viewProj;
uniform bool u_ortho;      // depth pass of the shadow map: parallel rays along u_dir
uniform vec3 u_eye;        // perspective: the camera position
uniform vec3 u_dir;        // ortho: the (unit) ray direction

in vec3 v_world;           // this fragment's point on the impostor's billboard
flat in vec3 v_center;
flat in float v_radius;

// Returns false when the pixel's ray misses the sphere; else the hit point and normal.
bool hitSphere(out vec3 hit, out vec3 normal, out vec3 rd) {
    vec3 ro;
    if (u_ortho) {
        rd = u_dir;
        ro = v_world - u_dir * (2.0 * v_radius);
    } else {
        rd = normalize(v_world - u_eye);
        ro = u_eye;
    }
    vec3 oc = ro - v_center;
    float b = dot(oc, rd);
    vec3 p = oc - b * rd;
    float r2 = v_radius * v_radius;
    float disc = r2 - dot(p, p);
    if (disc < 0.0) return false;
    float c = dot(oc, oc) - r2;
    if (b >= 0.0 && c > 0.0) return false;       // sphere behind the ray origin
    float t = c > 0.0 ? c / (-b + sqrt(disc)) : -b + sqrt(disc);
    hit = ro + t * rd;
    normal = (hit - v_center) / v_radius;
    return true;
}

float depthOf(vec3 world) {
    vec4 clip = u_viewProj * vec4(world, 1.0);
    return clamp(clip.z / clip.w * 0.5 + 0.5, 0.0, 1.0);
}
