#include "plugin/vtk/vtk_convert.h"

#include <vtkCamera.h>
#include <vtkColorTransferFunction.h>
#include <vtkDataArray.h>
#include <vtkImageData.h>
#include <vtkMatrix3x3.h>
#include <vtkMatrix4x4.h>
#include <vtkPiecewiseFunction.h>
#include <vtkPointData.h>
#include <vtkVolumeProperty.h>

#include <cstring>

#include "plugin/base/error.h"

namespace mvr::vtkconv {

namespace {

bool scalar_type_from_vtk(int t, ScalarType* out) {
    switch (t) {
        case VTK_UNSIGNED_CHAR: *out = ScalarType::UInt8; return true;
        case VTK_SIGNED_CHAR:
        case VTK_CHAR: *out = ScalarType::Int8; return true;
        case VTK_UNSIGNED_SHORT: *out = ScalarType::UInt16; return true;
        case VTK_SHORT: *out = ScalarType::Int16; return true;
        case VTK_UNSIGNED_INT: *out = ScalarType::UInt32; return true;
        case VTK_INT: *out = ScalarType::Int32; return true;
        case VTK_FLOAT: *out = ScalarType::Float32; return true;
        case VTK_DOUBLE: *out = ScalarType::Float64; return true;
        default: return false;
    }
}

int scalar_type_to_vtk(ScalarType t) {
    switch (t) {
        case ScalarType::UInt8: return VTK_UNSIGNED_CHAR;
        case ScalarType::Int8: return VTK_SIGNED_CHAR;
        case ScalarType::UInt16: return VTK_UNSIGNED_SHORT;
        case ScalarType::Int16: return VTK_SHORT;
        case ScalarType::UInt32: return VTK_UNSIGNED_INT;
        case ScalarType::Int32: return VTK_INT;
        case ScalarType::Float32: return VTK_FLOAT;
        case ScalarType::Float64: return VTK_DOUBLE;
    }
    return VTK_VOID;
}

// Places a crop of `grid` as a vtkImageData: origin = world position of the crop's first
// voxel, spacing and direction from index_to_world (which must be a scaled rotation).
void place(vtkImageData* img, const Grid& grid, const IndexBox& crop) {
    auto s = crop.size();
    img->SetDimensions(s[0], s[1], s[2]);
    Vec3 o = grid.index_to_world.point({double(crop.lo[0]), double(crop.lo[1]), double(crop.lo[2])});
    Vec3 sp = grid.spacing();
    auto d = grid.direction();
    img->SetOrigin(o.x, o.y, o.z);
    img->SetSpacing(sp.x, sp.y, sp.z);
    img->SetDirectionMatrix(d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7], d[8]);
}

}  // namespace

Grid grid_from_vtk(vtkImageData* image) {
    if (!image) fail("vtkImageData input is null");
    vtkDataArray* arr = image->GetPointData() ? image->GetPointData()->GetScalars() : nullptr;
    if (!arr) fail("vtkImageData input has no point scalars");
    if (arr->GetNumberOfComponents() != 1)
        fail("vtkImageData input has " + std::to_string(arr->GetNumberOfComponents()) +
             " components; mvr renders single-component scalars");
    Grid g;
    if (!scalar_type_from_vtk(arr->GetDataType(), &g.type))
        fail(std::string("vtkImageData scalar type ") + arr->GetDataTypeAsString() + " is not supported");
    int ext[6];
    image->GetExtent(ext);
    g.dims = {ext[1] - ext[0] + 1, ext[3] - ext[2] + 1, ext[5] - ext[4] + 1};
    if (g.dims[0] < 1 || g.dims[1] < 1 || g.dims[2] < 1) fail("vtkImageData input is empty");
    if (static_cast<size_t>(arr->GetNumberOfTuples()) != g.voxel_count())
        fail("vtkImageData scalars do not match its extent");
    double m[16];
    vtkImageData::ComputeIndexToPhysicalMatrix(image->GetOrigin(), image->GetSpacing(),
                                               image->GetDirectionMatrix()->GetData(), m);
    // VTK's index includes the extent start; mvr's starts at 0.
    g.index_to_world = Mat4::from_row_major(m) * Mat4::translate({double(ext[0]), double(ext[2]), double(ext[4])});
    g.allocate();
    std::memcpy(g.data->data(), arr->GetVoidPointer(0), g.bytes());
    return g;
}

vtkSmartPointer<vtkImageData> grid_to_vtk(const Grid& grid, const IndexBox& crop) {
    auto img = vtkSmartPointer<vtkImageData>::New();
    place(img, grid, crop);
    img->AllocateScalars(scalar_type_to_vtk(grid.type), 1);
    auto s = crop.size();
    const size_t es = scalar_size(grid.type);
    auto* dst = static_cast<uint8_t*>(img->GetScalarPointer());
    for (int k = 0; k < s[2]; ++k)
        for (int j = 0; j < s[1]; ++j) {
            const uint8_t* src = grid.data->data() +
                                 grid.index(crop.lo[0], crop.lo[1] + j, crop.lo[2] + k) * es;
            std::memcpy(dst + ((static_cast<size_t>(k) * s[1] + j) * s[0]) * es, src, s[0] * es);
        }
    // Rescaled values are what the transfer function sees: VTK has no rescale, so non-trivial
    // rescales are applied here into float (rare: mvr's own loaders keep int16 CT unscaled).
    if (grid.rescale_slope != 1.0 || grid.rescale_intercept != 0.0) {
        auto f = vtkSmartPointer<vtkImageData>::New();
        place(f, grid, crop);
        f->AllocateScalars(VTK_FLOAT, 1);
        auto* fp = static_cast<float*>(f->GetScalarPointer());
        vtkDataArray* a = img->GetPointData()->GetScalars();
        for (vtkIdType i = 0; i < a->GetNumberOfTuples(); ++i)
            fp[i] = static_cast<float>(a->GetTuple1(i) * grid.rescale_slope + grid.rescale_intercept);
        return f;
    }
    return img;
}

vtkSmartPointer<vtkImageData> mask_to_vtk(const Grid& grid, const IndexBox& crop,
                                          const std::vector<uint8_t>& mask) {
    auto img = vtkSmartPointer<vtkImageData>::New();
    place(img, grid, crop);
    img->AllocateScalars(VTK_UNSIGNED_CHAR, 1);
    if (mask.size() != crop.voxel_count()) fail("mask size does not match its crop box");
    std::memcpy(img->GetScalarPointer(), mask.data(), mask.size());
    return img;
}

TransferFunction tf_from_vtk(vtkVolumeProperty* p, int samples, std::string* note) {
    TransferFunction tf;
    // A gray transfer function (SetColor(vtkPiecewiseFunction*): one colour channel) as the
    // RGB function with r = g = b, its nodes' midpoints and sharpness kept. (With no colour
    // set VTK has one channel too, and both defaults are the same black-to-white ramp.)
    vtkSmartPointer<vtkColorTransferFunction> from_gray;
    if (p->GetColorChannels(0) == 1) {
        vtkPiecewiseFunction* gray = p->GetGrayTransferFunction(0);
        from_gray = vtkSmartPointer<vtkColorTransferFunction>::New();
        for (int i = 0; i < gray->GetSize(); ++i) {
            double n[4];
            gray->GetNodeValue(i, n);
            from_gray->AddRGBPoint(n[0], n[1], n[1], n[1], n[2], n[3]);
        }
        from_gray->SetClamping(gray->GetClamping());
    }
    vtkColorTransferFunction* ctf = from_gray ? from_gray.Get() : p->GetRGBTransferFunction(0);
    vtkPiecewiseFunction* pwf = p->GetScalarOpacity(0);
    tf.unit_distance = p->GetScalarOpacityUnitDistance(0);
    bool linear = ctf->GetColorSpace() == VTK_CTF_RGB;
    for (int i = 0; i < ctf->GetSize(); ++i) {
        double n[6];
        ctf->GetNodeValue(i, n);
        if (n[4] != 0.5 || n[5] != 0.0) linear = false;
    }
    for (int i = 0; i < pwf->GetSize(); ++i) {
        double n[4];
        pwf->GetNodeValue(i, n);
        if (n[2] != 0.5 || n[3] != 0.0) linear = false;
    }
    if (linear) {
        for (int i = 0; i < ctf->GetSize(); ++i) {
            double n[6];
            ctf->GetNodeValue(i, n);
            tf.color.push_back({n[0], n[1], n[2], n[3]});
        }
        for (int i = 0; i < pwf->GetSize(); ++i) {
            double n[4];
            pwf->GetNodeValue(i, n);
            tf.opacity.push_back({n[0], n[1]});
        }
        if (note) *note = "VTK functions are piecewise linear: nodes used as they are";
    } else {
        double r0[2], r1[2];
        ctf->GetRange(r0);
        pwf->GetRange(r1);
        double lo = std::min(r0[0], r1[0]), hi = std::max(r0[1], r1[1]);
        int n = std::max(2, samples);
        std::vector<double> rgb(static_cast<size_t>(n) * 3), a(static_cast<size_t>(n));
        ctf->GetTable(lo, hi, n, rgb.data());
        pwf->GetTable(lo, hi, n, a.data());
        for (int i = 0; i < n; ++i) {
            double x = lo + (hi - lo) * i / (n - 1);
            tf.color.push_back({x, rgb[i * 3], rgb[i * 3 + 1], rgb[i * 3 + 2]});
            tf.opacity.push_back({x, std::clamp(a[i], 0.0, 1.0)});
        }
        if (note)
            *note = "VTK functions have midpoints/sharpness or a non-RGB colour space: sampled at " +
                    std::to_string(n) + " points";
    }
    if (tf.opacity.empty()) tf.opacity = {{0.0, 0.0}};
    return tf;
}

void tf_to_vtk(const TransferFunction& tf, vtkVolumeProperty* p) {
    auto ctf = vtkSmartPointer<vtkColorTransferFunction>::New();
    for (const auto& c : tf.color) ctf->AddRGBPoint(c.x, c.r, c.g, c.b);
    if (tf.color.empty()) ctf->AddRGBPoint(0, 1, 1, 1);
    auto pwf = vtkSmartPointer<vtkPiecewiseFunction>::New();
    // VTK merges nodes with equal x; mvr allows them (a step). Nudge the second of a pair by
    // the smallest representable amount so the step survives.
    double last = -INFINITY;
    for (const auto& o : tf.opacity) {
        double x = o.x <= last ? std::nextafter(last, INFINITY) : o.x;
        pwf->AddPoint(x, o.a);
        last = x;
    }
    p->SetColor(0, ctf);
    p->SetScalarOpacity(0, pwf);
    p->SetScalarOpacityUnitDistance(0, tf.unit_distance);
}

Mat4 mat_from_vtk(vtkMatrix4x4* m) {
    Mat4 r;
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) r(i, j) = m->GetElement(i, j);
    return r;
}

void mat_to_vtk(const Mat4& m, vtkMatrix4x4* out) {
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) out->SetElement(i, j, m(i, j));
}

Camera camera_from_vtk(vtkCamera* cam) {
    Camera c;
    double v[3];
    cam->GetPosition(v);
    c.position = {v[0], v[1], v[2]};
    cam->GetFocalPoint(v);
    c.focal_point = {v[0], v[1], v[2]};
    cam->GetViewUp(v);
    c.view_up = {v[0], v[1], v[2]};
    c.view_angle = cam->GetViewAngle();
    c.parallel = cam->GetParallelProjection() != 0;
    c.parallel_scale = cam->GetParallelScale();
    return c;
}

void camera_to_vtk(const Camera& c, vtkCamera* cam) {
    cam->SetPosition(c.position.x, c.position.y, c.position.z);
    cam->SetFocalPoint(c.focal_point.x, c.focal_point.y, c.focal_point.z);
    cam->SetViewUp(c.view_up.x, c.view_up.y, c.view_up.z);
    cam->SetViewAngle(c.view_angle);
    cam->SetParallelProjection(c.parallel ? 1 : 0);
    cam->SetParallelScale(c.parallel_scale);
}

}  // namespace mvr::vtkconv
