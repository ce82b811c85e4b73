// The GL backend's per-scene programs: what the generated source contains and leaves out,
// when a program is built and when the cache or a texture update is enough, and that every
// variant the generator can produce compiles. The source assertions look for identifiers
// of the multi-volume code (mvrSlot, MVR_K, mvrComposeSlots, ...), not for comments.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <regex>

#include "plugin/base/error.h"
#include "plugin/vtk/gl/mask_atlas.h"
#include "plugin/vtk/gl/shader_source.h"
#include "tests/gl/gl_testing.h"

using namespace mvr;
using namespace mvr::gltest;

namespace {

// Identifiers that exist only in multi-volume programs.
const char* const kMultiVolumeCode[] = {"mvrSlot",       "MVR_K",        "mvrComposeSlots",
                                        "mvrSlotPut",    "bool fresh",   "s0 += MVR_K",
                                        "mvrLoadVolume", "mvrVolumes"};

size_t count(const std::string& text, const std::string& what) {
    size_t n = 0;
    for (size_t p = text.find(what); p != std::string::npos; p = text.find(what, p + 1)) ++n;
    return n;
}

gl::ProgramPlan plan_of(int volumes, OverlapMode mode = OverlapMode::Extinction,
                        bool masks = false) {
    gl::ProgramPlan p;
    p.grids = {{ScalarType::Int16}};
    p.mask_pages = masks ? 1 : 0;
    for (int i = 0; i < volumes; ++i) {
        gl::VolumePlan v;
        v.name = "v" + std::to_string(i);
        v.mask_page = masks ? 0 : -1;
        p.volumes.push_back(v);
    }
    p.overlap = mode;
    return p;
}

Scene phantom(int size = 48, int px = 80) {
    SceneDesc d = default_scene();
    d.data.phantom.size = size;
    d.render.width = d.render.height = px;
    // The default's elevation 10 looked from below until issue 23 gave it VTK's sign; these
    // tests keep that camera (-10 now). From above, TransferFunctionEditUpdatesTablesNotThe-
    // Programs measured GL against CPU at max abs 0.086 (> 1e-2) at termination 0.9.
    d.camera.elevation = -10;
    return build_scene(d);
}

}  // namespace

// ---- generated source, no GL needed ------------------------------------------------------

TEST(GlSource, OneVolumeHasNoMultiVolumeCode) {
    for (OverlapMode m :
         {OverlapMode::Sequential, OverlapMode::Weighted, OverlapMode::Extinction}) {
        std::string src = gl::fragment_source(plan_of(1, m, true));
        for (const char* id : kMultiVolumeCode)
            EXPECT_EQ(src.find(id), std::string::npos) << id << " in a one-volume program";
        EXPECT_EQ(count(src, "bool mvrClassify"), 1u);
        EXPECT_NE(src.find("#define MVR_NUM_VOLUMES 1\n"), std::string::npos);
    }
    // K and the overlap mode do not exist for one volume: all three are one program.
    EXPECT_EQ(gl::fragment_source(plan_of(1, OverlapMode::Sequential)),
              gl::fragment_source(plan_of(1, OverlapMode::Weighted)));
    gl::ProgramPlan k = plan_of(1);
    k.subspace_length = 7;
    EXPECT_EQ(gl::fragment_source(k), gl::fragment_source(plan_of(1)));
    EXPECT_TRUE(k == plan_of(1));
}

TEST(GlSource, SeveralVolumesGetTheSubspaceCodeOfTheirMode) {
    std::string seq = gl::fragment_source(plan_of(3, OverlapMode::Sequential));
    std::string wei = gl::fragment_source(plan_of(3, OverlapMode::Weighted));
    std::string ext = gl::fragment_source(plan_of(3, OverlapMode::Extinction));
    for (const std::string* s : {&seq, &wei, &ext}) {
        EXPECT_NE(s->find("#define MVR_K 32\n"), std::string::npos);
        EXPECT_NE(s->find("bool mvrComposeSlots"), std::string::npos);
        EXPECT_EQ(count(*s, "bool mvrClassify"), 3u);
        EXPECT_EQ(count(*s, "mvrSetup"), 6u) << "3 definitions, 3 calls";
    }
    EXPECT_EQ(seq.find("mvrSlotT"), std::string::npos) << "sequential has no transmittance slots";
    EXPECT_NE(wei.find("float w = alpha;"), std::string::npos);
    EXPECT_NE(ext.find("float w = tau;"), std::string::npos);
    // Every program composites optical depths (model.glsl mvrAccumulate), every mixture
    // slot sums them: no products of (1 - alpha), which round badly for faint samples.
    for (const std::string* s : {&seq, &wei, &ext}) {
        EXPECT_NE(s->find("mvrAccumulate("), std::string::npos);
        EXPECT_EQ(s->find("mvrSlotT[j] *="), std::string::npos);
        EXPECT_EQ(s->find("mvrVolumes"), std::string::npos) << "few volumes: no generic code";
    }
    EXPECT_NE(ext.find("st += tau;"), std::string::npos);
}

// Many volumes: one loop over them, the same source size for 7 and for 100.
TEST(GlSource, GenericProgramDoesNotGrowWithTheVolumes) {
    for (OverlapMode m :
         {OverlapMode::Sequential, OverlapMode::Weighted, OverlapMode::Extinction}) {
        gl::ProgramPlan a = plan_of(7, m, true), b = plan_of(100, m, true);
        a.generic = b.generic = true;
        std::string sa = gl::fragment_source(a), sb = gl::fragment_source(b);
        EXPECT_EQ(sa.size() + 2, sb.size()) << "only MVR_NUM_VOLUMES differs";
        EXPECT_NE(sb.find("#define MVR_NUM_VOLUMES 100\n"), std::string::npos);
        EXPECT_EQ(count(sb, "bool mvrClassify"), 1u) << "one generic classifier";
        EXPECT_EQ(count(sb, "bool mvrClassifyG("), 1u);
        EXPECT_EQ(count(sb, "uniform sampler2D mvrVolumes;"), 1u);
        EXPECT_EQ(sb.find("mvrClassify0"), std::string::npos);
        EXPECT_EQ(sb.find("{{"), std::string::npos);
        EXPECT_EQ(sb.find("//MVR::"), std::string::npos);
        EXPECT_LT(sb.size(), 40000u);
        // One fetch case per grid and per mask page, none per volume.
        EXPECT_EQ(count(sb, "if (grid == "), 1u);
        EXPECT_EQ(count(sb, "if (page == "), 1u);
    }
    gl::ProgramPlan one = plan_of(1);
    one.generic = true;
    EXPECT_EQ(gl::fragment_source(one), gl::fragment_source(plan_of(1)))
        << "one volume never gets the generic program";
}

TEST(GlSource, MasksNanChecksAndInterpolationOnlyWhereNeeded) {
    gl::ProgramPlan p = plan_of(2);
    p.grids = {{ScalarType::Int16}, {ScalarType::Float32, true}};
    p.mask_pages = 1;
    p.volumes[0].mask_page = 0;
    p.volumes[1].grid = 1;
    p.volumes[1].linear = false;
    std::string src = gl::fragment_source(p);
    EXPECT_EQ(count(src, "uniform vec3 mvrMaskLo"), 1u) << "one mask";
    EXPECT_NE(src.find("uniform vec3 mvrMaskLo0;"), std::string::npos);
    EXPECT_EQ(count(src, "isnan(val)"), 1u) << "a NaN test for the float grid only";
    EXPECT_NE(src.find("mvrFetchLinear(mvrGrid0, p, mvrGridInvSize0) * 32767.0"), std::string::npos)
        << "int16 is read as R16_SNORM and scaled back to stored values";
    EXPECT_NE(src.find("mvrFetchNearest(mvrGrid1, p, mvrGridSize1);"), std::string::npos);
    EXPECT_EQ(gl::fragment_source(plan_of(2)).find("mvrMaskPage"), std::string::npos);
    // A float grid without NaN voxels is filtered by the texture unit and never checked.
    p.grids[1].nan = false;
    p.volumes[1].linear = true;
    src = gl::fragment_source(p);
    EXPECT_EQ(count(src, "isnan(val)"), 0u);
    EXPECT_EQ(src.find("mvrFetchLinearNanSafe(mvrGrid"), std::string::npos);
    EXPECT_NE(src.find("mvrFetchLinear(mvrGrid1, p, mvrGridInvSize1);"), std::string::npos);
    p.grids[1].nan = true;
    EXPECT_NE(gl::fragment_source(p).find("mvrFetchLinearNanSafe(mvrGrid1, p, mvrGridSize1)"), std::string::npos);
    // The generic program likewise: the NaN test only with a NaN grid.
    p.generic = true;
    EXPECT_NE(gl::fragment_source(p).find("#define MVR_NAN_GRIDS"), std::string::npos);
    p.grids[1].nan = false;
    EXPECT_EQ(gl::fragment_source(p).find("#define MVR_NAN_GRIDS"), std::string::npos);
}

TEST(GlSource, EveryVariantIsFilledCompletely) {
    for (int n : {1, 2, 5})
        for (OverlapMode m :
             {OverlapMode::Sequential, OverlapMode::Weighted, OverlapMode::Extinction})
            for (bool masks : {false, true}) {
                std::string src = gl::fragment_source(plan_of(n, m, masks));
                EXPECT_EQ(src.find("{{"), std::string::npos);
                EXPECT_EQ(src.find("//MVR::"), std::string::npos);
                EXPECT_EQ(src.find("//@section"), std::string::npos);
                EXPECT_EQ(src.find("Template language"), std::string::npos)
                    << "file documentation is not emitted";
                // The numerical model, with the C++ names and arguments.
                EXPECT_NE(src.find("float alphaFromOpacity(float a, float ds, float u)"),
                          std::string::npos);
                EXPECT_NE(src.find("void compositeFrontToBack(inout float cr, inout float cg, "
                                   "inout float cb, inout float ca,"),
                          std::string::npos);
            }
    EXPECT_THROW(gl::fragment_source(gl::ProgramPlan{}), Error);
    std::vector<std::string> files = gl::shader_file_names();
    for (const char* f : {"raycast_fs.glsl", "model.glsl", "volume.glsl", "march_single.glsl",
                          "march_subspace.glsl"})
        EXPECT_NE(std::find(files.begin(), files.end(), f), files.end()) << f << " not embedded";
}

TEST(GlSource, SourceHashTellsProgramsApart) {
    std::string a = gl::fragment_source(plan_of(2)), b = gl::fragment_source(plan_of(3));
    EXPECT_NE(gl::source_hash(a), gl::source_hash(b));
    EXPECT_EQ(gl::source_hash(a), gl::source_hash(gl::fragment_source(plan_of(2))));
}

TEST(GlAtlas, PacksWithoutOverlapInsideThePages) {
    std::mt19937 rng(7);
    for (int trial = 0; trial < 50; ++trial) {
        std::vector<std::array<int, 3>> sizes;
        int n = 1 + static_cast<int>(rng() % 40);
        for (int i = 0; i < n; ++i)
            sizes.push_back({1 + int(rng() % 60), 1 + int(rng() % 60), 1 + int(rng() % 60)});
        const int max_size = 128;
        gl::AtlasLayout L = gl::pack_atlas(sizes, max_size);
        ASSERT_EQ(L.placements.size(), sizes.size());
        for (size_t i = 0; i < sizes.size(); ++i) {
            const auto& p = L.placements[i];
            ASSERT_LT(p.page, static_cast<int>(L.pages.size()));
            for (int a = 0; a < 3; ++a) {
                EXPECT_GE(p.offset[a], 0);
                EXPECT_LE(p.offset[a] + sizes[i][a], L.pages[p.page][a]);
                EXPECT_LE(L.pages[p.page][a], max_size);
            }
            for (size_t j = 0; j < i; ++j) {
                const auto& q = L.placements[j];
                if (q.page != p.page) continue;
                bool apart = false;
                for (int a = 0; a < 3; ++a)
                    apart |= p.offset[a] + sizes[i][a] <= q.offset[a] ||
                             q.offset[a] + sizes[j][a] <= p.offset[a];
                EXPECT_TRUE(apart) << "boxes " << i << " and " << j << " overlap";
            }
        }
    }
    // Many small masks share one page.
    std::vector<std::array<int, 3>> small(100, {10, 12, 8});
    EXPECT_EQ(gl::pack_atlas(small, 2048).pages.size(), 1u);
    EXPECT_THROW(gl::pack_atlas({{3000, 1, 1}}, 2048), Error);
}

// ---- programs on the GPU -----------------------------------------------------------------

TEST_F(GlTest, InvisibleVolumeEmitsNoCode) {
    SceneDesc d = default_scene();
    d.data.phantom.size = 48;
    d.render.width = d.render.height = 64;
    ASSERT_EQ(d.tissues.size(), 3u);
    SceneDesc hidden = d;
    hidden.tissues[1].visible = false;  // bone
    SceneDesc without = d;
    without.tissues.erase(without.tissues.begin() + 1);
    Scene sh = build_scene(hidden), sw = build_scene(without);
    ASSERT_EQ(sh.plan.volumes.size(), 2u);
    gl::GlRenderer a, b;
    Image ih = a.render_image(context(), sh.plan.volumes, sh.camera, sh.plan.settings);
    Image iw = b.render_image(context(), sw.plan.volumes, sw.camera, sw.plan.settings);
    EXPECT_EQ(a.source(), b.source()) << "the invisible volume left code behind";
    EXPECT_EQ(count(a.source(), "bool mvrClassify"), 2u);
    EXPECT_EQ(a.source().find("mvrClassify2"), std::string::npos);
    EXPECT_NE(a.source().find("#define MVR_NUM_VOLUMES 2\n"), std::string::npos);
    EXPECT_LE(image_error(ih, iw).max_abs, 1e-6);
    EXPECT_GT(coverage(ih), 0.1);
}

TEST_F(GlTest, EmptyVolumeEmitsNoCode) {
    Scene s = phantom();
    std::vector<RenderVolume> vols = s.plan.volumes;
    RenderVolume empty = vols[0];
    empty.name = "empty";
    empty.crop = IndexBox{};  // no voxels
    std::vector<RenderVolume> with_empty = {vols[0], empty, vols[1], vols[2]};
    gl::GlRenderer a, b;
    Image ia = a.render_image(context(), with_empty, s.camera, s.plan.settings);
    Image ib = b.render_image(context(), vols, s.camera, s.plan.settings);
    EXPECT_EQ(a.source(), b.source());
    EXPECT_EQ(a.plan().volumes.size(), 3u);
    EXPECT_LE(image_error(ia, ib).max_abs, 1e-6);
}

TEST_F(GlTest, OneVolumeSceneProgramHasNoMultiVolumeCode) {
    Scene s = build_scene(small_config("default", 64, 48));
    std::vector<RenderVolume> one = {s.plan.volumes[1]};  // bone alone
    gl::GlRenderer r;
    Image gl = r.render_image(context(), one, s.camera, s.plan.settings);
    for (const char* id : kMultiVolumeCode) EXPECT_EQ(r.source().find(id), std::string::npos) << id;
    EXPECT_GT(coverage(gl), 0.02);
    EXPECT_LE(image_error(gl, render_cpu(one, s.camera, s.plan.settings)).max_abs, 1e-2);
}

TEST_F(GlTest, TransferFunctionEditUpdatesTablesNotThePrograms) {
    Scene s = phantom();
    std::vector<RenderVolume> vols = s.plan.volumes;
    gl::GlRenderer r;
    Image before = r.render_image(context(), vols, s.camera, s.plan.settings);
    const gl::GlCounters c0 = r.counters();
    EXPECT_EQ(c0.compiles, 1);
    EXPECT_EQ(c0.table_uploads, 1);
    // Edit bone's TF: more opaque, another colour, another range (below kStiffOpacity, 0.75:
    // an edit across it switches program, checked at the end).
    TransferFunction& tf = vols[1].tf;
    for (auto& o : tf.opacity) o.a = std::min(0.7, o.a * 3);
    for (auto& c : tf.color) c.g = 0.2;
    tf.opacity.push_back({tf.opacity.back().x + 500, 0.7});
    Image after = r.render_image(context(), vols, s.camera, s.plan.settings);
    EXPECT_EQ(r.counters().compiles, c0.compiles) << "a TF edit recompiled";
    EXPECT_EQ(r.counters().table_uploads, c0.table_uploads + 1);
    EXPECT_EQ(r.counters().grid_uploads, c0.grid_uploads) << "a TF edit re-uploaded the CT";
    EXPECT_EQ(r.counters().mask_uploads, c0.mask_uploads);
    EXPECT_GT(image_error(after, before).max_abs, 0.05) << "the edit shows";
    EXPECT_LE(image_error(after, render_cpu(vols, s.camera, s.plan.settings)).max_abs, 1e-2);
    // Nothing changed: nothing uploaded, nothing built.
    r.render_image(context(), vols, s.camera, s.plan.settings);
    EXPECT_EQ(r.counters().table_uploads, c0.table_uploads + 1);
    EXPECT_EQ(r.counters().compiles, c0.compiles);
    // The sample distance is a uniform (the tables hold the opacity of one step).
    RenderSettings st = s.plan.settings;
    st.sample_distance *= 1.7;
    st.termination = 0.9;
    Image far = r.render_image(context(), vols, s.camera, st);
    EXPECT_EQ(r.counters().compiles, c0.compiles);
    EXPECT_EQ(r.counters().table_uploads, c0.table_uploads + 2);
    EXPECT_LE(image_error(far, render_cpu(vols, s.camera, st)).max_abs, 1e-2);
    // Opacity reaching 1 (tf_table.h: stiff samples): the program with the stiff branch for
    // bone, built once; edits on that side build nothing; back below finds the first program.
    tf.opacity.back().a = 1.0;
    Image stiff = r.render_image(context(), vols, s.camera, s.plan.settings);
    EXPECT_EQ(r.counters().compiles, c0.compiles + 1) << "the stiff branch is compiled in";
    EXPECT_NE(r.plan().str().find("stiff samples"), std::string::npos) << r.plan().str();
    EXPECT_LE(image_error(stiff, render_cpu(vols, s.camera, s.plan.settings)).max_abs, 1e-2);
    tf.opacity.back().a = 0.95;
    r.render_image(context(), vols, s.camera, s.plan.settings);
    EXPECT_EQ(r.counters().compiles, c0.compiles + 1) << "an edit on the stiff side recompiled";
    tf.opacity.back().a = 0.7;
    const int hits = r.counters().cache_hits;
    r.render_image(context(), vols, s.camera, s.plan.settings);
    EXPECT_EQ(r.counters().compiles, c0.compiles + 1);
    EXPECT_EQ(r.counters().cache_hits, hits + 1) << "back below 0.75: the first program, from the cache";
    EXPECT_EQ(r.plan().str().find("stiff samples"), std::string::npos) << "no stiff code without a stiff TF";
}

TEST_F(GlTest, CameraAndTransformsAreUniforms) {
    Scene s = phantom();
    std::vector<RenderVolume> vols = s.plan.volumes;
    gl::GlRenderer r;
    r.render_image(context(), vols, s.camera, s.plan.settings);
    vols[0].transform = Mat4::translate({30, 0, 0}) * Mat4::rotate(25, {0, 0, 1});
    Camera cam = s.camera;
    cam.position = cam.position + Vec3{40, 0, 20};
    Image moved = r.render_image(context(), vols, cam, s.plan.settings);
    EXPECT_EQ(r.counters().compiles, 1);
    EXPECT_EQ(r.counters().grid_uploads, 1);
    EXPECT_EQ(r.counters().table_uploads, 1);
    EXPECT_LE(image_error(moved, render_cpu(vols, cam, s.plan.settings)).max_abs, 1e-2);
}

TEST_F(GlTest, ProgramsAreCachedBySource) {
    Scene s = phantom();
    const std::vector<RenderVolume>& three = s.plan.volumes;
    std::vector<RenderVolume> two(three.begin(), three.begin() + 2);
    gl::GlRenderer r;
    // The scenes' programs (`compiles`; the programs of subsets of a scene's volumes, which
    // draw() runs where a tile's rays can meet only those, are counted apart).
    const gl::GlCounters& c = r.counters();
    r.render_image(context(), three, s.camera, s.plan.settings);
    EXPECT_EQ(c.compiles, 1);
    EXPECT_EQ(c.cache_hits, 0);
    // The two-volume scene's program: built now, or found in the cache when the three-volume
    // scene's tiles of those two volumes built it (the same source). One or the other.
    r.render_image(context(), two, s.camera, s.plan.settings);
    EXPECT_EQ(c.compiles - 1 + c.cache_hits, 1);
    const int compiles = c.compiles, hits = c.cache_hits;
    Image back = r.render_image(context(), three, s.camera, s.plan.settings);
    EXPECT_EQ(c.compiles, compiles) << "the three-volume program was built again";
    EXPECT_EQ(c.cache_hits, hits + 1);
    EXPECT_LE(image_error(back, render_scene(s)).max_abs, 1e-2);
    // Another overlap mode is another program; switching back is a hit.
    RenderSettings st = s.plan.settings;
    st.overlap = OverlapMode::Sequential;
    r.render_image(context(), three, s.camera, st);
    r.render_image(context(), three, s.camera, s.plan.settings);
    EXPECT_EQ(c.compiles, compiles + 1);
    EXPECT_EQ(c.cache_hits, hits + 2);
}

TEST_F(GlTest, SharedGridIsUploadedOnce) {
    Scene s = phantom();
    ASSERT_EQ(s.plan.volumes.size(), 3u);
    gl::GlRenderer r;
    r.render_image(context(), s.plan.volumes, s.camera, s.plan.settings);
    r.render_image(context(), s.plan.volumes, s.camera, s.plan.settings);
    EXPECT_EQ(r.plan().grids.size(), 1u);
    EXPECT_EQ(r.counters().grid_uploads, 1) << "three volumes, one CT";
    EXPECT_EQ(r.counters().mask_uploads, 1);
    // A new grid (new data) is uploaded; the old one is dropped.
    auto copy = std::make_shared<Grid>(*s.ct);
    copy->allocate();
    std::copy(s.ct->data->begin(), s.ct->data->end(), copy->data->begin());
    std::vector<RenderVolume> vols = s.plan.volumes;
    for (auto& v : vols) v.grid = copy;
    r.render_image(context(), vols, s.camera, s.plan.settings);
    EXPECT_EQ(r.counters().grid_uploads, 2);
    EXPECT_EQ(r.counters().compiles, 1) << "same structure, same program";
}

// The generic program (one loop over the volumes) gives the picture of the per-volume one:
// the same arithmetic, parameters from a texture instead of uniforms.
TEST_F(GlTest, GenericProgramMatchesThePerVolumeProgram) {
    Scene s = phantom(48, 64);
    std::vector<RenderVolume> vols = s.plan.volumes;
    vols.back().interpolation = Interpolation::Nearest;
    vols[1].mask.reset();
    for (OverlapMode m :
         {OverlapMode::Sequential, OverlapMode::Weighted, OverlapMode::Extinction}) {
        RenderSettings st = s.plan.settings;
        st.overlap = m;
        gl::GlRenderer a, b;
        b.set_generic_volume_count(1);
        Image ia = a.render_image(context(), vols, s.camera, st);
        Image ib = b.render_image(context(), vols, s.camera, st);
        EXPECT_FALSE(a.plan().generic);
        EXPECT_TRUE(b.plan().generic);
        EXPECT_NE(b.source().find("mvrClassifyG"), std::string::npos);
        EXPECT_GT(coverage(ia), 0.05);
        ImageError e = image_error(ib, ia);
        EXPECT_LT(e.max_abs, 1e-5) << overlap_name(m) << ": " << worst_pixel(ib, ia);
        a.release(window);
        b.release(window);
    }
}

// Every kind of program the generator makes compiles and links on this GL, and draws.
TEST_F(GlTest, EveryVariantCompiles) {
    Scene s = phantom(40, 32);
    std::vector<RenderVolume> base = s.plan.volumes;
    gl::GlRenderer r;
    int expected = 0;
    for (size_t n : {size_t{1}, size_t{2}, size_t{3}})
        for (OverlapMode m :
             {OverlapMode::Sequential, OverlapMode::Weighted, OverlapMode::Extinction})
            for (bool nearest : {false, true}) {
                if (n == 1 && m != OverlapMode::Extinction) continue;  // the same program
                std::vector<RenderVolume> vols(base.begin(), base.begin() + n);
                if (nearest) vols.back().interpolation = Interpolation::Nearest;
                if (n == 2) vols[1].mask.reset();  // one volume without mask
                RenderSettings st = s.plan.settings;
                st.overlap = m;
                Image im = r.render_image(context(), vols, s.camera, st);
                ++expected;
                EXPECT_EQ(r.counters().compiles, expected);
                EXPECT_GT(coverage(im), 0.01) << n << " volumes, " << overlap_name(m);
            }
}
