// vtkMvrSubspaceMapper with the GL backend inside VTK: vtkMultiVolume, the renderer's
// background, opaque geometry in front of and inside the volumes, several renderers in one
// window, visibility and TF edits through VTK objects. Pixels come from the 8-bit
// framebuffer, so tolerances are in steps of 1/255; the reference is the same VTK scene with
// the CPU backend, which makes the comparison test the backend alone.
#include <gtest/gtest.h>
#include <vtkActor.h>
#include <vtkCamera.h>
#include <vtkCubeSource.h>
#include <vtkImageData.h>
#include <vtkMultiVolume.h>
#include <vtkNew.h>
#include <vtkPiecewiseFunction.h>
#include <vtkPolyDataMapper.h>
#include <vtkProperty.h>
#include <vtkRenderWindow.h>
#include <vtkRenderer.h>
#include <vtkVolume.h>
#include <vtkVolumeProperty.h>
#include <vtkWindowToImageFilter.h>

#include <chrono>

#include "plugin/base/error.h"
#include "plugin/core/raycaster.h"
#include "plugin/vtk/vtkMvrSubspaceMapper.h"
#include "plugin/vtk/vtk_convert.h"
#include "plugin/vtk/vtk_scene.h"
#include "tests/gl/gl_testing.h"

using namespace mvr;
using namespace mvr::gltest;

namespace {

// The window's pixels as an opaque linear image, row 0 at the top.
Image grab(vtkRenderWindow* win) {
    win->Render();
    vtkNew<vtkWindowToImageFilter> f;
    f->SetInput(win);
    f->SetInputBufferTypeToRGB();
    f->ReadFrontBufferOff();
    f->Update();
    vtkImageData* im = f->GetOutput();
    int dims[3];
    im->GetDimensions(dims);
    Image out(dims[0], dims[1]);
    auto* p = static_cast<unsigned char*>(im->GetScalarPointer());
    for (int y = 0; y < dims[1]; ++y)
        for (int x = 0; x < dims[0]; ++x) {
            const unsigned char* s = p + (static_cast<size_t>(y) * dims[0] + x) * 3;
            float* d = out.pixel(x, dims[1] - 1 - y);
            for (int c = 0; c < 3; ++c) d[c] = s[c] / 255.0f;
            d[3] = 1.0f;
        }
    return out;
}

// One VTK scene (window, renderer, mapper, volumes) for a given backend.
struct VtkScene {
    vtkNew<vtkRenderWindow> win;
    vtkNew<vtkRenderer> ren;
    vtkSmartPointer<vtkMvrSubspaceMapper> mapper = vtkSmartPointer<vtkMvrSubspaceMapper>::New();
    vtkconv::VtkVolumes parts;

    VtkScene(const Scene& s, int backend, const double bg[3] = nullptr) {
        win->SetOffScreenRendering(1);
        win->SetMultiSamples(0);
        win->SetSize(s.plan.settings.width, s.plan.settings.height);
        if (bg) ren->SetBackground(bg[0], bg[1], bg[2]);
        win->AddRenderer(ren);
        mapper->SetBackend(backend);
        mapper->SetSampleDistance(static_cast<float>(s.plan.settings.sample_distance));
        mapper->SetSubspaceLength(s.plan.settings.subspace_length);
        mapper->SetOverlapMode(static_cast<int>(s.plan.settings.overlap));
        mapper->SetTerminationOpacity(s.plan.settings.termination);
        parts = vtkconv::make_vtk_volumes(s.plan.volumes, mapper);
        ren->AddVolume(parts.multi);
        vtkconv::camera_to_vtk(s.camera, ren->GetActiveCamera());
        ren->ResetCameraClippingRange();
    }
};

Scene phantom(int px = 96) {
    SceneDesc d = default_scene();
    d.data.phantom.size = 48;
    d.render.width = d.render.height = px;
    return build_scene(d);
}

Scene cubes(int count, int px) {
    SceneDesc d;
    d.file = "<test>";
    d.data.kind = DataDesc::Kind::Cubes;
    d.data.cubes.count = count;
    d.data.cubes.size = 32;
    d.data.cubes.gap = -0.3;
    d.render.width = d.render.height = px;
    d.camera.view = "anterior";
    d.camera.azimuth = 35;
    d.camera.elevation = 25;
    return build_scene(d);
}

// An unlit white box centred at p with edge e.
vtkSmartPointer<vtkActor> white_box(Vec3 p, double e) {
    vtkNew<vtkCubeSource> cube;
    cube->SetCenter(p.x, p.y, p.z);
    cube->SetXLength(e);
    cube->SetYLength(e);
    cube->SetZLength(e);
    vtkNew<vtkPolyDataMapper> pm;
    pm->SetInputConnection(cube->GetOutputPort());
    auto actor = vtkSmartPointer<vtkActor>::New();
    actor->SetMapper(pm);
    actor->GetProperty()->SetColor(1, 1, 1);
    actor->GetProperty()->SetAmbient(1);
    actor->GetProperty()->SetDiffuse(0);
    actor->GetProperty()->SetSpecular(0);
    return actor;
}

void expect_8bit_close(const Image& got, const Image& want, double max_steps, double rmse_steps,
                       const std::string& what) {
    ImageError e = image_error(got, want);
    std::printf("[ measured ] %-40s max %.2f/255, rmse %.3f/255\n", what.c_str(), e.max_abs * 255,
                e.rmse * 255);
    EXPECT_LE(e.max_abs, max_steps / 255)
        << what << ": " << e.str() << "; " << worst_pixel(got, want);
    EXPECT_LE(e.rmse, rmse_steps / 255) << what << ": " << e.str();
}

}  // namespace

// The GL backend's picture in VTK equals mvr's own CPU render over the background, within
// the 8-bit framebuffer's rounding and the masks' 8-bit filtering (measured on llvmpipe: max
// 1.4/255, rmse 0.38/255 against the CPU image; 1/255 and 0.09/255 against the CPU backend).
TEST_F(GlTest, MapperGlMatchesCpuRenderOverBackground) {
    Scene s = phantom();
    const double bg[3] = {0.2, 0.3, 0.5};
    VtkScene v(s, vtkMvrSubspaceMapper::GL, bg);
    Image got = grab(v.win);
    EXPECT_EQ(v.mapper->GetLastBackend(), vtkMvrSubspaceMapper::GL);
    const float fbg[3] = {0.2f, 0.3f, 0.5f};
    Image want = over_background(render_scene(s), fbg);
    expect_8bit_close(got, want, 2.01, 0.5, "phantom over a blue background");
    EXPECT_GT(coverage(render_scene(s)), 0.1);
    EXPECT_FALSE(v.mapper->GetLastShaderSource().empty());
    // The CPU backend of the same mapper: no GL program.
    v.mapper->SetBackendToCPU();
    Image cpu = grab(v.win);
    EXPECT_EQ(v.mapper->GetLastBackend(), vtkMvrSubspaceMapper::CPU);
    EXPECT_TRUE(v.mapper->GetLastShaderSource().empty());
    expect_8bit_close(got, cpu, 2.01, 0.25, "GL vs CPU backend of the mapper");
}

TEST_F(GlTest, MapperAutoUsesGl) {
    Scene s = cubes(2, 64);
    VtkScene v(s, vtkMvrSubspaceMapper::Auto);
    grab(v.win);
    EXPECT_EQ(v.mapper->GetLastBackend(), vtkMvrSubspaceMapper::GL);
}

TEST_F(GlTest, OpaqueGeometryInFrontHidesTheVolume) {
    Scene s = cubes(2, 112);
    Image alone = over_background(render_scene(s), std::array<float, 3>{0, 0, 0}.data());
    VtkScene v(s, vtkMvrSubspaceMapper::GL);
    Vec3 c = s.camera.focal_point, eye = s.camera.position;
    v.ren->AddActor(white_box(c + (eye - c) * 0.5, 8));
    v.ren->ResetCameraClippingRange();
    Image got = grab(v.win);
    const float* mid = got.pixel(56, 56);
    const float* before = alone.pixel(56, 56);
    EXPECT_GT(before[0] + before[1] + before[2], 0.05f)
        << "test setup: the volume covers the centre";
    for (int ch = 0; ch < 3; ++ch) EXPECT_NEAR(mid[ch], 1.0f, 1.5f / 255) << "the box is hidden";
    const float* corner = got.pixel(30, 30);
    const float* corner_alone = alone.pixel(30, 30);
    for (int ch = 0; ch < 3; ++ch) EXPECT_NEAR(corner[ch], corner_alone[ch], 2.5f / 255);
}

// A box inside the volumes: rays stop at its surface, the volume in front of it is blended
// over it. The GL and CPU backends read the same depth buffer and must agree.
TEST_F(GlTest, GeometryInsideTheVolumeLimitsTheRays) {
    Scene s = phantom(112);
    Image pics[2];
    int i = 0;
    for (int backend : {vtkMvrSubspaceMapper::GL, vtkMvrSubspaceMapper::CPU}) {
        VtkScene v(s, backend);
        Vec3 lo, hi;
        s.plan.volumes[0].world_bounds(&lo, &hi);
        v.ren->AddActor(white_box((lo + hi) * 0.5, 0.4 * (hi.x - lo.x)));
        v.ren->ResetCameraClippingRange();
        pics[i++] = grab(v.win);
    }
    expect_8bit_close(pics[0], pics[1], 2.01, 0.25, "box inside the phantom");
    // The box shows through the volume in front of it: the centre is brighter than without.
    VtkScene plain(s, vtkMvrSubspaceMapper::GL);
    Image without = grab(plain.win);
    const float* a = pics[0].pixel(56, 56);
    const float* b = without.pixel(56, 56);
    EXPECT_GT(a[2], b[2] + 0.05f) << "rays did not stop at the box";
}

// Two renderers side by side, each with its own camera and background, one mapper each
// (VTK props belong to one renderer), opaque geometry in one of them: each viewport gets its
// own rays and its own part of the depth buffer.
TEST_F(GlTest, SeveralViewports) {
    Scene s = phantom(96);
    const int W = 192, H = 96;
    Image pics[2];
    int i = 0;
    for (int backend : {vtkMvrSubspaceMapper::GL, vtkMvrSubspaceMapper::CPU}) {
        vtkNew<vtkRenderWindow> win;
        win->SetOffScreenRendering(1);
        win->SetMultiSamples(0);
        win->SetSize(W, H);
        std::vector<vtkSmartPointer<vtkMvrSubspaceMapper>> mappers;
        std::vector<vtkconv::VtkVolumes> parts;
        for (int side = 0; side < 2; ++side) {
            vtkNew<vtkRenderer> ren;
            ren->SetViewport(side * 0.5, 0, side * 0.5 + 0.5, 1);
            ren->SetBackground(side ? 0.3 : 0.0, 0.1, side ? 0.0 : 0.3);
            auto m = vtkSmartPointer<vtkMvrSubspaceMapper>::New();
            m->SetBackend(backend);
            m->SetSampleDistance(static_cast<float>(s.plan.settings.sample_distance));
            parts.push_back(vtkconv::make_vtk_volumes(s.plan.volumes, m));
            ren->AddVolume(parts.back().multi);
            Camera cam = s.camera;
            if (side) {  // the other side: from the patient's left, closer
                cam.position =
                    cam.focal_point +
                    Vec3{-1, 0, 0} * (0.8 * length(s.camera.position - s.camera.focal_point));
                cam.view_up = {0, 0, 1};
            }
            if (side) {
                // Opaque geometry in the right viewport only: its depth must be read at the
                // viewport's own pixels, not the window's.
                Vec3 lo, hi;
                s.plan.volumes[0].world_bounds(&lo, &hi);
                ren->AddActor(white_box((lo + hi) * 0.5 + Vec3{0, 0, 0.2 * (hi.z - lo.z)},
                                        0.3 * (hi.x - lo.x)));
            }
            vtkconv::camera_to_vtk(cam, ren->GetActiveCamera());
            ren->ResetCameraClippingRange();
            win->AddRenderer(ren);
            mappers.push_back(m);
        }
        pics[i++] = grab(win);
        if (backend == vtkMvrSubspaceMapper::GL) {
            for (auto& m : mappers) EXPECT_EQ(m->GetLastBackend(), vtkMvrSubspaceMapper::GL);
        }
    }
    expect_8bit_close(pics[0], pics[1], 2.01, 0.25, "two viewports");
    // Both halves show the volume, and differently.
    Image left(96, 96), right(96, 96);
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < 96; ++x)
            for (int c = 0; c < 4; ++c) {
                left.pixel(x, y)[c] = pics[0].pixel(x, y)[c];
                right.pixel(x, y)[c] = pics[0].pixel(x + 96, y)[c];
            }
    EXPECT_GT(image_error(left, right).max_abs, 0.2);
}

TEST_F(GlTest, InvisibleVtkVolumeEmitsNoCode) {
    Scene s = phantom(64);
    VtkScene v(s, vtkMvrSubspaceMapper::GL);
    grab(v.win);
    EXPECT_NE(v.mapper->GetLastShaderSource().find("#define MVR_NUM_VOLUMES 3\n"),
              std::string::npos);
    v.parts.volumes[1]->VisibilityOff();
    v.parts.multi->Modified();
    Image hidden = grab(v.win);
    std::string src = v.mapper->GetLastShaderSource();
    EXPECT_NE(src.find("#define MVR_NUM_VOLUMES 2\n"), std::string::npos);
    EXPECT_EQ(src.find("mvrClassify2"), std::string::npos);
    // The same as a scene without that volume.
    Scene two = s;
    two.plan.volumes.erase(two.plan.volumes.begin() + 1);
    VtkScene w(two, vtkMvrSubspaceMapper::GL);
    Image want = grab(w.win);
    EXPECT_EQ(w.mapper->GetLastShaderSource(), src);
    EXPECT_LE(image_error(hidden, want).max_abs, 0.5 / 255);
}

TEST_F(GlTest, VolumePropertyEditDoesNotRecompile) {
    Scene s = phantom(64);
    VtkScene v(s, vtkMvrSubspaceMapper::GL);
    Image before = grab(v.win);
    int compiles = v.mapper->GetNumberOfShaderCompiles();
    int uploads = v.mapper->GetNumberOfTableUploads();
    EXPECT_EQ(compiles, 1);
    vtkPiecewiseFunction* pwf = v.parts.volumes[1]->GetProperty()->GetScalarOpacity();
    for (int i = 0; i < pwf->GetSize(); ++i) {
        double n[4];
        pwf->GetNodeValue(i, n);
        n[1] = std::min(0.7, n[1] * 4);  // below kStiffOpacity (0.75): no other program
        pwf->SetNodeValue(i, n);
    }
    Image after = grab(v.win);
    EXPECT_EQ(v.mapper->GetNumberOfShaderCompiles(), compiles) << "a TF edit recompiled";
    EXPECT_EQ(v.mapper->GetNumberOfTableUploads(), uploads + 1);
    EXPECT_GT(image_error(after, before).max_abs, 0.05);
    grab(v.win);  // nothing changed
    EXPECT_EQ(v.mapper->GetNumberOfTableUploads(), uploads + 1);
    EXPECT_EQ(v.mapper->GetNumberOfShaderCompiles(), compiles);
}

// Ten ports (VTK's limit for its own mapper), through vtkMultiVolume.
TEST_F(GlTest, TenPorts) {
    Scene s = cubes(10, 96);
    ASSERT_EQ(s.plan.volumes.size(), 10u);
    VtkScene v(s, vtkMvrSubspaceMapper::GL);
    Image got = grab(v.win);
    EXPECT_EQ(v.mapper->GetLastBackend(), vtkMvrSubspaceMapper::GL);
    EXPECT_NE(v.mapper->GetLastShaderSource().find("#define MVR_NUM_VOLUMES 10\n"),
              std::string::npos);
    Image want = over_background(render_scene(s), std::array<float, 3>{0, 0, 0}.data());
    expect_8bit_close(got, want, 1.01, 0.5, "ten cubes");
}

// More distinct CT grids than texture units (40 here, llvmpipe has 32 units): their voxels
// are packed into one texture with a border of one voxel each, and the picture is the CPU's,
// for trilinear and nearest reads, one-voxel-thick grids, turned and overlapping grids, and
// grids that several cropped volumes share.
TEST_F(GlTest, ManyGridsArePackedIntoFewTextures) {
    std::vector<RenderVolume> vols;
    uint32_t seed = 12345;
    auto rnd = [&] {
        seed = seed * 1664525u + 1013904223u;
        return (seed >> 8) % 1000 / 1000.0;
    };
    for (int i = 0; i < 40; ++i) {
        auto g = std::make_shared<Grid>();
        g->dims = {5 + i % 4, 6 + i % 3, i % 7 == 0 ? 1 : 4 + i % 5};
        g->type = ScalarType::Int16;
        const double c = std::cos(0.3 * i), sn = std::sin(0.3 * i);
        g->set_geometry({(i % 8) * 4.5, (i / 8) * 5.0, 0.4 * (i % 3)}, {0.9, 1.0, 1.1},
                        {c, -sn, 0, sn, c, 0, 0, 0, 1});
        g->allocate();
        for (size_t v = 0; v < g->voxel_count(); ++v) g->set_stored(v, std::floor(rnd() * 200));
        RenderVolume r;
        r.name = "grid" + std::to_string(i);
        r.grid = g;
        r.crop = IndexBox::whole(*g);
        r.interpolation = i % 5 == 3 ? Interpolation::Nearest : Interpolation::Linear;
        r.tf.color = {{0, 0.2, 0.4 + 0.01 * i, 1}, {200, 1, 0.8, 0.1}};
        r.tf.opacity = {{0, 0.0}, {200, 0.6}};
        vols.push_back(r);
    }
    // Two more volumes on grids already there, with crop boxes inside them: their grid's box
    // is the union, packed once.
    for (int i : {2, 9}) {
        RenderVolume extra = vols[i];
        extra.name += " part";
        extra.crop.lo = {1, 2, 0};
        extra.crop.hi = {3, 4, extra.grid->dims[2] - 1};
        extra.transform = Mat4::translate({0.3, 0.2, 0.5});
        extra.tf.color = {{0, 1, 0.1, 0.1}, {200, 0.1, 1, 0.2}};
        vols.push_back(extra);
    }
    vols[2].crop.lo = {2, 0, 0};  // and the grid's own volume cropped too
    RenderSettings st;
    st.width = st.height = 96;
    st.sample_distance = 0.3;
    CameraDesc cd;
    cd.view = "anterior";
    cd.elevation = 25;
    cd.azimuth = 20;
    Camera cam = scene_camera(cd, vols);
    Image cpu = render_cpu(vols, cam, st);
    ASSERT_GT(coverage(cpu), 0.1);
    gl::GlRenderer r;
    Image got = r.render_image(context(), vols, cam, st);
    ImageError e = image_error(got, cpu);
    std::printf("[ measured ] 40 grids packed, GL vs CPU: rmse %.3g, max abs %.3g\n", e.rmse, e.max_abs);
    EXPECT_LE(e.rmse, 2e-5) << e.str() << "; " << worst_pixel(got, cpu);
    EXPECT_LE(e.max_abs, 5e-4) << e.str() << "; " << worst_pixel(got, cpu);
    EXPECT_EQ(r.counters().packed_sources, 40);
    EXPECT_EQ(r.counters().packed_grids, 1);
    EXPECT_EQ(r.counters().grid_uploads, 1) << "one packed texture";
    EXPECT_EQ(r.plan().grids.size(), 1u);
    // The next frame reuses the packed texture; a TF edit does not repack either.
    vols[3].tf.opacity = {{0, 0.0}, {200, 0.9}};
    Image again = r.render_image(context(), vols, cam, st);
    EXPECT_EQ(r.counters().grid_uploads, 1);
    EXPECT_LE(image_error(again, render_cpu(vols, cam, st)).max_abs, 5e-4);
    // New voxels in one grid (a new Grid object): packed and uploaded again.
    auto g2 = std::make_shared<Grid>(*vols[5].grid);
    g2->data = std::make_shared<std::vector<uint8_t>>(*g2->data);
    for (size_t v = 0; v < g2->voxel_count(); ++v) g2->set_stored(v, 190);
    vols[5].grid = g2;
    Image third = r.render_image(context(), vols, cam, st);
    EXPECT_EQ(r.counters().grid_uploads, 2);
    EXPECT_LE(image_error(third, render_cpu(vols, cam, st)).max_abs, 5e-4);
}

// A grid GL cannot hold (wider than the 3D texture limit): Auto renders on the CPU after one
// warning; GL alone draws nothing and logs why.
TEST_F(GlTest, AutoFallsBackToTheCpu) {
    auto g = std::make_shared<Grid>();
    g->dims = {4100, 3, 3};  // llvmpipe: 3D textures up to 2048
    g->type = ScalarType::Int16;
    g->set_geometry({-20.5, -1, -1}, {0.01, 1, 1}, {1, 0, 0, 0, 1, 0, 0, 0, 1});
    g->allocate();
    for (size_t v = 0; v < g->voxel_count(); ++v) g->set_stored(v, 100);
    RenderVolume rv;
    rv.name = "long";
    rv.grid = g;
    rv.crop = IndexBox::whole(*g);
    rv.tf.color = {{0, 1, 0.5, 0.2}, {200, 1, 0.5, 0.2}};
    rv.tf.opacity = {{0, 0.3}, {200, 0.3}};
    Scene s;
    s.plan.volumes = {rv};
    s.plan.settings.width = s.plan.settings.height = 48;
    s.plan.settings.sample_distance = 0.25;
    s.camera = scene_camera(CameraDesc{}, s.plan.volumes);
    VtkScene v(s, vtkMvrSubspaceMapper::Auto);
    Image got = grab(v.win);
    EXPECT_EQ(v.mapper->GetLastBackend(), vtkMvrSubspaceMapper::CPU);
    EXPECT_EQ(log->warnings, 1) << "one warning for the fallback";
    EXPECT_NE(log->last_warning.find("3D texture size"), std::string::npos) << log->last_warning;
    grab(v.win);
    EXPECT_EQ(log->warnings, 1) << "only once";
    Image cpu = render_cpu(s.plan.volumes, s.camera, s.plan.settings);
    EXPECT_GT(coverage(cpu), 0.02);
    EXPECT_LE(image_error(got, over_background(cpu, std::array<float, 3>{0, 0, 0}.data())).max_abs,
              1.01 / 255);
    v.mapper->SetBackendToGL();
    grab(v.win);
    EXPECT_GE(log->errors, 1) << "GL alone reports why it drew nothing";
    log->warnings = 0;  // the expected ones
    log->errors = 0;
}

namespace {

// The atlas (one volume per label and parcel, each its own vtkImageData and mask) with more
// than 100 volumes.
Scene big_atlas(int px) {
    std::string dir = mvr::testing::temp_dir("mapper_atlas");
    mvr::testing::write_text(dir + "/a.json",
                             R"({"data": {"ct": "phantom", "phantom": {"size": 64}, "atlas": {"parcels": 6}},
                                 "camera": {"view": "anterior", "elevation": 10},
                                 "render": {"size": [)" + std::to_string(px) + ", " + std::to_string(px) + "]}}");
    return build_scene(parse_scene(dir + "/a.json"));
}

}  // namespace

// More than 100 volumes through one vtkMultiVolume, on both backends: VTK's own mapper stops
// at port 9; this one adds ports, and GL packs the 100+ grids into few textures. Both draw
// mvr's own picture of all the volumes, and the volumes on the last ports are in it.
TEST_F(GlTest, MoreThanOneHundredPortsOnBothBackends) {
    Scene s = big_atlas(96);
    const size_t n = s.plan.volumes.size();
    ASSERT_GE(n, 100u);
    Image want = over_background(render_scene(s), std::array<float, 3>{0, 0, 0}.data());
    ASSERT_GT(coverage(want), 0.05);
    // Without the volumes on the last ten ports the picture differs: they are drawn.
    Scene fewer = s;
    fewer.plan.volumes.resize(n - 10);
    Image want_fewer = over_background(render_scene(fewer), std::array<float, 3>{0, 0, 0}.data());
    const double missing = image_error(want_fewer, want).max_abs;
    std::printf("[ measured ] %zu volumes; the last 10 change a pixel by up to %.1f/255\n", n,
                missing * 255);
    ASSERT_GT(missing, 8.0 / 255);

    for (int backend : {vtkMvrSubspaceMapper::CPU, vtkMvrSubspaceMapper::GL}) {
        const std::string name = backend == vtkMvrSubspaceMapper::GL ? "GL" : "CPU";
        VtkScene v(s, backend);
        EXPECT_GE(v.mapper->GetNumberOfInputPorts(), static_cast<int>(n));
        EXPECT_EQ(v.mapper->GetNumberOfInputConnections(static_cast<int>(n) - 1), 1);
        auto t0 = std::chrono::steady_clock::now();
        Image got = grab(v.win);
        double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        std::printf("[ measured ] %s backend: first frame %.2f s\n", name.c_str(), secs);
        EXPECT_EQ(v.mapper->GetLastBackend(), backend) << name;
        // Measured on llvmpipe: CPU max 0.5/255, rmse 0.18/255; GL max 0.96/255, rmse 0.18/255.
        expect_8bit_close(got, want, backend == vtkMvrSubspaceMapper::GL ? 2.01 : 1.01, 0.3,
                          std::to_string(n) + " volumes, " + name + " backend");
        EXPECT_GT(image_error(got, want_fewer).max_abs, missing / 2) << name;
    }
}
