// The subspace march of a scene with several visible volumes (DESIGN.md: the paper's method
// with per-ray intervals and the smart selector). At each point s0 of the ray the selector
// looks at which volumes are on the ray there:
//   none  - jump to the next volume's first sample, however far (an empty stretch is free);
//   one   - sample it and composite directly until it ends or another volume begins: no
//           sample array where nothing overlaps;
//   more  - a subspace of at most MVR_K samples, ending where the set of volumes changes:
//           every volume writes its classified samples into the slots of a sample array,
//           combined by the overlap mode where several meet at one slot; the array is then
//           composited front to back.
// The CPU backend makes the same choices; they change the work, not the picture.
//
// Slots of section "march":
//   OVERLAP   section "sequential" or "mixture", then section "subspace_length". The
//             first defines mvrSlot (and mvrSlotTau), void mvrSlotPut(int j, bool fresh,
//             bool hit, vec3 c, float alpha, float tau) (combine a sample into slot j;
//             `fresh`: the subspace's first volume, which overwrites what an earlier subspace
//             left there) and bool mvrComposeSlots(int n) (composite slots [0, n) onto the
//             ray, true when the ray reached the termination opacity); the second
//             mvrSubspaceLength and mvrComposeSubspace. The slots are never cleared: every
//             volume active at a subspace's start lasts to its end, so the first one writes
//             every slot of it.
//   RANGE     per volume (section "range"): widen [kmin, kmax] to its samples.
//   SELECT    per volume (section "select"): count it in `nactive` (and set `only`, lower
//             `end` to its last sample) when it is on the ray at s0, else lower `next` to its
//             first sample when it starts after s0.
//   ONE       per volume (section "one"): if it is `only`, composite [s0, e] directly
//             (mvrDirect<v> of volume.glsl).
//   RUNS      per volume (section "run"): if it is on the ray at s0, write its samples
//             s0..s1 to the slots (it lasts at least until s1, by the choice of s1).

//@section march
//MVR::OVERLAP

void mvrMarch()
{
    const int kNone = 2147483647;
    int kmin = kNone;
    int kmax = -kNone;
    //MVR::RANGE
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
        //MVR::SELECT
        if (nactive == 0) {
            if (next == kNone) {
                break;
            }
            s0 = next;  // jump over the empty stretch
            continue;
        }
        if (nactive == 1) {
            int e = min(end, next - 1);
            bool done = false;
            //MVR::ONE
            if (done) {
                break;
            }
            s0 = e + 1;
            continue;
        }
        len = mvrSubspaceLength(len, rate);
        int s1 = min(s0 + len - 1, min(end, next - 1));
        bool fresh = true;  // no volume has written this subspace's slots yet
        //MVR::RUNS
        if (mvrComposeSubspace(s1 - s0 + 1, rate)) {
            break;
        }
        s0 = s1 + 1;
    }
}

//@section range
if (mvrKe{{V}} >= mvrKb{{V}}) {
    kmin = min(kmin, mvrKb{{V}});
    kmax = max(kmax, mvrKe{{V}});
}

//@section select
if (mvrKe{{V}} >= mvrKb{{V}} && mvrKe{{V}} >= s0) {
    if (mvrKb{{V}} > s0) {
        next = min(next, mvrKb{{V}});
    } else {
        ++nactive;
        only = {{V}};
        end = min(end, mvrKe{{V}});
    }
}

//@section one
if (only == {{V}}) {
    done = mvrDirect{{V}}(s0, e);
}

//@section run
// volume {{V}}
if (mvrKe{{V}} >= s0 && mvrKb{{V}} <= s0) {
    for (int k = s0; k <= s1; ++k) {
        vec3 c = vec3(0.0);
        float alpha = 0.0, tau = 0.0;
        bool hit = mvrClassify{{V}}(k, c, alpha, tau);
        mvrSlotPut(k - s0, fresh, hit, c, alpha, tau);
    }
    fresh = false;
}

//@section subspace_length
// The length of the next subspace: K, but once the ray has seen opacity not longer than the
// samples it is expected to need before it terminates (past that point a subspace samples
// every volume for nothing), the CPU backend's estimate from the optical depth per sample
// seen in earlier subspaces (`rate`; 0: none yet, `len` stays). Unlike the CPU, which starts
// at 8 samples and doubles while nothing is seen, the first subspaces are K long: on llvmpipe
// every subspace costs the code of every section of the march, and shorter ones made the
// phantom (long overlapping crop boxes, mostly empty) 1.38x slower.
int mvrSubspaceLength(int len, float rate)
{
    float depth = mvrDepthSoFar();
    if (!(rate > 0.0) || !(depth > 0.0) || !(mvrTauStop < 1e29)) {
        return len;
    }
    float need = (mvrTauStop - depth) / rate;
    return int(clamp(ceil(need) + 1.0, float(min(4, MVR_K)), float(MVR_K)));
}

// Composites the subspace's n slots (mvrComposeSlots of the overlap section, emitted before
// this one) and folds the optical depth per sample they held into `rate`, the running
// estimate mvrSubspaceLength reads. True when the ray terminated.
bool mvrComposeSubspace(int n, inout float rate)
{
    float before = mvrDepthSoFar();
    if (mvrComposeSlots(n)) {
        return true;
    }
    float sub = (mvrDepthSoFar() - before) / float(n);
    if (sub > 0.0) {
        rate = rate > 0.0 ? 0.5 * (rate + sub) : sub;
    }
    return false;
}

//@section sequential
// Overlap "sequential" (the paper's first approach, VTK's behaviour): co-located samples are
// composited onto each other in volume order. A slot holds premultiplied colour and opacity.
vec4 mvrSlot[MVR_K];

void mvrSlotPut(int j, bool fresh, bool hit, vec3 c, float alpha, float tau)
{
    vec4 s = fresh ? vec4(0.0) : mvrSlot[j];
    if (hit) {
        float w = (1.0 - s.a) * alpha;
        s += vec4(w * c, w);
    }
    mvrSlot[j] = s;
}

bool mvrComposeSlots(int n)
{
    for (int j = 0; j < n; ++j) {
        vec4 slot = mvrSlot[j];
        float a = slot.a;
        if (!(a > 0.0)) {
            continue;
        }
        float tau = a >= 1.0 ? MVR_TAU_MAX : -mvrLog1p(-a);
        mvrKeepLevels();
        if (mvrAccumulate(slot.rgb, a, tau)) {
            return true;
        }
    }
    return false;
}

//@section mixture
// Overlap "{{MODE}}": order-independent mixing of co-located samples. A slot holds
// sum(w_v c_v) in rgb and sum(w_v) in a, with w_v = {{WEIGHT}}, and mvrSlotTau the optical
// depth sum(tau_v) (1 - prod(1 - alpha_v) = 1 - exp(-sum tau_v), without the rounding of
// 1 - alpha for faint samples); the slot's sample is (sum(w c) / sum(w), 1 - exp(-sum tau)).
vec4 mvrSlot[MVR_K];
float mvrSlotTau[MVR_K];

void mvrSlotPut(int j, bool fresh, bool hit, vec3 c, float alpha, float tau)
{
    vec4 s = fresh ? vec4(0.0) : mvrSlot[j];
    float st = fresh ? 0.0 : mvrSlotTau[j];
    if (hit) {
        float w = {{WEIGHT}};
        s += vec4(w * c, w);
        st += tau;
    }
    mvrSlot[j] = s;
    mvrSlotTau[j] = st;
}

bool mvrComposeSlots(int n)
{
    for (int j = 0; j < n; ++j) {
        vec4 slot = mvrSlot[j];
        float tau = mvrSlotTau[j];
        if (!(tau > 0.0) || !(slot.a > 0.0)) {
            continue;
        }
        float alpha = -mvrExpm1(-tau);
        mvrKeepLevels();
        if (mvrAccumulate(slot.rgb * (alpha / slot.a), alpha, tau)) {
            return true;
        }
    }
    return false;
}
