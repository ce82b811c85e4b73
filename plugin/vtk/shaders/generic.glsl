// The program of a scene with many visible volumes (more than kGenericVolumeCount, see
// shader_source.h): one loop over the volumes instead of one block of code per volume, so
// that the source does not grow with their number (32 or 100 overlapping volumes compile in
// the time of three). The volumes' parameters are rows of a float texture (mvrVolumes), not
// uniforms: a row per volume, MVR_VOLUME_TEXELS texels each (the layout is written by
// gl_renderer.cpp, VolumeRow):
//   0..2  columns of the world -> index matrix (xyz) and the index position of the rays'
//         reference point (w: x, y, z)
//   3     box lo (xyz), opacity unit distance u (w)
//   4     box hi (xyz), grid index (w)
//   5     table mapping: entry = stored * x + y, clamped to [0, z]; w: 1 linear, 0 nearest
//   6     table rows (x: colour and alpha of ds, y: a per u and tau of ds), mask page
//         (z, -1: no mask), table row of colour and tau of ds (w)
//   7..9  mask: crop box's first voxel, crop size - 1, offset in its atlas page (xyz)
//   14..16 (MVR_STIFF only) stiff samples (model.glsl section stiff): the key e.a is compared
//         with, stored -> table coordinate (y, z), nodes (w) (14); unit distance, the rows of
//         the extinction integral, of a colour and of the opaque neighbours (15); the row of
//         the colour-weighted integral (16 x)
//   10..13 (MVR_PREINTEGRATION only) pre-integration: table x0, y0, n, 1 when this volume
//         is pre-integrated (10); TF range lo, hi, extinction below and above (11); colour
//         below (12 xyz) and above (13 xyz) the range; stored -> rescaled slope (12 w),
//         intercept (13 w)
// The march is march_subspace.glsl's (the same selector, direct runs, subspaces of at most
// MVR_K samples and overlap sections), with the per-volume blocks turned into loops. The
// grids and mask pages stay separate samplers (GLSL 1.50 indexes sampler arrays only with
// constants): mvrFetchG and mvrFetchMaskG pick one by an if per grid or page, which are few.
//
// Slots of section "volumes":
//   FETCH_CASES  per grid (section "fetch_case"): return its value at p when grid == {{G}};
//                "fetch_case_one" when every volume interpolates alike (all trilinear or
//                all nearest), which leaves out the other read.
//   MASK_CASES   per mask page (section "mask_case", or "mask_case_linear" /
//                "mask_case_nearest" likewise): the same for the masks.
// Section "march" takes OVERLAP (march_subspace.glsl "sequential" or "mixture").

//@section volumes
// ---- the volumes, generic: parameters in mvrVolumes, per-ray state in arrays
uniform sampler2D mvrVolumes;

// This ray's samples in volume v: k in [mvrKbA[v], mvrKeA[v]], the index position of the
// first and the step (xyz) with the partial lengths of the first and last sample (w).
int mvrKbA[MVR_NUM_VOLUMES];
int mvrKeA[MVR_NUM_VOLUMES];
vec4 mvrP0A[MVR_NUM_VOLUMES];
vec4 mvrStepA[MVR_NUM_VOLUMES];
#ifdef MVR_PREINTEGRATION
// Pre-integrated volumes: the sample whose front scalar mvrPreFrontA holds.
int mvrPreKA[MVR_NUM_VOLUMES];
float mvrPreFrontA[MVR_NUM_VOLUMES];
#endif

// What classifying a sample of one volume needs, read once per run of samples.
struct MvrVolume {
    vec3 lo, hi;
    float unit;
    int grid;
    bool linear;
    vec3 lut;
    ivec3 rows;
    int page;
    vec3 mlo, mmax, moff;
#ifdef MVR_STIFF
    float stiffKey;
    vec4 stiffTable;
    ivec4 stiffRows;
#endif
#ifdef MVR_PREINTEGRATION
    bool pre;
    vec4 table, range;
    vec3 clo, chi;
    vec2 rescale;
#endif
};

vec4 mvrVolumeTexel(int v, int i)
{
    return texelFetch(mvrVolumes, ivec2(i, v), 0);
}

MvrVolume mvrLoadVolume(int v)
{
    MvrVolume P;
    vec4 t3 = mvrVolumeTexel(v, 3), t4 = mvrVolumeTexel(v, 4), t5 = mvrVolumeTexel(v, 5);
    vec4 t6 = mvrVolumeTexel(v, 6);
    P.lo = t3.xyz;
    P.unit = t3.w;
    P.hi = t4.xyz;
    P.grid = int(t4.w);
    P.lut = t5.xyz;
    P.linear = t5.w > 0.5;
    P.rows = ivec3(t6.xyw);
    P.page = int(t6.z);
    if (P.page >= 0) {
        P.mlo = mvrVolumeTexel(v, 7).xyz;
        P.mmax = mvrVolumeTexel(v, 8).xyz;
        P.moff = mvrVolumeTexel(v, 9).xyz;
    }
#ifdef MVR_STIFF
    vec4 t14 = mvrVolumeTexel(v, 14), t15 = mvrVolumeTexel(v, 15);
    P.stiffKey = t14.x;
    P.stiffTable = vec4(t14.yzw, t15.x);
    P.stiffRows = ivec4(t15.yzw, mvrVolumeTexel(v, 16).x);
#endif
#ifdef MVR_PREINTEGRATION
    P.table = mvrVolumeTexel(v, 10);
    P.pre = P.table.w > 0.5;
    if (P.pre) {
        P.range = mvrVolumeTexel(v, 11);
        vec4 t12 = mvrVolumeTexel(v, 12), t13 = mvrVolumeTexel(v, 13);
        P.clo = t12.xyz;
        P.chi = t13.xyz;
        P.rescale = vec2(t12.w, t13.w);
    }
#endif
    return P;
}

// The stored CT value of grid `grid` at index position p.
float mvrFetchG(int grid, bool linear, vec3 p)
{
    //MVR::FETCH_CASES
    return 0.0;
}

// The mask fraction of a mask on page `page` at q (relative to the crop box's first voxel).
float mvrFetchMaskG(int page, bool linear, vec3 q, vec3 qmax, vec3 offset)
{
    //MVR::MASK_CASES
    return 0.0;
}

// Every volume's interval on this ray, once per ray (volume.glsl mvrSetup<v>, in a loop).
void mvrSetupAll(vec3 woff, vec3 d, float tmin, float tmax)
{
    for (int v = 0; v < MVR_NUM_VOLUMES; ++v) {
        mvrKbA[v] = 0;
        mvrKeA[v] = -1;
#ifdef MVR_PREINTEGRATION
        mvrPreKA[v] = -2147483647;
#endif
        vec4 a0 = mvrVolumeTexel(v, 0), a1 = mvrVolumeTexel(v, 1), a2 = mvrVolumeTexel(v, 2);
        mat3 A = mat3(a0.xyz, a1.xyz, a2.xyz);
        vec3 oi = vec3(a0.w, a1.w, a2.w) + A * woff;
        vec3 di = A * d;
        float t0, t1;
        if (!mvrSlab(oi, di, mvrVolumeTexel(v, 3).xyz, mvrVolumeTexel(v, 4).xyz, tmin, tmax, t0,
                     t1)) {
            continue;
        }
        int kb = int(floor(t0 / mvrDs - 0.5)) + 1;
        int ke = int(ceil(t1 / mvrDs + 0.5)) - 1;
        if (ke < kb) {
            continue;
        }
        mvrKbA[v] = kb;
        mvrKeA[v] = ke;
        mvrP0A[v] = vec4(oi + (float(kb) * mvrDs) * di, mvrSegment(kb, t0, t1));
        mvrStepA[v] = vec4(di * mvrDs, mvrSegment(ke, t0, t1));
        mvrAnyHit = true;
    }
}

// Classifies sample k of volume v (parameters P): volume.glsl mvrClassify<v>, generic.
bool mvrClassifyG(int v, MvrVolume P, int k, out vec3 c, out float alpha, out float tau)
{
    int kb = mvrKbA[v];
    vec3 p = clamp(mvrP0A[v].xyz + float(k - kb) * mvrStepA[v].xyz, P.lo, P.hi);
    float m = 1.0;
#ifdef MVR_MASKS
    if (P.page >= 0) {
        m = mvrFetchMaskG(P.page, P.linear, p - P.mlo, P.mmax, P.moff);
        if (!(m > 0.0)) {
            return false;
        }
    }
#endif
#ifdef MVR_PREINTEGRATION
    if (P.pre) {
        // volume.glsl classify_pre, generic.
        int ke = mvrKeA[v];
        bool one = kb == ke;
        float off = float(k - kb);
        float fo = k == kb && !one ? 0.5 - mvrP0A[v].w / mvrDs : off - 0.5;
        float bo = k == ke && !one ? off - 0.5 + mvrStepA[v].w / mvrDs : off + 0.5;
        float sf = mvrPreKA[v] == k
                       ? mvrPreFrontA[v]
                       : mvrFetchG(P.grid, P.linear,
                                   clamp(mvrP0A[v].xyz + fo * mvrStepA[v].xyz, P.lo, P.hi));
        float sb = mvrFetchG(P.grid, P.linear, clamp(mvrP0A[v].xyz + bo * mvrStepA[v].xyz, P.lo, P.hi));
        mvrPreKA[v] = k + 1;
        mvrPreFrontA[v] = sb;
        float plen = mvrDs;
        if (k == kb) {
            plen = mvrP0A[v].w;
        }
        if (k == ke) {
            plen = mvrStepA[v].w;
        }
#ifdef MVR_STIFF
        return mvrPreClassifyStiff(sf, sb, m, plen, P.unit, P.rescale, P.table, P.range, P.clo, P.chi,
                                   P.stiffKey, P.stiffTable, P.stiffRows, c, alpha, tau);
#else
        return mvrPreClassify(sf, sb, m, plen, P.unit, P.rescale, P.table, P.range, P.clo, P.chi,
                              c, alpha, tau);
#endif
    }
#endif
    float val = mvrFetchG(P.grid, P.linear, p);
#ifdef MVR_NAN_GRIDS
    if (isnan(val) || val <= MVR_NO_DATA) {
        return false;  // only grids with NaN voxels can give these (GridPlan::nan)
    }
#endif
    int idx = int(clamp(val * P.lut.x + P.lut.y, 0.0, P.lut.z));
    float len = mvrDs;
    bool partial = false;
    if (k == kb) {
        len = mvrP0A[v].w;
        partial = true;
    }
    if (k == mvrKeA[v]) {
        len = mvrStepA[v].w;
        partial = true;
    }
#ifdef MVR_MASKS
    vec4 e = mvrTableFetch(idx, P.rows.x);
    vec4 aux = mvrTableFetch(idx, P.rows.y);
    mvrStepOptics(e.a, aux.y, aux.x, m, len, partial, P.unit, alpha, tau);
#else
    vec4 e = mvrTableFetch(idx, P.rows.z);  // colour and tau of ds (volume.glsl opacity_unmasked)
    mvrStepOpticsUnmasked(e.a, len, partial, alpha, tau);
#endif
#ifdef MVR_STIFF
    if (e.a >= P.stiffKey) {
        // volume.glsl classify_stiff, generic (MVR_STIFF: some volume's TF reaches
        // kStiffOpacity; the others have a key no entry reaches).
        int ke = mvrKeA[v];
        bool one = kb == ke;
        float off = float(k - kb);
        float fo = k == kb && !one ? 0.5 - mvrP0A[v].w / mvrDs : off - 0.5;
        float bo = k == ke && !one ? off - 0.5 + mvrStepA[v].w / mvrDs : off + 0.5;
        if (one) {
            vec2 fb = mvrOnlySegment(mvrP0A[v].xyz, mvrStepA[v].xyz, P.lo, P.hi, len);
            fo = fb.x;
            bo = fb.y;
        }
        float sf = mvrFetchG(P.grid, P.linear, clamp(mvrP0A[v].xyz + fo * mvrStepA[v].xyz, P.lo, P.hi));
        float sb = mvrFetchG(P.grid, P.linear, clamp(mvrP0A[v].xyz + bo * mvrStepA[v].xyz, P.lo, P.hi));
        if (isnan(sf)) {
            sf = sb;
        }
        if (isnan(sb)) {
            sb = sf;
        }
        vec4 o = mvrStiffSegment(sf, sb, len, P.stiffTable, P.stiffRows);
        tau = o.a;
        if (m < 1.0 && tau > 0.0) {
            float am = min(-mvrExpm1(-tau * P.unit / len) * m, 0.99999994);
            tau = -mvrLog1p(-am) * len / P.unit;
        }
        tau = min(tau, MVR_TAU_MAX);
        alpha = -mvrExpm1(-tau);
        e.rgb = o.rgb;
    }
#endif
    c = e.rgb;
    return alpha > 0.0;
}

bool mvrSampleG(int v, MvrVolume P, int k)
{
    vec3 c;
    float alpha, tau;
    if (!mvrClassifyG(v, P, k, c, alpha, tau)) {
        return false;
    }
    return mvrAccumulate(alpha * c, alpha, tau);
}

//@section fetch_case
if (grid == {{G}}) {
    if (linear) {
        return {{LINEAR}};
    }
    return {{NEAREST}};
}

//@section fetch_case_one
// Every volume of the plan reads its grid the same way ({{HOW}}): no test, one read (a
// CPU rasteriser such as llvmpipe runs both sides of a branch).
if (grid == {{G}}) {
    return {{FETCH}};
}

//@section mask_case
if (page == {{P}}) {
    if (linear) {
        return mvrFetchMaskLinear(mvrMaskPage{{P}}, q, qmax, offset, mvrMaskPageInvSize{{P}});
    }
    return mvrFetchMaskNearest(mvrMaskPage{{P}}, q, qmax, offset);
}

//@section mask_case_linear
if (page == {{P}}) {
    return mvrFetchMaskLinear(mvrMaskPage{{P}}, q, qmax, offset, mvrMaskPageInvSize{{P}});
}

//@section mask_case_nearest
if (page == {{P}}) {
    return mvrFetchMaskNearest(mvrMaskPage{{P}}, q, qmax, offset);
}

//@section march
//MVR::OVERLAP

void mvrMarch()
{
    const int kNone = 2147483647;
    int kmin = kNone;
    int kmax = -kNone;
    for (int v = 0; v < MVR_NUM_VOLUMES; ++v) {
        if (mvrKeA[v] >= mvrKbA[v]) {
            kmin = min(kmin, mvrKbA[v]);
            kmax = max(kmax, mvrKeA[v]);
        }
    }
    int s0 = kmin;
    // Subspace length: K until the ray has seen opacity, then mvrSubspaceLength (section
    // "subspace_length"); it changes the work, not the picture.
    int len = MVR_K;
    float rate = 0.0;  // optical depth per sample in the subspaces so far
    while (s0 <= kmax) {
        int nactive = 0;
        int only = -1;
        int next = kNone;  // first sample of the next volume to enter after s0
        int end = kNone;   // last sample of the first active volume to leave
        for (int v = 0; v < MVR_NUM_VOLUMES; ++v) {
            if (mvrKeA[v] >= mvrKbA[v] && mvrKeA[v] >= s0) {
                if (mvrKbA[v] > s0) {
                    next = min(next, mvrKbA[v]);
                } else {
                    ++nactive;
                    only = v;
                    end = min(end, mvrKeA[v]);
                }
            }
        }
        if (nactive == 0) {
            if (next == kNone) {
                break;
            }
            s0 = next;  // jump over the empty stretch
            continue;
        }
        if (nactive == 1) {
            // One volume: composited directly, four samples per iteration (volume.glsl
            // mvrDirect<v>: llvmpipe's loop limiter).
            int e = min(end, next - 1);
            MvrVolume P = mvrLoadVolume(only);
            bool done = false;
            for (int k = s0; k <= e && !done; k += 4) {
                mvrKeepLevels();
                done = mvrSampleG(only, P, k) || (k + 1 <= e && mvrSampleG(only, P, k + 1)) ||
                       (k + 2 <= e && mvrSampleG(only, P, k + 2)) ||
                       (k + 3 <= e && mvrSampleG(only, P, k + 3));
            }
            if (done) {
                break;
            }
            s0 = e + 1;
            continue;
        }
        len = mvrSubspaceLength(len, rate);
        int s1 = min(s0 + len - 1, min(end, next - 1));
        bool fresh = true;  // march_subspace.glsl: the first active volume writes every slot
        for (int v = 0; v < MVR_NUM_VOLUMES; ++v) {
            if (mvrKeA[v] >= s0 && mvrKbA[v] <= s0) {
                MvrVolume P = mvrLoadVolume(v);
                for (int k = s0; k <= s1; ++k) {
                    vec3 c = vec3(0.0);
                    float alpha = 0.0, tau = 0.0;
                    bool hit = mvrClassifyG(v, P, k, c, alpha, tau);
                    mvrSlotPut(k - s0, fresh, hit, c, alpha, tau);
                }
                fresh = false;
            }
        }
        if (mvrComposeSubspace(s1 - s0 + 1, rate)) {
            break;
        }
        s0 = s1 + 1;
    }
}

//@section setup_call
mvrSetupAll(woff, dir, tmin, tmax);
