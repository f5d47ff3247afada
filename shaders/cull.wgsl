// Culling pass: one invocation per tetrahedron of a slab (one dispatch per slab). A
// tetrahedron survives when the range of its 20 coefficients (the convex hull bound of
// its values) contains an iso level; survivors are compacted into the slab's
// `survivors` and counted straight into the instance_count of its indirect draw.

@group(0) @binding(0) var<uniform> frame: Frame;
@group(0) @binding(1) var<storage, read> ordinates: array<u32>;
@group(0) @binding(2) var<storage, read_write> survivors: array<u32>;
// vertex_count, instance_count, first_vertex, first_instance
@group(0) @binding(3) var<storage, read_write> draw_args: array<atomic<u32>, 4>;
@group(0) @binding(4) var<uniform> slab: Slab;

fn ordinate(i: u32) -> f32 {
    if (frame.spacing.w > 0.5) {
        let v = unpack2x16float(ordinates[i >> 1u]);
        return select(v.x, v.y, (i & 1u) == 1u);
    }
    return bitcast<f32>(ordinates[i]);
}

@compute @workgroup_size(256)
fn cull(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let id = gid.x + gid.y * nwg.x * 256u;
    if (id >= slab.tets) { return; }
    let h = id % 6u;
    // Cube and lattice coordinates relative to the slab.
    let c = cube_of(id / 6u, frame.cubes.xyz);
    let base = 3u * c;
    var lo = 3.0e38;
    var hi = -3.0e38;
    for (var a = 0u; a < 20u; a++) {
        let o = base + tet_offset(h, a);
        let v = ordinate(o.x + frame.points.x * (o.y + frame.points.y * o.z));
        lo = min(lo, v);
        hi = max(hi, v);
    }
    var keep = false;
    for (var k = 0u; k < frame.cubes.w; k++) {
        let t = frame.iso[k];
        keep = keep || (lo <= t && t <= hi);
    }
    if (keep) {
        let slot = atomicAdd(&draw_args[1], 1u);
        survivors[slot] = id;
    }
}
