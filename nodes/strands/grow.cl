// Layered strand growth (paper §6.2, eq 8-10): one work-item per strand of one layer.
//
// The arithmetic mirrors the NumPy reference in _grow.py operation by operation, in float32,
// with contraction off and correctly rounded division and square root (build options), so
// both backends take the same discrete decisions (which voxel, which alpha).
#pragma OPENCL FP_CONTRACT OFF

#define IN_REGION 1
#define PASSABLE 3  // region or head: the normal phase may cross head voxels near the root
#define HAIR 4      // Omega_1, used or not
#define MAX_ALPHA 257

typedef struct {
    float ie, c0x, c0y, c0z;  // voxel of p: floor(p * ie + c0), ie = 1 / edge, c0 = 0.5 - origin * ie
    float cx, cy, cz, step;   // head centre, segment length d
    int nx, ny, nz, max_steps;
    int n_alpha, follow, n_strands, pad;
} GrowParams;

// Flat index of the voxel containing (x, y, z), or -1 outside the grid. For f >= 0 the
// truncating conversion is floor (and cheaper than calling floor).
inline int voxel_of(float x, float y, float z, __constant GrowParams *g) {
    float fi = x * g->ie + g->c0x;
    float fj = y * g->ie + g->c0y;
    float fk = z * g->ie + g->c0z;
    if (!(fi >= 0.0f && fi < (float)g->nx && fj >= 0.0f && fj < (float)g->ny && fk >= 0.0f && fk < (float)g->nz))
        return -1;
    return ((int)fi * g->ny + (int)fj) * g->nz + (int)fk;  // grids hold < 2^31 voxels
}

// alphas holds, per candidate k, (alpha_k, 2 alpha_k, alpha_k^2), largest alpha first:
// u_k = (w + alpha_k N) / |w + alpha_k N|, |w + alpha N|^2 = w.w + 2 alpha w.N + alpha^2 N.N.
__kernel void grow_layer(__global const uchar *state, __global const float *voxels, __constant GrowParams *g,
                         __constant float *alphas, __global const float *roots,
                         __global float *points, __global int *counts) {
    int s = get_global_id(0);
    if (s >= g->n_strands) return;
    __global float *out = points + (long)s * ((g->max_steps + 1) * 3);
    float px = roots[3 * s], py = roots[3 * s + 1], pz = roots[3 * s + 2];
    out[0] = px; out[1] = py; out[2] = pz;
    int count = 1;
    int phase = 0;  // 0: along N (eq 8), 1: along w + alpha N (eq 9)
    const float step = g->step;
    int v = voxel_of(px, py, pz, g);  // the voxel of the tip, carried from the accepted step
    for (int it = 0; it < g->max_steps; ++it) {
        float nx = 0.0f, ny = 0.0f, nz = 0.0f;
        float wx = 0.0f, wy = 0.0f, wz = 0.0f;
        if (v >= 0) {
            __global const float *wn6 = voxels + 6 * (long)v;
            wx = wn6[0]; wy = wn6[1]; wz = wn6[2];
            nx = wn6[3]; ny = wn6[4]; nz = wn6[5];
        }
        if (!((nx * nx + ny * ny) + nz * nz > 0.0f)) {  // no voxel normal: radial from the head centre
            float dx = px - g->cx, dy = py - g->cy, dz = pz - g->cz;
            float l2 = (dx * dx + dy * dy) + dz * dz;
            if (l2 > 0.0f) {
                float inv = 1.0f / sqrt(l2);
                nx = dx * inv; ny = dy * inv; nz = dz * inv;
            }
        }
        float qx = px, qy = py, qz = pz;
        int q = -1;
        int moved = 0;
        if (phase == 0) {
            qx = px + step * nx; qy = py + step * ny; qz = pz + step * nz;
            q = voxel_of(qx, qy, qz, g);
            if (q >= 0 && (state[q] & PASSABLE)) moved = 1; else phase = 1;
        }
        if (phase == 1 && !moved) {
            float ww = (wx * wx + wy * wy) + wz * wz;
            float wn = (wx * nx + wy * ny) + wz * nz;
            float nn = (nx * nx + ny * ny) + nz * nz;
            for (int k = 0; k < g->n_alpha; ++k) {
                float l2 = (ww + alphas[3 * k + 1] * wn) + alphas[3 * k + 2] * nn;
                if (!(l2 > 0.0f)) continue;
                float al = alphas[3 * k];
                float sc = step / sqrt(l2);
                qx = px + sc * (wx + al * nx); qy = py + sc * (wy + al * ny); qz = pz + sc * (wz + al * nz);
                q = voxel_of(qx, qy, qz, g);
                if (q >= 0 && (state[q] & IN_REGION)) { moved = 1; break; }
            }
            if (!moved && g->follow && ww > 0.0f) {  // 1: follow w anywhere, 2: while in Omega_1
                float sc = step / sqrt(ww);
                qx = px + sc * wx; qy = py + sc * wy; qz = pz + sc * wz;
                q = voxel_of(qx, qy, qz, g);
                moved = g->follow == 1 || (q >= 0 && (state[q] & HAIR));
            }
        }
        if (!moved) break;
        px = qx; py = qy; pz = qz;
        v = q;
        out[3 * count] = px; out[3 * count + 1] = py; out[3 * count + 2] = pz;
        ++count;
    }
    counts[s] = count;
}

// Omega_{l+1} = Omega_l minus every voxel a point of this layer lies in.
__kernel void mark_used(__global uchar *state, __constant GrowParams *g,
                        __global const float *points, __global const int *counts) {
    int s = get_global_id(0);
    if (s >= g->n_strands) return;
    __global const float *pts = points + (long)s * ((g->max_steps + 1) * 3);
    int n = counts[s];
    for (int i = 0; i < n; ++i) {
        int v = voxel_of(pts[3 * i], pts[3 * i + 1], pts[3 * i + 2], g);
        if (v >= 0) state[v] &= (uchar)~IN_REGION;
    }
}

// Copy each strand's points (row `s` of the per-layer buffer) to `dest[s]` in a packed
// output, so only the points grown come back to the host, already in follicle order.
__kernel void pack_points(__constant GrowParams *g, __global const float *points,
                          __global const int *counts, __global const long *dest, __global float *out) {
    int s = get_global_id(0);
    if (s >= g->n_strands) return;
    __global const float *src = points + (long)s * ((g->max_steps + 1) * 3);
    __global float *dst = out + 3 * dest[s];
    int n = 3 * counts[s];
    for (int i = 0; i < n; ++i) dst[i] = src[i];
}
