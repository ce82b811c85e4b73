// VTK XML image data (.vti) through VTK's own reader and writer. VTK's world is taken to be
// LPS (our convention), so origin, spacing and direction map over unchanged.
#include <vtkCallbackCommand.h>
#include <vtkCellData.h>
#include <vtkCommand.h>
#include <vtkDataArray.h>
#include <vtkDoubleArray.h>
#include <vtkFieldData.h>
#include <vtkImageData.h>
#include <vtkMatrix3x3.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkSmartPointer.h>
#include <vtkType.h>
#include <vtkXMLImageDataReader.h>
#include <vtkXMLImageDataWriter.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

#include "loaders/image_io.h"
#include "plugin/base/error.h"

namespace fs = std::filesystem;

namespace mvr::io_detail {

namespace {

// Collects VTK's error and warning messages instead of letting them go to stderr, so they
// can be reported as one mvr::Error naming the file.
struct VtkMessages {
    std::string text;
    static void on_event(vtkObject*, unsigned long, void* self, void* call_data) {
        auto* m = static_cast<VtkMessages*>(self);
        if (call_data) {
            std::string s = static_cast<const char*>(call_data);
            while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
            if (!m->text.empty()) m->text += "; ";
            m->text += s;
        }
    }
};

bool vtk_to_scalar(int vtk_type, ScalarType* t) {
    switch (vtk_type) {
        case VTK_UNSIGNED_CHAR:
            *t = ScalarType::UInt8;
            return true;
        case VTK_SIGNED_CHAR:
        case VTK_CHAR:
            *t = ScalarType::Int8;
            return true;
        case VTK_SHORT:
            *t = ScalarType::Int16;
            return true;
        case VTK_UNSIGNED_SHORT:
            *t = ScalarType::UInt16;
            return true;
        case VTK_INT:
            *t = ScalarType::Int32;
            return true;
        case VTK_UNSIGNED_INT:
            *t = ScalarType::UInt32;
            return true;
        case VTK_FLOAT:
            *t = ScalarType::Float32;
            return true;
        case VTK_DOUBLE:
            *t = ScalarType::Float64;
            return true;
        default:
            return false;
    }
}

int scalar_to_vtk(ScalarType t) {
    switch (t) {
        case ScalarType::UInt8:
            return VTK_UNSIGNED_CHAR;
        case ScalarType::Int8:
            return VTK_SIGNED_CHAR;
        case ScalarType::Int16:
            return VTK_SHORT;
        case ScalarType::UInt16:
            return VTK_UNSIGNED_SHORT;
        case ScalarType::Int32:
            return VTK_INT;
        case ScalarType::UInt32:
            return VTK_UNSIGNED_INT;
        case ScalarType::Float32:
            return VTK_FLOAT;
        case ScalarType::Float64:
            return VTK_DOUBLE;
    }
    return VTK_VOID;
}

// VTK's XML reader trusts the size words in front of each appended array: a compressed
// array's header (block count, block size, last block size, compressed sizes) that lies made
// it allocate 2 TB (found by fuzz_vti). Before VTK parses the file, every appended array's
// header must fit in the file and promise no more than deflate can give from it (at most
// 1032 bytes out per byte in).
void check_appended_headers(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::error_code ec;
    const uint64_t size = fs::file_size(path, ec);
    if (!in || ec) return;  // VTK's own open reports it
    // The XML part, up to the appended data's '_' (bounded: headers are small).
    std::string head(static_cast<size_t>(std::min<uint64_t>(size, 1 << 20)), '\0');
    in.read(&head[0], static_cast<std::streamsize>(head.size()));
    head.resize(static_cast<size_t>(in.gcount()));
    const size_t tag = head.find("<AppendedData");
    if (tag == std::string::npos) return;
    const size_t mark = head.find('_', head.find('>', tag));
    if (mark == std::string::npos) return;
    const uint64_t data = mark + 1;
    const bool wide = head.rfind("header_type=\"UInt64\"", tag) != std::string::npos;
    const bool compressed = head.rfind("compressor=\"", tag) != std::string::npos;
    const uint64_t hs = wide ? 8 : 4;
    auto word = [&](uint64_t at) {
        uint8_t b[8] = {0};
        in.clear();
        in.seekg(static_cast<std::streamoff>(at));
        in.read(reinterpret_cast<char*>(b), static_cast<std::streamsize>(hs));
        uint64_t v = 0;
        for (uint64_t i = hs; i-- > 0;) v = v << 8 | b[i];  // little endian (VTK's default)
        return v;
    };
    for (size_t at = head.find(" offset=\""); at != std::string::npos && at < tag;
         at = head.find(" offset=\"", at + 1)) {
        const uint64_t off = std::strtoull(head.c_str() + at + 9, nullptr, 10);
        const uint64_t pos = data + off;
        if (pos > size || size - pos < (compressed ? 3 : 1) * hs)
            fail(path + ": appended array at offset " + std::to_string(off) +
                 " starts past the end of the file (" + std::to_string(size) + " bytes)");
        const uint64_t left = size - pos;
        if (!compressed) {
            if (word(pos) > left - hs)
                fail(path + ": appended array at offset " + std::to_string(off) + " claims " +
                     std::to_string(word(pos)) + " bytes; the file holds " +
                     std::to_string(left - hs) + " after it");
            continue;
        }
        const uint64_t blocks = word(pos), block = word(pos + hs), last = word(pos + 2 * hs);
        if (blocks > left / hs - 3)
            fail(path + ": appended array at offset " + std::to_string(off) + " claims " +
                 std::to_string(blocks) + " compressed blocks; the file is too short for them");
        const uint64_t limit = 1032 * size;
        const uint64_t full = blocks ? blocks - 1 : 0;
        if (block > limit || last > limit || (full && block > limit / full) ||
            full * block + last > limit)
            fail(path + ": appended array at offset " + std::to_string(off) +
                 " claims more uncompressed data (" + std::to_string(blocks) + " blocks of " +
                 std::to_string(block) + " bytes, the last " + std::to_string(last) +
                 ") than a " + std::to_string(size) + "-byte file can hold");
    }
}

}  // namespace

LoadedImage load_vti(const std::string& path, const LoadOptions& options) {
    vtkNew<vtkXMLImageDataReader> reader;
    VtkMessages msgs;
    vtkNew<vtkCallbackCommand> cb;
    cb->SetCallback(&VtkMessages::on_event);
    cb->SetClientData(&msgs);
    reader->AddObserver(vtkCommand::ErrorEvent, cb);
    reader->AddObserver(vtkCommand::WarningEvent, cb);
    if (!reader->CanReadFile(path.c_str()))
        fail(path + ": not a VTK XML image data file (or unreadable)");
    check_appended_headers(path);
    reader->SetFileName(path.c_str());
    reader->Update();
    vtkImageData* img = reader->GetOutput();
    if (reader->GetErrorCode() != 0 || !msgs.text.empty() || !img)
        fail(path + ": VTK could not read the file" + (msgs.text.empty() ? "" : ": " + msgs.text));

    int ext[6];
    img->GetExtent(ext);
    int dims[3] = {ext[1] - ext[0] + 1, ext[3] - ext[2] + 1, ext[5] - ext[4] + 1};
    if (dims[0] <= 0 || dims[1] <= 0 || dims[2] <= 0) fail(path + ": image has no voxels");
    vtkDataArray* scalars = img->GetPointData()->GetScalars();
    if (!scalars) {
        if (img->GetCellData() && img->GetCellData()->GetNumberOfArrays() > 0)
            fail(path + ": only cell data, no point scalars (mvr needs point data)");
        if (img->GetPointData()->GetNumberOfArrays() == 0) fail(path + ": no point data");
        scalars = img->GetPointData()->GetArray(0);
        if (!scalars) fail(path + ": the point data array is not numeric");
    }
    if (scalars->GetNumberOfComponents() != 1)
        fail(path + ": point scalars \"" +
             std::string(scalars->GetName() ? scalars->GetName() : "") + "\" have " +
             std::to_string(scalars->GetNumberOfComponents()) +
             " components; only single-component images are supported");
    ScalarType type;
    if (!vtk_to_scalar(scalars->GetDataType(), &type))
        fail(path + ": unsupported VTK scalar type " + std::string(scalars->GetDataTypeAsString()));

    LoadedImage out;
    Grid& g = out.grid;
    g.dims = {dims[0], dims[1], dims[2]};
    g.type = type;
    size_t bytes = checked_block_bytes(path, {dims[0], dims[1], dims[2]}, scalar_size(type));
    if (static_cast<size_t>(scalars->GetNumberOfTuples()) * scalar_size(type) != bytes)
        fail(path + ": point data size does not match the extent");

    double origin[3], spacing[3];
    img->GetOrigin(origin);
    img->GetSpacing(spacing);
    vtkMatrix3x3* dm = img->GetDirectionMatrix();
    // VTK places index (i, j, k) of the extent at origin + D * (spacing .* (i, j, k)); our
    // index starts at the extent's first corner, so that corner becomes the origin.
    Vec3 o{origin[0], origin[1], origin[2]};
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) o[r] += dm->GetElement(r, c) * spacing[c] * ext[2 * c];
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) g.index_to_world(r, c) = dm->GetElement(r, c) * spacing[c];
        g.index_to_world(r, 3) = o[r];
    }
    bool identity = true;
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c)
            if (dm->GetElement(r, c) != (r == c ? 1.0 : 0.0)) identity = false;
    if (!identity) out.notes.push_back("direction matrix from the file used");
    if (ext[0] != 0 || ext[2] != 0 || ext[4] != 0)
        out.notes.push_back("extent starts at (" + std::to_string(ext[0]) + ", " +
                            std::to_string(ext[2]) + ", " + std::to_string(ext[4]) +
                            "): folded into the origin");

    g.data = std::make_shared<std::vector<uint8_t>>(bytes);
    std::memcpy(g.data->data(), scalars->GetVoidPointer(0), bytes);

    // mvr stores its rescale as field data; other writers have none.
    if (vtkFieldData* fd = img->GetFieldData()) {
        if (vtkDataArray* a = fd->GetArray("mvr_rescale"))
            if (a->GetNumberOfTuples() * a->GetNumberOfComponents() == 2) {
                double s = a->GetComponent(0, 0), i = a->GetComponent(0, 1);
                if (a->GetNumberOfComponents() == 1) i = a->GetComponent(1, 0);
                if (std::isfinite(s) && s != 0) g.rescale_slope = s;
                if (std::isfinite(i)) g.rescale_intercept = i;
            }
    }
    if (options.progress) options.progress(0.95);
    return out;
}

void save_vti(const Grid& g, const std::string& path, const SaveOptions& options) {
    vtkNew<vtkImageData> img;
    img->SetExtent(0, g.dims[0] - 1, 0, g.dims[1] - 1, 0, g.dims[2] - 1);
    Vec3 sp = g.spacing();
    auto d = g.direction();
    img->SetSpacing(sp.x, sp.y, sp.z);
    Vec3 o = g.origin();
    img->SetOrigin(o.x, o.y, o.z);
    img->SetDirectionMatrix(d.data());

    vtkSmartPointer<vtkDataArray> arr;
    arr.TakeReference(vtkDataArray::CreateDataArray(scalar_to_vtk(g.type)));
    arr->SetName("scalars");
    arr->SetNumberOfComponents(1);
    arr->SetNumberOfTuples(static_cast<vtkIdType>(g.voxel_count()));
    std::memcpy(arr->GetVoidPointer(0), g.data->data(), g.bytes());
    img->GetPointData()->SetScalars(arr);

    if (g.rescale_slope != 1.0 || g.rescale_intercept != 0.0) {
        vtkNew<vtkDoubleArray> rs;
        rs->SetName("mvr_rescale");
        rs->SetNumberOfComponents(2);
        rs->InsertNextTuple2(g.rescale_slope, g.rescale_intercept);
        img->GetFieldData()->AddArray(rs);
    }

    std::string tmp = path + ".tmp";
    {
        // Fail here, with our message, rather than inside VTK's pipeline (which reports to
        // the global output window).
        std::FILE* probe = std::fopen(tmp.c_str(), "wb");
        if (!probe) fail(path + ": cannot create " + tmp + ": " + std::strerror(errno));
        std::fclose(probe);
    }
    vtkNew<vtkXMLImageDataWriter> writer;
    VtkMessages msgs;
    vtkNew<vtkCallbackCommand> cb;
    cb->SetCallback(&VtkMessages::on_event);
    cb->SetClientData(&msgs);
    writer->AddObserver(vtkCommand::ErrorEvent, cb);
    writer->SetInputData(img);
    writer->SetFileName(tmp.c_str());
    writer->SetDataModeToAppended();
    writer->EncodeAppendedDataOff();  // raw bytes, not base64
    if (options.compress)
        writer->SetCompressorTypeToZLib();
    else
        writer->SetCompressorTypeToNone();
    // 64-bit headers: blocks of huge volumes would overflow 32-bit sizes.
    writer->SetHeaderTypeToUInt64();
    int ok = writer->Write();
    std::error_code ec;
    if (!ok || !msgs.text.empty()) {
        fs::remove(tmp, ec);
        fail(path + ": VTK could not write the file" + (msgs.text.empty() ? "" : ": " + msgs.text));
    }
    fs::rename(tmp, path, ec);
    if (ec) {
        std::string why = ec.message();
        fs::remove(tmp, ec);
        fail(path + ": cannot rename " + tmp + " into place: " + why);
    }
}

}  // namespace mvr::io_detail
