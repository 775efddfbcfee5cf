// Direction-constrained nearest-neighbour matching of strand points (contracts.md metrics).
//
// One work item per query point scans the reference points of the grid cells within
// D_MAX of it (cells sorted by cell id, `cell_start` their ranges), skipping every cell
// whose box lies farther than the distance still worth looking at. For each threshold t
// (squared distance dist2[t], cosine cos_t[t]) and variant v (0 signed, 1 unsigned |cos|)
// it keeps the nearest passing reference point; it also keeps the nearest reference point
// of any direction within D_MAX. Compile-time: NT (thresholds), N_OFFSETS, D_MAX2, ALL_FOUND.

__kernel void match_points(
    __global const float *query_pos,     // (M, 3)
    __global const float *query_dir,     // (M, 3)
    __global const float *ref_pos,       // (N, 3), sorted by cell
    __global const float *ref_dir,       // (N, 3), sorted by cell
    __global const int *ref_strand,      // (N,), sorted by cell
    __global const int *cell_start,      // (G0 * G1 * G2 + 1,)
    __constant const float *dist2,       // (NT,)
    __constant const float *cos_t,       // (NT,)
    __constant const int *offsets,       // (N_OFFSETS, 3) cell offsets, nearest first
    __constant const float *offset_gap2, // (N_OFFSETS,) least squared distance from the own cell
    const float ox, const float oy, const float oz, const float cell,
    const int g0, const int g1, const int g2,
    const int m,
    __global uint *matched_bits,         // (M,): bit 2 t + v
    __global int *matched_strand,        // (NT, 2, M) or unused when want_strand == 0
    __global float *nearest_d2,          // (M,): INFINITY when none within D_MAX
    __global float *nearest_cos,         // (M,): NAN when none
    const int want_strand)
{
    const int i = get_global_id(0);
    if (i >= m) return;
    const float qx = query_pos[3 * i], qy = query_pos[3 * i + 1], qz = query_pos[3 * i + 2];
    const float ux = query_dir[3 * i], uy = query_dir[3 * i + 1], uz = query_dir[3 * i + 2];
    float best[2 * NT];
    int best_strand[2 * NT];
    uint found = 0u;
    for (int k = 0; k < NT; ++k) {
        best[2 * k] = dist2[k];
        best[2 * k + 1] = dist2[k];
        best_strand[2 * k] = -1;
        best_strand[2 * k + 1] = -1;
    }
    float near_d2 = D_MAX2;
    float near_cos = NAN;
    int near_found = 0;
    const int cx = (int)floor((qx - ox) / cell);
    const int cy = (int)floor((qy - oy) / cell);
    const int cz = (int)floor((qz - oz) / cell);
    // the farthest distance at which any answer could still improve: it only shrinks
    float bound = D_MAX2;
    // cells in order of the least distance any point of the query's cell can have to them,
    // so that the bound shrinks early and the scan stops once no cell can hold an answer
    for (int o = 0; o < N_OFFSETS; ++o) {
        if (offset_gap2[o] > bound) break;
        const int x = cx + offsets[3 * o], y = cy + offsets[3 * o + 1], z = cz + offsets[3 * o + 2];
        if (x < 0 || x >= g0 || y < 0 || y >= g1 || z < 0 || z >= g2) continue;
        const float lx = ox + x * cell, ly = oy + y * cell, lz = oz + z * cell;
        const float ex = fmax(fmax(lx - qx, qx - (lx + cell)), 0.0f);
        const float ey = fmax(fmax(ly - qy, qy - (ly + cell)), 0.0f);
        const float ez = fmax(fmax(lz - qz, qz - (lz + cell)), 0.0f);
        const float box2 = ex * ex + ey * ey + ez * ez;
        if (box2 > bound) continue;
        const int c = x + g0 * (y + g1 * z);
        const int end = cell_start[c + 1];
        for (int j = cell_start[c]; j < end; ++j) {
            const float rx = ref_pos[3 * j] - qx, ry = ref_pos[3 * j + 1] - qy, rz = ref_pos[3 * j + 2] - qz;
            const float d2 = rx * rx + ry * ry + rz * rz;
            if (d2 > bound) continue;
            const float cs = ux * ref_dir[3 * j] + uy * ref_dir[3 * j + 1] + uz * ref_dir[3 * j + 2];
            if (d2 < near_d2 || (!near_found && d2 <= near_d2)) {
                near_d2 = d2;
                near_cos = cs;
                near_found = 1;
            }
            const float acs = fabs(cs);
            const uint before = found;
            for (int k = 0; k < NT; ++k) {
                if (d2 > dist2[k]) continue;
                const uint bs = 1u << (2 * k), bu = 1u << (2 * k + 1);
                if (cs >= cos_t[k] && (d2 < best[2 * k] || !(found & bs))) {
                    best[2 * k] = d2;
                    best_strand[2 * k] = ref_strand[j];
                    found |= bs;
                }
                if (acs >= cos_t[k] && (d2 < best[2 * k + 1] || !(found & bu))) {
                    best[2 * k + 1] = d2;
                    best_strand[2 * k + 1] = ref_strand[j];
                    found |= bu;
                }
            }
            if (found == ALL_FOUND || found != before) {
                bound = near_d2;
                for (int k = 0; k < 2 * NT; ++k) bound = fmax(bound, best[k]);
            }
        }
    }
    matched_bits[i] = found;
    nearest_d2[i] = near_found ? near_d2 : INFINITY;
    nearest_cos[i] = near_found ? near_cos : NAN;
    if (want_strand) {
        for (int k = 0; k < 2 * NT; ++k) matched_strand[(size_t)k * m + i] = best_strand[k];
    }
}
