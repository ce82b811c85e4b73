// The march of a scene with one visible volume: its samples are classified and composited
// in order, with early ray termination. No sample array and no overlap code: with one volume
// no two samples ever meet at one position (the CPU's subspaces give the same picture, since
// they too composite sample by sample and test the threshold after each).
//
// Section "march" defines void mvrMarch(inout vec4 acc) for volume 0; no slots.

//@section march
void mvrMarch(inout vec4 acc)
{
    for (int k = mvrKb0; k <= mvrKe0; ++k) {
        vec3 c;
        float alpha, tau;
        if (!mvrClassify0(k, c, alpha, tau)) {
            continue;
        }
        compositeFrontToBack(acc.r, acc.g, acc.b, acc.a, c.r, c.g, c.b, alpha);
        if (acc.a >= mvrTermination) {
            break;
        }
    }
}
