// Shared WGSL of btvol's GPU renderer: the frame uniforms, tetrahedron indexing on
// the ordinate lattice, Bezier tetrahedron blossoms, the cubic root finder and
// shading. Every stage is compiled as `common.wgsl` followed by the stage's file.
// Each function here has a CPU twin in src/render/gpu/twin.rs or in the CPU renderer.

struct Frame {
    eye: vec4<f32>,
    right: vec4<f32>,
    up: vec4<f32>,
    forward: vec4<f32>,
    // x: 0 orthographic, 1 perspective; y, z: half width and height of the view
    // (world units, or tangents for perspective); w: refinement (cubes per voxel).
    proj: vec4<f32>,
    // width, height (pixels), near, far (ray distances bounding the volume).
    viewport: vec4<f32>,
    // xyz: world origin; w: depth-peeling epsilon (ray distance).
    origin: vec4<f32>,
    // xyz: world spacing; w: 1 when ordinates are packed f16 pairs.
    spacing: vec4<f32>,
    // xyz: cubes per axis; w: number of iso levels.
    cubes: vec4<u32>,
    iso: vec4<f32>,
    // rgb and opacity per level.
    colors: array<vec4<f32>, 4>,
    // ambient, diffuse, specular, shininess.
    shading: vec4<f32>,
    background: vec4<f32>,
    view_proj: mat4x4<f32>,
    // Shading normals from the kernel reconstruction (src/reconstruction.rs): the
    // profile's constants; padded samples per x, y, the padding (kernel radius) and the
    // profile kind (0: none, use the BT gradient; 1 tent, 2 Mitchell-Netravali (b, c),
    // 3 Gaussian (sigma, radius, tail, norm), 4 Lanczos (a)); the largest sample index
    // per axis.
    recon: vec4<f32>,
    recon_dims: vec4<u32>,
    recon_max: vec4<f32>,
}

// One chunk of the GPU's cube pool: the 4^3 ordinates of each of its cubes in a block
// of its own (block b's point o at 64 b + o.x + 4 o.y + 16 o.z) and, per block, the
// cube's index and range; tetrahedron ids count 6 per block.
struct Chunk {
    blocks: u32,
    // First padded sample plane (z) in the chunk's samples buffer.
    samples_first: u32,
    pad0: u32,
    pad1: u32,
}

// Index of lattice point `o` (0..3 per axis) of block `b` in a chunk's ordinates.
fn block_point(b: u32, o: vec3<u32>) -> u32 {
    return 64u * b + o.x + 4u * (o.y + 4u * o.z);
}

// Accumulated opacity at which a pixel stops (the CPU renderer's OPAQUE).
const OPAQUE: f32 = 0.9999;
// "No surface" distance.
const FAR_AWAY: f32 = 3.0e38;

const KUHN = array<vec3<u32>, 6>(
    vec3<u32>(0u, 1u, 2u), vec3<u32>(0u, 2u, 1u), vec3<u32>(1u, 0u, 2u),
    vec3<u32>(1u, 2u, 0u), vec3<u32>(2u, 0u, 1u), vec3<u32>(2u, 1u, 0u));
const MULTI = array<vec4<u32>, 20>(vec4<u32>(3u, 0u, 0u, 0u), vec4<u32>(2u, 1u, 0u, 0u), vec4<u32>(2u, 0u, 1u, 0u), vec4<u32>(2u, 0u, 0u, 1u), vec4<u32>(1u, 2u, 0u, 0u), vec4<u32>(1u, 1u, 1u, 0u), vec4<u32>(1u, 1u, 0u, 1u), vec4<u32>(1u, 0u, 2u, 0u), vec4<u32>(1u, 0u, 1u, 1u), vec4<u32>(1u, 0u, 0u, 2u), vec4<u32>(0u, 3u, 0u, 0u), vec4<u32>(0u, 2u, 1u, 0u), vec4<u32>(0u, 2u, 0u, 1u), vec4<u32>(0u, 1u, 2u, 0u), vec4<u32>(0u, 1u, 1u, 1u), vec4<u32>(0u, 1u, 0u, 2u), vec4<u32>(0u, 0u, 3u, 0u), vec4<u32>(0u, 0u, 2u, 1u), vec4<u32>(0u, 0u, 1u, 2u), vec4<u32>(0u, 0u, 0u, 3u));
const QUAD_UP = array<vec4<u32>, 10>(vec4<u32>(0u, 1u, 2u, 3u), vec4<u32>(1u, 4u, 5u, 6u), vec4<u32>(2u, 5u, 7u, 8u), vec4<u32>(3u, 6u, 8u, 9u), vec4<u32>(4u, 10u, 11u, 12u), vec4<u32>(5u, 11u, 13u, 14u), vec4<u32>(6u, 12u, 14u, 15u), vec4<u32>(7u, 13u, 16u, 17u), vec4<u32>(8u, 14u, 17u, 18u), vec4<u32>(9u, 15u, 18u, 19u));
const LIN_UP = array<vec4<u32>, 4>(vec4<u32>(0u, 1u, 2u, 3u), vec4<u32>(1u, 4u, 5u, 6u), vec4<u32>(2u, 5u, 7u, 8u), vec4<u32>(3u, 6u, 8u, 9u));

// Cube coordinates of a cube index (x fastest).
fn cube_of(ci: u32, cubes: vec3<u32>) -> vec3<u32> {
    return vec3<u32>(ci % cubes.x, (ci / cubes.x) % cubes.y, ci / (cubes.x * cubes.y));
}

// Lattice offset (0..3 per axis) of coefficient `a` of Kuhn tetrahedron `h`.
fn tet_offset(h: u32, a: u32) -> vec3<u32> {
    let s = KUHN[h];
    let m = MULTI[a];
    var o = vec3<u32>(m.w, m.w, m.w);
    o[s.x] += m.y + m.z;
    o[s.y] += m.z;
    return o;
}

// Vertex `k` (0..3) of Kuhn tetrahedron `h` in the unit cube.
fn tet_vertex(h: u32, k: u32) -> vec3<f32> {
    let s = KUHN[h];
    var v = vec3<f32>(0.0);
    if (k >= 1u) { v[s.x] = 1.0; }
    if (k >= 2u) { v[s.y] = 1.0; }
    if (k >= 3u) { v[s.z] = 1.0; }
    return v;
}

// Barycentric coordinates of fractional point `f` in tetrahedron `h`.
fn barycentric(f: vec3<f32>, h: u32) -> vec4<f32> {
    let s = KUHN[h];
    return vec4<f32>(1.0 - f[s.x], f[s.x] - f[s.y], f[s.y] - f[s.z], f[s.z]);
}

// One de Casteljau step from degree 3 to degree 2 at barycentric point p.
fn reduce3(b: ptr<function, array<f32, 20>>, p: vec4<f32>) -> array<f32, 10> {
    var q: array<f32, 10>;
    for (var i = 0u; i < 10u; i++) {
        let u = QUAD_UP[i];
        q[i] = p.x * (*b)[u.x] + p.y * (*b)[u.y] + p.z * (*b)[u.z] + p.w * (*b)[u.w];
    }
    return q;
}

// One de Casteljau step from degree 2 to degree 1.
fn reduce2(q: ptr<function, array<f32, 10>>, p: vec4<f32>) -> vec4<f32> {
    var l: vec4<f32>;
    for (var i = 0u; i < 4u; i++) {
        let u = LIN_UP[i];
        l[i] = p.x * (*q)[u.x] + p.y * (*q)[u.y] + p.z * (*q)[u.z] + p.w * (*q)[u.w];
    }
    return l;
}

// Bernstein coefficients on [0, 1] of the cubic along the segment a -> b.
fn restrict_to_segment(b: ptr<function, array<f32, 20>>, a: vec4<f32>, e: vec4<f32>) -> vec4<f32> {
    var qa = reduce3(b, a);
    var qb = reduce3(b, e);
    let laa = reduce2(&qa, a);
    let lab = reduce2(&qa, e);
    let lbb = reduce2(&qb, e);
    return vec4<f32>(dot(laa, a), dot(laa, e), dot(lab, e), dot(lbb, e));
}

// Gradient (cube units) of tetrahedron h at barycentric point l.
fn tet_gradient(b: ptr<function, array<f32, 20>>, h: u32, l: vec4<f32>) -> vec3<f32> {
    var q = reduce3(b, l);
    let d = 3.0 * reduce2(&q, l);
    let s = KUHN[h];
    var g = vec3<f32>(0.0);
    g[s.x] = d.y - d.x;
    g[s.y] = d.z - d.y;
    g[s.z] = d.w - d.z;
    return g;
}

fn cubic_eval(c: vec4<f32>, t: f32) -> f32 {
    let u = 1.0 - t;
    let b01 = u * c.x + t * c.y;
    let b12 = u * c.y + t * c.z;
    let b23 = u * c.z + t * c.w;
    return u * (u * b01 + t * b12) + t * (u * b12 + t * b23);
}

fn cubic_derivative(c: vec4<f32>, t: f32) -> f32 {
    let u = 1.0 - t;
    return 3.0 * (u * u * (c.y - c.x) + 2.0 * u * t * (c.z - c.y) + t * t * (c.w - c.z));
}

// The root of c in [lo, hi], where c(lo) and c(hi) have opposite signs: Newton steps
// kept inside the shrinking bracket, bisection when a step leaves it.
fn bracketed_root(c: vec4<f32>, lo_in: f32, hi_in: f32) -> f32 {
    var lo = lo_in;
    var hi = hi_in;
    let rising = cubic_eval(c, hi) > 0.0;
    var t = 0.5 * (lo + hi);
    for (var i = 0; i < 40; i++) {
        let f = cubic_eval(c, t);
        if (f == 0.0) { return t; }
        if ((f > 0.0) == rising) { hi = t; } else { lo = t; }
        let d = cubic_derivative(c, t);
        var next = t - f / d;
        if (!(next > lo && next < hi)) { next = 0.5 * (lo + hi); }
        if (abs(next - t) <= 1e-7 * max(1.0, abs(t)) || hi - lo <= 1e-7) { return next; }
        t = next;
    }
    return t;
}

// Roots of the Bernstein cubic c in [0, 1], ascending (at most 3), written to `out`;
// returns how many. The cubic is split at its critical points into monotonic pieces,
// each solved by a bracketed Newton iteration; a critical point where |c| is within
// `1e-6` of the coefficient scale counts as a (touching) root.
fn cubic_roots(c: vec4<f32>, out: ptr<function, array<f32, 3>>) -> u32 {
    var n = 0u;
    let lo_c = min(min(c.x, c.y), min(c.z, c.w));
    let hi_c = max(max(c.x, c.y), max(c.z, c.w));
    if (lo_c > 0.0 || hi_c < 0.0) { return 0u; }
    let tol = 1e-6 * max(abs(lo_c), abs(hi_c));
    // Critical points: roots of the derivative's quadratic a t^2 + b t + cc.
    let q0 = c.y - c.x;
    let q1 = c.z - c.y;
    let q2 = c.w - c.z;
    let a = q0 - 2.0 * q1 + q2;
    let b = 2.0 * (q1 - q0);
    let cc = q0;
    var cuts = array<f32, 4>(0.0, 2.0, 2.0, 1.0);
    var nc = 1u;
    if (abs(a) > 1e-12 * (abs(b) + abs(cc))) {
        let disc = b * b - 4.0 * a * cc;
        if (disc >= 0.0) {
            let sq = sqrt(disc);
            let r0 = (-b - sq) / (2.0 * a);
            let r1 = (-b + sq) / (2.0 * a);
            let lo = min(r0, r1);
            let hi = max(r0, r1);
            if (lo > 0.0 && lo < 1.0) { cuts[nc] = lo; nc++; }
            if (hi > 0.0 && hi < 1.0 && hi > cuts[nc - 1u]) { cuts[nc] = hi; nc++; }
        }
    } else if (b != 0.0) {
        let r = -cc / b;
        if (r > 0.0 && r < 1.0) { cuts[nc] = r; nc++; }
    }
    cuts[nc] = 1.0;
    var t0 = 0.0;
    var f0 = c.x;
    if (f0 == 0.0) { (*out)[n] = 0.0; n++; }
    for (var i = 1u; i <= nc; i++) {
        let t1 = cuts[i];
        let f1 = cubic_eval(c, t1);
        if ((f0 < 0.0 && f1 > 0.0) || (f0 > 0.0 && f1 < 0.0)) {
            if (n < 3u) { (*out)[n] = bracketed_root(c, t0, t1); n++; }
        } else if (f1 == 0.0 || (i < nc && abs(f1) <= tol)) {
            // A zero at a piece end, or a touch at a critical point.
            if (n < 3u && (n == 0u || t1 > (*out)[n - 1u] + 1e-6)) { (*out)[n] = t1; n++; }
        }
        t0 = t1;
        f0 = f1;
    }
    return n;
}

// Blinn-Phong with a headlight, two-sided (the CPU renderer's `shade`).
fn shade(gradient: vec3<f32>, dir: vec3<f32>, color: vec3<f32>, s: vec4<f32>) -> vec3<f32> {
    var n = normalize(gradient);
    if (dot(n, dir) > 0.0) { n = -n; }
    let ndl = max(-dot(n, dir), 0.0);
    var spec = 0.0;
    if (ndl > 0.0) { spec = pow(ndl, s.w); }
    let k = s.x + s.y * ndl;
    return min(color * k + vec3<f32>(s.z * spec), vec3<f32>(1.0));
}

// The pixel ray through framebuffer point `px` (the CPU Camera::ray).
fn camera_ray(f: Frame, px: vec2<f32>, origin: ptr<function, vec3<f32>>, dir: ptr<function, vec3<f32>>) {
    let nx = 2.0 * px.x / f.viewport.x - 1.0;
    let ny = 1.0 - 2.0 * px.y / f.viewport.y;
    if (f.proj.x < 0.5) {
        *origin = f.eye.xyz + f.right.xyz * (nx * f.proj.y) + f.up.xyz * (ny * f.proj.z);
        *dir = f.forward.xyz;
    } else {
        *origin = f.eye.xyz;
        *dir = normalize(f.forward.xyz + f.right.xyz * (nx * f.proj.y) + f.up.xyz * (ny * f.proj.z));
    }
}

// `sinc(x) = sin(pi x) / (pi x)` and its derivative (the CPU's sinc_and_derivative).
fn sinc_and_derivative(x: f32) -> vec2<f32> {
    let pi = 3.14159265358979;
    if (abs(x) < 1e-4) {
        return vec2<f32>(1.0 - pi * pi * x * x / 6.0, -pi * pi * x / 3.0);
    }
    let px = pi * x;
    let s = sin(px) / px;
    return vec2<f32>(s, (cos(px) - s) / x);
}

// Value and derivative of the reconstruction's 1D profile at x (the CPU's Profile::eval).
fn profile_eval(kind: u32, c: vec4<f32>, x: f32) -> vec2<f32> {
    let a = abs(x);
    let sign = select(1.0, -1.0, x < 0.0);
    var r = vec2<f32>(0.0);
    if (kind == 1u) {
        if (a < 1.0) { r = vec2<f32>(1.0 - a, -1.0); }
    } else if (kind == 2u) {
        let b = c.x;
        let cc = c.y;
        if (a < 1.0) {
            let p3 = 12.0 - 9.0 * b - 6.0 * cc;
            let p2 = -18.0 + 12.0 * b + 6.0 * cc;
            let p0 = 6.0 - 2.0 * b;
            r = vec2<f32>((p3 * a * a * a + p2 * a * a + p0) / 6.0, (3.0 * p3 * a * a + 2.0 * p2 * a) / 6.0);
        } else if (a < 2.0) {
            let p3 = -b - 6.0 * cc;
            let p2 = 6.0 * b + 30.0 * cc;
            let p1 = -12.0 * b - 48.0 * cc;
            let p0 = 8.0 * b + 24.0 * cc;
            r = vec2<f32>((p3 * a * a * a + p2 * a * a + p1 * a + p0) / 6.0, (3.0 * p3 * a * a + 2.0 * p2 * a + p1) / 6.0);
        }
    } else if (kind == 3u) {
        if (a < c.y) {
            let g = exp(-a * a / (2.0 * c.x * c.x));
            r = vec2<f32>(max(g - c.z, 0.0) / c.w, -a / (c.x * c.x) * g / c.w);
        }
    } else if (kind == 4u) {
        if (a < c.x) {
            let s1 = sinc_and_derivative(a);
            let s2 = sinc_and_derivative(a / c.x);
            r = vec2<f32>(s1.x * s2.x, s1.y * s2.x + s1.x * s2.y / c.x);
        }
    }
    return vec2<f32>(r.x, sign * r.y);
}
