// Visual hull carving (shell.visual_hull, issue 16): one work-item per voxel.
//
// A voxel is kept when its centre projects, in front of the camera and inside the frame,
// onto a silhouette pixel of every view. The arithmetic mirrors the NumPy reference
// (_visual_hull.carve_numpy) operation by operation in float32, with contraction off and
// correctly rounded division (build option), so both backends keep the same voxels.
//
// Camera coordinates of voxel (i, j, k) in view v are (A[v, i] + B[v, j]) + C[v, k], the
// per-axis tables holding R[:, 0] x_i, R[:, 1] y_j and R[:, 2] z_k + t (float32, made once
// on the host), so no product of the voxel's coordinates is rounded differently anywhere.
#pragma OPENCL FP_CONTRACT OFF

// per view: fx, s, cx, fy, cy, k1, k2, k3, p1, 2 p1, p2, 2 p2, width, height, distorted, pad
#define CAM_FLOATS 16

// Whether voxel (i, j, k) projects onto a silhouette pixel of every view.
inline uchar keep_voxel(__global const float *A, __global const float *B, __global const float *C,
                        __global const float *cams, __global const uchar *masks, __global const ulong *mask_offset,
                        const int nviews, const int nx, const int ny, const int nz, const int i, const int j,
                        const int k)
{
    for (int v = 0; v < nviews; ++v) {
        __global const float *a = A + ((size_t)v * nx + i) * 3;
        __global const float *b = B + ((size_t)v * ny + j) * 3;
        __global const float *c = C + ((size_t)v * nz + k) * 3;
        __global const float *q = cams + (size_t)v * CAM_FLOATS;
        const float x0 = (a[0] + b[0]) + c[0];
        const float x1 = (a[1] + b[1]) + c[1];
        const float x2 = (a[2] + b[2]) + c[2];
        if (!(x2 > 0.0f))
            return 0;
        float x = x0 / x2;
        float y = x1 / x2;
        if (q[14] != 0.0f) {
            const float r2 = x * x + y * y;
            const float radial = 1.0f + r2 * (q[5] + r2 * (q[6] + r2 * q[7]));
            const float xy = x * y;
            const float xd = x * radial + (q[9] * xy + q[10] * (r2 + 2.0f * (x * x)));
            const float yd = y * radial + (q[8] * (r2 + 2.0f * (y * y)) + q[11] * xy);
            x = xd;
            y = yd;
        }
        const float u = (q[0] * x + q[1] * y) + q[2];
        const float w = q[3] * y + q[4];
        const float fu = floor(u + 0.5f);
        const float fv = floor(w + 0.5f);
        if (!(fu >= 0.0f && fu < q[12] && fv >= 0.0f && fv < q[13]))
            return 0;
        const size_t width = (size_t)q[12];
        if (!masks[mask_offset[v] + (size_t)fv * width + (size_t)fu])
            return 0;
    }
    return 1;
}

// Every voxel of the grid: global size (nz, ny, nx).
__kernel void carve(__global const float *A, __global const float *B, __global const float *C,
                    __global const float *cams, __global const uchar *masks, __global const ulong *mask_offset,
                    const int nviews, const int nx, const int ny, const int nz, __global uchar *out)
{
    const int k = get_global_id(0);
    const int j = get_global_id(1);
    const int i = get_global_id(2);
    if (k >= nz || j >= ny || i >= nx)
        return;
    out[((size_t)i * ny + j) * nz + k] = keep_voxel(A, B, C, cams, masks, mask_offset, nviews, nx, ny, nz, i, j, k);
}

// The voxels of a list of flat indices (i * ny + j) * nz + k: those the block test left open.
#define CARVE_LIST(NAME, INDEX)                                                                         \
__kernel void NAME(__global const float *A, __global const float *B, __global const float *C,          \
                   __global const float *cams, __global const uchar *masks,                              \
                   __global const ulong *mask_offset, const int nviews, const int nx, const int ny,      \
                   const int nz, __global const INDEX *index, const ulong count, __global uchar *out)    \
{                                                                                                        \
    const size_t g = get_global_id(0);                                                                   \
    if (g >= count)                                                                                      \
        return;                                                                                          \
    const ulong f = index[g];                                                                            \
    const int k = (int)(f % (ulong)nz);                                                                  \
    const int j = (int)((f / (ulong)nz) % (ulong)ny);                                                    \
    const int i = (int)(f / ((ulong)nz * (ulong)ny));                                                    \
    out[f] = keep_voxel(A, B, C, cams, masks, mask_offset, nviews, nx, ny, nz, i, j, k);                \
}
CARVE_LIST(carve_list, uint)
CARVE_LIST(carve_list64, ulong)
