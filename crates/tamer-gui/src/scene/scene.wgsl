// The training scene: lit (or flat) triangles into an offscreen target, then a blit of that
// target into egui's render pass.

struct Uniforms {
    view_proj: mat4x4<f32>,
    // xyz: unit direction towards the light; w: unused. The output is linear: the target
    // is an sRGB view that encodes it.
    light: vec4<f32>,
};

@group(0) @binding(0) var<uniform> u: Uniforms;

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) color: vec4<f32>,
};

// Lit per vertex: the meshes are flat-faced boxes, cylinders and spheres whose normals
// vary little across a triangle, and a software rasteriser (lavapipe) pays for every
// instruction of the fragment shader at every pixel.
@vertex
fn vs_mesh(@location(0) position: vec3<f32>, @location(1) normal: vec3<f32>,
           @location(2) color: vec4<f32>) -> VsOut {
    var out: VsOut;
    out.clip = u.view_proj * vec4<f32>(position, 1.0);
    var rgb = color.rgb;
    let len = length(normal);
    if (len > 0.5) {
        let n = normal / len;
        // Half-Lambert diffuse plus a sky ambient, so faces turned away still read.
        let diffuse = max(dot(n, u.light.xyz), 0.0);
        let ambient = 0.35 + 0.15 * n.z;
        rgb = rgb * (ambient + 0.75 * diffuse);
    }
    out.color = vec4<f32>(rgb, color.a);
    return out;
}

@fragment
fn fs_mesh(in: VsOut) -> @location(0) vec4<f32> {
    return in.color;
}
