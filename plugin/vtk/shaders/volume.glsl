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
//   MASK_DECL   the mask's uniforms and reader (section "mask_decl"); empty without a mask.
//   NAN_CHECK   "return false" for a NaN value (section "nan_check"); only for float grids,
//               the only ones that can hold NaN.
//   MASK_CALL   m = the interpolated mask fraction, and an early "return false" where it is 0
//               (section "mask_linear" or "mask_nearest"); empty without a mask.
//   OPACITY     must set alpha (the opacity of this sample over its segment length len) and
//               tau (its optical depth) from the table entry e, the mask m and len: section
//               "opacity_alpha" (tau left 0) or, where the overlap mode weighs colours by
//               optical depth (extinction), "opacity_tau".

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
uniform mat4 mvrWorldToIndex{{V}};  // world -> this volume's index space (incl. its transform)
uniform vec3 mvrBoxLo{{V}};         // the box marched in index space (RenderVolume::index_bounds)
uniform vec3 mvrBoxHi{{V}};
uniform vec4 mvrLut{{V}};           // table entry = stored * x + y, clamped to [0, z]
uniform ivec2 mvrLutRows{{V}};      // first row of (r, g, b, alpha of ds), of (a per u, tau of ds)
uniform float mvrUnit{{V}};         // the opacity unit distance u

// This ray's samples in the volume: k in [mvrKb, mvrKe], the index position of sample mvrKb,
// the index step per sample, and the partial segment lengths of the first and last sample.
int mvrKb{{V}} = 0;
int mvrKe{{V}} = -1;
vec3 mvrP0{{V}};
vec3 mvrStep{{V}};
float mvrLenB{{V}};
float mvrLenE{{V}};

// The per-ray interval, once per ray (the sample loop only reads it).
void mvrSetup{{V}}(vec3 o, vec3 d, float tmax)
{
    vec3 oi = (mvrWorldToIndex{{V}} * vec4(o, 1.0)).xyz;
    vec3 di = mat3(mvrWorldToIndex{{V}}) * d;
    float t0, t1;
    if (!mvrSlab(oi, di, mvrBoxLo{{V}}, mvrBoxHi{{V}}, tmax, t0, t1)) {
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
    float val = {{FETCH}};
    //MVR::NAN_CHECK
    int idx = int(clamp(val * mvrLut{{V}}.x + mvrLut{{V}}.y, 0.0, mvrLut{{V}}.z));
    vec4 e = mvrTableFetch(idx, mvrLutRows{{V}}.x);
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
    c = e.rgb;
    return alpha > 0.0;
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

//@section opacity_alpha
// A full step of an unmasked (or fully masked-in) sample uses the table's alpha of ds;
// otherwise the model is evaluated for this sample's opacity and length.
tau = 0.0;
if (!partial && m >= 1.0) {
    alpha = e.a;
} else {
    alpha = alphaFromOpacity(mvrTableFetch(idx, mvrLutRows{{V}}.y).x * min(m, 1.0), len,
                             mvrUnit{{V}});
}

//@section opacity_tau
// As opacity_alpha, and the optical depth tau = -(len / u) ln(1 - a m), capped at
// MVR_TAU_MAX so that fully opaque samples keep finite colour weights.
if (!partial && m >= 1.0) {
    vec4 aux = mvrTableFetch(idx, mvrLutRows{{V}}.y);
    alpha = e.a;
    tau = aux.y;
} else {
    float a = mvrTableFetch(idx, mvrLutRows{{V}}.y).x * min(m, 1.0);
    if (a >= 1.0) {
        alpha = len > 0.0 ? 1.0 : 0.0;
        tau = len > 0.0 ? MVR_TAU_MAX : 0.0;
    } else {
        tau = min(MVR_TAU_MAX, -(len / mvrUnit{{V}}) * mvrLog1p(-a));
        alpha = -mvrExpm1(-tau);
    }
}

//@section setup_call
mvrSetup{{V}}(origin, dir, tmax);
