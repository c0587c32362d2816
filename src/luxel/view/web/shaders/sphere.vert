#version 300 es
// sphere.vert — one instanced billboard per particle (sphere impostor).
//
// The quad lies in the plane through the sphere's centre perpendicular to the ray from the
// eye to the centre; its half-size r d / sqrt(d^2 - r^2) is the radius of the sphere's
// silhouette in that plane, so it covers exactly the pixels whose rays can hit the sphere
// (under perspective; in the orthographic shadow pass the half-size is r). The fragment
// shader intersects each pixel's ray with the sphere. Per-particle colour and texture
// lookup data are computed here once and handed on flat.
precision highp float;
precision highp int;

in vec2 a_corner;            // per vertex: (+-1, +-1)
in vec3 a_center;            // per instance
in float a_radius;
in float a_value;            // type index or attribute value, for the colour
in uint a_tile;              // atlas tile of the particle's texture; 0xFFFFFFFF = black
in vec4 a_coef0;             // PCA coefficients 0..15 (raw attribute values, see u_coefU8)
in vec4 a_coef1;
in vec4 a_coef2;
in vec4 a_coef3;

uniform mat4 u_viewProj;
uniform bool u_ortho;
uniform vec3 u_eye;
uniform vec3 u_dir;          // ortho: view direction
uniform vec3 u_camUp;        // a direction not along the view, to span the billboard

// Colour: 0 one colour, 1 by type (palette), 2 attribute through a colormap table.
uniform int u_colorMode;
uniform vec3 u_color;
uniform sampler2D u_palette; // (T, 1) RGB32F linear colours of the types
uniform sampler2D u_lut;     // (L, 1) RGB32F linear colormap entries
uniform vec2 u_range;        // attribute (lo, hi)

uniform bool u_coefU8;       // PCA coefficients as uint8 codes: c = lo + q / 255 (hi - lo)
uniform vec4 u_lo[4];
uniform vec4 u_hi[4];

out vec3 v_world;
flat out vec3 v_center;
flat out float v_radius;
flat out vec3 v_color;
flat out uint v_tile;
flat out vec4 v_c0;
flat out vec4 v_c1;
flat out vec4 v_c2;
flat out vec4 v_c3;

vec3 particleColor() {
    if (u_colorMode == 1) {
        int n = textureSize(u_palette, 0).x;
        return texelFetch(u_palette, ivec2(clamp(int(a_value), 0, n - 1), 0), 0).rgb;
    }
    if (u_colorMode == 2) {
        if (isnan(a_value)) return vec3(0.21404114);   // sRGB mid grey, as the CPU renderer
        int n = textureSize(u_lut, 0).x;
        float span = u_range.y > u_range.x ? u_range.y - u_range.x : 1.0;
        float x = clamp((a_value - u_range.x) / span, 0.0, 1.0);
        // matplotlib's binning: entry floor(x * N), x = 1 -> N - 1.
        return texelFetch(u_lut, ivec2(min(int(floor(x * float(n))), n - 1), 0), 0).rgb;
    }
    return u_color;
}

vec4 dequant(vec4 q, int j) {
    return u_coefU8 ? u_lo[j] + q * (u_hi[j] - u_lo[j]) : q;
}

void main() {
    vec3 w;
    float s;
    if (u_ortho) {
        w = u_dir;
        s = a_radius;
    } else {
        vec3 d = a_center - u_eye;
        float dist = length(d);
        w = d / dist;
        // The eye inside (or on) the sphere: nothing sensible to draw; collapse the quad.
        s = dist > a_radius * 1.0001 ? a_radius * dist / sqrt(dist * dist - a_radius * a_radius) : 0.0;
    }
    vec3 u = cross(w, u_camUp);
    if (dot(u, u) < 1e-12) u = cross(w, vec3(1.0, 0.0, 0.0));
    u = normalize(u);
    vec3 v = cross(u, w);
    // 0.2% larger than the silhouette: rasterisation must not lose edge pixels to rounding.
    v_world = a_center + (a_corner.x * u + a_corner.y * v) * (s * 1.002);
    v_center = a_center;
    v_radius = a_radius;
    v_color = particleColor();
    v_tile = a_tile;
    v_c0 = dequant(a_coef0, 0);
    v_c1 = dequant(a_coef1, 1);
    v_c2 = dequant(a_coef2, 2);
    v_c3 = dequant(a_coef3, 3);
    gl_Position = u_viewProj * vec4(v_world, 1.0);
}
