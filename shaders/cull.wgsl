// Culling pass: one invocation per block of a chunk of the cube pool (one dispatch per
// chunk). A block whose cube's range (the range of its 64 ordinates) holds no iso level
// is dropped after one read: the pool keeps the cubes of earlier levels too. In the
// others each of the 6 tetrahedra survives when the range of its 20 coefficients (the
// convex hull bound of its values) contains an iso level; survivors are compacted into
// the chunk's `survivors` and counted straight into the instance_count of its indirect
// draw.

@group(0) @binding(0) var<uniform> frame: Frame;
@group(0) @binding(1) var<storage, read> ordinates: array<u32>;
@group(0) @binding(2) var<storage, read_write> survivors: array<u32>;
// vertex_count, instance_count, first_vertex, first_instance
@group(0) @binding(3) var<storage, read_write> draw_args: array<atomic<u32>, 4>;
@group(0) @binding(4) var<uniform> chunk: Chunk;
// Per block: its cube's index (x fastest), min and max ordinate (f32 bits).
@group(0) @binding(5) var<storage, read> blocks: array<u32>;

fn ordinate(i: u32) -> f32 {
    if (frame.spacing.w > 0.5) {
        let v = unpack2x16float(ordinates[i >> 1u]);
        return select(v.x, v.y, (i & 1u) == 1u);
    }
    return bitcast<f32>(ordinates[i]);
}

// Whether [lo, hi] contains one of the frame's iso levels.
fn holds_level(lo: f32, hi: f32) -> bool {
    var keep = false;
    for (var k = 0u; k < frame.cubes.w; k++) {
        let t = frame.iso[k];
        keep = keep || (lo <= t && t <= hi);
    }
    return keep;
}

@compute @workgroup_size(256)
fn cull(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let b = gid.x + gid.y * nwg.x * 256u;
    if (b >= chunk.blocks) { return; }
    if (!holds_level(bitcast<f32>(blocks[3u * b + 1u]), bitcast<f32>(blocks[3u * b + 2u]))) { return; }
    for (var h = 0u; h < 6u; h++) {
        var lo = 3.0e38;
        var hi = -3.0e38;
        for (var a = 0u; a < 20u; a++) {
            let v = ordinate(block_point(b, tet_offset(h, a)));
            lo = min(lo, v);
            hi = max(hi, v);
        }
        if (holds_level(lo, hi)) {
            let slot = atomicAdd(&draw_args[1], 1u);
            survivors[slot] = 6u * b + h;
        }
    }
}
