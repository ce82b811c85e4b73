/* LD_PRELOADed by scripts/test_sanitizers.sh: dlclose does nothing, so libraries loaded at
 * run time (Mesa's llvmpipe driver, opened and closed by libGLX for every window) stay mapped
 * until exit. LeakSanitizer can then name the module of what they keep allocated, and
 * tests/sanitizers/lsan.supp suppresses those by name; without it their leaks show as
 * "<unknown module>" and cannot be told from ours. */
int dlclose(void* handle) {
    (void)handle;
    return 0;
}
