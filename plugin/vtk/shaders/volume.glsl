// What one visible, non-empty volume puts into the program, and the declarations per CT grid
// and per mask atlas page. Every name carries the volume's index {{V}} among the visible
// volumes, so the blocks of several volumes live side by side; an invisible or empty volume
// is not in the plan and gets no block.
//
// Placeholders: {{V}} volume index (names stay out of the source, so that scenes of the
// same structure share one program); {{G}} its grid; {{FETCH}} the expression giving the
// stored CT value at p (filtered or nearest read times the grid's normalisation factor);
// {{P}} its mask atlas page.
//
// Slots of section "volume":
//   PRE_DECL    a pre-integrated volume's table uniforms and CT reader (section "pre_decl");
//               empty for the others.
//   MASK_DECL   the mask's uniforms and reader (section "mask_decl"); empty without a mask.
//   CLASSIFY    the rest of the classifier after the mask: section "classify_table" (one
//               table entry per sample, with NAN_CHECK and OPACITY filled into it) or, for a
//               pre-integrated volume, "classify_pre" (the segment's two end scalars).
//   NAN_CHECK   "return false" for a NaN value (section "nan_check"); only for float grids,
//               the only ones that can hold NaN.
//   MASK_CALL   m = the interpolated mask fraction, and an early "return false" where it is 0
//               (section "mask_linear" or "mask_nearest"); empty without a mask.
//   OPACITY     must set e (the table entry, colour in e.rgb), alpha (the opacity of this
//               sample over its segment length len) and tau (its optical depth, which the
//               ray accumulates) from the table index idx, the mask m and len: section
//               "opacity", or "opacity_unmasked" for a volume without a mask (one texel read
//               and no logarithm).

//@section grid_decl
// CT grid {{G}}: {{DESC}}.
uniform sampler3D mvrGrid{{G}};
uniform vec3 mvrGridInvSize{{G}};   // 1 / dims: texture coordinate of index p is (p + 0.5) / dims
uniform vec3 mvrGridSize{{G}};      // dims (float: whole numbers)

//@section mask_page_decl
// Mask atlas page {{P}}: the masks of several volumes packed side by side (8 bit, filtered).
uniform sampler3D mvrMaskPage{{P}};
uniform vec3 mvrMaskPageInvSize{{P}};

//@section volume
// ---- volume {{V}}
uniform mat3 mvrIndexMat{{V}};      // world -> this volume's index space, linear part
uniform vec3 mvrRayO{{V}};          // index position of the rays' reference point (main)
uniform vec3 mvrBoxLo{{V}};         // the box marched in index space (RenderVolume::index_bounds)
uniform vec3 mvrBoxHi{{V}};
uniform vec4 mvrLut{{V}};           // table entry = stored * x + y, clamped to [0, z]
uniform ivec2 mvrLutRows{{V}};      // first row of (r, g, b, alpha of ds), of (a per u, tau of ds)
uniform int mvrLutDepthRow{{V}};    // first row of (r, g, b, tau of ds)
uniform float mvrUnit{{V}};         // the opacity unit distance u

// This ray's samples in the volume: k in [mvrKb, mvrKe], the index position of sample mvrKb,
// the index step per sample, and the partial segment lengths of the first and last sample.
int mvrKb{{V}} = 0;
int mvrKe{{V}} = -1;
vec3 mvrP0{{V}};
vec3 mvrStep{{V}};
float mvrLenB{{V}};
float mvrLenE{{V}};

// The per-ray interval, once per ray (the sample loop only reads it). t and k count from
// the reference sample (main): woff is the ray's world offset from the reference point.
void mvrSetup{{V}}(vec3 woff, vec3 d, float tmin, float tmax)
{
    vec3 oi = mvrRayO{{V}} + mvrIndexMat{{V}} * woff;
    vec3 di = mvrIndexMat{{V}} * d;
    float t0, t1;
    if (!mvrSlab(oi, di, mvrBoxLo{{V}}, mvrBoxHi{{V}}, tmin, tmax, t0, t1)) {
        return;
    }
    // Sample k owns [(k - 1/2) ds, (k + 1/2) ds): every k whose segment meets (t0, t1).
    mvrKb{{V}} = int(floor(t0 / mvrDs - 0.5)) + 1;
    mvrKe{{V}} = int(ceil(t1 / mvrDs + 0.5)) - 1;
    if (mvrKe{{V}} < mvrKb{{V}}) {
        return;
    }
    mvrP0{{V}} = oi + (float(mvrKb{{V}}) * mvrDs) * di;
    mvrStep{{V}} = di * mvrDs;
    mvrLenB{{V}} = mvrSegment(mvrKb{{V}}, t0, t1);
    mvrLenE{{V}} = mvrSegment(mvrKe{{V}}, t0, t1);
    mvrAnyHit = true;
}

//MVR::PRE_DECL
//MVR::MASK_DECL
// Classifies sample k (mvrKb <= k <= mvrKe): colour c, opacity alpha over the sample's
// segment, optical depth tau. False when the sample contributes nothing.
bool mvrClassify{{V}}(int k, out vec3 c, out float alpha, out float tau)
{
    // From the first sample, not accumulated (no drift); clamped into the box, since the
    // end samples may sit up to half a step outside it.
    vec3 p = clamp(mvrP0{{V}} + float(k - mvrKb{{V}}) * mvrStep{{V}}, mvrBoxLo{{V}}, mvrBoxHi{{V}});
    // The mask first: where it is 0 (most of a tissue's crop box) the CT is not read at all.
    // The CPU reads them the other way round; the result is the same.
    float m = 1.0;
    //MVR::MASK_CALL
    //MVR::CLASSIFY
}

// Classifies sample k and composites it onto the ray (mvrAccumulate); true when the ray
// reached the termination opacity.
bool mvrSample{{V}}(int k)
{
    vec3 c;
    float alpha, tau;
    if (!mvrClassify{{V}}(k, c, alpha, tau)) {
        return false;
    }
    return mvrAccumulate(alpha * c, alpha, tau);
}

// Samples k0..k1 composited directly, four per loop iteration: llvmpipe ends a fragment's
// loops after 65535 iterations in all (its loop limiter), which would cut rays of more than
// about 65000 samples; four per iteration take them to 250000. True when the ray terminated.
bool mvrDirect{{V}}(int k0, int k1)
{
    for (int k = k0; k <= k1; k += 4) {
        mvrKeepLevels();
        if (mvrSample{{V}}(k) || (k + 1 <= k1 && mvrSample{{V}}(k + 1)) ||
            (k + 2 <= k1 && mvrSample{{V}}(k + 2)) || (k + 3 <= k1 && mvrSample{{V}}(k + 3))) {
            return true;
        }
    }
    return false;
}

//@section classify_table
// One sample: the CT value at the sample, its table entry, the opacity over its segment.
float val = {{FETCH}};
//MVR::NAN_CHECK
int idx = int(clamp(val * mvrLut{{V}}.x + mvrLut{{V}}.y, 0.0, mvrLut{{V}}.z));
float len = mvrDs;
bool partial = false;
if (k == mvrKb{{V}}) {
    len = mvrLenB{{V}};
    partial = true;
}
if (k == mvrKe{{V}}) {
    len = mvrLenE{{V}};
    partial = true;
}
//MVR::OPACITY
//MVR::STIFF
c = e.rgb;
return alpha > 0.0;

//@section classify_pre
// Pre-integrated: the scalars at the two ends of the sample's segment (clamped into the box;
// the volume's first and last samples own only the part inside it), the segment's optics
// from the table (mvrPreClassify). The back scalar of sample k is the front of k + 1: kept
// for the next call, so a run of n samples reads n + 1 scalars.
bool one = mvrKb{{V}} == mvrKe{{V}};
float off = float(k - mvrKb{{V}});
float fo = k == mvrKb{{V}} && !one ? 0.5 - mvrLenB{{V}} / mvrDs : off - 0.5;
float bo = k == mvrKe{{V}} && !one ? off - 0.5 + mvrLenE{{V}} / mvrDs : off + 0.5;
float sf = mvrPreK{{V}} == k
               ? mvrPreFront{{V}}
               : mvrScalar{{V}}(clamp(mvrP0{{V}} + fo * mvrStep{{V}}, mvrBoxLo{{V}}, mvrBoxHi{{V}}));
float sb = mvrScalar{{V}}(clamp(mvrP0{{V}} + bo * mvrStep{{V}}, mvrBoxLo{{V}}, mvrBoxHi{{V}}));
mvrPreK{{V}} = k + 1;
mvrPreFront{{V}} = sb;
float len = mvrDs;
if (k == mvrKb{{V}}) {
    len = mvrLenB{{V}};
}
if (k == mvrKe{{V}}) {
    len = mvrLenE{{V}};
}
//MVR::PRE_CALL

//@section pre_call
return mvrPreClassify(sf, sb, m, len, mvrUnit{{V}}, mvrRescale{{V}}, mvrPreTable{{V}},
                      mvrPreRange{{V}}, mvrPreColorLo{{V}}, mvrPreColorHi{{V}}, c, alpha, tau);

//@section pre_call_stiff
// Its TF reaches kStiffOpacity: stiff segments as the one-sample rule's (preintegration.glsl).
return mvrPreClassifyStiff(sf, sb, m, len, mvrUnit{{V}}, mvrRescale{{V}}, mvrPreTable{{V}},
                           mvrPreRange{{V}}, mvrPreColorLo{{V}}, mvrPreColorHi{{V}}, mvrStiffKey{{V}},
                           mvrStiffTable{{V}}, ivec4(mvrStiffRows{{V}}), c, alpha, tau);

//@section pre_decl
// Pre-integration table of this volume in mvrPreTables, and the CT value reader.
uniform vec4 mvrPreTable{{V}};      // x, y: the table's first texel; z: n entries per axis
uniform vec4 mvrPreRange{{V}};      // TF range lo, hi; extinction below lo, above hi
uniform vec3 mvrPreColorLo{{V}};    // TF colour below lo, above hi
uniform vec3 mvrPreColorHi{{V}};
uniform vec2 mvrRescale{{V}};       // rescaled scalar = stored * x + y
int mvrPreK{{V}} = -2147483647;      // the sample whose front scalar mvrPreFront holds
float mvrPreFront{{V}} = 0.0;

float mvrScalar{{V}}(vec3 p)
{
    return {{FETCH}};
}

//@section stiff_decl
// A TF that reaches kStiffOpacity (plugin/core/tf_table.h): its stiff samples (e.a from
// mvrStiffKey on) are integrated over their segments from the extinction integral.
uniform float mvrStiffKey{{V}};     // the least e.a of a stiff entry (alpha of ds, or tau of ds)
uniform vec4 mvrStiffTable{{V}};    // stored -> table coordinate (x, y), nodes, unit distance
uniform vec4 mvrStiffRows{{V}};     // first rows: extinction integral, a colour, opaque neighbours, colour integral

float mvrScalarS{{V}}(vec3 p)
{
    return {{FETCH}};
}

//@section classify_stiff
// A stiff sample: the scalars at its segment's two ends (as classify_pre), the segment's
// optical depth and colour from the extinction integral (model.glsl mvrStiffSegment).
if (e.a >= mvrStiffKey{{V}}) {
    bool one = mvrKb{{V}} == mvrKe{{V}};
    float off = float(k - mvrKb{{V}});
    float fo = k == mvrKb{{V}} && !one ? 0.5 - mvrLenB{{V}} / mvrDs : off - 0.5;
    float bo = k == mvrKe{{V}} && !one ? off - 0.5 + mvrLenE{{V}} / mvrDs : off + 0.5;
    if (one) {
        vec2 fb = mvrOnlySegment(mvrP0{{V}}, mvrStep{{V}}, mvrBoxLo{{V}}, mvrBoxHi{{V}}, len);
        fo = fb.x;
        bo = fb.y;
    }
    float sf = mvrScalarS{{V}}(clamp(mvrP0{{V}} + fo * mvrStep{{V}}, mvrBoxLo{{V}}, mvrBoxHi{{V}}));
    float sb = mvrScalarS{{V}}(clamp(mvrP0{{V}} + bo * mvrStep{{V}}, mvrBoxLo{{V}}, mvrBoxHi{{V}}));
    if (isnan(sf)) {
        sf = sb;
    }
    if (isnan(sb)) {
        sb = sf;
    }
    vec4 o = mvrStiffSegment(sf, sb, len, mvrStiffTable{{V}}, ivec4(mvrStiffRows{{V}}));
    tau = o.a;
    if (m < 1.0 && tau > 0.0) {
        // Opacity times mask, through the segment's mean opacity per unit distance.
        float u = mvrStiffTable{{V}}.w;
        float am = min(-mvrExpm1(-tau * u / len) * m, 0.99999994);
        tau = -mvrLog1p(-am) * len / u;
    }
    tau = min(tau, MVR_TAU_MAX);
    alpha = -mvrExpm1(-tau);
    e.rgb = o.rgb;
}

//@section mask_decl
uniform vec3 mvrMaskLo{{V}};        // crop box's first voxel (the mask's voxel 0)
uniform vec3 mvrMaskMax{{V}};       // crop size - 1
uniform vec3 mvrMaskOffset{{V}};    // where the mask starts in its atlas page, voxels

//@section mask_linear
m = mvrFetchMaskLinear(mvrMaskPage{{P}}, p - mvrMaskLo{{V}}, mvrMaskMax{{V}}, mvrMaskOffset{{V}},
                       mvrMaskPageInvSize{{P}});
if (!(m > 0.0)) {
    return false;
}

//@section mask_nearest
m = mvrFetchMaskNearest(mvrMaskPage{{P}}, p - mvrMaskLo{{V}}, mvrMaskMax{{V}}, mvrMaskOffset{{V}});
if (!(m > 0.0)) {
    return false;
}

//@section nan_check
if (isnan(val) || val <= MVR_NO_DATA) {
    return false;  // a sample with no valid voxel in its cell contributes nothing
}

//@section opacity
// The table entry e (colour, alpha of ds), step opacity and optical depth (model.glsl
// mvrStepOptics).
vec4 e = mvrTableFetch(idx, mvrLutRows{{V}}.x);
vec4 aux = mvrTableFetch(idx, mvrLutRows{{V}}.y);
mvrStepOptics(e.a, aux.y, aux.x, m, len, partial, mvrUnit{{V}}, alpha, tau);

//@section opacity_unmasked
// A volume without a mask reads one texel, e = (colour, tau of ds), and takes the opacity
// from the depth (model.glsl mvrStepOpticsUnmasked).
vec4 e = mvrTableFetch(idx, mvrLutDepthRow{{V}});
mvrStepOpticsUnmasked(e.a, len, partial, alpha, tau);

//@section setup_call
mvrSetup{{V}}(woff, dir, tmin, tmax);
