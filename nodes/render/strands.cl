// Strand rendering kernels (launched by nodes/render/_strands_cl.py). Each has a NumPy twin in
// nodes/render/_strands.py that performs the same float32 operations in the same order.
//
//   splat_first       per vertex: first hair depth per light-map cell (atomic min on the
//                     float bits, order independent)
//   splat_opacity     per vertex: its hair's area seen from the light, added (fixed point,
//                     order independent) to the depth layer below the first hit it lies in:
//                     a deep opacity map (Yuksel & Keyser 2008)
//   project_vertices  per vertex: camera projection, projected width
//   bin_count / bin_fill
//                     per segment: the screen tiles it touches (counts, then keys
//                     depth bits << 32 | vertex, in arbitrary order), less the tiles where
//                     the head hides it; the vertices of the binned segments are marked used
//   shade_vertices    per used vertex: Kajiya-Kay shading
//   sort_tiles        per tile: merge sort of its keys (unique, so the order is deterministic)
//   composite_tiles   per tile: coverage and front-to-back compositing
//   direction_colors  per vertex: the unit image-space tangent as a colour (the direction
//                     pass composites it through composite_tiles once more)
//
// Coverage: along the segment's major axis one column (row) per integer coordinate, half
// open in the segment parameter t so joints are covered once; across it, the strand band
// filtered by a tent of radius one pixel. A strand thinner than a pixel so leaves exactly
// its width in "ink", centred where it projects. Compositing per pixel: C += T a c, T *= 1 - a, skipped once T <= t_min.

#pragma OPENCL FP_CONTRACT OFF
#pragma OPENCL EXTENSION cl_khr_int64_base_atomics : enable

#define MAX_LIGHTS 8
// N_LIGHTS, DEEP_LAYERS, DEEP_STEP (mm) and DEEP_SCALE (fixed point) come as build options

typedef struct {
    float R[9];
    float t[3];
    float f, c, cell;   // focal (px), principal point (px), cell size (mm)
    int size, offset;   // map side (cells) and offset of the map in the concatenated maps
} light_cam_t;

static inline float3 xform(__constant const float *R, __constant const float *t, float3 p)
{
    return (float3)(R[0] * p.x + R[1] * p.y + R[2] * p.z + t[0],
                    R[3] * p.x + R[4] * p.y + R[5] * p.z + t[1],
                    R[6] * p.x + R[7] * p.y + R[8] * p.z + t[2]);
}

static inline float3 unit3(float3 v)
{
    const float n = sqrt(v.x * v.x + v.y * v.y + v.z * v.z);
    const float s = fmax(n, 1e-12f);
    return (float3)(v.x / s, v.y / s, v.z / s);
}

static inline float dot3(float3 a, float3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }

// Polynomial log2 / exp2 (errors 2.5e-6 and 3e-9 absolute), inlined and vectorisable where
// the built-ins are library calls, and bit-identical to their NumPy twins.
static inline float fast_log2(float x)   // x > 0
{
    const int bits = as_int(x);
    const float e = (float)((bits >> 23) - 127);
    const float t = as_float((bits & 0x007fffff) | 0x3f800000) - 1.0f;   // mantissa - 1, [0, 1)
    const float p = ((((( -0.025790711864829063f * t + 0.12146852910518646f) * t - 0.2773372232913971f) * t
                       + 0.45715612173080444f) * t - 0.7180331945419312f) * t + 1.4425348043441772f) * t;
    return e + p;
}

// floor for |x| < 2^31 without a library call
static inline float floor_inline(float x)
{
    const float t = (float)(int)x;
    return x < t ? t - 1.0f : t;
}

static inline float fast_exp2(float y)
{
    y = clamp(y, -126.0f, 126.0f);
    const float fi = floor_inline(y);
    const float t = y - fi;
    const float p = ((((( 0.00021796271903440356f * t + 0.0012414237717166543f) * t + 0.009681276977062225f) * t
                       + 0.0554824098944664f) * t + 0.24022991955280304f) * t + 0.6931470036506653f) * t + 1.0f;
    return as_float(as_int(p) + ((int)fi << 23));
}

static inline float fast_exp(float x) { return fast_exp2(x * 1.44269504f); }

// x^e for x in [0, 1] (0 for x <= 0)
static inline float lobe(float x, float e)
{
    const float v = fast_exp2(e * fast_log2(fmax(x, 1e-30f)));
    return x > 0.0f ? v : 0.0f;
}

// a sine-like wave of period 1 (a triangle wave through a cubic), cheaper than sin
static inline float wave(float x)
{
    const float h = 4.0f * fabs(x - floor_inline(x) - 0.5f) - 1.0f;
    return h * (1.5f - 0.5f * h * h);
}

static inline int light_cell(__constant const light_cam_t *L, float3 q)
{
    const float u = L->f * q.x / q.z + L->c;
    const float v = L->f * q.y / q.z + L->c;
    // nearest cell by truncation after the clamp (rint and floor are library calls on
    // some devices, which stops the vertex loop from vectorising)
    const int ix = (int)clamp(u + 0.5f, 0.0f, (float)(L->size - 1));
    const int iy = (int)clamp(v + 0.5f, 0.0f, (float)(L->size - 1));
    return iy * L->size + ix;
}

typedef struct {
    float R[9];
    float t[3];
    float fx, fy, skew, cx, cy;
    float dist[5];
    float eye[3];
    float head_centre[3];
    float light_dir[3 * MAX_LIGHTS];
    float light_intensity[MAX_LIGHTS];
    int n_lights, has_dist;
    float ambient, ks1, ks2, e1, e2, s1, s2, density, root_width, tip_width, f_mean, head_bias;
} shade_params_t;

// width (mm) of vertex i of strand s
static inline float vertex_width(__constant const shade_params_t *sp, __global const float *widths, int has_widths,
                                 int i, int o0, int o1)
{
    const float frac = (float)(i - o0) / (float)max(o1 - o0 - 1, 1);
    return has_widths ? widths[i] : sp->root_width * (1.0f + (sp->tip_width - 1.0f) * frac);
}


// Splats use every second vertex (the first-hit maps are dilated by one cell afterwards,
// and each splatted vertex stands for two in the opacity maps).
// They visit the vertices in the order ``visit`` lists them (the even vertices, strands
// grouped by where they grow: _strands.visit_order), so that consecutive work-items touch
// the same map cells; the atomics make the maps independent of that order.
__kernel void splat_first(__global const float *P, __global const int *visit, const int n_visit,
                          __constant const light_cam_t *lights, const int n_lights,
                          __global int *first)            // float bits, init +inf
{
    const int g = get_global_id(0);
    if (g >= n_visit) return;
    const int i = visit[g];
    const float3 p = vload3(i, P);
    for (int l = 0; l < n_lights; ++l) {
        const float3 q = xform(lights[l].R, lights[l].t, p);
        atomic_min(&first[lights[l].offset + light_cell(&lights[l], q)], as_int(q.z));
    }
}

#define MAP_RECORD 16   // floats per light-map cell record (map_records)

// The opacity splat of vertex visit[g]: the first hit of a cell at first[cell * fstride],
// its layer k at layers[cell * lstride + loff + k]
static inline void splat_opacity_one(__global const float *P, __global const int *visit, const int g,
                                     __global const int *strand_of, __global const int *offsets,
                                     __global const float *widths, const int has_widths,
                                     __constant const shade_params_t *sp,
                                     __constant const light_cam_t *lights, const int n_lights,
                                     __global const float *first, const int fstride,
                                     __global int *layers, const int lstride, const int loff)
{
    const int i = visit[g];
    const int s = strand_of[i];
    const int o0 = offsets[s], o1 = offsets[s + 1];
    const float3 p = vload3(i, P);
    // the hair this vertex stands for: its width times the length of its segment(s)
    const int j = i + 1 < o1 ? i + 1 : max(i - 1, o0);
    const float3 d = vload3(j, P) - p;
    const float len = sqrt(d.x * d.x + d.y * d.y + d.z * d.z);
    const float area = 2.0f * vertex_width(sp, widths, has_widths, i, o0, o1) * len;   // mm^2, two vertices
    for (int l = 0; l < n_lights; ++l) {
        const float3 q = xform(lights[l].R, lights[l].t, p);
        const long cell = lights[l].offset + light_cell(&lights[l], q);
        const float cover = area / (lights[l].cell * lights[l].cell);
        const int k = clamp((int)(fmax(q.z - first[cell * fstride], 0.0f) / DEEP_STEP), 0, DEEP_LAYERS - 1);
        atomic_add(&layers[cell * lstride + loff + k], (int)(cover * DEEP_SCALE + 0.5f));
    }
}

__kernel void splat_opacity(__global const float *P, __global const int *visit, const int n_visit,
                            __global const int *strand_of, __global const int *offsets,
                            __global const float *widths, const int has_widths,
                            __constant const shade_params_t *sp,
                            __constant const light_cam_t *lights, const int n_lights,
                            __global const float *first,    // filtered first-hit maps
                            __global int *layers)           // cells x DEEP_LAYERS, fixed point
{
    const int g = get_global_id(0);
    if (g >= n_visit) return;
    splat_opacity_one(P, visit, g, strand_of, offsets, widths, has_widths, sp, lights, n_lights, first, 1, layers,
                      DEEP_LAYERS, 0);
}

// splat_opacity into the cells' records (init_records: the first hit in float 0, the layers
// as ints 3 .. 3 + DEEP_LAYERS), so that each splat reads and adds in one cache line
__kernel void splat_opacity_records(__global const float *P, __global const int *visit, const int n_visit,
                                    __global const int *strand_of, __global const int *offsets,
                                    __global const float *widths, const int has_widths,
                                    __constant const shade_params_t *sp,
                                    __constant const light_cam_t *lights, const int n_lights,
                                    __global int *rec)
{
    const int g = get_global_id(0);
    if (g >= n_visit) return;
    splat_opacity_one(P, visit, g, strand_of, offsets, widths, has_widths, sp, lights, n_lights,
                      (__global const float *)rec, MAP_RECORD, rec, MAP_RECORD, 3);
}

// Per cell: its record's first hit and head depth, the layers (ints) cleared
__kernel void init_records(__global const float *first, __global const float *head_maps, const int n_cells,
                           __global float *rec)
{
    const int c = get_global_id(0);
    if (c >= n_cells) return;
    __global float *r = rec + (long)c * MAP_RECORD;
    r[0] = first[c];
    r[1] = head_maps[c];
    for (int k = 2; k < MAP_RECORD; ++k) r[k] = 0.0f;   // (float 0 is int 0)
}

// Per cell, in place: the layers (ints 3 ..) of its record replaced by their prefix sums as
// floats (r[2] = 0, r[3 + k] = sum of layers 0 .. k), as map_records writes them
__kernel void records_cumulative(const int n_cells, __global float *rec)
{
    const int c = get_global_id(0);
    if (c >= n_cells) return;
    __global float *r = rec + (long)c * MAP_RECORD;
    __global const int *l = (__global const int *)r + 3;
    int v[DEEP_LAYERS];
    for (int k = 0; k < DEEP_LAYERS; ++k) v[k] = l[k];
    long acc = 0;
    r[2] = 0.0f;
    for (int k = 0; k < DEEP_LAYERS; ++k) {
        acc += v[k];
        r[3 + k] = (float)acc * (1.0f / DEEP_SCALE);
    }
}

// Per light-map cell its record for shade_vertices, MAP_RECORD floats (a 64-byte line, so
// that a vertex's lookup in a light map reads one cache line rather than three): the first
// hit, the head's depth, the exclusive prefix sums of the cell's layers' fixed-point
// coverage and their total (DEEP_LAYERS + 1: the twin of _deep_cumulative, an integer sum
// rounded once to float times a power of two), zeros.
__kernel void map_records(__global const int *layers, const int n_cells, __global const float *first,
                          __global const float *head_maps, __global float *rec)
{
    const int c = get_global_id(0);
    if (c >= n_cells) return;
    __global float *r = rec + (long)c * MAP_RECORD;
    r[0] = first[c];
    r[1] = head_maps[c];
    r[2] = 0.0f;
    long acc = 0;
    for (int k = 0; k < DEEP_LAYERS; ++k) {
        acc += layers[(long)c * DEEP_LAYERS + k];
        r[3 + k] = (float)acc * (1.0f / DEEP_SCALE);
    }
    for (int k = DEEP_LAYERS + 3; k < MAP_RECORD; ++k) r[k] = 0.0f;
}

// ---- 8-wide versions for the light loop of shade_vertices: the same operations in the same
// order as the scalar ones (so the results are identical), written on float8 because the
// work-item loop does not vectorise by itself here
#define LANES 8
typedef float8 vfloat;
typedef int8 vint;

static inline vfloat fast_log2_v(vfloat x)
{
    const vint bits = as_int8(x);
    const vfloat e = convert_float8((bits >> 23) - 127);
    const vfloat t = as_float8((bits & 0x007fffff) | 0x3f800000) - 1.0f;
    const vfloat p = ((((( -0.025790711864829063f * t + 0.12146852910518646f) * t - 0.2773372232913971f) * t
                        + 0.45715612173080444f) * t - 0.7180331945419312f) * t + 1.4425348043441772f) * t;
    return e + p;
}

static inline vfloat fast_exp2_v(vfloat y)
{
    y = clamp(y, -126.0f, 126.0f);
    const vfloat tr = convert_float8(convert_int8(y));
    const vfloat fi = select(tr, tr - 1.0f, y < tr);
    const vfloat t = y - fi;
    const vfloat p = ((((( 0.00021796271903440356f * t + 0.0012414237717166543f) * t + 0.009681276977062225f) * t
                        + 0.0554824098944664f) * t + 0.24022991955280304f) * t + 0.6931470036506653f) * t + 1.0f;
    return as_float8(as_int8(p) + (convert_int8(fi) << 23));
}

static inline vfloat fast_exp_v(vfloat x) { return fast_exp2_v(x * 1.44269504f); }

static inline vfloat lobe_v(vfloat x, float e)
{
    const vfloat v = fast_exp2_v(e * fast_log2_v(fmax(x, 1e-30f)));
    return select((vfloat)(0.0f), v, x > 0.0f);
}

// hair optical depth at camera-space depth z of light-map cell: the layers' cumulative
// coverage (cum holds DEEP_LAYERS + 1 exclusive prefix sums per cell) interpolated within
// the layer z falls in
// (branch free, so that the vertex loop vectorises)
static inline float hair_optical(__global const float *first, __global const float *cum, int cell, float z)
{
    const float f0 = first[cell];
    const int hit = f0 < INFINITY;   // finite, or +inf where no hair
    const float d = fmin(fmax(z - (hit ? f0 : z), 0.0f) / DEEP_STEP, (float)DEEP_LAYERS);
    const int k = min((int)d, DEEP_LAYERS - 1);
    __global const float *c = cum + cell * (DEEP_LAYERS + 1);
    const float a = c[k], b = c[k + 1];
    const float inside = a + (d - (float)k) * (b - a);
    return hit ? inside : 0.0f;
}

// Per vertex: the projection through the camera (with OpenCV distortion) and the projected
// width: geo = (u, v, camera z, width px). Every vertex (binning needs them all).
__kernel void project_vertices(__global const float *restrict P, const int n_vertices,
                               __global const int *restrict strand_of, __global const int *restrict offsets,
                               __global const float *restrict widths, const int has_widths,
                               __constant const shade_params_t *restrict sp, __global float4 *restrict geo)
{
    const int i = get_global_id(0);
    if (i >= n_vertices) return;
    const int s = strand_of[i];
    const int o0 = offsets[s], o1 = offsets[s + 1];
    const float3 p = vload3(i, P);
    const float3 xc = xform(sp->R, sp->t, p);
    float xn = xc.x / xc.z, yn = xc.y / xc.z;
    if (sp->has_dist) {
        const float k1 = sp->dist[0], k2 = sp->dist[1], p1 = sp->dist[2], p2 = sp->dist[3], k3 = sp->dist[4];
        const float r2 = xn * xn + yn * yn;
        const float radial = 1.0f + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2;
        const float xd = xn * radial + 2.0f * p1 * xn * yn + p2 * (r2 + 2.0f * xn * xn);
        const float yd = yn * radial + p1 * (r2 + 2.0f * yn * yn) + 2.0f * p2 * xn * yn;
        xn = xd;
        yn = yd;
    }
    const float u = sp->fx * xn + sp->skew * yn + sp->cx;
    const float v = sp->fy * yn + sp->cy;
    const float wmm = vertex_width(sp, widths, has_widths, i, o0, o1);
    geo[i] = (float4)(u, v, xc.z, wmm * sp->f_mean / xc.z);
}

// Per vertex of ``visit`` (the vertices some binned segment uses, in visiting order; the
// others' colours are never read): Kajiya-Kay shading.
__kernel void shade_vertices(__global const float *restrict P, const int n_vertices,
                             __global const int *restrict visit,            // the vertices to shade, in visiting order
                             const int n_visit,
                             __global const int *restrict strand_of, __global const int *restrict offsets,
                             __global const float4 *restrict strand_info,   // albedo rgb, shift jitter
                             __global const float *restrict strand_phase,
                             __constant const shade_params_t *restrict sp,
                             __constant const light_cam_t *restrict lights,
                             __global const float *restrict cells_rec,      // per map cell MAP_RECORD floats:
                                                                            // first hit, head depth, prefix sums
                             __global const float4 *restrict vertex_albedo, // per vertex rgb, or NULL-sized
                             const int has_vertex_albedo,
                             __global float4 *restrict color)
{
    // LANES consecutive vertices of the visiting order per work-item (strands grouped by
    // where they grow, so that the light-map lookups of neighbouring work-items hit the
    // cache; each vertex's results are its own, in any order): the per-vertex part is
    // scalar, the light loop (most of the work) runs on all lanes at once
    const int i0 = get_global_id(0) * LANES;
    int I[LANES];
    float Px[LANES], Py[LANES], Pz[LANES], Tx[LANES], Ty[LANES], Tz[LANES], Vx[LANES], Vy[LANES], Vz[LANES];
    float Nx[LANES], Ny[LANES], Nz[LANES], T1x[LANES], T1y[LANES], T1z[LANES], T2x[LANES], T2y[LANES], T2z[LANES];
    float Ar[LANES], Ag[LANES], Ab[LANES];
    for (int k = 0; k < LANES; ++k) {
        const int i = visit[min(i0 + k, n_visit - 1)];   // tail lanes repeat the last vertex, unstored
        I[k] = i;
        const int s = strand_of[i];
        const int o0 = offsets[s], o1 = offsets[s + 1];
        const float3 p = vload3(i, P);

        // tangent: mean of the unit directions of the neighbouring segments
        const float3 nxt = (vload3(min(i + 1, n_vertices - 1), P) - p) * (float)(i + 1 < o1);
        const float3 prv = (p - vload3(max(i - 1, 0), P)) * (float)(i > o0);
        const float3 un = unit3(nxt), up = unit3(prv);
        const float3 T = unit3((float3)(un.x + up.x, un.y + up.y, un.z + up.z));

        const float frac = (float)(i - o0) / (float)max(o1 - o0 - 1, 1);

        // shading frame: V toward the eye, N the tube's mean normal (radial from the head
        // centre, made perpendicular to T), T1 / T2 the shifted tangents of the two highlights
        const float3 V = unit3((float3)(sp->eye[0] - p.x, sp->eye[1] - p.y, sp->eye[2] - p.z));
        const float3 rad = (float3)(p.x - sp->head_centre[0], p.y - sp->head_centre[1], p.z - sp->head_centre[2]);
        const float rt = dot3(rad, T);
        const float3 N = unit3((float3)(rad.x - rt * T.x, rad.y - rt * T.y, rad.z - rt * T.z));
        const float4 info = strand_info[s];
        const float wobble = 0.04f * wave(3.0f * frac + strand_phase[s]);
        const float sh1 = sp->s1 + info.w + wobble, sh2 = sp->s2 + info.w + wobble;
        const float3 T1 = unit3((float3)(T.x + sh1 * N.x, T.y + sh1 * N.y, T.z + sh1 * N.z));
        const float3 T2 = unit3((float3)(T.x + sh2 * N.x, T.y + sh2 * N.y, T.z + sh2 * N.z));
        Px[k] = p.x; Py[k] = p.y; Pz[k] = p.z;
        Tx[k] = T.x; Ty[k] = T.y; Tz[k] = T.z;
        Vx[k] = V.x; Vy[k] = V.y; Vz[k] = V.z;
        Nx[k] = N.x; Ny[k] = N.y; Nz[k] = N.z;
        T1x[k] = T1.x; T1y[k] = T1.y; T1z[k] = T1.z;
        T2x[k] = T2.x; T2y[k] = T2.y; T2z[k] = T2.z;
        if (has_vertex_albedo) {
            const float4 a = vertex_albedo[i];
            Ar[k] = a.x; Ag[k] = a.y; Ab[k] = a.z;
        } else {
            Ar[k] = info.x; Ag[k] = info.y; Ab[k] = info.z;
        }
    }
    const vfloat px = vload8(0, Px), py = vload8(0, Py), pz = vload8(0, Pz);
    const vfloat tx = vload8(0, Tx), ty = vload8(0, Ty), tz = vload8(0, Tz);
    const vfloat vx = vload8(0, Vx), vy = vload8(0, Vy), vz = vload8(0, Vz);
    const vfloat nx = vload8(0, Nx), ny = vload8(0, Ny), nz = vload8(0, Nz);
    const vfloat t1x = vload8(0, T1x), t1y = vload8(0, T1y), t1z = vload8(0, T1z);
    const vfloat t2x = vload8(0, T2x), t2y = vload8(0, T2y), t2z = vload8(0, T2z);
    const vfloat ar = vload8(0, Ar), ag = vload8(0, Ag), ab = vload8(0, Ab);
    vfloat r = (vfloat)(0.0f), g = (vfloat)(0.0f), bl = (vfloat)(0.0f);
    vfloat ambient_vis = (vfloat)(0.0f);   // ambient occlusion: mean hair transmittance toward the lights
    int cells[LANES], ks[LANES];
    float f0s[LANES], ca[LANES], cb[LANES], hds[LANES];

    // N_LIGHTS is a build option, so that the loop unrolls
    for (int l = 0; l < N_LIGHTS; ++l) {
        __constant const light_cam_t *lc = &lights[l];
        const float Lx = sp->light_dir[3 * l], Ly = sp->light_dir[3 * l + 1], Lz = sp->light_dir[3 * l + 2];
        const vfloat qx = lc->R[0] * px + lc->R[1] * py + lc->R[2] * pz + lc->t[0];
        const vfloat qy = lc->R[3] * px + lc->R[4] * py + lc->R[5] * pz + lc->t[1];
        const vfloat qz = lc->R[6] * px + lc->R[7] * py + lc->R[8] * pz + lc->t[2];
        const vfloat cu = lc->f * qx / qz + lc->c;
        const vfloat cv = lc->f * qy / qz + lc->c;
        const vint ix = convert_int8(clamp(cu + 0.5f, 0.0f, (float)(lc->size - 1)));
        const vint iy = convert_int8(clamp(cv + 0.5f, 0.0f, (float)(lc->size - 1)));
        vstore8(lc->offset + iy * lc->size + ix, 0, cells);
        for (int k = 0; k < LANES; ++k) {
            __global const float *rec = cells_rec + (long)cells[k] * MAP_RECORD;
            f0s[k] = rec[0];
            hds[k] = rec[1];
        }
        // hair_optical on all lanes
        const vfloat f0 = vload8(0, f0s);
        const vint hit = f0 < INFINITY;
        const vfloat d = fmin(fmax(qz - select(qz, f0, hit), 0.0f) / DEEP_STEP, (float)DEEP_LAYERS);
        const vint kk = min(convert_int8(d), DEEP_LAYERS - 1);
        vstore8(kk, 0, ks);
        for (int k = 0; k < LANES; ++k) {
            __global const float *c = cells_rec + (long)cells[k] * MAP_RECORD + 2;
            ca[k] = c[ks[k]];
            cb[k] = c[ks[k] + 1];
        }
        const vfloat a = vload8(0, ca), b = vload8(0, cb);
        const vfloat inside = a + (d - convert_float8(kk)) * (b - a);
        const vfloat optical = select((vfloat)(0.0f), inside, hit);
        vfloat vis = fast_exp_v(-sp->density * optical);
        ambient_vis += vis;
        // no head in the cell: hd = inf and the clamp gives 1
        const vfloat hd = vload8(0, hds);
        vis = vis * clamp(1.0f - (qz - hd - sp->head_bias) / 2.0f, 0.0f, 1.0f);
        vis = vis * sp->light_intensity[l];
        const vfloat TL = tx * Lx + ty * Ly + tz * Lz;
        const vfloat diffuse = sqrt(fmax(1.0f - TL * TL, 0.0f));
        const vfloat hx0 = Lx + vx, hy0 = Ly + vy, hz0 = Lz + vz;
        const vfloat hn = fmax(sqrt(hx0 * hx0 + hy0 * hy0 + hz0 * hz0), 1e-12f);
        const vfloat hx = hx0 / hn, hy = hy0 / hn, hz = hz0 / hn;
        const vfloat c1 = t1x * hx + t1y * hy + t1z * hz, c2 = t2x * hx + t2y * hy + t2z * hz;
        // sin^e = (1 - cos^2)^(e / 2)
        const vfloat spec1 = lobe_v(1.0f - c1 * c1, 0.5f * sp->e1);
        const vfloat spec2 = lobe_v(1.0f - c2 * c2, 0.5f * sp->e2);
        const vfloat facing = clamp(0.5f + 0.5f * (nx * Lx + ny * Ly + nz * Lz), 0.0f, 1.0f);
        const vfloat kd = diffuse * (0.5f + 0.5f * facing);
        const vfloat w1 = sp->ks1 * spec1 * facing;
        const vfloat w2 = sp->ks2 * spec2 * facing;
        r += vis * (ar * kd + w1 + w2 * ar);
        g += vis * (ag * kd + w1 + w2 * ag);
        bl += vis * (ab * kd + w1 + w2 * ab);
    }
    const vfloat amb = sp->ambient * ambient_vis / (float)N_LIGHTS;
    r += amb * ar;
    g += amb * ag;
    bl += amb * ab;
    float R_[LANES], G_[LANES], B_[LANES];
    vstore8(r, 0, R_);
    vstore8(g, 0, G_);
    vstore8(bl, 0, B_);
    for (int k = 0; k < LANES && i0 + k < n_visit; ++k)
        color[I[k]] = (float4)(R_[k], G_[k], B_[k], 0.0f);
}

// The integral of the unit tent filter max(0, 1 - |x|) up to x: the coverage of a pixel at
// y by a band [c - h, c + h] is tent_cdf(y - c + h) - tent_cdf(y - c - h). The tent sums to
// one over pixel centres and reproduces linear functions, so a band's samples add up to
// its width and their centroid is its centre, at any sub-pixel position.
static inline float tent_cdf(float x)
{
    const float a = clamp(x, -1.0f, 1.0f);
    return a < 0.0f ? 0.5f * (a + 1.0f) * (a + 1.0f) : 1.0f - 0.5f * (1.0f - a) * (1.0f - a);
}

// The tile range of segment (i, i + 1), or 0 when the segment is not drawn.
static inline int segment_tiles(__global const float4 *geo, __global const int *strand_of, int i,
                                int tiles_x, int tiles_y, int tile_size, float near,
                                int *tx0, int *ty0, int *tx1, int *ty1)
{
    if (strand_of[i + 1] != strand_of[i]) return 0;   // i is a tip
    const float4 a = geo[i], b = geo[i + 1];
    if (!(a.z > near && b.z > near)) return 0;
    if (!(isfinite(a.x) && isfinite(a.y) && isfinite(b.x) && isfinite(b.y))) return 0;
    const float margin = 0.75f * fmax(a.w, b.w) + 1.5f;
    const float ts = (float)tile_size;
    const float fx0 = floor((fmin(a.x, b.x) - margin) / ts), fx1 = floor((fmax(a.x, b.x) + margin) / ts);
    const float fy0 = floor((fmin(a.y, b.y) - margin) / ts), fy1 = floor((fmax(a.y, b.y) + margin) / ts);
    if (fx1 < 0.0f || fy1 < 0.0f || fx0 >= (float)tiles_x || fy0 >= (float)tiles_y) return 0;
    *tx0 = (int)fmax(fx0, 0.0f);
    *ty0 = (int)fmax(fy0, 0.0f);
    *tx1 = (int)fmin(fx1, (float)(tiles_x - 1));
    *ty1 = (int)fmin(fy1, (float)(tiles_y - 1));
    return 1;
}

// The depth beyond which segment (i, i + 1) is hidden by the head in a tile whose farthest
// visible depth (head depth + depth bias, inf where a pixel has no head) is tile_far: every
// fragment's z = a + t (b - a), t in [0, 1), is at least min(a, b) where b - a is exact
// (Sterbenz: max <= 2 min), so min(a, b) > tile_far fails every pixel's depth test. Culling
// those segment-tile pairs leaves the image as it is.
static inline float segment_near(__global const float4 *geo, int i)
{
    const float za = geo[i].z, zb = geo[i + 1].z;
    const float lo = fmin(za, zb), hi = fmax(za, zb);
    return hi <= 2.0f * lo ? lo : -INFINITY;
}

// counts per tile; used[i], used[i + 1] = 1 for a segment binned in some tile (the vertices
// shade_vertices shades)
__kernel void bin_count(__global const float4 *geo, __global const int *strand_of, const int n_segments,
                        const int tiles_x, const int tiles_y, const int tile_size, const float near,
                        __global const float *tile_far, __global int *counts, __global uchar *used)
{
    const int i = get_global_id(0);
    if (i >= n_segments) return;
    int tx0, ty0, tx1, ty1;
    if (!segment_tiles(geo, strand_of, i, tiles_x, tiles_y, tile_size, near, &tx0, &ty0, &tx1, &ty1)) return;
    const float zn = segment_near(geo, i);
    int any = 0;
    for (int ty = ty0; ty <= ty1; ++ty)
        for (int tx = tx0; tx <= tx1; ++tx) {
            if (zn > tile_far[ty * tiles_x + tx]) continue;
            atomic_inc(&counts[ty * tiles_x + tx]);
            any = 1;
        }
    if (any) {
        used[i] = 1;
        used[i + 1] = 1;
    }
}

__kernel void bin_fill(__global const float4 *geo, __global const int *strand_of, const int n_segments,
                       const int tiles_x, const int tiles_y, const int tile_size, const float near,
                       __global const float *tile_far, __global int *cursor, __global ulong *keys)
{
    const int i = get_global_id(0);
    if (i >= n_segments) return;
    int tx0, ty0, tx1, ty1;
    if (!segment_tiles(geo, strand_of, i, tiles_x, tiles_y, tile_size, near, &tx0, &ty0, &tx1, &ty1)) return;
    const float zn = segment_near(geo, i);
    const float mid = 0.5f * (geo[i].z + geo[i + 1].z);
    const ulong key = ((ulong)as_uint(mid) << 32) | (ulong)(uint)i;
    for (int ty = ty0; ty <= ty1; ++ty)
        for (int tx = tx0; tx <= tx1; ++tx) {
            if (zn > tile_far[ty * tiles_x + tx]) continue;
            keys[atomic_inc(&cursor[ty * tiles_x + tx])] = key;
        }
}

#define SORT_RUN 16

// per tile: its keys ascending (unique keys, so any correct sort gives the same order):
// insertion sort of runs of SORT_RUN keys, then bottom-up merges between keys and scratch
// (sequential passes: a third of heapsort's time on a CPU device)
__kernel void sort_tiles(__global const int *tile_start, __global ulong *keys, __global ulong *scratch)
{
    const int tile = get_global_id(0);
    __global ulong *a = keys + tile_start[tile];
    __global ulong *b = scratch + tile_start[tile];
    const int n = tile_start[tile + 1] - tile_start[tile];
    for (int r0 = 0; r0 < n; r0 += SORT_RUN) {
        const int r1 = min(r0 + SORT_RUN, n);
        for (int i = r0 + 1; i < r1; ++i) {
            const ulong v = a[i];
            int j = i - 1;
            while (j >= r0 && a[j] > v) {
                a[j + 1] = a[j];
                --j;
            }
            a[j + 1] = v;
        }
    }
    __global ulong *src = a, *dst = b;
    for (int width = SORT_RUN; width < n; width *= 2) {
        for (int lo = 0; lo < n; lo += 2 * width) {
            const int mid = min(lo + width, n), hi = min(lo + 2 * width, n);
            int i = lo, j = mid, k = lo;
            while (i < mid && j < hi) {
                const ulong x = src[i], y = src[j];
                if (x <= y) { dst[k++] = x; ++i; } else { dst[k++] = y; ++j; }
            }
            while (i < mid) dst[k++] = src[i++];
            while (j < hi) dst[k++] = src[j++];
        }
        __global ulong *t = src;
        src = dst;
        dst = t;
    }
    if (src != a)
        for (int i = 0; i < n; ++i) a[i] = src[i];
}

// The compositing of one tile; with ``two`` a second colour per vertex (color2) is composited
// with the same weights into out2 (its w unused), in the same loop (the direction pass).
static inline void composite_tile(
    __global const float4 *geo, __global const float4 *color, __global const int *tile_start,
    __global const ulong *keys, __global const float *head_depth, __global float4 *out,
    const int width, const int height, const int tiles_x, const int tile_size,
    const float opacity, const float depth_bias, const float profile, const float t_min,
    const int two, __global const float4 *color2, __global float4 *out2)
{
    const int tile = get_global_id(0);
    const int x0 = (tile % tiles_x) * tile_size;
    const int y0 = (tile / tiles_x) * tile_size;
    const int x1 = min(x0 + tile_size, width);   // exclusive
    const int y1 = min(y0 + tile_size, height);

    for (int y = y0; y < y1; ++y)
        for (int x = x0; x < x1; ++x)
            out[y * width + x] = (float4)(0.0f, 0.0f, 0.0f, 1.0f);
    if (two)
        for (int y = y0; y < y1; ++y)
            for (int x = x0; x < x1; ++x)
                out2[y * width + x] = (float4)(0.0f, 0.0f, 0.0f, 0.0f);
    int live = (x1 - x0) * (y1 - y0);

    const int end = tile_start[tile + 1];
    for (int k = tile_start[tile]; k < end && live > 0; ++k) {
        const int i = (int)(uint)(keys[k] & 0xffffffffUL);
        const float4 ga = geo[i], gb = geo[i + 1];
        const float dx = gb.x - ga.x, dy = gb.y - ga.y;
        const int xmajor = fabs(dx) >= fabs(dy);
        // along the major axis a, across it b
        const float a0 = xmajor ? ga.x : ga.y, da = xmajor ? dx : dy;
        const float b0 = xmajor ? ga.y : ga.x, db = xmajor ? dy : dx;
        if (da == 0.0f) continue;
        const float4 ca = color[i], cb = color[i + 1];
        const float4 da2 = two ? color2[i] : (float4)(0.0f), db2 = two ? color2[i + 1] : (float4)(0.0f);
        const float stretch = sqrt(dx * dx + dy * dy) / fabs(da);
        const int alo = xmajor ? x0 : y0, ahi = xmajor ? x1 : y1;  // tile range on a (exclusive hi)
        const int blo = xmajor ? y0 : x0, bhi = xmajor ? y1 : x1;
        const int as = (int)fmax(ceil(fmin(a0, a0 + da)), (float)alo);
        const int ae = (int)fmin(floor(fmax(a0, a0 + da)), (float)(ahi - 1));
        for (int a = as; a <= ae; ++a) {
            const float t = ((float)a - a0) / da;
            if (!(t >= 0.0f && t < 1.0f)) continue;
            const float bc = b0 + t * db;
            const float wpx = ga.w + t * (gb.w - ga.w);
            const float hw = 0.5f * wpx * stretch;      // half band width across the major axis
            const int bs = (int)fmax(ceil(bc - hw - 1.0f), (float)blo);
            const int be = (int)fmin(floor(bc + hw + 1.0f), (float)(bhi - 1));
            if (bs > be) continue;
            const float z = ga.z + t * (gb.z - ga.z);
            const float cr = ca.x + t * (cb.x - ca.x);
            const float cg = ca.y + t * (cb.y - ca.y);
            const float cbl = ca.z + t * (cb.z - ca.z);
            const float wide = profile * clamp(wpx - 1.0f, 0.0f, 1.0f);
            const float4 c2 = da2 + t * (db2 - da2);
            for (int b = bs; b <= be; ++b) {
                const int x = xmajor ? a : b, y = xmajor ? b : a;
                const int p = y * width + x;
                float4 o = out[p];
                if (o.w <= t_min) continue;
                const float cov = tent_cdf((float)b - bc + hw) - tent_cdf((float)b - bc - hw);
                if (!(cov > 0.0f)) continue;
                if (z > head_depth[p] + depth_bias) continue;
                const float alpha = opacity * fmin(cov, 1.0f);
                // tube profile: strands wider than a pixel darken toward their silhouette
                const float s = ((float)b - bc) / fmax(hw, 0.5f);
                const float shade = 1.0f - wide * fmin(s * s, 1.0f);
                const float wt = o.w * alpha * shade;
                o.x += wt * cr;
                o.y += wt * cg;
                o.z += wt * cbl;
                o.w *= 1.0f - alpha;
                if (o.w <= t_min) --live;
                out[p] = o;
                if (two) {
                    float4 o2 = out2[p];
                    o2.x += wt * c2.x;
                    o2.y += wt * c2.y;
                    o2.z += wt * c2.z;
                    out2[p] = o2;
                }
            }
        }
    }
}


__kernel void composite_tiles(
    __global const float4 *geo,        // per vertex (u, v, z, width_px)
    __global const float4 *color,      // per vertex (r, g, b, unused), linear
    __global const int *tile_start,    // ntiles + 1 offsets into keys
    __global const ulong *keys,        // per tile, ascending: depth bits << 32 | start vertex
    __global const float *head_depth,  // H x W camera z of the head, INFINITY where none
    __global float4 *out,              // H x W (r, g, b, T)
    const int width, const int height, const int tiles_x, const int tile_size,
    const float opacity, const float depth_bias, const float profile, const float t_min)
{
    composite_tile(geo, color, tile_start, keys, head_depth, out, width, height, tiles_x, tile_size, opacity,
                   depth_bias, profile, t_min, 0, color, out);
}

// composite_tiles with the direction pass: color2 (direction_colors) composited into out2
__kernel void composite_tiles_two(
    __global const float4 *geo, __global const float4 *color, __global const int *tile_start,
    __global const ulong *keys, __global const float *head_depth, __global float4 *out,
    const int width, const int height, const int tiles_x, const int tile_size,
    const float opacity, const float depth_bias, const float profile, const float t_min,
    __global const float4 *color2, __global float4 *out2)
{
    composite_tile(geo, color, tile_start, keys, head_depth, out, width, height, tiles_x, tile_size, opacity,
                   depth_bias, profile, t_min, 1, color2, out2);
}


// Per vertex: the unit image-space tangent (central difference of the projected vertices,
// one-sided at the root and the tip) in x, y and 1 in z, as the colour of the direction
// pass. The twin of _direction_colors in _strands.py, the same float32 operations in order.
static inline float2 unit2(float2 d)
{
    const float n = sqrt(d.x * d.x + d.y * d.y);
    return n > 0.0f ? (float2)(d.x / fmax(n, 1e-12f), d.y / fmax(n, 1e-12f)) : (float2)(0.0f, 0.0f);
}

__kernel void direction_colors(__global const float4 *geo, __global const int *strand_of,
                               __global const int *offsets, const int n_vertices, __global float4 *color)
{
    const int i = get_global_id(0);
    if (i >= n_vertices) return;
    const int s = strand_of[i];
    const float2 here = (float2)(geo[i].x, geo[i].y);
    float2 nxt = (float2)(0.0f, 0.0f), prv = (float2)(0.0f, 0.0f);
    if (i + 1 < offsets[s + 1]) nxt = (float2)(geo[i + 1].x, geo[i + 1].y) - here;
    if (i > offsets[s]) prv = here - (float2)(geo[i - 1].x, geo[i - 1].y);
    const float2 t = unit2(unit2(nxt) + unit2(prv));
    color[i] = (float4)(t.x, t.y, 1.0f, 0.0f);
}
