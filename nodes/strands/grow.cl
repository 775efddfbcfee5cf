// Layered strand growth (paper §6.2, eq 8-10): one work-item per strand of one layer.
//
// The arithmetic mirrors the NumPy reference in _grow.py operation by operation, in float32,
// with contraction off and correctly rounded division and square root (build options), so
// both backends take the same discrete decisions (which voxel, which alpha).
#pragma OPENCL FP_CONTRACT OFF

#define IN_REGION 1
#define PASSABLE 3  // region or head: the normal phase may cross head voxels near the root
#define HAIR 4      // Omega_1, used or not
#define FLOW 8      // the field defines w here (elsewhere w = 0)

typedef struct {
    float ie, c0x, c0y, c0z;  // voxel of p: floor(p * ie + c0), ie = 1 / edge, c0 = 0.5 - origin * ie
    float cx, cy, cz, step;   // head centre, segment length d
    int nx, ny, nz, max_steps;
    int n_alpha, alpha_stride, follow, n_steer;
    int normal_steps;  // steps along N at most (eq 8); -1: while the region allows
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

// The first candidate of eq 9 (largest alpha first) whose next point from p along
// w + alpha N lies in the current region: its index, with the point in q and its voxel in
// *qv; n_alpha where none does. Four candidates at a time in SIMD lanes: their square roots
// and divisions run side by side, so the typical step (accepted among the first four) waits
// for one of each. alphas holds three planes of alpha_stride floats (a multiple of 4, zero
// padded): alpha_k, 2 alpha_k and alpha_k^2, with u_k = (w + alpha_k N) / |w + alpha_k N|
// and |w + alpha N|^2 = w.w + 2 alpha w.N + alpha^2 N.N.
inline int first_inside(float px, float py, float pz, float wx, float wy, float wz, float nx, float ny, float nz,
                        float *q, int *qv, __global const uchar *state, __constant GrowParams *g,
                        __constant float *alphas) {
    const float step = g->step;
    float ww = (wx * wx + wy * wy) + wz * wz;
    float wn = (wx * nx + wy * ny) + wz * nz;
    float nn = (nx * nx + ny * ny) + nz * nz;
    for (int a = 0; a < g->n_alpha; a += 4) {
        float4 al = vload4(0, alphas + a);
        float4 l2 = (ww + vload4(0, alphas + g->alpha_stride + a) * wn) + vload4(0, alphas + 2 * g->alpha_stride + a) * nn;
        float4 sc = step / sqrt(l2);
        float4 cx = px + sc * (wx + al * nx), cy = py + sc * (wy + al * ny), cz = pz + sc * (wz + al * nz);
        float4 fi = cx * g->ie + g->c0x, fj = cy * g->ie + g->c0y, fk = cz * g->ie + g->c0z;
        int4 ok = (l2 > 0.0f) & (fi >= 0.0f) & (fi < (float)g->nx) & (fj >= 0.0f) & (fj < (float)g->ny)
                  & (fk >= 0.0f) & (fk < (float)g->nz) & ((int4)(0, 1, 2, 3) < g->n_alpha - a);
        int4 idx = (convert_int4(fi) * g->ny + convert_int4(fj)) * g->nz + convert_int4(fk);
#define TRY_LANE(c, lane) \
        if (ok.c && (state[idx.c] & IN_REGION)) { q[0] = cx.c; q[1] = cy.c; q[2] = cz.c; *qv = idx.c; return a + lane; }
        TRY_LANE(s0, 0) TRY_LANE(s1, 1) TRY_LANE(s2, 2) TRY_LANE(s3, 3)
#undef TRY_LANE
    }
    return g->n_alpha;
}

// One step of one strand from tip p in voxel v (eq 8 while *phase is 0, else eq 9); writes
// the next point to q and its voxel to *qv, and returns whether the strand moved. When no
// alpha keeps the strand inside, w turned about N by each steering angle (cos, sin, 1 - cos
// after the alpha planes in `alphas`) is tried to both sides; the side with the larger alpha
// wins, the positive one on a tie.
inline int grow_step(int it, float px, float py, float pz, int v, int *phase, float *q, int *qv,
                     __global const uchar *state, __global const float *flow, __global const float *normals,
                     __constant GrowParams *g, __constant float *alphas) {
    const float step = g->step;
    float nx = 0.0f, ny = 0.0f, nz = 0.0f;
    float wx = 0.0f, wy = 0.0f, wz = 0.0f;
    if (v >= 0) {
        __global const float *n3 = normals + 3 * (long)v;
        nx = n3[0]; ny = n3[1]; nz = n3[2];
        if (state[v] & FLOW) {
            __global const float *w3 = flow + 3 * (long)v;
            wx = w3[0]; wy = w3[1]; wz = w3[2];
        }
    }
    if (!((nx * nx + ny * ny) + nz * nz > 0.0f)) {  // no voxel normal: radial from the head centre
        float dx = px - g->cx, dy = py - g->cy, dz = pz - g->cz;
        float l2 = (dx * dx + dy * dy) + dz * dz;
        if (l2 > 0.0f) {
            float inv = 1.0f / sqrt(l2);
            nx = dx * inv; ny = dy * inv; nz = dz * inv;
        }
    }
    float qx, qy, qz;
    int k;
    if (*phase == 0 && it == g->normal_steps) *phase = 1;
    if (*phase == 0) {
        qx = px + step * nx; qy = py + step * ny; qz = pz + step * nz;
        k = voxel_of(qx, qy, qz, g);
        if (k >= 0 && (state[k] & PASSABLE)) { q[0] = qx; q[1] = qy; q[2] = qz; *qv = k; return 1; }
        *phase = 1;
    }
    if (first_inside(px, py, pz, wx, wy, wz, nx, ny, nz, q, qv, state, g, alphas) < g->n_alpha) return 1;
    if (g->n_steer) {
        // Rodrigues: w' = (w cos + (N x w) sin) + N (N.w)(1 - cos)
        float d = (nx * wx + ny * wy) + nz * wz;
        float rx = ny * wz - nz * wy, ry = nz * wx - nx * wz, rz = nx * wy - ny * wx;
        __constant float *turn = alphas + 3 * g->alpha_stride;
        for (int m = 0; m < g->n_steer; ++m) {
            float c = turn[3 * m], sn = turn[3 * m + 1], omc = turn[3 * m + 2];
            float ax = wx * c, ay = wy * c, az = wz * c;
            float bx = rx * sn, by = ry * sn, bz = rz * sn;
            float ex = nx * (d * omc), ey = ny * (d * omc), ez = nz * (d * omc);
            float qp[3], qm[3];
            int vp, vm;
            int kp = first_inside(px, py, pz, (ax + bx) + ex, (ay + by) + ey, (az + bz) + ez, nx, ny, nz,
                                  qp, &vp, state, g, alphas);
            int km = first_inside(px, py, pz, (ax - bx) + ex, (ay - by) + ey, (az - bz) + ez, nx, ny, nz,
                                  qm, &vm, state, g, alphas);
            if (kp < g->n_alpha && kp <= km) { q[0] = qp[0]; q[1] = qp[1]; q[2] = qp[2]; *qv = vp; return 1; }
            if (km < g->n_alpha) { q[0] = qm[0]; q[1] = qm[1]; q[2] = qm[2]; *qv = vm; return 1; }
        }
    }
    float ww = (wx * wx + wy * wy) + wz * wz;
    if (g->follow == 2 && !(ww > 0.0f)) {  // no flow at the tip (a root in a head voxel): along N
        wx = nx; wy = ny; wz = nz;
        ww = (wx * wx + wy * wy) + wz * wz;
    }
    if (g->follow && ww > 0.0f) {  // 1: follow w anywhere, 2: while in Omega_1
        float sc = step / sqrt(ww);
        qx = px + sc * wx; qy = py + sc * wy; qz = pz + sc * wz;
        k = voxel_of(qx, qy, qz, g);
        if (g->follow == 1 || (k >= 0 && (state[k] & HAIR))) { q[0] = qx; q[1] = qy; q[2] = qz; *qv = k; return 1; }
    }
    return 0;
}

// One strand per work-item: roots (n, 3) in, points (n, max_steps + 1, 3) and counts (n) out.
// Every voxel a point lies in (the root's included) gets IN_REGION set in `used`; strands of
// one layer read only `state`, so they do not see each other (apply_used removes the used
// voxels from the region after the layer). Work-items may store the same byte concurrently.
__kernel void grow_layer(__global const uchar *state, __global uchar *used, __global const float *flow,
                         __global const float *normals, __constant GrowParams *g, __constant float *alphas,
                         __global const float *roots, int n, __global float *points, __global int *counts) {
    int s = get_global_id(0);
    if (s >= n) return;
    __global float *out = points + (long)s * ((g->max_steps + 1) * 3);
    float p[3] = {roots[3 * s], roots[3 * s + 1], roots[3 * s + 2]};
    out[0] = p[0]; out[1] = p[1]; out[2] = p[2];
    int count = 1;
    int phase = 0;  // 0: along N (eq 8), 1: along w + alpha N (eq 9)
    int v = voxel_of(p[0], p[1], p[2], g);  // the tip's voxel, carried from step to step
    if (v >= 0) used[v] = IN_REGION;
    for (int it = 0; it < g->max_steps; ++it) {
        if (!grow_step(it, p[0], p[1], p[2], v, &phase, p, &v, state, flow, normals, g, alphas)) break;
        if (v >= 0) used[v] = IN_REGION;
        out[3 * count] = p[0]; out[3 * count + 1] = p[1]; out[3 * count + 2] = p[2];
        ++count;
    }
    counts[s] = count;
}

// Omega_{l+1} = Omega_l minus every voxel a point of the layer lies in; clears `used`.
__kernel void apply_used(__global uchar *state, __global uchar *used, long n_voxels) {
    long i = get_global_id(0);
    if (i >= n_voxels) return;
    uchar u = used[i];
    if (u) { state[i] &= (uchar)~u; used[i] = 0; }
}

// Copy each strand's points (row `s` of grow_layer's output) to point `dest[s]` of a packed
// output, so only the points grown reach the host, already in follicle order.
__kernel void pack_points(__constant GrowParams *g, __global const float *points, int n,
                          __global const int *counts, __global const long *dest, __global float *out) {
    int s = get_global_id(0);
    if (s >= n) return;
    __global const float *src = points + (long)s * ((g->max_steps + 1) * 3);
    __global float *dst = out + 3 * dest[s];
    int floats = 3 * counts[s];
    for (int i = 0; i < floats; ++i) dst[i] = src[i];
}
