#version 300 es
// depth.frag — shadow-map pass: only the depth of each impostor's true sphere surface,
// seen from the light along parallel rays (u_ortho). The colour output is unused.
precision highp float;
precision highp int;

//#include common.glsl

out vec4 o_color;

void main() {
    vec3 hit, n, rd;
    if (!hitSphere(hit, n, rd)) discard;
    gl_FragDepth = depthOf(hit);
    o_color = vec4(0.0);
}
