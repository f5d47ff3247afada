// Render pass: each surviving tetrahedron is drawn as its 4 outward faces (12
// vertices), one indirect draw per chunk of the cube pool. The fragment shader forms the exact cubic along the pixel's ray inside
// the tetrahedron, finds its roots for every iso level, keeps the nearest one beyond
// the previous depth-peeling layer, shades it and writes its depth.

@group(0) @binding(0) var<uniform> frame: Frame;
@group(0) @binding(1) var<storage, read> ordinates: array<u32>;
@group(0) @binding(2) var<storage, read> survivors: array<u32>;
// Ray distance of the previous layer (-FAR_AWAY before the first).
@group(0) @binding(3) var prev_t: texture_2d<f32>;
// Accumulated colour and opacity per pixel (opaque pixels stop early).
@group(0) @binding(4) var<storage, read> accum: array<vec4<f32>>;
@group(0) @binding(5) var<uniform> chunk: Chunk;
// The padded sample planes of this chunk's shading normals (Frame.recon_dims).
@group(0) @binding(6) var<storage, read> samples: array<f32>;
// Per block: its cube's index (x fastest), min and max ordinate (the cull pass's).
@group(0) @binding(7) var<storage, read> blocks: array<u32>;

// Gradient (per voxel) of the kernel reconstruction at voxel point v, clamped into the
// sampled box (the CPU's Reconstruction::value_gradient_voxel).
fn recon_gradient(v_in: vec3<f32>) -> vec3<f32> {
    let kind = frame.recon_dims.w;
    let pad = i32(frame.recon_dims.z);
    let taps = 2 * pad;
    var first: vec3<i32>;
    var w: array<array<f32, 32>, 3>;
    var d: array<array<f32, 32>, 3>;
    for (var a = 0; a < 3; a++) {
        let x = clamp(v_in[a], 0.0, frame.recon_max[a]);
        let fl = i32(floor(x));
        // Padded index of the first tap, sample fl - pad + 1.
        first[a] = fl + 1;
        for (var k = 0; k < taps; k++) {
            let e = profile_eval(kind, frame.recon, x - f32(fl - pad + 1 + k));
            w[a][k] = e.x;
            d[a][k] = e.y;
        }
    }
    first.z -= i32(chunk.samples_first);
    let sx = i32(frame.recon_dims.x);
    let sy = i32(frame.recon_dims.y);
    var g = vec3<f32>(0.0);
    for (var kz = 0; kz < taps; kz++) {
        var fz = 0.0;
        var gxz = 0.0;
        var gyz = 0.0;
        for (var ky = 0; ky < taps; ky++) {
            let row = ((first.z + kz) * sy + first.y + ky) * sx + first.x;
            var s = 0.0;
            var ds = 0.0;
            for (var kx = 0; kx < taps; kx++) {
                let val = samples[row + kx];
                s += val * w[0][kx];
                ds += val * d[0][kx];
            }
            fz += s * w[1][ky];
            gxz += ds * w[1][ky];
            gyz += s * d[1][ky];
        }
        g += vec3<f32>(gxz * w[2][kz], gyz * w[2][kz], fz * d[2][kz]);
    }
    return g;
}

fn ordinate(i: u32) -> f32 {
    if (frame.spacing.w > 0.5) {
        let v = unpack2x16float(ordinates[i >> 1u]);
        return select(v.x, v.y, (i & 1u) == 1u);
    }
    return bitcast<f32>(ordinates[i]);
}

struct VsOut {
    @builtin(position) pos: vec4<f32>,
    @location(0) @interpolate(flat) tet: u32,
    @location(1) @interpolate(flat) cube: vec3<u32>,
}

// World position of cube-unit point p.
fn to_world(p: vec3<f32>) -> vec3<f32> {
    return frame.origin.xyz + frame.spacing.xyz * (p / frame.proj.w);
}

@vertex
fn vs_main(@builtin(vertex_index) vi: u32, @builtin(instance_index) ii: u32) -> VsOut {
    let id = survivors[ii];
    let h = id % 6u;
    let cu = cube_of(blocks[3u * (id / 6u)], frame.cubes.xyz);
    let c = vec3<f32>(cu);
    // Face `f` is opposite vertex `f`; order its corners so the face points outward.
    let face = vi / 3u;
    var corner = array<u32, 3>(0u, 0u, 0u);
    var n = 0u;
    for (var k = 0u; k < 4u; k++) {
        if (k != face) { corner[n] = k; n++; }
    }
    let a = to_world(c + tet_vertex(h, corner[0]));
    let b = to_world(c + tet_vertex(h, corner[1]));
    let d = to_world(c + tet_vertex(h, corner[2]));
    let opp = to_world(c + tet_vertex(h, face));
    // In a mirrored frame (right.w = 1) the projection reverses the winding.
    if ((dot(cross(b - a, d - a), opp - a) > 0.0) != (frame.right.w > 0.5)) {
        let t = corner[1];
        corner[1] = corner[2];
        corner[2] = t;
    }
    let p = to_world(c + tet_vertex(h, corner[vi % 3u]));
    var out: VsOut;
    out.pos = frame.view_proj * vec4<f32>(p, 1.0);
    out.tet = id;
    out.cube = cu;
    return out;
}

struct FsOut {
    @location(0) color: vec4<f32>,
    @location(1) t: f32,
    @builtin(frag_depth) depth: f32,
}

@fragment
fn fs_main(in: VsOut) -> FsOut {
    let pix = vec2<u32>(in.pos.xy);
    let pi = pix.x + pix.y * u32(frame.viewport.x);
    if (accum[pi].w >= OPAQUE) { discard; }
    let prev = textureLoad(prev_t, vec2<i32>(pix), 0).x;
    var ro: vec3<f32>;
    var rd: vec3<f32>;
    camera_ray(frame, in.pos.xy, &ro, &rd);
    let h = in.tet % 6u;
    let c = vec3<f32>(in.cube);
    let r = frame.proj.w;
    // Work relative to the point of the ray nearest the cube's centre, so the f32
    // arithmetic sees small numbers: t = t_c + s, f(s) = o + s d in local coordinates.
    let centre = frame.origin.xyz + frame.spacing.xyz * ((c + vec3<f32>(0.5)) / r);
    let t_c = dot(centre - ro, rd);
    let o = (ro + t_c * rd - frame.origin.xyz) / frame.spacing.xyz * r - c;
    let d = rd / frame.spacing.xyz * r;
    // Barycentric coordinates are affine along the ray: l(s) = l0 + s l1.
    let l0 = barycentric(o, h);
    let l1 = barycentric(d, h) - barycentric(vec3<f32>(0.0), h);
    // Inside where every coordinate >= 0; slightly widened so that a root on a shared
    // face is found by at least one of the two tetrahedra.
    let eps = 1e-5;
    var t_in = -3.0e38;
    var t_out = 3.0e38;
    for (var a = 0u; a < 4u; a++) {
        if (l1[a] > 0.0) {
            t_in = max(t_in, (-eps - l0[a]) / l1[a]);
        } else if (l1[a] < 0.0) {
            t_out = min(t_out, (-eps - l0[a]) / l1[a]);
        } else if (l0[a] < -eps) {
            discard;
        }
    }
    t_in = max(t_in, -t_c);
    if (!(t_in < t_out)) { discard; }
    var b: array<f32, 20>;
    let block = in.tet / 6u;
    for (var a = 0u; a < 20u; a++) {
        b[a] = ordinate(block_point(block, tet_offset(h, a)));
    }
    let la = l0 + t_in * l1;
    let lb = l0 + t_out * l1;
    var best = FAR_AWAY;
    var level = 0u;
    for (var k = 0u; k < frame.cubes.w; k++) {
        // Shift by the iso level before restricting: near the surface the shifted
        // coefficients are small, so f32 keeps more of their digits.
        var bs: array<f32, 20>;
        for (var a = 0u; a < 20u; a++) { bs[a] = b[a] - frame.iso[k]; }
        let cub = restrict_to_segment(&bs, la, lb);
        var roots: array<f32, 3>;
        let n = cubic_roots(cub, &roots);
        for (var i = 0u; i < n; i++) {
            let t = t_c + t_in + roots[i] * (t_out - t_in);
            if (t > prev + frame.origin.w && t < best) {
                best = t;
                level = k;
            }
        }
    }
    if (best >= FAR_AWAY) { discard; }
    var g = tet_gradient(&b, h, l0 + (best - t_c) * l1) * r / frame.spacing.xyz;
    if (frame.recon_dims.w != 0u) {
        // The hit in voxel units: the cube-local point plus the cube, over the refinement.
        g = recon_gradient((o + (best - t_c) * d + c) / r) / frame.spacing.xyz;
    }
    let col = frame.colors[level];
    var out: FsOut;
    out.color = vec4<f32>(shade(g, rd, col.xyz, frame.shading), col.w);
    out.t = best;
    out.depth = clamp((best - frame.viewport.z) / (frame.viewport.w - frame.viewport.z), 0.0, 1.0);
    return out;
}
