// The numerical model of DESIGN.md in GLSL, with the names and arguments of its C++ twin in
// transfer_functions/transfer_function.h (alphaFromOpacity, compositeFrontToBack), and the
// sampling helpers every volume block calls. Section "model" is emitted into every program.
//
// GLSL has no log1p or expm1, and the naive log(1 + x) loses all digits of small opacities
// (0.999 per step is common with fine steps). The versions here use a short series near 0,
// where the cancellation would be, and the library function elsewhere, so that no
// algebraic rewriting by the GLSL compiler can undo them (the classic log(u) * x / (u - 1)
// trick is exactly what a compiler may simplify away).

//@section model
// log(1 + x) for x > -1, relative error about 1e-7 for every x.
float mvrLog1p(float x)
{
    if (abs(x) < 0.5) {
        // 2 atanh(z), z = x / (2 + x): |z| <= 1/3, eight odd terms reach float precision.
        float z = x / (2.0 + x);
        float z2 = z * z;
        float s = 1.0 / 15.0;
        s = s * z2 + 1.0 / 13.0;
        s = s * z2 + 1.0 / 11.0;
        s = s * z2 + 1.0 / 9.0;
        s = s * z2 + 1.0 / 7.0;
        s = s * z2 + 1.0 / 5.0;
        s = s * z2 + 1.0 / 3.0;
        s = s * z2 + 1.0;
        return 2.0 * z * s;
    }
    return log(1.0 + x);
}

// exp(x) - 1, relative error about 1e-7 for every x.
float mvrExpm1(float x)
{
    if (abs(x) < 0.5) {
        // Taylor series to x^10 / 10!: the remainder is below 1e-10 for |x| < 0.5.
        float s = 1.0 / 3628800.0;
        s = s * x + 1.0 / 362880.0;
        s = s * x + 1.0 / 40320.0;
        s = s * x + 1.0 / 5040.0;
        s = s * x + 1.0 / 720.0;
        s = s * x + 1.0 / 120.0;
        s = s * x + 1.0 / 24.0;
        s = s * x + 1.0 / 6.0;
        s = s * x + 0.5;
        s = s * x + 1.0;
        return x * s;
    }
    return exp(x) - 1.0;
}

// Opacity of a step of length ds through a medium with opacity a per unit distance u:
// 1 - (1 - a)^(ds / u). Defined for every input like the C++ function: a <= 0 or ds <= 0
// gives 0, a >= 1 gives 1, an infinite ratio gives 1.
float alphaFromOpacity(float a, float ds, float u)
{
    if (!(a > 0.0) || !(ds > 0.0)) {
        return 0.0;
    }
    if (a >= 1.0) {
        return 1.0;
    }
    float r = ds / u;
    if (!(r < 1e30)) {
        return 1.0;
    }
    return -mvrExpm1(r * mvrLog1p(-a));
}

// Step opacity and optical depth of one sample: a full step of an unmasked (or fully
// masked-in) sample takes the table's values for ds (alphaDs, tauDs); otherwise the model is
// evaluated for this sample's opacity per unit distance a (times the mask m) and length len:
// tau = -(len / u) ln(1 - a m), capped at MVR_TAU_MAX so that fully opaque samples keep finite
// colour weights, alpha = 1 - exp(-tau).
void mvrStepOptics(float alphaDs, float tauDs, float a, float m, float len, bool partial, float u,
                   out float alpha, out float tau)
{
    if (!partial && m >= 1.0) {
        alpha = alphaDs;
        tau = tauDs;
        return;
    }
    float am = a * min(m, 1.0);
    if (am >= 1.0) {
        alpha = len > 0.0 ? 1.0 : 0.0;
        tau = len > 0.0 ? MVR_TAU_MAX : 0.0;
    } else {
        tau = min(MVR_TAU_MAX, -(len / u) * mvrLog1p(-am));
        alpha = -mvrExpm1(-tau);
    }
}

// mvrStepOptics for a volume without a mask (m = 1), from the optical depth of a full step
// alone: a partial step of length len has the full step's depth scaled, tau = tauDs len / ds
// (the same -(len / u) ln(1 - a), without the logarithm), and alpha = 1 - exp(-tau) (for a
// full step the table's alpha of ds, to rounding). An opaque sample (depth MVR_TAU_MAX)
// stays opaque over any length > 0, as in mvrStepOptics. One exponential per sample, where
// reading alpha from the table cost a second texel (llvmpipe evaluates both sides of the
// partial-step branch anyway).
void mvrStepOpticsUnmasked(float tauDs, float len, bool partial, out float alpha, out float tau)
{
    tau = tauDs;
    if (partial) {
        tau = tauDs >= MVR_TAU_MAX ? (len > 0.0 ? MVR_TAU_MAX : 0.0) : min(MVR_TAU_MAX, tauDs * (len / mvrDs));
    }
    alpha = -mvrExpm1(-tau);
}

// Front-to-back compositing of one sample onto the premultiplied accumulator:
// C += (1 - A) alpha c, A += (1 - A) alpha.
void compositeFrontToBack(inout float cr, inout float cg, inout float cb, inout float ca,
                          float r, float g, float b, float alpha)
{
    float w = (1.0 - ca) * alpha;
    cr += w * r;
    cg += w * g;
    cb += w * b;
    ca += w;
}

// The ray's accumulator: premultiplied colour and optical depth (the CPU's RayAcc, which
// holds the depth in double). Front-to-back compositing of 1e5 faint samples in float, as
// C += (1 - A) alpha c, A += (1 - A) alpha, drifts by 1e-3 (1 - A rounds to 1 ulp of 1, a
// third of a 1e-7 sample); so the ray keeps optical depths, summed in three levels of at
// most 64 terms each (cascaded summation: every level's float sum has at most 64 rounding
// steps, and no compiler reordering can merge the levels). Level 1 composites up to 64
// samples with its own transmittance mvrL1T = prod(1 - alpha); a full level is folded into
// the next one, weighted by that level's transmittance exp(-tau). The ray's opacity is
// 1 - exp(-tau) of the total depth, evaluated once at the end.
vec4 mvrL1 = vec4(0.0);  // rgb: premultiplied colour, a: optical depth
float mvrL1T = 1.0;
int mvrL1N = 0;
vec4 mvrL2 = vec4(0.0);
int mvrL2N = 0;
vec4 mvrL3 = vec4(0.0);

void mvrFold2()
{
    mvrL3.rgb += exp(-mvrL3.a) * mvrL2.rgb;
    mvrL3.a += mvrL2.a;
    mvrL2 = vec4(0.0);
    mvrL2N = 0;
}

void mvrFold1()
{
    mvrL2.rgb += exp(-mvrL2.a) * mvrL1.rgb;
    mvrL2.a += mvrL1.a;
    mvrL1 = vec4(0.0);
    mvrL1T = 1.0;
    mvrL1N = 0;
    if (++mvrL2N == 64) {
        mvrFold2();
    }
}

// The ray's optical depth so far.
float mvrDepthSoFar()
{
    return mvrL3.a + mvrL2.a + mvrL1.a;
}

// Folds a full level 1 into level 2. The loops call it once per iteration, before their
// (at most four) mvrAccumulate calls, so level 1 holds at most 67 terms; not per sample: a
// CPU rasteriser (llvmpipe) runs the code of every branch whether a lane takes it or not,
// and the folds' exponentials would cost every sample.
void mvrKeepLevels()
{
    if (mvrL1N >= 64) {
        mvrFold1();
    }
}

// Composites one sample (premultiplied colour pc = alpha c, opacity alpha, optical depth
// tau = -ln(1 - alpha)) behind what the ray holds; true when the ray's opacity reached
// mvrTermination (its depth reached mvrTauStop = -ln(1 - termination)).
bool mvrAccumulate(vec3 pc, float alpha, float tau)
{
    mvrL1.rgb += mvrL1T * pc;
    mvrL1T *= 1.0 - alpha;
    mvrL1.a += tau;
    ++mvrL1N;
    return mvrDepthSoFar() >= mvrTauStop;
}

// The ray's premultiplied colour and opacity.
vec4 mvrResult()
{
    mvrFold1();
    mvrFold2();
    return vec4(mvrL3.rgb, -mvrExpm1(-mvrL3.a));
}

// The interval [t0, t1] of the ray o + t d (index space, t in world units) inside the box
// [lo, hi], clipped to [tmin, tmax]; false when empty. A direction component of exactly 0
// (a ray parallel to a pair of faces) is tested explicitly: 0 * inf would give NaN. t is
// counted from the ray's reference point (main: t - mvrTRef), so o is near the volume and
// t0, t1 are small numbers however far away the camera is.
bool mvrSlab(vec3 o, vec3 d, vec3 lo, vec3 hi, float tmin, float tmax, out float t0, out float t1)
{
    t0 = tmin;
    t1 = tmax;
    for (int a = 0; a < 3; ++a) {
        if (d[a] == 0.0) {
            if (o[a] < lo[a] || o[a] > hi[a]) {
                return false;
            }
            continue;
        }
        float inv = 1.0 / d[a];
        float ta = (lo[a] - o[a]) * inv;
        float tb = (hi[a] - o[a]) * inv;
        t0 = max(t0, min(ta, tb));
        t1 = min(t1, max(ta, tb));
    }
    return t1 > t0 && t1 < MVR_FAR;
}

// Length of sample k's segment [(k - 1/2) ds, (k + 1/2) ds) inside [t0, t1].
float mvrSegment(int k, float t0, float t1)
{
    float a = max(t0, (float(k) - 0.5) * mvrDs);
    float b = min(t1, (float(k) + 0.5) * mvrDs);
    return max(0.0, b - a);
}

// Trilinear CT value at index position p (voxel centres at integers). The texture clamps to
// its edge, which is the CPU's clamped cell lookup. Level 0 explicitly: there are no mipmaps,
// and implicit derivatives inside the per-ray loops would be undefined and cost time.
float mvrFetchLinear(sampler3D grid, vec3 p, vec3 invSize)
{
    return textureLod(grid, (p + 0.5) * invSize, 0.0).r;
}

// Trilinear value of a float grid, which may hold NaN: NaN voxels are no data, so the valid
// corners of the cell are interpolated with renormalised weights; when all eight are NaN it
// returns MVR_NO_DATA (GLSL 1.50 cannot write a NaN literal), which nan_check rejects. As the
// CPU's clamped cell lookup: the cell is clamped into the grid.
#define MVR_NO_DATA (-3.0e38)
void mvrNanSafeCorner(sampler3D grid, ivec3 c, ivec3 hi, float w, inout float sum, inout float wsum)
{
    float v = texelFetch(grid, min(c, hi), 0).r;
    if (!isnan(v)) {
        sum += w * v;
        wsum += w;
    }
}

// The eight corners are written out, not looped over: llvmpipe stops a fragment's loops
// after 65535 iterations in all (its loop limiter), so per-sample loops would cut long rays.
float mvrFetchLinearNanSafe(sampler3D grid, vec3 p, vec3 size)
{
    vec3 q = clamp(p, vec3(0.0), size - 1.0);
    ivec3 i0 = ivec3(floor(q));
    vec3 f = q - vec3(i0);
    vec3 g = vec3(1.0) - f;
    ivec3 hi = ivec3(size) - 1;
    float sum = 0.0, wsum = 0.0;
    mvrNanSafeCorner(grid, i0 + ivec3(0, 0, 0), hi, g.x * g.y * g.z, sum, wsum);
    mvrNanSafeCorner(grid, i0 + ivec3(1, 0, 0), hi, f.x * g.y * g.z, sum, wsum);
    mvrNanSafeCorner(grid, i0 + ivec3(0, 1, 0), hi, g.x * f.y * g.z, sum, wsum);
    mvrNanSafeCorner(grid, i0 + ivec3(1, 1, 0), hi, f.x * f.y * g.z, sum, wsum);
    mvrNanSafeCorner(grid, i0 + ivec3(0, 0, 1), hi, g.x * g.y * f.z, sum, wsum);
    mvrNanSafeCorner(grid, i0 + ivec3(1, 0, 1), hi, f.x * g.y * f.z, sum, wsum);
    mvrNanSafeCorner(grid, i0 + ivec3(0, 1, 1), hi, g.x * f.y * f.z, sum, wsum);
    mvrNanSafeCorner(grid, i0 + ivec3(1, 1, 1), hi, f.x * f.y * f.z, sum, wsum);
    return wsum > 0.0 ? sum / wsum : MVR_NO_DATA;
}

// Nearest voxel, clamped into the grid, read without filtering.
float mvrFetchNearest(sampler3D grid, vec3 p, vec3 size)
{
    return texelFetch(grid, clamp(ivec3(floor(p + 0.5)), ivec3(0), ivec3(size) - 1), 0).r;
}

// A volume's mask inside an atlas page: q is the position relative to the crop box's first
// voxel; clamping q to the box's voxel centres [0, qmax] keeps the filter off neighbouring
// masks in the atlas and equals the CPU's clamped lookup.
float mvrFetchMaskLinear(sampler3D page, vec3 q, vec3 qmax, vec3 offset, vec3 invPage)
{
    return textureLod(page, (clamp(q, vec3(0.0), qmax) + offset + 0.5) * invPage, 0.0).r;
}

float mvrFetchMaskNearest(sampler3D page, vec3 q, vec3 qmax, vec3 offset)
{
    ivec3 i = clamp(ivec3(floor(q + 0.5)), ivec3(0), ivec3(qmax));
    return texelFetch(page, i + ivec3(offset), 0).r;
}

// Entry `entry` of a table that starts at row `row0` of mvrTables. A table longer than the
// texture is wide wraps onto further rows (MVR_TABLE_WRAP, only then: integer division per
// sample is slow on SIMD hardware).
vec4 mvrTableFetch(int entry, int row0)
{
#ifdef MVR_TABLE_WRAP
    return texelFetch(mvrTables, ivec2(entry % mvrTableWidth, row0 + entry / mvrTableWidth), 0);
#else
    return texelFetch(mvrTables, ivec2(entry, row0), 0);
#endif
}

//@section stiff
// ---- stiff samples (plugin/core/tf_table.h, the CPU's stiff_segment) ----------------------
// Emitted only when some volume's TF reaches kStiffOpacity (VolumePlan::stiff).
// A volume's extinction-integral row holds per node i: P(i) as a float pair (x + y), the
// opaque cells up to i (z; each weighs kTauMax / ds), the opacity per unit distance (w).
// T: stored -> coordinate (x, y), nodes n (z), unit distance (w).

// mean_log_transmittance (transfer_function.h): the mean of -ln(1 - a) while a goes linearly
// from a0 to a1, in closed form (finite where one end is 1); both ends 1: opaque, not here.
float mvrMeanLogT(float a0, float a1)
{
    float d = a1 - a0;
    if (abs(d) < 1e-6) {
        return -mvrLog1p(-min(0.5 * (a0 + a1), 0.99999994));
    }
    float v0 = 1.0 - a0, v1 = 1.0 - a1;
    float h0 = v0 > 0.0 ? v0 * log(v0) - v0 : 0.0;
    float h1 = v1 > 0.0 ? v1 * log(v1) - v1 : 0.0;
    return (h1 - h0) / d;
}

// The integrals up to table coordinate x (continued beyond the ends with the end values),
// within a cell in closed form, as on the CPU (TfTable::prefix_at): P's two floats and the
// opaque cells (P), the colour-weighted integral (Q). rows: x the extinction integral's row
// (P pair, opaque cells, a), y a colour row, w the colour integral's row.
void mvrPrefixAt(float x, ivec4 rows, vec4 T, out vec3 P, out vec3 Q)
{
    float top = T.z - 1.0;
    if (x < 0.0 || x > top) {
        int e = x < 0.0 ? 0 : int(top);
        vec4 q = mvrTableFetch(e, rows.x);
        vec3 c = mvrTableFetch(e, rows.y).rgb;
        vec3 q0 = mvrTableFetch(e, rows.w).rgb;
        float dist = x < 0.0 ? x : x - top;
        P = x < 0.0 ? vec3(0.0) : q.xyz;
        Q = x < 0.0 ? vec3(0.0) : q0;
        if (q.w >= 1.0) {
            P.z += dist;
        } else {
            float w = dist * -mvrLog1p(-q.w) / T.w;
            P.y += w;
            Q += w * c;
        }
        return;
    }
    int i = min(int(x), int(top) - 1);
    float f = x - float(i);
    vec4 q0 = mvrTableFetch(i, rows.x), q1 = mvrTableFetch(i + 1, rows.x);
    P = q0.xyz;
    Q = mvrTableFetch(i, rows.w).rgb;
    if (!(f > 0.0)) {
        return;
    }
    float a1 = mix(q0.w, q1.w, f);
    if (q0.w >= 1.0 && a1 >= 1.0) {
        P.z += f;
        return;
    }
    float w = f * mvrMeanLogT(q0.w, a1) / T.w;
    P.y += w;
    Q += w * mix(mvrTableFetch(i, rows.y).rgb, mvrTableFetch(i + 1, rows.y).rgb, 0.5 * f);
}

vec3 mvrStiffColor(float x, int row, vec4 T)
{
    return mvrTableFetch(int(clamp(floor(x + 0.5), 0.0, T.z - 1.0)), row).rgb;
}

// The segment of a volume's only sample on a ray (at index position q, index step s per
// sample, length len of ds): the ray's stretch inside the box, in steps from the sample
// (the CPU's stiff_sample does the same).
vec2 mvrOnlySegment(vec3 q, vec3 s, vec3 lo, vec3 hi, float len)
{
    // Per axis, where the ray crosses the box's two planes (no limit along an axis it does not
    // move on); no loop (llvmpipe's loop limiter).
    bvec3 still = equal(s, vec3(0.0));
    vec3 t0 = (lo - q) / mix(s, vec3(1.0), still), t1 = (hi - q) / mix(s, vec3(1.0), still);
    vec3 a = mix(min(t0, t1), vec3(-0.5), still), b = mix(max(t0, t1), vec3(0.5), still);
    vec2 fb = vec2(max(-0.5, max(a.x, max(a.y, a.z))), min(0.5, min(b.x, min(b.y, b.z))));
    return fb.y > fb.x ? fb : vec2(-0.5, 0.5) * (len / mvrDs);
}

// Where a segment from coordinate xf to xb first enters an opaque cell, as a fraction of the
// segment (1: it enters none). rows.z: the opaque-neighbour row (per node the first opaque
// cell at or after it, the top of the last one at or below it). No loop: llvmpipe's loop
// limiter counts every loop a fragment passes, taken or not.
float mvrOpaqueEntry(float xf, float xb, ivec4 rows, vec4 T)
{
    float top = T.z - 1.0;
    bool opaque_lo = mvrTableFetch(0, rows.x).w >= 1.0;
    bool opaque_hi = mvrTableFetch(int(top), rows.x).w >= 1.0;
    if (xb > xf) {
        if (xf < 0.0 && opaque_lo) {
            return 0.0;
        }
        float e = mvrTableFetch(int(clamp(floor(xf), 0.0, top)), rows.z).x;
        if (e >= T.z) {
            if (!opaque_hi) {
                return 1.0;
            }
            e = top;
        }
        float xe = max(xf, e);
        return xe < xb ? (xe - xf) / (xb - xf) : 1.0;
    }
    if (xf > top && opaque_hi) {
        return 0.0;
    }
    float e = mvrTableFetch(int(clamp(ceil(xf), 0.0, top)), rows.z).y;
    if (e < 0.0) {
        if (!opaque_lo) {
            return 1.0;
        }
        e = 0.0;
    }
    float xe = min(xf, e);
    return xe > xb ? (xf - xe) / (xf - xb) : 1.0;
}

// A stiff sample's segment from stored scalar sf to sb of length len (the CPU's
// stiff_segment): its part in front of an opaque stretch with the optical depth exact from P
// and the extinction-weighted colour dQ / dP; where it enters one, the rest of the light in
// the stretch's colour. Returns the effective colour (rgb) and the optical depth (a).
vec4 mvrStiffSegment(float sf, float sb, float len, vec4 T, ivec4 rows)
{
    float xf = sf * T.x + T.y, xb = sb * T.x + T.y;
    float end = abs(xb - xf) >= 1e-4 ? mvrOpaqueEntry(xf, xb, rows, T) : 1.0;
    float xe = mix(xf, xb, end);
    vec3 C = vec3(0.0);
    float tau = 0.0;
    if (end > 0.0) {
        vec3 c = mvrStiffColor(0.5 * (xf + xb), rows.y, T);
        if (abs(xe - xf) >= 1e-4) {
            vec3 pf, qf, pb, qb;
            mvrPrefixAt(xf, rows, T, pf, qf);
            mvrPrefixAt(xe, rows, T, pb, qb);
            float dp = (pb.x - pf.x) + (pb.y - pf.y);
            tau = clamp(len * end * dp / (xe - xf), 0.0, MVR_TAU_MAX);
            if (abs(dp) > 1e-30) {
                c = clamp((qb - qf) / dp, 0.0, 1.0);
            }
        } else {
            // No change along the piece: the extinction at its point.
            float x = clamp(0.5 * (xf + xe), 0.0, T.z - 1.0);
            int i = min(int(x), max(0, int(T.z) - 2));
            float a = mix(mvrTableFetch(i, rows.x).w, mvrTableFetch(min(i + 1, int(T.z) - 1), rows.x).w, x - float(i));
            tau = a >= 1.0 ? MVR_TAU_MAX : min(MVR_TAU_MAX, -mvrLog1p(-a) * len * end / T.w);
        }
        C = -mvrExpm1(-tau) * c;
    }
    if (end < 1.0) {
        C += exp(-tau) * mvrStiffColor(xe + (xb > xf ? 0.5 : -0.5), rows.y, T);
        tau = MVR_TAU_MAX;
    }
    tau = min(tau, MVR_TAU_MAX);
    float alpha = -mvrExpm1(-tau);
    return vec4(alpha > 1e-30 ? clamp(C / alpha, 0.0, 1.0) : mvrStiffColor(0.5 * (xf + xb), rows.y, T), tau);
}
