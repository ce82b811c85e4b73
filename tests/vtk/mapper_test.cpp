// vtkMvrSubspaceMapper inside VTK: the same pixels as mvr's own render, as a drop-in for a
// plain vtkVolume and for vtkMultiVolume, hidden by opaque geometry in front.
#include <gtest/gtest.h>
#include <vtkColorTransferFunction.h>

#include <functional>
#include <vtkActor.h>
#include <vtkCallbackCommand.h>
#include <vtkCamera.h>
#include <vtkCubeSource.h>
#include <vtkImageData.h>
#include <vtkMultiVolume.h>
#include <vtkNew.h>
#include <vtkPolyDataMapper.h>
#include <vtkProperty.h>
#include <vtkRenderWindow.h>
#include <vtkRenderer.h>
#include <vtkUnsignedCharArray.h>
#include <vtkVolume.h>
#include <vtkVolumeProperty.h>
#include <vtkWindowToImageFilter.h>
#include <vtkPointData.h>
#include <vtkOutputWindow.h>
#include <vtkPiecewiseFunction.h>
#include <vtkPlane.h>

#include "plugin/vtk/gl/gl_renderer.h"
#include "plugin/vtk/vtkMvrSubspaceMapper.h"
#include "plugin/vtk/vtk_convert.h"
#include "plugin/vtk/vtk_scene.h"
#include "ui/scene/scene.h"

using namespace mvr;

namespace {

// Counts VTK errors and warnings (VTK only logs shader errors; tests must look).
class ErrorCounter : public vtkOutputWindow {
public:
    static ErrorCounter* New();
    vtkTypeMacro(ErrorCounter, vtkOutputWindow);
    void DisplayErrorText(const char* t) override {
        ++errors;
        last = t;
        std::fprintf(stderr, "VTK error: %s\n", t);
    }
    void DisplayWarningText(const char* t) override {
        ++warnings;
        texts.push_back(t);
        std::fprintf(stderr, "VTK warning: %s\n", t);
    }
    void DisplayGenericWarningText(const char* t) override { DisplayWarningText(t); }
    int errors = 0, warnings = 0;
    std::string last;
    std::vector<std::string> texts;  // the warnings
};
vtkStandardNewMacro(ErrorCounter);

struct Window {
    vtkNew<vtkRenderWindow> win;
    vtkNew<vtkRenderer> ren;
    Window(int w, int h) {
        win->SetOffScreenRendering(1);
        win->SetSize(w, h);
        win->SetMultiSamples(0);
        ren->SetBackground(0, 0, 0);
        win->AddRenderer(ren);
    }
    // The framebuffer as an opaque linear image, row 0 at the top.
    Image grab() {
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
};

Scene cubes_scene(int count, int size, double gap, int px) {
    SceneDesc d;
    d.file = "<test>";
    d.data.kind = DataDesc::Kind::Cubes;
    d.data.cubes.count = count;
    d.data.cubes.size = size;
    d.data.cubes.gap = gap;
    d.render.width = d.render.height = px;
    d.camera.view = "anterior";
    // The camera this test was set up with (azimuth and elevation took VTK's signs in
    // issue 23; these are the old angles in the new convention).
    d.camera.azimuth = -35;
    d.camera.elevation = -25;
    return build_scene(d);
}

Image opaque(const Image& premult) {
    const float black[3] = {0, 0, 0};
    return over_background(premult, black);
}

void configure(vtkMvrSubspaceMapper* m, const Scene& s) {
    m->SetSampleDistance(s.plan.settings.sample_distance);
    m->SetSubspaceLength(s.plan.settings.subspace_length);
    m->SetOverlapMode(static_cast<int>(s.plan.settings.overlap));
    m->SetTerminationOpacity(s.plan.settings.termination);
}

// The scene's volumes as one vtkMultiVolume drawn by `m` (configured from the scene) in w,
// seen with the scene's camera; the VTK objects live as long as the returned parts.
vtkconv::VtkVolumes show_scene(Window& w, const Scene& s, vtkMvrSubspaceMapper* m) {
    configure(m, s);
    auto parts = vtkconv::make_vtk_volumes(s.plan.volumes, m);
    w.ren->AddVolume(parts.multi);
    vtkconv::camera_to_vtk(s.camera, w.ren->GetActiveCamera());
    w.ren->ResetCameraClippingRange();
    return parts;
}

// A flat white box (8 mm, unlit) half way between the camera and its focal point, covering
// the middle of the picture; kept alive by the returned actor.
vtkSmartPointer<vtkActor> add_white_box(Window& w, const Camera& cam) {
    Vec3 c = cam.focal_point, eye = cam.position;
    Vec3 p = c + (eye - c) * 0.5;
    vtkNew<vtkCubeSource> cube;
    cube->SetCenter(p.x, p.y, p.z);
    cube->SetXLength(8);
    cube->SetYLength(8);
    cube->SetZLength(8);
    vtkNew<vtkPolyDataMapper> pm;
    pm->SetInputConnection(cube->GetOutputPort());
    auto actor = vtkSmartPointer<vtkActor>::New();
    actor->SetMapper(pm);
    actor->GetProperty()->SetColor(1, 1, 1);
    actor->GetProperty()->SetAmbient(1);
    actor->GetProperty()->SetDiffuse(0);
    actor->GetProperty()->SetSpecular(0);
    w.ren->AddActor(actor);
    return actor;
}

}  // namespace

class MapperTest : public ::testing::Test {
protected:
    void SetUp() override {
        counter = vtkSmartPointer<ErrorCounter>::New();
        vtkOutputWindow::SetInstance(counter);
        // Keeps one X connection open for the whole program: Xvfb resets when its last client
        // leaves, and a window opened during the reset makes VTK abort (tests here open and
        // close many windows in a row).
        std::string why;
        ASSERT_TRUE(gl::gl_context_available(&why)) << why;
    }
    void TearDown() override {
        EXPECT_EQ(counter->errors, 0) << "VTK logged errors, last: " << counter->last;
        vtkOutputWindow::SetInstance(nullptr);
    }
    vtkSmartPointer<ErrorCounter> counter;
};

TEST_F(MapperTest, MultiVolumeGivesTheSamePixelsAsMvrRender) {
    Scene s = cubes_scene(3, 40, -0.3, 160);
    Image expect = opaque(render_scene(s));
    Window w(160, 160);
    auto mapper = vtkSmartPointer<vtkMvrSubspaceMapper>::New();
    auto parts = show_scene(w, s, mapper);
    Image got = w.grab();
    ImageError e = image_error(got, expect);
    // Only the 8-bit framebuffer differs: at most one step of 1/255 per channel.
    EXPECT_LE(e.max_abs, 1.01 / 255) << e.str();
    EXPECT_LE(e.rmse, 0.5 / 255) << e.str();
    EXPECT_GT(mapper->GetLastSampleCount(), 0u);
    // The picture is not empty: the cubes cover a good part of it.
    size_t lit = 0;
    for (size_t p = 0; p < got.pixel_count(); ++p) lit += got.rgba[p * 4] + got.rgba[p * 4 + 1] + got.rgba[p * 4 + 2] > 0.1f;
    EXPECT_GT(lit, got.pixel_count() / 10);
}

TEST_F(MapperTest, PlainVolumeDropIn) {
    Scene s = cubes_scene(1, 32, 0, 96);
    Image expect = opaque(render_scene(s));
    Window w(96, 96);
    auto mapper = vtkSmartPointer<vtkMvrSubspaceMapper>::New();
    configure(mapper, s);
    const RenderVolume& v = s.plan.volumes[0];
    auto img = vtkconv::grid_to_vtk(*v.grid, v.crop);
    mapper->SetInputData(img);
    vtkNew<vtkVolumeProperty> prop;
    vtkconv::tf_to_vtk(v.tf, prop);
    prop->SetInterpolationTypeToLinear();  // VTK's default is nearest
    vtkNew<vtkVolume> vol;
    vol->SetMapper(mapper);
    vol->SetProperty(prop);
    w.ren->AddVolume(vol);
    vtkconv::camera_to_vtk(s.camera, w.ren->GetActiveCamera());
    w.ren->ResetCameraClippingRange();
    Image got = w.grab();
    ImageError e = image_error(got, expect);
    EXPECT_LE(e.max_abs, 1.01 / 255) << e.str();
    int shown = 0;
    for (int y = 0; y < got.height && shown < 10; ++y)
        for (int x = 0; x < got.width && shown < 10; ++x)
            for (int c = 0; c < 3; ++c)
                if (std::fabs(got.pixel(x, y)[c] - expect.pixel(x, y)[c]) > 0.1f) {
                    ADD_FAILURE() << "pixel " << x << "," << y << " got " << got.pixel(x, y)[c]
                                  << " expected " << expect.pixel(x, y)[c];
                    ++shown;
                    break;
                }
}

TEST_F(MapperTest, TissueMasksMatchMvrRender) {
    SceneDesc d = default_scene();
    d.data.phantom.size = 64;
    d.render.width = d.render.height = 96;
    Scene s = build_scene(d);
    ASSERT_GE(s.plan.volumes.size(), 3u);
    Image expect = opaque(render_scene(s));
    Window w(96, 96);
    auto mapper = vtkSmartPointer<vtkMvrSubspaceMapper>::New();
    auto parts = show_scene(w, s, mapper);
    ImageError e = image_error(w.grab(), expect);
    EXPECT_LE(e.max_abs, 2.01 / 255) << e.str();
    EXPECT_LE(e.rmse, 0.5 / 255) << e.str();
}

// mvr's own volumes handed to the mapper (SetVolumes: what `mvr render --backend gl`, the
// bench and the viewer do) render with no input ports, on both backends, with every setting
// and per-volume property (masks, pre-integration of one volume, the table size), placed by
// the holding vtkVolume's matrix.
TEST_F(MapperTest, OwnVolumesRenderWithoutInputPorts) {
    SceneDesc d = default_scene();
    d.data.phantom.size = 64;
    d.render.width = d.render.height = 96;
    d.render.lut_size = 64;
    Scene s = build_scene(d);
    ASSERT_GE(s.plan.volumes.size(), 3u);
    s.plan.volumes[1].preintegrated = true;
    Image expect = opaque(render_scene(s));
    std::vector<RenderVolume> moved = s.plan.volumes;
    for (auto& v : moved) v.transform = Mat4::translate({12, 0, 0}) * v.transform;
    Image expect_moved = opaque(render_cpu(moved, s.camera, s.plan.settings));
    ASSERT_GT(image_error(expect, expect_moved).max_abs, 0.2) << "the move shows";
    for (int backend : {vtkMvrSubspaceMapper::CPU, vtkMvrSubspaceMapper::GL}) {
        SCOPED_TRACE(backend == vtkMvrSubspaceMapper::CPU ? "cpu" : "gl");
        Window w(96, 96);
        auto mapper = vtkSmartPointer<vtkMvrSubspaceMapper>::New();
        mapper->SetBackend(backend);
        mapper->SetRenderSettings(s.plan.settings);
        mapper->SetVolumes(s.plan.volumes);
        ASSERT_EQ(mapper->GetVolumes().size(), s.plan.volumes.size());
        Vec3 lo, hi, a, b;
        s.plan.volumes[0].world_bounds(&lo, &hi);
        for (const auto& v : s.plan.volumes) {
            v.world_bounds(&a, &b);
            for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], a[k]), hi[k] = std::max(hi[k], b[k]);
        }
        const double* bounds = mapper->GetBounds();
        for (int k = 0; k < 3; ++k) {
            EXPECT_DOUBLE_EQ(bounds[2 * k], lo[k]);
            EXPECT_DOUBLE_EQ(bounds[2 * k + 1], hi[k]);
        }
        vtkNew<vtkVolume> holder;
        holder->SetMapper(mapper);
        w.ren->AddVolume(holder);
        vtkconv::camera_to_vtk(s.camera, w.ren->GetActiveCamera());
        w.ren->ResetCameraClippingRange();
        Image got = w.grab();
        EXPECT_EQ(mapper->GetLastBackend(), backend);
        ImageError e = image_error(got, expect);
        EXPECT_LE(e.max_abs, (backend == vtkMvrSubspaceMapper::CPU ? 2.01 : 3.01) / 255) << e.str();
        EXPECT_LE(e.rmse, 0.5 / 255) << e.str();
        size_t lit = 0;
        for (size_t p = 0; p < got.pixel_count(); ++p) lit += got.rgba[p * 4] + got.rgba[p * 4 + 1] > 0.1f;
        EXPECT_GT(lit, got.pixel_count() / 20) << "the phantom is drawn";

        holder->SetPosition(12, 0, 0);
        w.ren->ResetCameraClippingRange();
        e = image_error(w.grab(), expect_moved);
        EXPECT_LE(e.max_abs, (backend == vtkMvrSubspaceMapper::CPU ? 2.01 : 3.01) / 255) << "moved: " << e.str();

        // The placeholder input VTK needs to draw the volume goes with the volumes.
        EXPECT_EQ(mapper->GetNumberOfInputConnections(0), 1);
        mapper->SetVolumes({});
        EXPECT_EQ(mapper->GetNumberOfInputConnections(0), 0);
        w.ren->RemoveVolume(holder);
    }
}

TEST_F(MapperTest, IntegratorsAndPerPortPreintegrationReachTheKernel) {
    // Step transfer functions (where pre-integration matters), one port pre-integrated.
    Scene s = cubes_scene(2, 40, -0.3, 128);
    for (auto& v : s.plan.volumes) {
        double lo, hi;
        v.tf.range(&lo, &hi);
        const double mid = 0.5 * (lo + hi);
        v.tf.opacity = {{lo, 0.0}, {mid, 0.0}, {mid, 0.3}, {hi, 0.3}};
    }
    RenderSettings st = s.plan.settings;
    Image plain = opaque(render_cpu(s.plan.volumes, s.camera, st));
    std::vector<RenderVolume> pre = s.plan.volumes;
    pre[0].preintegrated = true;
    Image expect_pre = opaque(render_cpu(pre, s.camera, st));
    RenderSettings ad = st;
    ad.integrator = Integrator::Adaptive;
    ad.tolerance = 1e-3;
    Image expect_ad = opaque(render_cpu(s.plan.volumes, s.camera, ad));
    // The settings change the picture by more than the framebuffer's rounding.
    ASSERT_GT(image_error(plain, expect_pre).max_abs, 4.0 / 255);
    ASSERT_GT(image_error(plain, expect_ad).max_abs, 4.0 / 255);

    Window w(128, 128);
    auto mapper = vtkSmartPointer<vtkMvrSubspaceMapper>::New();
    auto parts = show_scene(w, s, mapper);
    mapper->SetPreintegrated(0, true);
    EXPECT_TRUE(mapper->GetPreintegrated(0));
    EXPECT_FALSE(mapper->GetPreintegrated(1));
    ImageError e = image_error(w.grab(), expect_pre);
    EXPECT_LE(e.max_abs, 1.01 / 255) << "pre-integrated port 0: " << e.str();
    mapper->SetPreintegrated(0, false);
    mapper->SetIntegrator(vtkMvrSubspaceMapper::AdaptiveIntegrator);
    mapper->SetTolerance(1e-3);
    e = image_error(w.grab(), expect_ad);
    EXPECT_LE(e.max_abs, 1.01 / 255) << "adaptive: " << e.str();
}

// VTK's windows are multisampled unless told otherwise (MultiSamples 8 here), and a
// multisampled depth buffer can be neither read nor copied: the mapper used to get zeros,
// ended every ray at the near plane and drew nothing, on both backends, in any application
// that did not call SetMultiSamples(0) (every test here did). The volume shows now, and
// geometry in front still hides it.
TEST_F(MapperTest, MultisampledWindowShowsTheVolumeBehindGeometry) {
    Scene s = cubes_scene(2, 40, 0, 128);
    Image alone = opaque(render_scene(s));
    for (int backend : {vtkMvrSubspaceMapper::CPU, vtkMvrSubspaceMapper::GL}) {
        SCOPED_TRACE(backend == vtkMvrSubspaceMapper::CPU ? "cpu" : "gl");
        Window w(128, 128);
        w.win->SetMultiSamples(8);
        auto mapper = vtkSmartPointer<vtkMvrSubspaceMapper>::New();
        mapper->SetBackend(backend);
        configure(mapper, s);
        auto parts = vtkconv::make_vtk_volumes(s.plan.volumes, mapper);
        w.ren->AddVolume(parts.multi);
        auto box = add_white_box(w, s.camera);
        vtkconv::camera_to_vtk(s.camera, w.ren->GetActiveCamera());
        w.ren->ResetCameraClippingRange();
        Image got = w.grab();
        EXPECT_EQ(mapper->GetLastBackend(), backend);
        size_t lit = 0;
        for (size_t q = 0; q < got.pixel_count(); ++q) lit += got.rgba[q * 4] + got.rgba[q * 4 + 1] > 0.1f;
        EXPECT_GT(lit, got.pixel_count() / 10) << "the volume is drawn";
        const float* mid = got.pixel(64, 64);
        for (int ch = 0; ch < 3; ++ch) EXPECT_NEAR(mid[ch], 1.0f, 1.5f / 255) << "the box hides the volume";
        // Away from the box and the volume's edges the picture is the volume alone.
        for (auto [x, y] : {std::pair{40, 40}, std::pair{88, 80}, std::pair{64, 96}}) {
            const float* a = got.pixel(x, y);
            const float* b = alone.pixel(x, y);
            for (int ch = 0; ch < 3; ++ch) EXPECT_NEAR(a[ch], b[ch], 3.5f / 255) << x << "," << y;
        }
    }
}

TEST_F(MapperTest, HiddenByOpaqueGeometryInFront) {
    Scene s = cubes_scene(2, 40, 0, 128);
    Image alone = opaque(render_scene(s));
    Window w(128, 128);
    auto mapper = vtkSmartPointer<vtkMvrSubspaceMapper>::New();
    configure(mapper, s);
    auto parts = vtkconv::make_vtk_volumes(s.plan.volumes, mapper);
    w.ren->AddVolume(parts.multi);
    auto box = add_white_box(w, s.camera);
    vtkconv::camera_to_vtk(s.camera, w.ren->GetActiveCamera());
    w.ren->ResetCameraClippingRange();
    Image got = w.grab();
    const float* mid = got.pixel(64, 64);
    EXPECT_NEAR(mid[0], 1.0f, 1.5f / 255);
    EXPECT_NEAR(mid[1], 1.0f, 1.5f / 255);
    EXPECT_NEAR(mid[2], 1.0f, 1.5f / 255);
    // Where the volume was visible before, the box now hides it entirely (the volume is not
    // blended over the box).
    const float* before = alone.pixel(64, 64);
    EXPECT_GT(before[0] + before[1] + before[2], 0.05f) << "test setup: the volume covers the centre";
    // Far from the box the picture is the volume alone.
    const float* corner_got = got.pixel(40, 40);
    const float* corner_alone = alone.pixel(40, 40);
    for (int ch = 0; ch < 3; ++ch) EXPECT_NEAR(corner_got[ch], corner_alone[ch], 1.5f / 255);
}

TEST_F(MapperTest, GeometryBehindShowsThroughTransparentParts) {
    // A white backdrop behind the cubes: where the volume has opacity A the pixel is
    // C + (1 - A) * white, i.e. the volume is blended over what VTK drew.
    Scene s = cubes_scene(1, 40, 0, 96);
    Image premult = render_scene(s);
    Window w(96, 96);
    w.ren->SetBackground(1, 1, 1);
    auto mapper = vtkSmartPointer<vtkMvrSubspaceMapper>::New();
    auto parts = show_scene(w, s, mapper);
    const float white[3] = {1, 1, 1};
    ImageError e = image_error(w.grab(), over_background(premult, white));
    EXPECT_LE(e.max_abs, 1.01 / 255) << e.str();
}

namespace {

// One setting the mapper does not implement yet, and what its warning must name.
struct UnsupportedCase {
    const char* what;
    std::function<void(vtkMvrSubspaceMapper*, vtkVolume* first, vtkVolume* second)> set;
    std::vector<std::string> named;  // substrings of the one warning
};

}  // namespace

// Each unsupported VTK setting gives exactly one warning naming it (and the ports whose
// property sets it), at the first render, none in the frames after; the defaults give none.
TEST_F(MapperTest, UnsupportedSettingsWarnOnceEach) {
    Scene s = cubes_scene(2, 16, -0.3, 48);
    const std::vector<UnsupportedCase> cases = {
        {"none", [](vtkMvrSubspaceMapper*, vtkVolume*, vtkVolume*) {}, {}},
        {"shading on one volume",
         [](vtkMvrSubspaceMapper*, vtkVolume*, vtkVolume* b) { b->GetProperty()->ShadeOn(); },
         {"shading (vtkVolumeProperty::ShadeOn) on port 1 is not supported yet and is ignored"}},
        {"shading on both",
         [](vtkMvrSubspaceMapper*, vtkVolume* a, vtkVolume* b) {
             a->GetProperty()->ShadeOn();
             b->GetProperty()->ShadeOn();
         },
         {"ShadeOn) on ports 0, 1 is"}},
        {"cropping", [](vtkMvrSubspaceMapper* m, vtkVolume*, vtkVolume*) {
             m->CroppingOn();
             m->SetCroppingRegionPlanes(-100, 100, -100, 100, -100, 0);
         },
         {"cropping (vtkVolumeMapper::CroppingOn"}},
        {"clipping plane", [](vtkMvrSubspaceMapper* m, vtkVolume*, vtkVolume*) {
             vtkNew<vtkPlane> p;
             p->SetNormal(1, 0, 0);
             m->AddClippingPlane(p);
         },
         {"clipping planes (vtkAbstractMapper::AddClippingPlane", ": 1)"}},
        {"maximum intensity",
         [](vtkMvrSubspaceMapper* m, vtkVolume*, vtkVolume*) { m->SetBlendModeToMaximumIntensity(); },
         {"blend mode maximum intensity (vtkVolumeMapper::SetBlendMode)", "composites"}},
        {"additive", [](vtkMvrSubspaceMapper* m, vtkVolume*, vtkVolume*) { m->SetBlendModeToAdditive(); },
         {"blend mode additive"}},
        {"gradient opacity",
         [](vtkMvrSubspaceMapper*, vtkVolume* a, vtkVolume*) {
             vtkNew<vtkPiecewiseFunction> g;
             g->AddPoint(0, 0);
             g->AddPoint(50, 1);
             a->GetProperty()->SetGradientOpacity(g);
         },
         {"gradient opacity (vtkVolumeProperty::SetGradientOpacity) on port 0 is"}},
        {"2D transfer function",
         [](vtkMvrSubspaceMapper*, vtkVolume* a, vtkVolume*) {
             a->GetProperty()->SetTransferFunctionMode(vtkVolumeProperty::TF_2D);
         },
         {"2D transfer functions"}},
        {"VTK's mask input",
         [](vtkMvrSubspaceMapper* m, vtkVolume*, vtkVolume*) {
             vtkNew<vtkImageData> mask;
             mask->SetDimensions(2, 2, 2);
             mask->AllocateScalars(VTK_UNSIGNED_CHAR, 1);
             m->SetMaskInput(mask);
         },
         {"vtkGPUVolumeRayCastMapper::SetMaskInput", "SetMaskInputData"}},
        {"jittering", [](vtkMvrSubspaceMapper* m, vtkVolume*, vtkVolume*) { m->UseJitteringOn(); },
         {"jittering (vtkGPUVolumeRayCastMapper::UseJitteringOn)"}},
        {"lock sample distance",
         [](vtkMvrSubspaceMapper* m, vtkVolume*, vtkVolume*) { m->LockSampleDistanceToInputSpacingOn(); },
         {"LockSampleDistanceToInputSpacingOn"}},
        {"image sample distance",
         [](vtkMvrSubspaceMapper* m, vtkVolume*, vtkVolume*) {
             m->AutoAdjustSampleDistancesOff();
             m->SetImageSampleDistance(2);
         },
         {"image sample distance of 2", "SetImageSampleDistance"}},
        {"render to image", [](vtkMvrSubspaceMapper* m, vtkVolume*, vtkVolume*) { m->RenderToImageOn(); },
         {"RenderToImageOn"}},
        {"depth pass", [](vtkMvrSubspaceMapper* m, vtkVolume*, vtkVolume*) { m->UseDepthPassOn(); },
         {"UseDepthPassOn"}},
    };
    for (const UnsupportedCase& c : cases) {
        Window w(48, 48);
        auto mapper = vtkSmartPointer<vtkMvrSubspaceMapper>::New();
        auto parts = show_scene(w, s, mapper);
        ASSERT_EQ(parts.volumes.size(), 2u);
        c.set(mapper, parts.volumes[0], parts.volumes[1]);
        counter->texts.clear();
        for (int frame = 0; frame < 3; ++frame) w.grab();
        if (c.named.empty()) {
            EXPECT_TRUE(counter->texts.empty()) << c.what << ": " << counter->texts[0];
            continue;
        }
        ASSERT_EQ(counter->texts.size(), 1u) << c.what << ": one warning in three frames";
        const std::string& t = counter->texts[0];
        EXPECT_NE(t.find("vtkMvrSubspaceMapper"), std::string::npos) << t;
        for (const std::string& n : c.named) EXPECT_NE(t.find(n), std::string::npos) << c.what << ": " << t;
    }
    // Two settings: two warnings, then none.
    Window w(48, 48);
    auto mapper = vtkSmartPointer<vtkMvrSubspaceMapper>::New();
    auto parts = show_scene(w, s, mapper);
    parts.volumes[0]->GetProperty()->ShadeOn();
    mapper->CroppingOn();
    counter->texts.clear();
    w.grab();
    EXPECT_EQ(counter->texts.size(), 2u);
    mapper->SetBlendModeToMinimumIntensity();
    w.grab();
    w.grab();
    ASSERT_EQ(counter->texts.size(), 3u) << "a third setting later: its own warning";
    EXPECT_NE(counter->texts[2].find("minimum intensity"), std::string::npos) << counter->texts[2];
}

// A gray transfer function (SetColor(vtkPiecewiseFunction*)) colours like the RGB function
// with r = g = b, not like VTK's default ramp.
TEST_F(MapperTest, GrayTransferFunctionIsUsed) {
    Scene s = cubes_scene(1, 24, 0, 64);
    auto render_with = [&](const std::function<void(vtkVolumeProperty*)>& colour) {
        Window w(64, 64);
        auto mapper = vtkSmartPointer<vtkMvrSubspaceMapper>::New();
        auto parts = show_scene(w, s, mapper);
        colour(parts.volumes[0]->GetProperty());
        return w.grab();
    };
    double lo, hi;
    s.plan.volumes[0].tf.range(&lo, &hi);
    Image gray = render_with([&](vtkVolumeProperty* p) {
        vtkNew<vtkPiecewiseFunction> g;
        g->AddPoint(lo, 0.2);
        g->AddPoint(hi, 0.6);
        p->SetColor(0, g);
    });
    Image rgb = render_with([&](vtkVolumeProperty* p) {
        vtkNew<vtkColorTransferFunction> c;
        c->AddRGBPoint(lo, 0.2, 0.2, 0.2);
        c->AddRGBPoint(hi, 0.6, 0.6, 0.6);
        p->SetColor(0, c);
    });
    Image white = render_with([&](vtkVolumeProperty* p) {
        vtkNew<vtkColorTransferFunction> c;
        c->AddRGBPoint(lo, 1, 1, 1);
        p->SetColor(0, c);
    });
    EXPECT_LE(image_error(gray, rgb).max_abs, 1.01 / 255);
    EXPECT_GT(image_error(gray, white).max_abs, 0.1) << "the gray function is not ignored";
    EXPECT_EQ(counter->warnings, 0);
}
