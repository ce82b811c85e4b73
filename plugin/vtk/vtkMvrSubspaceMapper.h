/**
 * @class   vtkMvrSubspaceMapper
 * @brief   Subspace multi-volume ray casting (mvr) as a drop-in for vtkGPUVolumeRayCastMapper.
 *
 * Renders a vtkVolume, or a vtkMultiVolume with one vtkImageData per input port, with mvr's
 * subspace ray caster: one set of sample positions shared by all
 * volumes, each volume intersected in its own index space, co-located samples combined by the
 * overlap mode (sequential, weighted or extinction), front-to-back compositing with early ray
 * termination. Each port's vtkVolumeProperty gives colour, scalar opacity, unit distance and
 * interpolation; each port's vtkVolume matrix places its data. The result is drawn into the
 * VTK render window over what is there, and rays stop at the depth of opaque geometry drawn
 * before, so geometry in front hides the volume.
 *
 * Because vtkMultiVolume requires a vtkGPUVolumeRayCastMapper, an existing scene switches to
 * mvr by replacing vtkGPUVolumeRayCastMapper::New() with vtkMvrSubspaceMapper::New().
 *
 * Ports: vtkGPUVolumeRayCastMapper has 10 input ports and VTK refuses a connection to port 10
 * or above. This mapper starts with the same 10 and adds ports as inputs are connected
 * (SetInputConnection, SetInputDataObject and their Add variants on port n give it at least
 * n + 1 ports, up to kMaxInputPorts), so a vtkMultiVolume of 100 or more volumes renders on
 * both backends. The GL backend packs the voxels of many small inputs into few 3D textures
 * (gl_renderer.h), so the texture units do not limit the number of volumes either.
 *
 * Two backends give the same picture within stated tolerances (docs/gl_backend.md): GL runs
 * the ray caster as a GLSL program generated for the scene (CT and masks as 8/16-bit 3D
 * textures, transfer functions as tables; a transfer-function edit never recompiles), CPU
 * renders on the host threads and draws the image (the default, which also counts samples).
 * Auto uses GL and falls back to the CPU, with one warning, where GL cannot hold the scene.
 * SampleDistance (world units) is the step.
 *
 * Not supported yet: blend modes other than composite, cropping, clipping planes, shading,
 * gradient opacity, 2D transfer functions,
 * VTK's SetMaskInput (use SetMaskInputData), jittering, LockSampleDistanceToInputSpacing, an
 * ImageSampleDistance other than 1 (with AutoAdjustSampleDistances off), RenderToImage and
 * the depth pass. Each one that is set gives one VTK warning naming it (and the ports whose
 * vtkVolumeProperty sets it) at the first render that meets it, then none; the picture is
 * drawn without it. AutoAdjustSampleDistances (on by default in VTK) is ignored without a
 * word: mvr keeps SampleDistance and one ray per pixel. Multi-component data is an error.
 * A gray transfer function (vtkVolumeProperty::SetColor(vtkPiecewiseFunction*)) is used as
 * the colour with r = g = b.
 */
#ifndef vtkMvrSubspaceMapper_h
#define vtkMvrSubspaceMapper_h

#include <vtkGPUVolumeRayCastMapper.h>
#include <vtkSmartPointer.h>

#include "plugin/core/raycaster.h"

#include <map>
#include <memory>
#include <string>
#include <vector>

class vtkImageData;
class vtkOpenGLQuadHelper;
class vtkTextureObject;

struct vtkMvrSubspaceMapperInternals;
namespace mvr {
struct Camera;
struct RenderSettings;
struct RenderVolume;
}  // namespace mvr

class vtkMvrSubspaceMapper : public vtkGPUVolumeRayCastMapper {
public:
    static vtkMvrSubspaceMapper* New();
    vtkTypeMacro(vtkMvrSubspaceMapper, vtkGPUVolumeRayCastMapper);
    void PrintSelf(ostream& os, vtkIndent indent) override;

    enum OverlapModes { Sequential = 0, Weighted = 1, Extinction = 2 };
    enum Backends { CPU = 0, GL = 1, Auto = 2 };

    ///@{
    /// Which backend renders (default CPU; Auto: GL, or the CPU where GL cannot hold the scene).
    vtkSetClampMacro(Backend, int, CPU, Auto);
    vtkGetMacro(Backend, int);
    void SetBackendToCPU() { this->SetBackend(CPU); }
    void SetBackendToGL() { this->SetBackend(GL); }
    void SetBackendToAuto() { this->SetBackend(Auto); }
    ///@}

    /// The backend that drew the last frame (CPU or GL), -1 before the first.
    int GetLastBackend() const;

    ///@{
    /// Transfer-function table entries per volume (default 4096), both backends.
    vtkSetClampMacro(LookupTableSize, int, mvr::SettingLimits::kMinTable, mvr::SettingLimits::kMaxTable);
    vtkGetMacro(LookupTableSize, int);
    ///@}

    /// GL backend: the fragment shader of the last frame ("" when the CPU drew it).
    std::string GetLastShaderSource() const;
    /// GL backend: programs compiled so far (the cache hits a program by its source).
    int GetNumberOfShaderCompiles() const;
    /// GL backend: how often the transfer-function tables were written to the GPU.
    int GetNumberOfTableUploads() const;
    /// GL backend: the fraction of the viewport's pixels the last frame ran the program for
    /// (the tiles the volumes project to; 0 before the first GL frame).
    double GetLastDrawnFraction() const;
    /// GL backend, several volumes: the fraction of the pixels drawn in the last frame that a
    /// program of fewer volumes than the scene's ran for (tiles that only those volumes project
    /// to), and how many such programs were compiled so far (not counted in
    /// GetNumberOfShaderCompiles).
    double GetLastSubsetFraction() const;
    int GetNumberOfSubsetCompiles() const;

    ///@{
    /// How samples of several volumes at one point combine (default Extinction).
    vtkSetClampMacro(OverlapMode, int, Sequential, Extinction);
    vtkGetMacro(OverlapMode, int);
    ///@}

    ///@{
    /// Samples per subspace, K (default 32).
    vtkSetClampMacro(SubspaceLength, int, 1, mvr::SettingLimits::kMaxSubspace);
    vtkGetMacro(SubspaceLength, int);
    ///@}

    ///@{
    /// CPU backend: the paper's subspace sample array for every ray (default off: packets of
    /// rays that combine the samples of one point at once, with no array; K then does
    /// nothing). The picture is the same either way (mvr::RenderSettings::sample_array).
    vtkSetMacro(SampleArray, bool);
    vtkGetMacro(SampleArray, bool);
    vtkBooleanMacro(SampleArray, bool);
    ///@}

    ///@{
    /**
     * How the ray integral is taken between samples (mvr::Integrator, docs/integrators.md):
     * Exponential (default), Preintegrated (every port), Trapezoid or Adaptive (error
     * controlled, within Tolerance per pixel). The GL backend has exponential and
     * pre-integrated segments only: with Trapezoid or Adaptive the mapper renders on the CPU
     * (a warning once when the backend is GL).
     */
    enum { ExponentialIntegrator = 0, PreintegratedIntegrator, TrapezoidIntegrator, AdaptiveIntegrator };
    vtkSetClampMacro(Integrator, int, ExponentialIntegrator, AdaptiveIntegrator);
    vtkGetMacro(Integrator, int);
    vtkSetClampMacro(Tolerance, double, 1e-9, 0.5);  // within the rule, (0, 1)
    vtkGetMacro(Tolerance, double);
    ///@}

    /// Pre-integrated transfer function for the volume on `port` only (CPU and GL).
    void SetPreintegrated(int port, bool on);

    /// Entries per axis of the pre-integration tables (RenderSettings::preintegration_size).
    vtkSetClampMacro(PreintegrationTableSize, int, mvr::SettingLimits::kMinPreintegration,
                     mvr::SettingLimits::kMaxPreintegration);
    vtkGetMacro(PreintegrationTableSize, int);

    ///@{
    /// All render settings at once, as mvr's own renderers take them (RenderSettings; the
    /// image size comes from the viewport and is not set here): what `mvr render --backend
    /// gl` hands the mapper, so that no setting is lost on the way. Get: the settings a frame
    /// of w x h pixels renders with.
    void SetRenderSettings(const mvr::RenderSettings& st);
    mvr::RenderSettings GetRenderSettings(int w, int h) const;
    ///@}
    bool GetPreintegrated(int port) const;

    ///@{
    /**
     * mvr's own volumes (plugin/core/volume.h), as `mvr render`, the bench and the viewer hold
     * them: while any are set, the mapper renders these instead of its input ports, nothing
     * converted to VTK objects and back. Each keeps its transfer function, mask, crop box,
     * interpolation and per-volume pre-integration; its transform is placed by the vtkVolume's
     * matrix (identity by default). The vtkVolume or vtkMultiVolume that holds this mapper
     * needs no input and its vtkVolumeProperty is not used (VTK draws a volume only when its
     * mapper has an input: where port 0 has none, the mapper connects a one-voxel placeholder
     * image there, and takes it away again with the volumes). The render settings are the
     * mapper's (SetRenderSettings). An empty vector returns to the input ports. A Grid is
     * recognised by its address: set the volumes again after changing voxels in place.
     */
    void SetVolumes(std::vector<mvr::RenderVolume> volumes);
    const std::vector<mvr::RenderVolume>& GetVolumes() const;
    ///@}

    /// The world bounds of the volumes set by SetVolumes() (before the vtkVolume's matrix),
    /// else the input's, as VTK's.
    using vtkGPUVolumeRayCastMapper::GetBounds;
    double* GetBounds() override;

    ///@{
    /// Opacity at which a ray stops (default 0.99; (0, 1]).
    vtkSetClampMacro(TerminationOpacity, double, 1e-6, 1.0);
    vtkGetMacro(TerminationOpacity, double);
    ///@}

    ///@{
    /// Host threads for the CPU backend; 0 = all (default).
    vtkSetClampMacro(NumberOfThreads, int, 0, mvr::SettingLimits::kMaxThreads);
    vtkGetMacro(NumberOfThreads, int);
    ///@}

    /**
     * A mask for the volume on `port`: unsigned char, the same dimensions as that port's
     * input, 0..255 = the fraction of each voxel that belongs to the volume. The opacity of a
     * sample is the transfer function's times the interpolated mask (no dark fringe at label
     * boundaries). nullptr removes it.
     */
    void SetMaskInputData(int port, vtkImageData* mask);

    /// Seconds and samples of the last render (GL: host time of the draw call, 0 samples:
    /// the GPU does not count them).
    double GetLastRenderSeconds() const;
    vtkTypeUInt64 GetLastSampleCount() const;

    ///@{
    /// Connecting an input to port n >= GetNumberOfInputPorts() first adds the ports up to n
    /// (VTK's own mapper has a fixed 10). Ports above kMaxInputPorts - 1 are refused with an
    /// error, as VTK refuses a negative port.
    static constexpr int kMaxInputPorts = 1 << 16;
    using vtkGPUVolumeRayCastMapper::AddInputConnection;
    using vtkGPUVolumeRayCastMapper::AddInputDataObject;
    using vtkGPUVolumeRayCastMapper::SetInputConnection;
    using vtkGPUVolumeRayCastMapper::SetInputDataObject;
    void SetInputConnection(int port, vtkAlgorithmOutput* input) override;
    void AddInputConnection(int port, vtkAlgorithmOutput* input) override;
    void SetInputDataObject(int port, vtkDataObject* data) override;
    void AddInputDataObject(int port, vtkDataObject* data) override;
    ///@}

    /// \warning INTERNAL METHOD - called by vtkVolume / vtkMultiVolume.
    void Render(vtkRenderer* ren, vtkVolume* vol) override;
    void ReleaseGraphicsResources(vtkWindow* win) override;

    // Required by vtkGPUVolumeRayCastMapper; mvr keeps data at full resolution.
    void GetReductionRatio(double ratio[3]) override { ratio[0] = ratio[1] = ratio[2] = 1.0; }

protected:
    vtkMvrSubspaceMapper();
    ~vtkMvrSubspaceMapper() override;

    // The AMR entry points of the base class are not used.
    void PreRender(vtkRenderer*, vtkVolume*, double[6], double[2], int, unsigned int) override {}
    void RenderBlock(vtkRenderer*, vtkVolume*, unsigned int) override {}
    void PostRender(vtkRenderer*, int) override {}

    // The render settings' defaults are RenderSettings' (plugin/core/raycaster.h), their one
    // home; GetRenderSettings() puts them back together.
    int OverlapMode = static_cast<int>(mvr::RenderSettings{}.overlap);
    int SubspaceLength = mvr::RenderSettings{}.subspace_length;
    bool SampleArray = mvr::RenderSettings{}.sample_array;
    double TerminationOpacity = mvr::RenderSettings{}.termination;
    int NumberOfThreads = mvr::RenderSettings{}.threads;
    int Backend = CPU;
    int LookupTableSize = mvr::RenderSettings{}.lut_size;
    int Integrator = static_cast<int>(mvr::RenderSettings{}.integrator);
    double Tolerance = mvr::RenderSettings{}.tolerance;
    int PreintegrationTableSize = mvr::RenderSettings{}.preintegration_size;

private:
    vtkMvrSubspaceMapper(const vtkMvrSubspaceMapper&) = delete;
    void operator=(const vtkMvrSubspaceMapper&) = delete;
    void RenderInternal(vtkRenderer* ren, vtkVolume* vol);
    // Adds input ports so that `port` exists (false, with an error, where it cannot).
    bool EnsureInputPort(int port);
    void DrawImage(vtkRenderer* ren, const float* rgba_bottom_up, int w, int h);
    // Draws the frame with the GL backend; throws mvr::Error where it cannot.
    void RenderGL(vtkRenderer* ren, const std::vector<mvr::RenderVolume>& volumes,
                  const mvr::Camera& camera, const mvr::RenderSettings& settings);

    std::unique_ptr<vtkMvrSubspaceMapperInternals> Internals;
};

#endif
