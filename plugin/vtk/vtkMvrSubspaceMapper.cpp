#include "plugin/vtk/vtkMvrSubspaceMapper.h"

#include <vtk_glew.h>  // before any other GL header
#include <vtkAlgorithm.h>
#include <vtkCamera.h>
#include <vtkImageData.h>
#include <vtkMatrix4x4.h>
#include <vtkMultiVolume.h>
#include <vtkObjectFactory.h>
#include <vtkOpenGLQuadHelper.h>
#include <vtkOpenGLRenderWindow.h>
#include <vtkOpenGLShaderCache.h>
#include <vtkRenderer.h>
#include <vtkShaderProgram.h>
#include <vtkTextureObject.h>
#include <vtkVolume.h>
#include <vtkVolumeProperty.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <set>
#include <vector>

#include "plugin/base/error.h"
#include "plugin/core/raycaster.h"
#include "plugin/vtk/gl/gl_renderer.h"
#include "plugin/vtk/depth_capture.h"
#include "plugin/vtk/vtk_convert.h"

namespace {

// Draws the ray-cast image (premultiplied RGBA) over the viewport.
const char* kImageFS = R"GLSL(//VTK::System::Dec
//VTK::Output::Dec
in vec2 texCoord;
uniform sampler2D mvrImage;
void main()
{
  gl_FragData[0] = texture(mvrImage, texCoord);
}
)GLSL";

struct CachedGrid {
    vtkMTimeType mtime = 0;
    std::shared_ptr<const mvr::Grid> grid;
};

struct CachedMask {
    vtkSmartPointer<vtkImageData> image;
    vtkMTimeType mtime = 0;
    std::shared_ptr<const std::vector<uint8_t>> mask;
};

// A VTK setting mvr does not implement yet (the clinical-rendering issue will): the mapper
// warns once per mapper for each, naming it, and renders without it.
struct Unsupported {
    std::string key;   // once per key
    std::string what;  // the warning's subject: the property and its setter
    std::string effect;
    std::vector<int> ports;  // the volumes' ports that set it (volume properties)
};

const char* const kIgnored = "is not supported yet and is ignored";

// Adds the setting `key` to `found` (once), with the port that sets it (-1: the mapper's own).
void add_unsupported(std::vector<Unsupported>* found, const std::string& key, const std::string& what,
                     const std::string& effect = kIgnored, int port = -1) {
    auto it = std::find_if(found->begin(), found->end(), [&](const Unsupported& u) { return u.key == key; });
    if (it == found->end()) {
        found->push_back({key, what, effect, {}});
        it = std::prev(found->end());
    }
    if (port >= 0) it->ports.push_back(port);
}

const char* blend_name(int mode) {
    switch (mode) {
        case vtkVolumeMapper::MAXIMUM_INTENSITY_BLEND: return "maximum intensity";
        case vtkVolumeMapper::MINIMUM_INTENSITY_BLEND: return "minimum intensity";
        case vtkVolumeMapper::AVERAGE_INTENSITY_BLEND: return "average intensity";
        case vtkVolumeMapper::ADDITIVE_BLEND: return "additive";
        case vtkVolumeMapper::ISOSURFACE_BLEND: return "isosurface";
        case vtkVolumeMapper::SLICE_BLEND: return "slice";
        default: return "unknown";
    }
}

std::string number(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", v);
    return buf;
}

// The mapper's own settings that change the picture and that mvr ignores.
std::vector<Unsupported> mapper_unsupported(vtkMvrSubspaceMapper* m) {
    std::vector<Unsupported> out;
    const std::string ignored = kIgnored;
    if (m->GetBlendMode() != vtkVolumeMapper::COMPOSITE_BLEND)
        add_unsupported(&out, "BlendMode",
                        std::string("the blend mode ") + blend_name(m->GetBlendMode()) +
                            " (vtkVolumeMapper::SetBlendMode)",
                        ignored + ": mvr composites front to back");
    if (m->GetCropping())
        add_unsupported(&out, "Cropping", "cropping (vtkVolumeMapper::CroppingOn, SetCroppingRegionPlanes)");
    if (m->GetNumberOfClippingPlanes() > 0)
        add_unsupported(&out, "ClippingPlanes",
                        "clipping planes (vtkAbstractMapper::AddClippingPlane, SetClippingPlanes: " +
                            std::to_string(m->GetNumberOfClippingPlanes()) + ")");
    if (m->GetMaskInput())
        add_unsupported(&out, "MaskInput", "the mask of vtkGPUVolumeRayCastMapper::SetMaskInput",
                        "is not supported and is ignored: use SetMaskInputData(port, mask)");
    if (m->GetUseJittering())
        add_unsupported(&out, "UseJittering", "jittering (vtkGPUVolumeRayCastMapper::UseJitteringOn)");
    if (m->GetLockSampleDistanceToInputSpacing())
        add_unsupported(&out, "LockSampleDistanceToInputSpacing",
                        "vtkGPUVolumeRayCastMapper::LockSampleDistanceToInputSpacingOn",
                        ignored + ": the step is SampleDistance");
    if (!m->GetAutoAdjustSampleDistances() && m->GetImageSampleDistance() != 1.0f)
        add_unsupported(&out, "ImageSampleDistance",
                        "an image sample distance of " + number(m->GetImageSampleDistance()) +
                            " (vtkGPUVolumeRayCastMapper::SetImageSampleDistance)",
                        ignored + ": mvr casts a ray per pixel");
    if (m->GetRenderToImage())
        add_unsupported(&out, "RenderToImage", "render to image (vtkGPUVolumeRayCastMapper::RenderToImageOn)");
    if (m->GetUseDepthPass())
        add_unsupported(&out, "UseDepthPass", "the depth pass (vtkGPUVolumeRayCastMapper::UseDepthPassOn)");
    return out;
}

// The settings of a volume's property that mvr ignores, added to `found` with the port.
void property_unsupported(vtkVolumeProperty* p, int port, std::vector<Unsupported>* found) {
    const std::string ignored = kIgnored;
    if (p->GetShade(0)) add_unsupported(found, "Shade", "shading (vtkVolumeProperty::ShadeOn)", ignored, port);
    if (p->GetTransferFunctionMode() == vtkVolumeProperty::TF_2D)
        add_unsupported(found, "TransferFunction2D",
                        "2D transfer functions (vtkVolumeProperty::SetTransferFunctionMode)",
                        ignored + ": the 1D colour and scalar opacity are used", port);
    else if (p->HasGradientOpacity(0) && !p->GetDisableGradientOpacity(0))
        add_unsupported(found, "GradientOpacity", "gradient opacity (vtkVolumeProperty::SetGradientOpacity)",
                        ignored, port);
}

// One warning for each setting in `found` not warned about before (`warned` keeps the keys).
void warn_unsupported(vtkObject* self, std::set<std::string>* warned,
                      const std::vector<Unsupported>& found) {
    for (const Unsupported& u : found) {
        if (!warned->insert(u.key).second) continue;
        std::string on;
        if (!u.ports.empty()) {
            on = u.ports.size() == 1 ? " on port " : " on ports ";
            for (size_t i = 0; i < u.ports.size() && i < 8; ++i)
                on += (i ? ", " : "") + std::to_string(u.ports[i]);
            if (u.ports.size() > 8) on += " and " + std::to_string(u.ports.size() - 8) + " more";
        }
        vtkWarningWithObjectMacro(self, << u.what << on << " " << u.effect
                                        << " (this warning is given once)");
    }
}

}  // namespace

struct vtkMvrSubspaceMapperInternals {
    std::map<vtkImageData*, CachedGrid> grids;  // shared when several ports hold one image
    std::map<int, CachedMask> masks;
    std::unique_ptr<vtkOpenGLQuadHelper> quad;
    vtkSmartPointer<vtkTextureObject> texture;
    mvr::RenderStats stats;
    mvr::FrameBuffer frame;  // CPU backend: the image kept between frames
    std::set<std::string> warned;  // unsupported properties already warned about (keys)
    // GL backend: the renderer (textures, program cache) and the captured depth buffer.
    mvr::gl::GlRenderer gl;
    mvr::vtkgl::DepthCapture depth;  // of the geometry drawn before (multisampled or not)
    int last_backend = -1;
    bool warned_fallback = false;
    bool warned_integrator = false;
    std::set<int> preintegrated;  // ports
    std::vector<mvr::RenderVolume> own;  // SetVolumes(): rendered instead of the ports
    vtkSmartPointer<vtkImageData> placeholder;  // port 0's input while `own` is set and it had none
};

vtkStandardNewMacro(vtkMvrSubspaceMapper);

vtkMvrSubspaceMapper::vtkMvrSubspaceMapper() : Internals(new vtkMvrSubspaceMapperInternals) {}

vtkMvrSubspaceMapper::~vtkMvrSubspaceMapper() = default;

void vtkMvrSubspaceMapper::PrintSelf(ostream& os, vtkIndent indent) {
    this->Superclass::PrintSelf(os, indent);
    os << indent << "OverlapMode: " << this->OverlapMode << "\n";
    os << indent << "SubspaceLength: " << this->SubspaceLength << "\n";
    os << indent << "SampleArray: " << (this->SampleArray ? "on" : "off") << "\n";
    os << indent << "TerminationOpacity: " << this->TerminationOpacity << "\n";
    os << indent << "NumberOfThreads: " << this->NumberOfThreads << "\n";
    os << indent << "Backend: "
       << (this->Backend == CPU ? "CPU" : this->Backend == GL ? "GL" : "Auto") << "\n";
    os << indent << "LookupTableSize: " << this->LookupTableSize << "\n";
    os << indent << "Integrator: " << this->Integrator << ", Tolerance: " << this->Tolerance << "\n";
}

int vtkMvrSubspaceMapper::GetLastBackend() const { return this->Internals->last_backend; }

std::string vtkMvrSubspaceMapper::GetLastShaderSource() const {
    return this->Internals->last_backend == GL ? this->Internals->gl.source() : std::string();
}

double vtkMvrSubspaceMapper::GetLastDrawnFraction() const {
    const mvr::gl::GlCounters& c = this->Internals->gl.counters();
    return c.viewport_pixels > 0 ? static_cast<double>(c.pixels_drawn) / c.viewport_pixels : 0.0;
}

double vtkMvrSubspaceMapper::GetLastSubsetFraction() const {
    const mvr::gl::GlCounters& c = this->Internals->gl.counters();
    return c.pixels_drawn > 0 ? static_cast<double>(c.pixels_subset) / c.pixels_drawn : 0.0;
}

int vtkMvrSubspaceMapper::GetNumberOfSubsetCompiles() const {
    return this->Internals->gl.counters().subset_compiles;
}

int vtkMvrSubspaceMapper::GetNumberOfShaderCompiles() const {
    return this->Internals->gl.counters().compiles;
}

int vtkMvrSubspaceMapper::GetNumberOfTableUploads() const {
    return this->Internals->gl.counters().table_uploads;
}

void vtkMvrSubspaceMapper::SetPreintegrated(int port, bool on) {
    if (on == this->GetPreintegrated(port)) return;
    if (on)
        this->Internals->preintegrated.insert(port);
    else
        this->Internals->preintegrated.erase(port);
    this->Modified();
}

bool vtkMvrSubspaceMapper::GetPreintegrated(int port) const {
    return this->Internals->preintegrated.count(port) > 0;
}

void vtkMvrSubspaceMapper::SetMaskInputData(int port, vtkImageData* mask) {
    if (!mask) {
        this->Internals->masks.erase(port);
    } else {
        CachedMask& c = this->Internals->masks[port];
        c.image = mask;
        c.mtime = 0;
        c.mask.reset();
    }
    this->Modified();
}

double vtkMvrSubspaceMapper::GetLastRenderSeconds() const { return this->Internals->stats.seconds; }

vtkTypeUInt64 vtkMvrSubspaceMapper::GetLastSampleCount() const {
    return this->Internals->stats.samples;
}

bool vtkMvrSubspaceMapper::EnsureInputPort(int port) {
    if (port < 0) return true;  // VTK's own error for a negative port follows
    if (port >= kMaxInputPorts) {
        vtkErrorMacro(<< "port " << port << " is out of range: vtkMvrSubspaceMapper takes ports 0.."
                      << kMaxInputPorts - 1);
        return false;
    }
    if (port >= this->GetNumberOfInputPorts()) this->SetNumberOfInputPorts(port + 1);
    return true;
}

void vtkMvrSubspaceMapper::SetInputConnection(int port, vtkAlgorithmOutput* input) {
    if (this->EnsureInputPort(port)) this->Superclass::SetInputConnection(port, input);
}

void vtkMvrSubspaceMapper::AddInputConnection(int port, vtkAlgorithmOutput* input) {
    if (this->EnsureInputPort(port)) this->Superclass::AddInputConnection(port, input);
}

void vtkMvrSubspaceMapper::SetInputDataObject(int port, vtkDataObject* data) {
    if (this->EnsureInputPort(port)) this->Superclass::SetInputDataObject(port, data);
}

void vtkMvrSubspaceMapper::AddInputDataObject(int port, vtkDataObject* data) {
    if (this->EnsureInputPort(port)) this->Superclass::AddInputDataObject(port, data);
}

void vtkMvrSubspaceMapper::SetVolumes(std::vector<mvr::RenderVolume> volumes) {
    auto& in = *this->Internals;
    in.own = std::move(volumes);
    const bool on_port = in.placeholder && this->GetNumberOfInputConnections(0) > 0 &&
                         this->GetInputDataObject(0, 0) == in.placeholder;
    if (!in.own.empty() && this->GetNumberOfInputConnections(0) == 0) {
        in.placeholder = vtkSmartPointer<vtkImageData>::New();
        in.placeholder->SetDimensions(1, 1, 1);
        in.placeholder->AllocateScalars(VTK_UNSIGNED_CHAR, 1);
        this->Superclass::SetInputDataObject(0, in.placeholder);
    } else if (in.own.empty() && on_port) {
        this->Superclass::SetInputDataObject(0, nullptr);
        in.placeholder = nullptr;
    }
    this->Modified();
}

const std::vector<mvr::RenderVolume>& vtkMvrSubspaceMapper::GetVolumes() const {
    return this->Internals->own;
}

double* vtkMvrSubspaceMapper::GetBounds() {
    const auto& own = this->Internals->own;
    if (own.empty()) return this->Superclass::GetBounds();
    mvr::Vec3 lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};
    for (const auto& v : own) {
        mvr::Vec3 a, b;
        v.world_bounds(&a, &b);
        lo = {std::min(lo.x, a.x), std::min(lo.y, a.y), std::min(lo.z, a.z)};
        hi = {std::max(hi.x, b.x), std::max(hi.y, b.y), std::max(hi.z, b.z)};
    }
    const double box[6] = {lo.x, hi.x, lo.y, hi.y, lo.z, hi.z};
    std::copy(box, box + 6, this->Bounds);
    return this->Bounds;
}

void vtkMvrSubspaceMapper::SetRenderSettings(const mvr::RenderSettings& st) {
    this->SetSampleDistance(static_cast<float>(st.sample_distance));
    this->SetSubspaceLength(st.subspace_length);
    this->SetSampleArray(st.sample_array);
    this->SetOverlapMode(static_cast<int>(st.overlap));
    this->SetTerminationOpacity(st.termination);
    this->SetNumberOfThreads(st.threads);
    this->SetLookupTableSize(st.lut_size);
    this->SetIntegrator(static_cast<int>(st.integrator));
    this->SetTolerance(st.tolerance);
    this->SetPreintegrationTableSize(st.preintegration_size);
}

mvr::RenderSettings vtkMvrSubspaceMapper::GetRenderSettings(int w, int h) const {
    mvr::RenderSettings st;
    st.width = w;
    st.height = h;
    st.sample_distance = this->SampleDistance > 0 ? this->SampleDistance : mvr::RenderSettings{}.sample_distance;
    st.subspace_length = this->SubspaceLength;
    st.sample_array = this->SampleArray;
    st.overlap = static_cast<mvr::OverlapMode>(this->OverlapMode);
    st.termination = this->TerminationOpacity;
    st.threads = this->NumberOfThreads;
    st.lut_size = this->LookupTableSize;
    st.integrator = static_cast<mvr::Integrator>(this->Integrator);
    st.tolerance = this->Tolerance;
    st.preintegration_size = this->PreintegrationTableSize;
    return st;
}

void vtkMvrSubspaceMapper::ReleaseGraphicsResources(vtkWindow* win) {
    if (this->Internals->quad) {
        this->Internals->quad->ReleaseGraphicsResources(win);
        this->Internals->quad.reset();
    }
    if (this->Internals->texture) this->Internals->texture->ReleaseGraphicsResources(win);
    this->Internals->gl.release(win);
    this->Internals->depth.release(win);
}

void vtkMvrSubspaceMapper::Render(vtkRenderer* ren, vtkVolume* vol) {
    // Nothing may unwind into VTK's render loop: report and draw nothing.
    try {
        this->RenderInternal(ren, vol);
    } catch (const std::exception& e) {
        vtkErrorMacro(<< "mvr: " << e.what());
    }
}

void vtkMvrSubspaceMapper::RenderInternal(vtkRenderer* ren, vtkVolume* vol) {
    auto& in = *this->Internals;
    vtkMultiVolume* multi = vtkMultiVolume::SafeDownCast(vol);
    std::vector<Unsupported> unsupported = mapper_unsupported(this);

    std::vector<mvr::RenderVolume> volumes;
    if (!in.own.empty()) {  // SetVolumes(): mvr's own volumes, placed by the vtkVolume
        if (vol->GetVisibility()) {
            const mvr::Mat4 place = mvr::vtkconv::mat_from_vtk(vol->GetMatrix());
            for (const mvr::RenderVolume& v : in.own) {
                volumes.push_back(v);
                volumes.back().transform = place * v.transform;
            }
        }
    }
    for (int port = 0; in.own.empty() && port < this->GetNumberOfInputPorts(); ++port) {
        if (this->GetNumberOfInputConnections(port) < 1) continue;
        vtkVolume* pv = multi ? multi->GetVolume(port) : (port == 0 ? vol : nullptr);
        if (!pv || !pv->GetVisibility() || !pv->GetProperty()) continue;
        vtkAlgorithm* alg = this->GetInputAlgorithm(port, 0);
        if (alg) alg->Update();
        auto* image = vtkImageData::SafeDownCast(this->GetInputDataObject(port, 0));
        if (!image) throw mvr::Error("input on port " + std::to_string(port) + " is not vtkImageData");

        CachedGrid& cg = in.grids[image];
        if (!cg.grid || cg.mtime != image->GetMTime()) {
            cg.grid = std::make_shared<mvr::Grid>(mvr::vtkconv::grid_from_vtk(image));
            cg.mtime = image->GetMTime();
        }
        mvr::RenderVolume rv;
        rv.name = "port " + std::to_string(port);
        rv.grid = cg.grid;
        rv.crop = mvr::IndexBox::whole(*cg.grid);
        auto mit = in.masks.find(port);
        if (mit != in.masks.end()) {
            CachedMask& cm = mit->second;
            if (!cm.mask || cm.mtime != cm.image->GetMTime()) {
                mvr::Grid mg = mvr::vtkconv::grid_from_vtk(cm.image);
                if (mg.type != mvr::ScalarType::UInt8 || mg.dims != cg.grid->dims)
                    throw mvr::Error("mask on port " + std::to_string(port) +
                                     " must be unsigned char with the input's dimensions");
                cm.mask = mg.data;
                cm.mtime = cm.image->GetMTime();
            }
            rv.mask = cm.mask;
        }
        vtkVolumeProperty* prop = pv->GetProperty();
        property_unsupported(prop, port, &unsupported);
        rv.tf = mvr::vtkconv::tf_from_vtk(prop);
        rv.interpolation = prop->GetInterpolationType() == VTK_NEAREST_INTERPOLATION
                               ? mvr::Interpolation::Nearest
                               : mvr::Interpolation::Linear;
        rv.transform = mvr::vtkconv::mat_from_vtk(pv->GetMatrix());
        rv.preintegrated = in.preintegrated.count(port) > 0;
        volumes.push_back(std::move(rv));
    }
    warn_unsupported(this, &in.warned, unsupported);
    // Drop grids no port uses any more.
    for (auto it = in.grids.begin(); it != in.grids.end();) {
        bool used = false;
        for (const auto& v : volumes) used |= v.grid == it->second.grid;
        it = used ? std::next(it) : in.grids.erase(it);
    }
    if (volumes.empty()) return;

    int w = 0, h = 0, x0 = 0, y0 = 0;
    ren->GetTiledSizeAndOrigin(&w, &h, &x0, &y0);
    if (w < 1 || h < 1) return;
    vtkCamera* vcam = ren->GetActiveCamera();
    mvr::Camera cam = mvr::vtkconv::camera_from_vtk(vcam);

    const mvr::RenderSettings st = this->GetRenderSettings(w, h);

    const bool gl_can = mvr::gl::supports_integrator(st.integrator);
    if (this->Backend == GL && !gl_can && !in.warned_integrator) {
        vtkWarningMacro(<< "mvr: the GL backend has no " << mvr::integrator_name(st.integrator)
                        << " integrator; rendering on the CPU");
        in.warned_integrator = true;
    }
    if (this->Backend != CPU && gl_can) {
        try {
            this->RenderGL(ren, volumes, cam, st);
            in.last_backend = GL;
            return;
        } catch (const std::exception& e) {
            if (this->Backend == GL) throw;  // reported by Render()
            if (!in.warned_fallback) {
                vtkWarningMacro(<< "mvr: the GL backend cannot render this scene (" << e.what()
                                << "); rendering on the CPU");
                in.warned_fallback = true;
            }
        }
    }
    in.last_backend = CPU;

    // Depth of the opaque geometry already drawn -> the farthest t each ray may reach.
    auto* glwin = vtkOpenGLRenderWindow::SafeDownCast(ren->GetRenderWindow());
    if (!glwin) throw mvr::Error("render window is not an OpenGL window");
    std::vector<float> depth;
    in.depth.read(glwin, x0, y0, w, h, &depth);
    std::vector<float> tmax(depth.size(), std::numeric_limits<float>::infinity());
    {
        vtkMatrix4x4* proj = vcam->GetCompositeProjectionTransformMatrix(ren->GetTiledAspectRatio(), -1, 1);
        bool ok = true;
        mvr::Mat4 inv = mvr::inverse(mvr::vtkconv::mat_from_vtk(proj), &ok);
        mvr::RayGenerator rays(cam, w, h);
        for (int yb = 0; yb < h && ok; ++yb) {
            int row = h - 1 - yb;  // mvr images are top-down
            for (int x = 0; x < w; ++x) {
                float d = depth[static_cast<size_t>(yb) * w + x];
                if (!(d < 1.0f)) continue;
                mvr::Vec3 ndc{2.0 * (x + 0.5) / w - 1.0, 2.0 * (yb + 0.5) / h - 1.0, 2.0 * d - 1.0};
                mvr::Vec3 p = inv.point(ndc);
                mvr::Ray r = rays.pixel_ray(x, row);
                tmax[static_cast<size_t>(row) * w + x] = static_cast<float>(std::max(0.0, mvr::dot(p - r.origin, r.dir)));
            }
        }
    }
    const mvr::Image& img = mvr::render_cpu(in.frame, volumes, cam, st, &in.stats, {tmax.data()});

    std::vector<float> bottom_up(img.rgba.size());
    for (int y = 0; y < h; ++y)
        std::copy_n(img.pixel(0, h - 1 - y), static_cast<size_t>(w) * 4,
                    &bottom_up[static_cast<size_t>(y) * w * 4]);
    this->DrawImage(ren, bottom_up.data(), w, h);
}

void vtkMvrSubspaceMapper::RenderGL(vtkRenderer* ren, const std::vector<mvr::RenderVolume>& volumes,
                                    const mvr::Camera& cam, const mvr::RenderSettings& st) {
    auto& in = *this->Internals;
    auto* win = vtkOpenGLRenderWindow::SafeDownCast(ren->GetRenderWindow());
    if (!win) throw mvr::Error("render window is not an OpenGL window");
    auto t0 = std::chrono::steady_clock::now();
    in.gl.prepare(win, volumes, st);
    in.stats = mvr::RenderStats{};
    if (!in.gl.has_volumes()) return;
    int w = 0, h = 0, x0 = 0, y0 = 0;
    ren->GetTiledSizeAndOrigin(&w, &h, &x0, &y0);

    // The depth of the opaque geometry VTK drew before the volume pass, copied out of the
    // framebuffer (a texture attached to the framebuffer being drawn must not be sampled).
    vtkTextureObject* depth = in.depth.capture(win, x0, y0, w, h);

    mvr::gl::GlView view;
    view.camera = cam;
    view.origin[0] = x0;
    view.origin[1] = y0;
    view.size[0] = w;
    view.size[1] = h;
    view.depth = depth;
    vtkMatrix4x4* proj = ren->GetActiveCamera()->GetCompositeProjectionTransformMatrix(
        ren->GetTiledAspectRatio(), -1, 1);
    bool ok = true;
    view.ndc_to_world = mvr::inverse(mvr::vtkconv::mat_from_vtk(proj), &ok);
    if (!ok) view.depth = nullptr;  // a degenerate projection: no depth limit
    in.gl.draw(view);
    in.stats.seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void vtkMvrSubspaceMapper::DrawImage(vtkRenderer* ren, const float* rgba, int w, int h) {
    auto* win = vtkOpenGLRenderWindow::SafeDownCast(ren->GetRenderWindow());
    if (!win) throw mvr::Error("render window is not an OpenGL window");
    auto& in = *this->Internals;
    if (!in.texture) {
        in.texture = vtkSmartPointer<vtkTextureObject>::New();
    }
    in.texture->SetContext(win);
    if (in.texture->GetWidth() != static_cast<unsigned>(w) ||
        in.texture->GetHeight() != static_cast<unsigned>(h)) {
        in.texture->ReleaseGraphicsResources(win);
        in.texture->SetContext(win);
    }
    in.texture->Create2DFromRaw(w, h, 4, VTK_FLOAT, const_cast<float*>(rgba));
    in.texture->SetMinificationFilter(vtkTextureObject::Nearest);
    in.texture->SetMagnificationFilter(vtkTextureObject::Nearest);

    if (!in.quad) {
        in.quad = std::make_unique<vtkOpenGLQuadHelper>(win, nullptr, kImageFS, "");
    } else {
        win->GetShaderCache()->ReadyShaderProgram(in.quad->Program);
    }
    if (!in.quad->Program || !in.quad->Program->GetCompiled())
        throw mvr::Error("could not compile the image-drawing shader");

    const mvr::gl::PremultipliedOver over(win);  // premultiplied colour over the framebuffer
    in.texture->Activate();
    in.quad->Program->SetUniformi("mvrImage", in.texture->GetTextureUnit());
    in.quad->Render();
    in.texture->Deactivate();
}
