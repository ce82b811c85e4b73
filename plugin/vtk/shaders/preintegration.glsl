// Pre-integrated transfer functions (transfer_functions/preintegration.h) in GLSL: emitted
// only when some visible volume is pre-integrated (RenderVolume::preintegrated, or
// RenderSettings::integrator = preintegrated); the others keep their one-entry-per-sample
// classifier and none of this code.
//
// mvrPreTables holds the tables of all pre-integrated volumes side by side (RGBA32F, linear
// filtering): a table of n x n entries for segments of length ds (mvrDs), entry (front i,
// back j) at texel (x0 + j, y0 + i): the segment's effective colour (rgb) and its optical
// depth (a), for the scalars x_i = lo + (hi - lo) i / (n - 1) at its ends. Texel centres
// are at (x0 + j + 0.5) / width, so the texture unit's bilinear filter is the C++ lookup's
// bilinear interpolation; indices are clamped to [0, n - 1], so the filter never reaches a
// neighbouring table.

//@section preintegration
uniform sampler2D mvrPreTables;
uniform vec2 mvrPreInvSize;  // 1 / the texture's size, texels

// Composites a piece (colour c, optical depth t) behind (C premultiplied, tau).
void mvrPrePiece(vec3 c, float t, inout vec3 C, inout float tau)
{
    C += exp(-tau) * -mvrExpm1(-t) * c;
    tau += t;
}

// preintegrated_segment(): the segment of length len from scalar sf to sb (rescaled
// values). T: the table (x0, y0, n); R: lo, hi, extinction below lo, above hi; clo, chi:
// colours below lo, above hi. A segment reaching out of [lo, hi] is split there into
// constant pieces and one tabulated piece, whose optical depth scales with its length.
// Returns the effective colour (rgb) and the optical depth (a).
vec4 mvrPreSegment(vec4 T, vec4 R, vec3 clo, vec3 chi, float sf, float sb, float len)
{
    vec3 C = vec3(0.0);
    float tau = 0.0;
    vec3 mid = clo;
    float lo = R.x, hi = R.y, n = T.z;
    // Pieces: [0, xa] constant on sf's side, [xa, xb] tabulated, [xb, 1] constant on sb's.
    float xa = 0.0, xb = 0.0;
    bool front_high = false, back_high = false;
    if (n < 1.5) {
        xa = 1.0;  // one TF point: constant
    } else if (sf == sb) {
        if (sf <= lo) {
            xa = 1.0;
        } else if (sf >= hi) {
            xa = 1.0;
            front_high = true;
        } else {
            xb = 1.0;
        }
    } else {
        float xlo = (lo - sf) / (sb - sf), xhi = (hi - sf) / (sb - sf);
        xa = clamp(min(xlo, xhi), 0.0, 1.0);
        xb = clamp(max(xlo, xhi), 0.0, 1.0);
        front_high = sf > hi;
        back_high = sb > hi;
    }
    if (xa > 0.0) {
        mvrPrePiece(front_high ? chi : clo,
                    min(MVR_TAU_MAX, (front_high ? R.w : R.z) * len * xa), C, tau);
    }
    if (xb > xa) {
        float k = (n - 1.0) / (hi - lo);
        float a = clamp(sf + (sb - sf) * xa, lo, hi);
        float b = clamp(sf + (sb - sf) * xb, lo, hi);
        float i = clamp((a - lo) * k, 0.0, n - 1.0);
        float j = clamp((b - lo) * k, 0.0, n - 1.0);
        vec4 v = textureLod(mvrPreTables, (T.xy + vec2(j, i) + 0.5) * mvrPreInvSize, 0.0);
        mid = v.rgb;
        mvrPrePiece(v.rgb, min(MVR_TAU_MAX, v.a * len * (xb - xa) / mvrDs), C, tau);
    }
    if (xb < 1.0 && !(n < 1.5) && !(sf == sb)) {
        mvrPrePiece(back_high ? chi : clo,
                    min(MVR_TAU_MAX, (back_high ? R.w : R.z) * len * (1.0 - xb)), C, tau);
    }
    tau = min(MVR_TAU_MAX, tau);
    float alpha = -mvrExpm1(-tau);
    return vec4(alpha > 1e-30 ? clamp(C / alpha, 0.0, 1.0) : mid, tau);
}

// The stored scalars at a segment's ends: NaN (no data) at one end takes the other; false
// when both are NaN or the segment is empty.
bool mvrPreEnds(inout float sf, inout float sb, float len)
{
    bool nf = isnan(sf) || sf <= MVR_NO_DATA;
    bool nb = isnan(sb) || sb <= MVR_NO_DATA;
    if ((nf && nb) || !(len > 0.0)) {
        return false;
    }
    if (nf) {
        sf = sb;
    }
    if (nb) {
        sb = sf;
    }
    return true;
}

// A segment's optics o (effective colour, optical depth) with a mask m < 1 scaling its mean
// opacity per unit distance u, as the one-sample rule does ("opacity times mask").
void mvrMaskedSegment(vec4 o, float m, float len, float unit, out vec3 c, out float alpha, out float tau)
{
    tau = o.a;
    if (m < 1.0 && tau > 0.0) {
        float a = -mvrExpm1(-tau * unit / len) * m;
        tau = a >= 1.0 ? MVR_TAU_MAX : -mvrLog1p(-a) * len / unit;
    }
    tau = min(MVR_TAU_MAX, tau);
    alpha = -mvrExpm1(-tau);
    c = o.rgb;
}

// A pre-integrated sample from the stored scalars at its segment's ends.
bool mvrPreClassify(float sf, float sb, float m, float len, float unit, vec2 rescale, vec4 T,
                    vec4 R, vec3 clo, vec3 chi, out vec3 c, out float alpha, out float tau)
{
    if (!mvrPreEnds(sf, sb, len)) {
        return false;
    }
    vec4 o = mvrPreSegment(T, R, clo, chi, sf * rescale.x + rescale.y, sb * rescale.x + rescale.y,
                           len);
    mvrMaskedSegment(o, m, len, unit, c, alpha, tau);
    return alpha > 0.0;
}

//@section pre_stiff
// mvrPreClassify for a pre-integrated volume whose TF reaches kStiffOpacity: a segment whose
// mean extinction is that of a stiff sample (depth >= key len / ds, key the least full-step
// depth of a stiff entry) is integrated as the one-sample rule's stiff samples (model.glsl
// mvrStiffSegment), as on the CPU. Emitted only where such a volume is in the program.
bool mvrPreClassifyStiff(float sf, float sb, float m, float len, float unit, vec2 rescale, vec4 T,
                         vec4 R, vec3 clo, vec3 chi, float key, vec4 ST, ivec4 rows, out vec3 c,
                         out float alpha, out float tau)
{
    if (!mvrPreEnds(sf, sb, len)) {
        return false;
    }
    vec4 o = mvrPreSegment(T, R, clo, chi, sf * rescale.x + rescale.y, sb * rescale.x + rescale.y,
                           len);
    if (o.a >= key * (len / mvrDs)) {
        o = mvrStiffSegment(sf, sb, len, ST, rows);
    }
    mvrMaskedSegment(o, m, len, unit, c, alpha, tau);
    return alpha > 0.0;
}
