// Copies the offscreen scene into egui's render pass (one triangle over the viewport).

@group(0) @binding(0) var blit_texture: texture_2d<f32>;

struct BlitOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
};

@vertex
fn vs_blit(@builtin(vertex_index) i: u32) -> BlitOut {
    // One triangle covering the viewport.
    let xy = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u));
    var out: BlitOut;
    out.clip = vec4<f32>(xy * 2.0 - 1.0, 0.0, 1.0);
    out.uv = vec2<f32>(xy.x, 1.0 - xy.y);
    return out;
}

@fragment
fn fs_blit(in: BlitOut) -> @location(0) vec4<f32> {
    // The image has the viewport's size, or a fraction of it: each pixel loads the texel it
    // falls in, with no filtering (a software rasteriser pays for every filtered sample).
    let size = vec2<i32>(textureDimensions(blit_texture));
    let texel = min(vec2<i32>(in.uv * vec2<f32>(size)), size - vec2<i32>(1));
    return textureLoad(blit_texture, texel, 0);
}
