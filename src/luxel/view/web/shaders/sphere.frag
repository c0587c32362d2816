#version 300 es
// sphere.frag — shades a sphere impostor's pixel: ray-sphere hit, correct depth, lighting.
//
// Lighting modes (u_mode):
//   0 plt            colour x T, T the particle's precomputed luminance texture looked up
//                    bilinearly at the hit normal (wrap in phi, clamp in theta: the tiles are
//                    padded, see luxel/view/data.py, so hardware filtering is exact). Raw,
//                    culled and VQ textures are atlas tiles; PCA is reconstructed here,
//                    T = mean + sum_k c_k basis_k (linear, so filtering each tile is exact).
//   1 phong          ambient + Lambert + specular (luxel.render.Phong's defaults)
//   2 phong-shadows  the same, the light's visibility from a shadow map (2x2 PCF)
//   A particle whose tile is PENDING (a bake in progress has not reached it) is lit with
//   Phong + shadows in plt mode, as the CPU renderer's plt shading does (PLTSource.pending);
//   u_pendingShadows also gives the stand-in before any texture arrived its shadows then.
// Output: sRGB(clip(linear)), the encoding of luxel.write_png, so images compare.
// Texture conventions (DESIGN.md): rows = polar angle theta from +z (row 0 at the north pole),
// latlong row = theta / pi * H or equal-area row = (1 - z) / 2 * H; columns = phi = atan2(y, x)
// in [0, 2 pi) from +x towards +y, col = phi / (2 pi) * W; texel centres at +0.5.
precision highp float;
precision highp int;
precision highp sampler2DArray;
precision highp sampler2DShadow;

//#include common.glsl

uniform int u_mode;
uniform vec3 u_background;

// Textures.
uniform bool u_texReady;          // false while textures are still arriving: Phong stand-in
uniform bool u_pendingShadows;    // the stand-in (and PENDING particles) with shadows
uniform highp sampler2DArray u_atlas;
uniform uvec2 u_tiles;            // tiles per layer (x, y)
uniform int u_res;
uniform int u_param;              // 0 lat-long, 1 equal-area
uniform float u_scale;            // T per unit of the texture's value
uniform uint u_tilesLoaded;       // tiles [0, u_tilesLoaded) are on the GPU
uniform bool u_pca;
uniform int u_k;

// Phong.
uniform vec3 u_light;             // world direction towards the light
uniform vec4 u_phong;             // ambient, diffuse, specular, shininess
uniform sampler2DShadow u_shadow;
uniform mat4 u_lightViewProj;
uniform float u_shadowTexel;      // world size of one shadow-map texel

flat in vec3 v_color;
flat in uint v_tile;
flat in vec4 v_c0;
flat in vec4 v_c1;
flat in vec4 v_c2;
flat in vec4 v_c3;

out vec4 o_color;

const float PI = 3.14159265358979;
const uint BLACK = 0xFFFFFFFFu;
const uint PENDING = 0xFFFFFFFEu;

float tileValue(uint tile, vec2 rc) {
    uint per = u_tiles.x * u_tiles.y;
    uint layer = tile / per;
    uint w = tile - layer * per;
    float p = float(u_res + 2);
    vec2 origin = vec2(float(w % u_tiles.x), float(w / u_tiles.x)) * p;
    vec2 size = vec2(u_tiles) * p;
    // +1: the padding column/row; rc = (row, col) -> texture (x = col, y = row).
    vec2 uv = (origin + 1.0 + rc.yx) / size;
    return texture(u_atlas, vec3(uv, float(layer))).r * u_scale;
}

vec2 texCoord(vec3 n) {
    float h = float(u_res);
    float z = clamp(n.z, -1.0, 1.0);
    float row = u_param == 1 ? (1.0 - z) * 0.5 * h : acos(z) / PI * h;
    float phi = atan(n.y, n.x);
    if (phi < 0.0) phi += 2.0 * PI;
    return vec2(row, phi / (2.0 * PI) * h);
}

float pltValue(vec3 n) {
    if (v_tile == BLACK) return 0.0;
    vec2 rc = texCoord(n);
    if (!u_pca) return tileValue(v_tile, rc);
    float t = tileValue(0u, rc);
    vec4 cs[4] = vec4[4](v_c0, v_c1, v_c2, v_c3);
    for (int k = 0; k < 16; k++) {
        if (k >= u_k) break;
        t += cs[k / 4][k % 4] * tileValue(uint(k + 1), rc);
    }
    return t;
}

float lightVisibility(vec3 hit, vec3 n) {
    // Offset along the normal by a couple of shadow texels: no self-shadowing acne.
    vec3 p = hit + n * (2.0 * u_shadowTexel);
    vec4 c = u_lightViewProj * vec4(p, 1.0);
    vec3 s = c.xyz / c.w * 0.5 + 0.5;
    if (any(lessThan(s.xy, vec2(0.0))) || any(greaterThan(s.xy, vec2(1.0)))) return 1.0;
    return texture(u_shadow, vec3(s.xy, s.z - 1e-4));
}

vec3 phong(vec3 hit, vec3 n, vec3 rd, bool shadows) {
    float ndotl = dot(n, u_light);
    float diff = 0.0;
    float spec = 0.0;
    if (ndotl > 0.0) {
        float vis = shadows ? lightVisibility(hit, n) : 1.0;
        vec3 r = 2.0 * ndotl * n - u_light;
        float rv = -dot(r, rd);
        diff = ndotl * vis;
        if (rv > 0.0) spec = u_phong.z * pow(rv, u_phong.w) * vis;
    }
    return v_color * (u_phong.x + u_phong.y * diff) + spec;
}

vec3 srgb(vec3 c) {
    c = clamp(c, 0.0, 1.0);
    return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(vec3(0.0031308), c));
}

void main() {
    vec3 hit, n, rd;
    if (!hitSphere(hit, n, rd)) discard;
    gl_FragDepth = depthOf(hit);
    vec3 lin;
    if (u_mode == 0 && u_texReady && v_tile != PENDING
            && (u_pca || v_tile == BLACK || v_tile < u_tilesLoaded)) {
        lin = v_color * pltValue(n);
    } else {
        lin = phong(hit, n, rd, u_mode == 2 || (u_mode == 0 && (u_pendingShadows || v_tile == PENDING)));
    }
    o_color = vec4(srgb(lin), 1.0);
}
