// Layered strand growth (paper §6.2, eq 8-10): one work-item per strand of one layer.
//
// The arithmetic mirrors the NumPy reference in _grow.py operation by operation, in float32,
// with contraction off and correctly rounded division and square root (build options), so
// both backends take the same discrete decisions (which voxel, which alpha).
#pragma OPENCL FP_CONTRACT OFF

#define IN_REGION 1
#define PASSABLE 3  // region or head: the normal phase may cross head voxels near the root

typedef struct {
    float ox, oy, oz, edge;
    float cx, cy, cz, step;
    int nx, ny, nz, max_steps;
    int n_alpha, follow, n_strands, pad;
} GrowParams;

// Flat index of the voxel containing (x, y, z), or -1 outside the grid.
inline long voxel_of(float x, float y, float z, __constant GrowParams *g) {
    float fi = floor((x - g->ox) / g->edge + 0.5f);
    float fj = floor((y - g->oy) / g->edge + 0.5f);
    float fk = floor((z - g->oz) / g->edge + 0.5f);
    if (!(fi >= 0.0f && fi < (float)g->nx && fj >= 0.0f && fj < (float)g->ny && fk >= 0.0f && fk < (float)g->nz))
        return -1;
    return ((long)(int)fi * g->ny + (long)(int)fj) * g->nz + (long)(int)fk;
}

__kernel void grow_layer(__global const uchar *state, __global const float *flow,
                         __global const float *normals, __constant GrowParams *g,
                         __constant float *alphas, __global const float *roots,
                         __global float *points, __global int *counts) {
    int s = get_global_id(0);
    if (s >= g->n_strands) return;
    int stride = (g->max_steps + 1) * 3;
    __global float *out = points + (long)s * stride;
    float px = roots[3 * s], py = roots[3 * s + 1], pz = roots[3 * s + 2];
    out[0] = px; out[1] = py; out[2] = pz;
    int count = 1;
    int phase = 0;  // 0: along N (eq 8), 1: along w + alpha N (eq 9)
    for (int step = 0; step < g->max_steps; ++step) {
        long v = voxel_of(px, py, pz, g);
        float nx = 0.0f, ny = 0.0f, nz = 0.0f;
        float wx = 0.0f, wy = 0.0f, wz = 0.0f;
        if (v >= 0) {
            nx = normals[3 * v]; ny = normals[3 * v + 1]; nz = normals[3 * v + 2];
            wx = flow[3 * v]; wy = flow[3 * v + 1]; wz = flow[3 * v + 2];
        }
        if (!((nx * nx + ny * ny) + nz * nz > 0.0f)) {  // no voxel normal: radial from the head centre
            float dx = px - g->cx, dy = py - g->cy, dz = pz - g->cz;
            float l = sqrt((dx * dx + dy * dy) + dz * dz);
            if (l > 0.0f) { nx = dx / l; ny = dy / l; nz = dz / l; }
        }
        float qx, qy, qz;
        int moved = 0;
        if (phase == 0) {
            qx = px + g->step * nx; qy = py + g->step * ny; qz = pz + g->step * nz;
            long q = voxel_of(qx, qy, qz, g);
            if (q >= 0 && (state[q] & PASSABLE)) moved = 1; else phase = 1;
        }
        if (phase == 1) {
            for (int a = 0; a < g->n_alpha; ++a) {
                float al = alphas[a];
                float vx = wx + al * nx, vy = wy + al * ny, vz = wz + al * nz;
                float l2 = (vx * vx + vy * vy) + vz * vz;
                if (!(l2 > 0.0f)) continue;
                float l = sqrt(l2);
                qx = px + g->step * (vx / l); qy = py + g->step * (vy / l); qz = pz + g->step * (vz / l);
                long q = voxel_of(qx, qy, qz, g);
                if (q >= 0 && (state[q] & IN_REGION)) { moved = 1; break; }
            }
            if (!moved && g->follow) {
                float l2 = (wx * wx + wy * wy) + wz * wz;
                if (l2 > 0.0f) {
                    float l = sqrt(l2);
                    qx = px + g->step * (wx / l); qy = py + g->step * (wy / l); qz = pz + g->step * (wz / l);
                    moved = 1;
                }
            }
        }
        if (!moved) break;
        px = qx; py = qy; pz = qz;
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
    __global const float *pts = points + (long)s * (g->max_steps + 1) * 3;
    int n = counts[s];
    for (int i = 0; i < n; ++i) {
        long v = voxel_of(pts[3 * i], pts[3 * i + 1], pts[3 * i + 2], g);
        if (v >= 0) state[v] &= (uchar)~IN_REGION;
    }
}
