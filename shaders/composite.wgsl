// Compositing passes over the pixel grid: `accumulate` adds one depth-peeling layer
// front to back (the CPU renderer's compositing) and counts pixels that may still
// see more surfaces; `resolve` blends the background and packs RGBA8.

@group(0) @binding(0) var<uniform> frame: Frame;
@group(0) @binding(1) var layer_color: texture_2d<f32>;
@group(0) @binding(2) var layer_t: texture_2d<f32>;
@group(0) @binding(3) var<storage, read_write> accum: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> depth: array<f32>;
@group(0) @binding(5) var<storage, read_write> counters: array<atomic<u32>, 4>;
@group(0) @binding(6) var<storage, read_write> rgba: array<u32>;

@compute @workgroup_size(8, 8)
fn accumulate(@builtin(global_invocation_id) gid: vec3<u32>) {
    let w = u32(frame.viewport.x);
    if (gid.x >= w || gid.y >= u32(frame.viewport.y)) { return; }
    let i = gid.x + gid.y * w;
    let t = textureLoad(layer_t, vec2<i32>(gid.xy), 0).x;
    if (t >= FAR_AWAY) { return; }
    var acc = accum[i];
    if (acc.w >= OPAQUE) { return; }
    let c = textureLoad(layer_color, vec2<i32>(gid.xy), 0);
    let wt = (1.0 - acc.w) * c.w;
    acc = vec4<f32>(acc.xyz + wt * c.xyz, acc.w + wt);
    accum[i] = acc;
    if (depth[i] >= FAR_AWAY) { depth[i] = t; }
    if (acc.w < OPAQUE) { atomicAdd(&counters[0], 1u); }
}

@compute @workgroup_size(8, 8)
fn resolve(@builtin(global_invocation_id) gid: vec3<u32>) {
    let w = u32(frame.viewport.x);
    if (gid.x >= w || gid.y >= u32(frame.viewport.y)) { return; }
    let i = gid.x + gid.y * w;
    let acc = accum[i];
    let bg = frame.background;
    let c = vec4<f32>(acc.xyz + (1.0 - acc.w) * bg.xyz, acc.w + (1.0 - acc.w) * bg.w);
    let q = vec4<u32>(clamp(round(c * 255.0), vec4<f32>(0.0), vec4<f32>(255.0)));
    rgba[i] = q.x | (q.y << 8u) | (q.z << 16u) | (q.w << 24u);
}
