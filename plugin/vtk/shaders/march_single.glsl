// The march of a scene with one visible volume: its samples are classified and composited
// in order, with early ray termination. No sample array and no overlap code: with one volume
// no two samples ever meet at one position (the CPU's subspaces give the same picture, since
// they too composite sample by sample and test the threshold after each).
//
// Section "march" defines void mvrMarch() for volume 0; no slots.

//@section march
void mvrMarch()
{
    mvrDirect0(mvrKb0, mvrKe0);
}
