// Strand raster + front-to-back compositing, one work-item (work-group of one) per screen tile.
//
// Inputs are prepared on the host (nodes/render/_strands.py): per vertex its pixel position,
// camera depth, projected width in pixels and shaded linear colour; per tile the start
// vertices of the segments that touch it, in global front-to-back order. Each tile walks
// its list and, for each segment, the pixels along the segment's major axis (one column or
// row per integer coordinate, half-open in the segment parameter so joints are covered
// once) and across it the pixels whose box overlaps the strand's band: coverage is that
// overlap, so a strand thinner than a pixel leaves exactly its width in "ink". Pixels
// composite front to back: C += T a c, T *= 1 - a, and a tile stops when all its pixels
// are opaque (T <= T_MIN). No atomics: the result is deterministic.
//
// Must match _composite_numpy in _strands.py operation for operation.

#pragma OPENCL FP_CONTRACT OFF

typedef struct {
    float u, v, z, w;     // pixel position, camera z (mm), projected width (px)
} vertex_t;

__kernel void composite_tiles(
    __global const float4 *geo,        // per vertex (u, v, z, width_px)
    __global const float4 *color,      // per vertex (r, g, b, unused), linear
    __global const int *tile_start,    // ntiles + 1 offsets into items
    __global const int *items,         // segment start vertices, front to back per tile
    __global const float *head_depth,  // H x W camera z of the head, INFINITY where none
    __global float4 *out,              // H x W (r, g, b, T)
    const int width, const int height, const int tiles_x, const int tile_size,
    const float opacity, const float depth_bias, const float profile, const float t_min)
{
    const int tile = get_global_id(0);
    const int x0 = (tile % tiles_x) * tile_size;
    const int y0 = (tile / tiles_x) * tile_size;
    const int x1 = min(x0 + tile_size, width);   // exclusive
    const int y1 = min(y0 + tile_size, height);

    for (int y = y0; y < y1; ++y)
        for (int x = x0; x < x1; ++x)
            out[y * width + x] = (float4)(0.0f, 0.0f, 0.0f, 1.0f);
    int live = (x1 - x0) * (y1 - y0);

    const int end = tile_start[tile + 1];
    for (int k = tile_start[tile]; k < end && live > 0; ++k) {
        const int i = items[k];
        const float4 ga = geo[i], gb = geo[i + 1];
        const float4 ca = color[i], cb = color[i + 1];
        const float dx = gb.x - ga.x, dy = gb.y - ga.y;
        const int xmajor = fabs(dx) >= fabs(dy);
        // along the major axis a, across it b
        const float a0 = xmajor ? ga.x : ga.y, da = xmajor ? dx : dy;
        const float b0 = xmajor ? ga.y : ga.x, db = xmajor ? dy : dx;
        if (da == 0.0f) continue;
        const float stretch = sqrt(dx * dx + dy * dy) / fabs(da);
        const int alo = xmajor ? x0 : y0, ahi = xmajor ? x1 : y1;  // tile range on a (exclusive hi)
        const int blo = xmajor ? y0 : x0, bhi = xmajor ? y1 : x1;
        const int as = max((int)ceil(fmin(a0, a0 + da)), alo);
        const int ae = min((int)floor(fmax(a0, a0 + da)), ahi - 1);
        for (int a = as; a <= ae; ++a) {
            const float t = ((float)a - a0) / da;
            if (!(t >= 0.0f && t < 1.0f)) continue;
            const float bc = b0 + t * db;
            const float wpx = ga.w + t * (gb.w - ga.w);
            const float hw = 0.5f * wpx * stretch;      // half band width across the major axis
            const float z = ga.z + t * (gb.z - ga.z);
            const int bs = max((int)ceil(bc - hw - 0.5f), blo);
            const int be = min((int)floor(bc + hw + 0.5f), bhi - 1);
            for (int b = bs; b <= be; ++b) {
                const float cov = fmin((float)b + 0.5f, bc + hw) - fmax((float)b - 0.5f, bc - hw);
                if (!(cov > 0.0f)) continue;
                const int x = xmajor ? a : b, y = xmajor ? b : a;
                const int p = y * width + x;
                float4 o = out[p];
                if (o.w <= t_min) continue;
                if (z > head_depth[p] + depth_bias) continue;
                const float alpha = opacity * fmin(cov, 1.0f);
                // tube profile: wide strands darken toward their silhouette
                const float s = ((float)b - bc) / fmax(hw, 0.5f);
                const float shade = 1.0f - profile * clamp(wpx - 1.0f, 0.0f, 1.0f) * fmin(s * s, 1.0f);
                const float wt = o.w * alpha * shade;
                o.x += wt * (ca.x + t * (cb.x - ca.x));
                o.y += wt * (ca.y + t * (cb.y - ca.y));
                o.z += wt * (ca.z + t * (cb.z - ca.z));
                o.w *= 1.0f - alpha;
                if (o.w <= t_min) --live;
                out[p] = o;
            }
        }
    }
}
