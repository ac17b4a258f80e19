"""GLSL sources: the main pass (radiance, camera z, semantic class), the sky, and the sun's shadow map.

Shading is linear radiance in scene units: albedo x irradiance, where the day sun gives ~3, the day sky
~0.7, and night light is three orders of magnitude weaker (the camera's exposure makes up part of it);
point lights fall off with the inverse square of distance (night street lamps, headlights). Procedural
textures are hashed value noise in surface coordinates, band-limited by the pixel footprint (no shimmer).

Speed on Mesa llvmpipe (the CPU renderer) shapes the code: it runs both sides of every branch under a lane
mask (only loops exit early), so the main shader is compiled once per material and time of day (`main_fs`)
and each draw call holds one material; lattice values cost one integer hash per corner; integer powers are
unrolled into multiplications (its pow is slow); one light loop with the lobe picked per light.
"""

from __future__ import annotations

from adfa.town import materials as mt
from adfa.town.cars import HEADLIGHT_EXPONENT
from adfa.town.classes import SEMANTIC_CLASSES as C
from adfa.town.lighting import LAMP_SHAPE, MAX_LIGHTS

NIGHT_EMISSION = 0.008  # radiance of a lit window (night scenes are ~1000x darker than day)
BEAM_EXPONENT = int(HEADLIGHT_EXPONENT)  # headlight lobes cos^p, unrolled (p must be an integer)
if BEAM_EXPONENT != HEADLIGHT_EXPONENT or LAMP_SHAPE[0] != 1.5:
    raise ImportError("the main shader's light loop hard-codes an integer beam exponent and lamp lobes cos^1.5")
# Draw order: big occluders first, so that llvmpipe's early depth test rejects the surfaces they hide.
DRAW_ORDER = (mt.FACADE, mt.CAR, mt.PLAIN, mt.FOLIAGE, mt.SIGN, mt.EMITTER, mt.PAVEMENT, mt.ROAD, mt.GROUND)


def _pow_int(name: str, n: int) -> str:
    """GLSL `float name(float x)` = x^n by repeated squaring."""
    body, terms, bit = ["float p1 = x;"], [], 1
    while True:
        if n & bit:
            terms.append(f"p{bit}")
        if bit * 2 > n:
            break
        body.append(f"float p{bit * 2} = p{bit} * p{bit};")
        bit *= 2
    return f"float {name}(float x) {{ {' '.join(body)} return {' * '.join(terms)}; }}\n"


_DEFINES = "\n".join([f"#define MAT_{name} {mid}" for mid, name in mt.NAMES.items()]
                     + [f"#define CLS_{n.upper().replace('-', '_')} {i}" for n, i in C.items()]
                     + [f"#define MAX_LIGHTS {MAX_LIGHTS}", f"#define EMIT {NIGHT_EMISSION}",
                        f"#define LAMP_FLOOR {LAMP_SHAPE[1]}", f"#define BEAM_POW pow{BEAM_EXPONENT}"])

_POWERS = "".join(_pow_int(f"pow{n}", n) for n in (5, 8, 60, 200, 400, BEAM_EXPONENT))

_COMMON = "\n" + _POWERS + """
uint hash_u(uint x) { x ^= x >> 16; x *= 0x7feb352du; x ^= x >> 15; x *= 0x846ca68bu; x ^= x >> 16; return x; }
float h3(ivec3 p, uint s) {
    uint h = hash_u(uint(p.z) * 0xcb1ab31fu ^ s);
    h = hash_u(uint(p.y) * 0xd8163841u ^ h);
    return float(hash_u(uint(p.x) * 0x8da6b343u ^ h)) * (1.0 / 4294967296.0);
}
float h2(vec2 p, uint s) { return h3(ivec3(floor(p), 0), s); }
const float U32 = 1.0 / 4294967296.0;
// Value noise with smoothstep interpolation; each lattice corner is one hash of its coordinates and the seed.
float vnoise(vec2 p, uint s) {
    vec2 i = floor(p); vec2 f = p - i; f = f * f * (3.0 - 2.0 * f);
    uvec2 c = uvec2(ivec2(i)) * uvec2(0x8da6b343u, 0xd8163841u) ^ uvec2(s, 0u);
    uvec2 d = c + uvec2(0x8da6b343u, 0xd8163841u);
    return mix(mix(float(hash_u(c.x ^ c.y)), float(hash_u(d.x ^ c.y)), f.x),
               mix(float(hash_u(c.x ^ d.y)), float(hash_u(d.x ^ d.y)), f.x), f.y) * U32;
}
float vnoise3(vec3 p, uint s) {
    vec3 i = floor(p); vec3 f = p - i; f = f * f * (3.0 - 2.0 * f);
    uvec3 c = uvec3(ivec3(i)) * uvec3(0x8da6b343u, 0xd8163841u, 0xcb1ab31fu) ^ uvec3(s, 0u, 0u);
    uvec3 d = c + uvec3(0x8da6b343u, 0xd8163841u, 0xcb1ab31fu);
    float a = mix(mix(float(hash_u(c.x ^ c.y ^ c.z)), float(hash_u(d.x ^ c.y ^ c.z)), f.x),
                  mix(float(hash_u(c.x ^ d.y ^ c.z)), float(hash_u(d.x ^ d.y ^ c.z)), f.x), f.y);
    float b = mix(mix(float(hash_u(c.x ^ c.y ^ d.z)), float(hash_u(d.x ^ c.y ^ d.z)), f.x),
                  mix(float(hash_u(c.x ^ d.y ^ d.z)), float(hash_u(d.x ^ d.y ^ d.z)), f.x), f.y);
    return mix(a, b, f.z) * U32;
}
// Four octaves from frequency `freq` (cycles per unit); octaves finer than the pixel footprint `fw` fade out.
float fbm(vec2 p, float freq, float fw, uint s) {
    float sum = 0.0, norm = 0.0, amp = 1.0;
    for (int k = 0; k < 4; ++k) {
        float w = amp * clamp(1.5 - 2.0 * freq * fw, 0.0, 1.0);
        norm += amp;
        if (w <= 0.0) break;  // finer octaves fall below the pixel footprint too
        sum += w * (vnoise(p * freq, s + uint(k)) - 0.5); freq *= 2.03; amp *= 0.55;
    }
    return sum / norm;
}
float fbm3(vec3 p, float freq, float fw, uint s) {
    float sum = 0.0, norm = 0.0, amp = 1.0;
    for (int k = 0; k < 3; ++k) {
        float w = amp * clamp(1.5 - 2.0 * freq * fw, 0.0, 1.0);
        norm += amp;
        if (w <= 0.0) break;
        sum += w * (vnoise3(p * freq, s + uint(k)) - 0.5); freq *= 2.1; amp *= 0.5;
    }
    return sum / norm;
}
// Anti-aliased box: 1 inside [lo, hi], fading over the footprint.
float band(float x, float lo, float hi, float fw) {
    float e = max(fw, 1e-4);
    return clamp((x - lo) / e + 0.5, 0.0, 1.0) * clamp((hi - x) / e + 0.5, 0.0, 1.0);
}
uniform vec3 u_sun_dir;
uniform vec3 u_sun_rgb;
vec3 sky_radiance(vec3 d) {
    float up = clamp(d.z, -0.2, 1.0);
#if NIGHT
    vec3 glow = vec3(0.0011, 0.0006, 0.00028) * exp(-max(up, 0.0) * 9.0);  // light pollution
    return vec3(0.00006, 0.00008, 0.00014) + glow;
#else
    vec3 zenith = vec3(0.16, 0.30, 0.62), horizon = vec3(0.62, 0.70, 0.78);
    vec3 col = mix(horizon, zenith, pow(max(up, 0.0), 0.6));
    float cs = max(dot(d, u_sun_dir), 0.0);
    col += u_sun_rgb * (0.08 * pow8(cs) + 0.6 * pow400(cs));
    if (d.z > 0.02) {  // clouds on a layer 1.5 km up
        vec2 q = d.xy / d.z * 1.5;
        float c = smoothstep(0.05, 0.35, fbm(q, 1.3, 0.0, 77u) + 0.08);
        col = mix(col, vec3(0.80, 0.80, 0.82) * (0.75 + 0.25 * d.z), c * 0.85);
    }
    return col;
#endif
}
"""

MAIN_VS = """
#version 330
in vec3 in_pos; in vec3 in_nrm; in vec2 in_uv; in vec4 in_a; in vec4 in_b; in float in_cls;
uniform mat4 u_view; uniform mat4 u_proj;
out vec3 v_pos; out vec2 v_uv; out float v_z;
flat out vec3 v_nrm;  // every face is flat (fewer values to interpolate)
flat out vec4 v_a; flat out vec4 v_b; flat out int v_cls;
void main() {
    vec4 eye = u_view * vec4(in_pos, 1.0);
    gl_Position = u_proj * eye;
    v_pos = in_pos; v_nrm = in_nrm; v_uv = in_uv; v_z = -eye.z;
    v_a = in_a; v_b = in_b; v_cls = int(in_cls + 0.5);
}
"""

_MAIN_FS = """
in vec3 v_pos; in vec2 v_uv; in float v_z;
flat in vec3 v_nrm; flat in vec4 v_a; flat in vec4 v_b; flat in int v_cls;
uniform vec3 u_cam;
uniform vec3 u_sky_rgb; uniform vec3 u_ground_rgb; uniform float u_ambient;
uniform mat4 u_shadow_mat; uniform sampler2DShadow u_shadow; uniform int u_use_shadow; uniform float u_shadow_texel;
uniform int u_nbeam; uniform int u_nl;  // lights [0, u_nbeam) are headlight beams, the rest street lamps
uniform vec3 u_lpos[MAX_LIGHTS]; uniform vec3 u_ldir[MAX_LIGHTS]; uniform vec3 u_lrgb[MAX_LIGHTS];
layout(location = 0) out vec4 o_rad;
layout(location = 1) out vec2 o_aux;

float sun_shadow(vec3 p, vec3 n) {
    if (u_use_shadow == 0) return 1.0;
    vec4 s = u_shadow_mat * vec4(p + n * 0.10, 1.0);
    vec3 c = s.xyz / s.w * 0.5 + 0.5;
    if (any(lessThan(c.xy, vec2(0.0))) || any(greaterThan(c.xy, vec2(1.0)))) return 1.0;
    float sum = 0.0;
    for (int k = 0; k < 4; ++k) {
        vec2 o = (vec2(k & 1, k >> 1) - 0.5) * u_shadow_texel;
        sum += texture(u_shadow, vec3(c.xy + o, c.z - 0.0015));
    }
    return sum * 0.25;
}

// Inverse-square irradiance of light i with lobe value `lobe`; adds the diffuse and (spec > 0) glossy terms.
void point_light(int i, vec3 l, float rd, float lobe, vec3 n, vec3 view, float spec, inout vec3 e, inout vec3 hl) {
    vec3 w = l * rd;
    vec3 irr = u_lrgb[i] * (lobe * rd * rd);
    e += irr * max(dot(n, w), 0.0);
    if (spec > 0.0) hl += irr * pow60(max(dot(n, normalize(w + view)), 0.0)) * 2.0;
}

// Diffuse irradiance and (when spec > 0) a glossy highlight term from the sun, sky and point lights.
vec3 light(vec3 p, vec3 n, vec3 view, float spec, out vec3 highlight) {
    vec3 e = u_ambient * (u_sky_rgb * (0.5 + 0.5 * n.z) + u_ground_rgb * (0.5 - 0.5 * n.z));
    highlight = vec3(0.0);
#if !NIGHT
    {
        float ndl = max(dot(n, u_sun_dir), 0.0);
        float sh = ndl > 0.0 ? sun_shadow(p, n) : 0.0;
        e += u_sun_rgb * ndl * sh;
        if (spec > 0.0)
            highlight += u_sun_rgb * sh * pow200(max(dot(n, normalize(u_sun_dir + view)), 0.0)) * 4.0;
    }
#endif
    for (int i = 0; i < u_nl; ++i) {  // headlight beams cos^p, then street lamps mix(floor, 1, cos^1.5)
        vec3 l = u_lpos[i] - p;
        float rd = inversesqrt(max(dot(l, l), 0.04));
        float c = max(-dot(l, u_ldir[i]) * rd, 0.0);
        point_light(i, l, rd, i < u_nbeam ? BEAM_POW(c) : mix(LAMP_FLOOR, 1.0, c * sqrt(c)), n, view, spec, e,
                    highlight);
    }
    return e;
}

void main() {
    vec3 n = normalize(v_nrm);
    vec3 view = normalize(u_cam - v_pos);
    float fw = length(fwidth(v_uv));
    float fwp = length(fwidth(v_pos));
    uint seed = uint(v_a.w);
    vec3 albedo = vec3(0.5);
    vec3 emit = vec3(0.0);
    float spec = 0.0;       // glossy reflection strength (sky and light highlights)
    int cls = v_cls;
    vec2 uv = v_uv;

#if MATERIAL == MAT_ROAD || MATERIAL == MAT_GROUND
    {
        vec2 q = MATERIAL == MAT_ROAD && v_b.x > 0.0 ? uv : v_pos.xy;
        float grain = fbm(q, 7.0, fw, seed);
        float patches = fbm(q, 0.12, fw, seed + 11u);
        float base = (MATERIAL == MAT_GROUND ? 0.07 : 0.085) * v_a.x;
        albedo = vec3(base) * (1.0 + 0.9 * grain + 0.7 * patches);
        if (MATERIAL == MAT_GROUND) albedo *= vec3(0.9, 1.0, 0.7);
        if (MATERIAL == MAT_ROAD && v_b.x > 0.0) {
            float lane = v_b.x, len = v_b.w;
            float y = uv.y, x = uv.x;
            float tr = (abs(abs(y) - lane * 0.5) - 0.8) / 0.3;
            float track = exp(-tr * tr);
            albedo *= 1.0 - 0.18 * track;
            vec2 cell = floor(uv / vec2(7.0, 2.6));
            if (h2(cell, seed + 5u) < 0.12) albedo *= 0.75 + 0.5 * h2(cell, seed + 6u);
            float m = 0.0;
            m = max(m, band(y, -0.06, 0.06, fw) * step(fract(x / 9.0), 0.45));
            if (v_b.y > 0.0) m = max(m, band(y, -lane - 0.05, -lane + 0.05, fw));
            if (v_b.z > 0.0) m = max(m, band(y, lane - 0.05, lane + 0.05, fw));
            float zs = band(x, 1.5, 4.5, fw) * v_a.y + band(x, len - 4.5, len - 1.5, fw) * v_a.z;
            m = max(m, zs * band(fract(y / 1.0), 0.0, 0.5, fw / 1.0) * step(abs(y), lane));
            m *= 0.6 + 0.4 * clamp(1.0 + 2.0 * fbm(q, 1.3, fw, seed + 9u), 0.0, 1.0);
            albedo = mix(albedo, vec3(0.62, 0.62, 0.58), m);
            if (m > 0.5) cls = CLS_LANE_MARKING;
        }
    }
#elif MATERIAL == MAT_PAVEMENT
    {
        if (n.z > 0.5) {
            vec2 q = v_pos.xy / 0.6;
            vec2 f = fract(q);
            float joint = 1.0 - band(min(min(f.x, 1.0 - f.x), min(f.y, 1.0 - f.y)), -1.0, 0.03, fw / 0.6);
            float slab = 0.88 + 0.24 * h2(q, seed);
            float stain = 1.0 + 0.6 * fbm(v_pos.xy, 0.4, fw, seed + 3u);
            albedo = vec3(0.24, 0.23, 0.21) * v_a.x * slab * (1.0 - 0.45 * joint) * stain;
        } else {
            albedo = vec3(0.33, 0.33, 0.31) * (1.0 + 0.5 * fbm(uv, 5.0, fw, seed + 4u));
        }
    }
#elif MATERIAL == MAT_FACADE
    {
        if (n.z > 0.5) {
            albedo = vec3(0.11, 0.105, 0.10) * (1.0 + 0.6 * fbm(v_pos.xy, 1.5, fwp, seed));
        } else {
            float fh = v_b.x, sp = v_b.y, shop = v_b.z, style = v_b.w;
            float gfh = fh * 1.25;
            float u = uv.x, v = uv.y;
            vec3 wall = v_a.rgb * (1.0 + 0.5 * fbm(uv, 1.2, fw, seed) + 0.25 * fbm(uv, 9.0, fw, seed + 1u));
            if (style < 1.5) {  // brick courses
                float course = band(fract(v / 0.30), 0.0, 0.14, fw / 0.30);
                wall *= 1.0 - 0.12 * course;
            }
            wall *= 1.0 - 0.35 * (1.0 - smoothstep(0.0, 1.2, v));
            wall *= 1.0 + 0.15 * band(fract((v - gfh) / fh), 0.0, 0.05, fw / fh) * step(gfh, v);
            albedo = wall;
            float ww = 0.38 + 0.06 * style, wh = 0.50 + 0.04 * style;
            vec2 cellp = vec2(u / sp, (v - gfh) / fh);
            vec2 cell = floor(cellp);
            vec2 lc = fract(cellp);
            float lit_share = 0.22 + 0.25 * h2(vec2(seed, 3.0), 1u);
            if (v >= gfh) {
                float win = band(lc.x, 0.5 - ww * 0.5, 0.5 + ww * 0.5, fw / sp) * band(lc.y, 0.22, 0.22 + wh, fw / fh);
                float frame = band(lc.x, 0.5 - ww * 0.5 - 0.05, 0.5 + ww * 0.5 + 0.05, fw / sp)
                            * band(lc.y, 0.19, 0.25 + wh, fw / fh);
                albedo = mix(albedo, style > 1.5 ? vec3(0.55) : vec3(0.18, 0.16, 0.14), frame);
                if (win > 0.5) {
                    cls = CLS_WINDOW;
                    albedo = vec3(0.03, 0.035, 0.04); spec = 0.35;
                    float r = h3(ivec3(cell, int(dot(n.xy, vec2(1.0, 7.0)) * 3.0)), seed + 17u);
                    if (NIGHT == 1 && r < lit_share) {
                        float curtain = 0.55 + 0.45 * step(0.35, lc.x - 0.5 + ww * 0.5 + 0.3 * h2(cell, seed + 4u));
                        vec3 tone = r < lit_share * 0.25 ? vec3(0.55, 0.68, 1.0) : vec3(1.0, 0.72, 0.42);
                        emit = tone * (0.25 + 0.5 * h2(cell, seed + 8u)) * curtain * EMIT;
                    }
                }
            } else if (shop > 0.5) {
                float glass = band(lc.x, 0.06, 0.94, fw / sp) * band(v, 0.35, gfh - 0.95, fw);
                float sign_band = band(v, gfh - 0.8, gfh - 0.15, fw);
                uint shop_id = uint(floor(u / (sp * 3.0))) + seed * 31u;
                float hs = h2(vec2(float(shop_id), 1.0), 5u);
                vec3 sign_col = hs < 0.25 ? vec3(0.45, 0.04, 0.03) : hs < 0.5 ? vec3(0.03, 0.08, 0.35)
                              : hs < 0.7 ? vec3(0.04, 0.25, 0.08) : hs < 0.85 ? vec3(0.6, 0.45, 0.05) : vec3(0.03);
                float letters = step(0.45, h2(vec2(u / 0.22, floor(v / 0.25)), shop_id))
                              * band(v, gfh - 0.68, gfh - 0.27, fw);
                albedo = mix(albedo, sign_col * (1.0 + 2.0 * letters), sign_band);
                if (glass > 0.5) {
                    cls = CLS_WINDOW; albedo = vec3(0.04, 0.045, 0.05); spec = 0.3;
                    if (NIGHT == 1 && hs > 0.3)
                        emit = vec3(1.0, 0.85, 0.65) * (0.3 + 0.3 * hs) * EMIT;
                }
                if (NIGHT == 1 && sign_band > 0.5 && h2(vec2(float(shop_id), 2.0), 6u) < 0.55)
                    emit += (sign_col + 0.1) * (1.0 + 3.0 * letters) * 1.2 * EMIT;
            } else {
                vec2 gc = vec2(u / sp, v / gfh);
                vec2 gl = fract(gc);
                bool door = h2(vec2(floor(gc.x), 9.0), seed) < 0.2;
                if (door) {
                    float d = band(gl.x, 0.28, 0.72, fw / sp) * band(v, 0.0, 2.2, fw);
                    albedo = mix(albedo, vec3(0.06, 0.04, 0.03), d);
                } else {
                    float win = band(gl.x, 0.5 - ww * 0.5, 0.5 + ww * 0.5, fw / sp) * band(v, 0.9, 0.9 + gfh * wh, fw);
                    if (win > 0.5) {
                        cls = CLS_WINDOW; albedo = vec3(0.03, 0.035, 0.04); spec = 0.35;
                        if (NIGHT == 1 && h2(floor(gc), seed + 21u) < lit_share)
                            emit = vec3(1.0, 0.75, 0.45) * 0.35 * EMIT;
                    }
                }
            }
        }
    }
#elif MATERIAL == MAT_FOLIAGE
    {
        float leaf = fbm3(v_pos, 1.6, fwp, seed);
        albedo = v_a.rgb * clamp(1.0 + 1.8 * leaf, 0.25, 2.0);
    }
#elif MATERIAL == MAT_PLAIN
    {
        albedo = v_a.rgb * (1.0 + v_a.w * 2.0 * fbm3(v_pos, 3.0, fwp, 5u));
    }
#elif MATERIAL == MAT_SIGN
    {
        vec2 fnrm = v_b.yz;
        albedo = vec3(0.3);
        if (dot(n.xy, fnrm) > 0.9) {
            vec3 q = v_pos - v_a.xyz;
            vec2 l = vec2(dot(q.xy, vec2(-fnrm.y, fnrm.x)), q.z) / v_b.w;
            float r = length(l);
            int kind = int(v_b.x + 0.5);
            vec3 red = vec3(0.5, 0.03, 0.03), white = vec3(0.75), blue = vec3(0.03, 0.1, 0.45);
            if (kind == 0) {         // speed limit: red ring, white disc, black digits
                bool digit = abs(l.x) < 0.3 && abs(l.y) < 0.3 && fract(l.x * 3.0) < 0.5;
                albedo = r < 0.72 ? (digit ? vec3(0.05) : white) : r < 0.98 ? red : albedo;
            } else if (kind == 1) {  // mandatory direction: white arrow on blue
                bool shaft = abs(l.x) < 0.12 && l.y < 0.4 && l.y > -0.6;
                bool head = l.y > 0.1 && abs(l.x) < 0.45 - (l.y - 0.1);
                albedo = r < 0.98 ? (shaft || head ? white : blue) : albedo;
            } else if (kind == 2) {  // warning triangle
                float t = max(abs(l.x) * 1.732 + l.y, -l.y);
                albedo = t < 0.5 ? white : t < 0.85 ? red : albedo;
            } else {                 // parking: white P on blue
                bool p = abs(l.x) < 0.3 && l.y > -0.55 && l.y < 0.55 && !(l.x > -0.1 && l.y < 0.1 && l.y > -0.55);
                albedo = p ? white : blue;
            }
            spec = 0.1;
        }
    }
#elif MATERIAL == MAT_EMITTER
    {
        albedo = v_a.rgb;
        if (NIGHT == 1 && v_b.w > 0.5) emit = v_b.rgb;
    }
#elif MATERIAL == MAT_CAR
    {
        albedo = v_a.rgb; spec = 0.25;
        if (v_b.x > 0.5 && n.z < 0.5) {
            float glass = band(uv.y, 0.03, 0.42, fw);
            albedo = mix(albedo, vec3(0.02, 0.025, 0.03), glass); spec = mix(0.25, 0.45, glass);
        }
    }
#endif

    vec3 hl;
    vec3 e = light(v_pos, n, view, spec, hl);
    vec3 rad = albedo * e + emit;
    if (spec > 0.0) {
        vec3 r = reflect(-view, n);
        float fres = 0.04 + 0.96 * pow5(1.0 - max(dot(n, view), 0.0));
        rad += spec * fres * (sky_radiance(r) + hl);
    }
    o_rad = vec4(rad, 1.0);
    o_aux = vec2(v_z, float(cls));
}
"""

SKY_VS = """
#version 330
in vec2 in_xy;
out vec2 v_xy;
void main() { v_xy = in_xy; gl_Position = vec4(in_xy, 1.0, 1.0); }
"""

_SKY_FS = """
in vec2 v_xy;
uniform mat4 u_inv_viewproj;
layout(location = 0) out vec4 o_rad;
layout(location = 1) out vec2 o_aux;
void main() {
    vec4 a = u_inv_viewproj * vec4(v_xy, -1.0, 1.0);
    vec4 b = u_inv_viewproj * vec4(v_xy, 1.0, 1.0);
    vec3 d = normalize(b.xyz / b.w - a.xyz / a.w);
    o_rad = vec4(sky_radiance(d), 1.0);
    o_aux = vec2(0.0, float(CLS_SKY));
}
"""



def _header(night: bool, material: int = -1) -> str:
    return f"#version 330\n#define NIGHT {int(night)}\n#define MATERIAL {material}\n" + _DEFINES + _COMMON


def main_fs(material: int, night: bool) -> str:
    """The main pass's fragment shader for one material by day or by night."""
    return _header(night, material) + _MAIN_FS


def sky_fs(night: bool) -> str:
    return _header(night) + _SKY_FS


SHADOW_VS = """
#version 330
in vec3 in_pos;
uniform mat4 u_mvp;
void main() { gl_Position = u_mvp * vec4(in_pos, 1.0); }
"""

SHADOW_FS = """
#version 330
void main() { }
"""
