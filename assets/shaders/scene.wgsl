// Ellipses and force-network lines of one scene, instanced over a unit quad.
// World coordinates (x, y) map to clip space by clip = world * scale + offset; `pixel` is the
// size of one pixel in world units (for anti-aliasing and outline widths).

struct Globals {
    scale: vec2<f32>,
    offset: vec2<f32>,
    pixel: f32,
    outline_px: f32,
    // 1: the target is not sRGB, so encode the output here.
    encode_srgb: f32,
    _pad: f32,
};

@group(0) @binding(0) var<uniform> g: Globals;

fn encode(rgb: vec3<f32>) -> vec3<f32> {
    if (g.encode_srgb < 0.5) {
        return rgb;
    }
    let c = clamp(rgb, vec3<f32>(0.0), vec3<f32>(1.0));
    let lo = c * 12.92;
    let hi = 1.055 * pow(c, vec3<f32>(1.0 / 2.4)) - 0.055;
    return select(hi, lo, c <= vec3<f32>(0.0031308));
}

struct EllipseIn {
    @location(0) center: vec2<f32>,
    @location(1) axes: vec2<f32>,
    @location(2) dir: vec2<f32>,
    @location(3) color: vec4<f32>,
};

struct EllipseOut {
    @builtin(position) pos: vec4<f32>,
    @location(0) local: vec2<f32>,
    @location(1) axes: vec2<f32>,
    @location(2) color: vec4<f32>,
};

fn corner(vi: u32) -> vec2<f32> {
    // Triangle strip over the unit square: (-1,-1), (1,-1), (-1,1), (1,1).
    return vec2<f32>(f32(vi & 1u) * 2.0 - 1.0, f32((vi >> 1u) & 1u) * 2.0 - 1.0);
}

@vertex
fn vs_ellipse(@builtin(vertex_index) vi: u32, e: EllipseIn) -> EllipseOut {
    var out: EllipseOut;
    // Coverage ends half a pixel outside the edge; one pixel of margin holds it.
    let pad = 1.0 * g.pixel;
    let local = corner(vi) * (e.axes + vec2<f32>(pad, pad));
    let world = e.center + vec2<f32>(local.x * e.dir.x - local.y * e.dir.y, local.x * e.dir.y + local.y * e.dir.x);
    out.pos = vec4<f32>(world * g.scale + g.offset, 0.0, 1.0);
    out.local = local;
    out.axes = e.axes;
    out.color = e.color;
    return out;
}

@fragment
fn fs_ellipse(v: EllipseOut) -> @location(0) vec4<f32> {
    // Distance to the boundary to first order: f / |∇f| with f = |p/axes|² − 1.
    let q = v.local / v.axes;
    let f = dot(q, q) - 1.0;
    let grad = 2.0 * v.local / (v.axes * v.axes);
    let dist_px = f / max(length(grad), 1e-9) / g.pixel;
    let coverage = clamp(0.5 - dist_px, 0.0, 1.0);
    if (coverage <= 0.0) {
        discard;
    }
    // A thin darker outline just inside the edge.
    let inner = clamp(-dist_px - g.outline_px + 0.5, 0.0, 1.0);
    let outline = vec3<f32>(v.color.rgb * 0.25);
    let rgb = mix(outline, v.color.rgb, inner);
    return vec4<f32>(encode(rgb), v.color.a * coverage);
}

struct LineIn {
    @location(0) from_pt: vec2<f32>,
    @location(1) to_pt: vec2<f32>,
    @location(2) half_width: f32,
    @location(3) color: vec4<f32>,
};

struct LineOut {
    @builtin(position) pos: vec4<f32>,
    @location(0) across_px: f32,
    @location(1) half_px: f32,
    @location(2) color: vec4<f32>,
};

@vertex
fn vs_line(@builtin(vertex_index) vi: u32, l: LineIn) -> LineOut {
    var out: LineOut;
    let c = corner(vi);
    let d = l.to_pt - l.from_pt;
    let len = max(length(d), 1e-9);
    let t = d / len;
    let n = vec2<f32>(-t.y, t.x);
    let half = l.half_width + g.pixel;
    let along = select(l.from_pt, l.to_pt, c.x > 0.0);
    let world = along + n * (c.y * half);
    out.pos = vec4<f32>(world * g.scale + g.offset, 0.0, 1.0);
    out.across_px = c.y * half / g.pixel;
    out.half_px = l.half_width / g.pixel;
    out.color = l.color;
    return out;
}

@fragment
fn fs_line(v: LineOut) -> @location(0) vec4<f32> {
    let coverage = clamp(v.half_px + 0.5 - abs(v.across_px), 0.0, 1.0);
    return vec4<f32>(encode(v.color.rgb), v.color.a * coverage);
}
