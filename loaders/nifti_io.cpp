// NIfTI-1 and NIfTI-2 single-file images (.nii, .nii.gz). Field offsets follow the
// published nifti1.h / nifti2.h layouts. NIfTI's world is RAS; ours is LPS, so the first two
// rows of the affine change sign on the way in and out.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "loaders/image_io.h"
#include "plugin/base/error.h"

namespace mvr::io_detail {

namespace {

// Reads fields from a raw header buffer in the file's byte order.
class HeaderView {
  public:
    HeaderView(const uint8_t* p, size_t n, bool swap) : p_(p), n_(n), swap_(swap) {}
    template <typename T>
    T get(size_t off) const {
        T v{};
        if (off + sizeof(T) > n_) return v;
        uint8_t b[sizeof(T)];
        std::memcpy(b, p_ + off, sizeof(T));
        if (swap_) std::reverse(b, b + sizeof(T));
        std::memcpy(&v, b, sizeof(T));
        return v;
    }

  private:
    const uint8_t* p_;
    size_t n_;
    bool swap_;
};

// The parts of either header version that we use, widened to the NIfTI-2 types.
struct NiftiHeader {
    int version = 1;
    bool swap = false;
    int64_t dim[8]{};
    int datatype = 0;
    int bitpix = 0;
    double pixdim[8]{};
    int64_t vox_offset = 0;
    double scl_slope = 0, scl_inter = 0;
    int qform_code = 0, sform_code = 0;
    double quatern[3]{}, qoffset[3]{};
    double srow[3][4]{};
    char magic[8]{};
};

uint32_t swap32(uint32_t v) {
    return (v >> 24) | ((v >> 8) & 0xff00u) | ((v << 8) & 0xff0000u) | (v << 24);
}

bool datatype_to_scalar(int code, ScalarType* t) {
    switch (code) {
        case 2:
            *t = ScalarType::UInt8;
            return true;
        case 4:
            *t = ScalarType::Int16;
            return true;
        case 8:
            *t = ScalarType::Int32;
            return true;
        case 16:
            *t = ScalarType::Float32;
            return true;
        case 64:
            *t = ScalarType::Float64;
            return true;
        case 256:
            *t = ScalarType::Int8;
            return true;
        case 512:
            *t = ScalarType::UInt16;
            return true;
        case 768:
            *t = ScalarType::UInt32;
            return true;
        default:
            return false;
    }
}

const char* datatype_name(int code) {
    switch (code) {
        case 1:
            return "binary";
        case 32:
            return "complex64";
        case 128:
            return "rgb24";
        case 1024:
            return "int64";
        case 1280:
            return "uint64";
        case 1536:
            return "float128";
        case 1792:
            return "complex128";
        case 2048:
            return "complex256";
        case 2304:
            return "rgba32";
        default:
            return "unknown";
    }
}

int scalar_to_datatype(ScalarType t) {
    switch (t) {
        case ScalarType::UInt8:
            return 2;
        case ScalarType::Int16:
            return 4;
        case ScalarType::Int32:
            return 8;
        case ScalarType::Float32:
            return 16;
        case ScalarType::Float64:
            return 64;
        case ScalarType::Int8:
            return 256;
        case ScalarType::UInt16:
            return 512;
        case ScalarType::UInt32:
            return 768;
    }
    return 0;
}

NiftiHeader parse_header(const uint8_t* b, size_t n, int version, bool swap) {
    HeaderView h(b, n, swap);
    NiftiHeader H;
    H.version = version;
    H.swap = swap;
    if (version == 1) {
        for (int i = 0; i < 8; ++i) H.dim[i] = h.get<int16_t>(40 + 2 * i);
        H.datatype = h.get<int16_t>(70);
        H.bitpix = h.get<int16_t>(72);
        for (int i = 0; i < 8; ++i) H.pixdim[i] = h.get<float>(76 + 4 * i);
        double vo = h.get<float>(108);
        H.vox_offset = std::isfinite(vo) && vo >= 0 && vo < 1e15 ? static_cast<int64_t>(vo) : -1;
        H.scl_slope = h.get<float>(112);
        H.scl_inter = h.get<float>(116);
        H.qform_code = h.get<int16_t>(252);
        H.sform_code = h.get<int16_t>(254);
        for (int i = 0; i < 3; ++i) H.quatern[i] = h.get<float>(256 + 4 * i);
        for (int i = 0; i < 3; ++i) H.qoffset[i] = h.get<float>(268 + 4 * i);
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 4; ++c) H.srow[r][c] = h.get<float>(280 + 16 * r + 4 * c);
        std::memcpy(H.magic, b + 344, 4);
    } else {
        std::memcpy(H.magic, b + 4, 8);
        H.datatype = h.get<int16_t>(12);
        H.bitpix = h.get<int16_t>(14);
        for (int i = 0; i < 8; ++i) H.dim[i] = h.get<int64_t>(16 + 8 * i);
        for (int i = 0; i < 8; ++i) H.pixdim[i] = h.get<double>(104 + 8 * i);
        H.vox_offset = h.get<int64_t>(168);
        H.scl_slope = h.get<double>(176);
        H.scl_inter = h.get<double>(184);
        H.qform_code = h.get<int32_t>(344);
        H.sform_code = h.get<int32_t>(348);
        for (int i = 0; i < 3; ++i) H.quatern[i] = h.get<double>(352 + 8 * i);
        for (int i = 0; i < 3; ++i) H.qoffset[i] = h.get<double>(376 + 8 * i);
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 4; ++c) H.srow[r][c] = h.get<double>(400 + 32 * r + 8 * c);
    }
    return H;
}

// RAS affine from the quaternion representation (NIfTI "method 2").
Mat4 qform_matrix(const NiftiHeader& H) {
    double b = H.quatern[0], c = H.quatern[1], d = H.quatern[2];
    double aa = 1.0 - (b * b + c * c + d * d);
    double a;
    if (aa < 1e-7) {
        // Rounding in float32 storage can push |(b,c,d)| just over 1: renormalise, a = 0.
        double s = std::sqrt(b * b + c * c + d * d);
        if (s > 0) {
            b /= s;
            c /= s;
            d /= s;
        }
        a = 0;
    } else {
        a = std::sqrt(aa);
    }
    double R[3][3] = {{a * a + b * b - c * c - d * d, 2 * (b * c - a * d), 2 * (b * d + a * c)},
                      {2 * (b * c + a * d), a * a + c * c - b * b - d * d, 2 * (c * d - a * b)},
                      {2 * (b * d - a * c), 2 * (c * d + a * b), a * a + d * d - c * c - b * b}};
    double qfac = H.pixdim[0] < 0 ? -1.0 : 1.0;
    // A missing voxel size (0, as 2D files often have for the third axis) means 1 mm.
    double s[3];
    for (int a = 0; a < 3; ++a) {
        double p = H.pixdim[a + 1];
        s[a] = std::isfinite(p) && p > 0 ? p : 1.0;
    }
    s[2] *= qfac;
    Mat4 m;
    for (int r = 0; r < 3; ++r) {
        for (int col = 0; col < 3; ++col) m(r, col) = R[r][col] * s[col];
        m(r, 3) = H.qoffset[r];
    }
    return m;
}

Mat4 ras_lps_flip(const Mat4& m) {
    Mat4 out = m;
    for (int r = 0; r < 2; ++r)
        for (int c = 0; c < 4; ++c) out(r, c) = -m(r, c);
    return out;
}

// Quaternion (b, c, d) and qfac of a rotation, possibly with one reflection, in the way the
// NIfTI qform expects: a reflection is carried by qfac = -1 on the third axis.
void rotation_to_quaternion(double R[3][3], double q[3], double* qfac) {
    double det = R[0][0] * (R[1][1] * R[2][2] - R[1][2] * R[2][1]) -
                 R[0][1] * (R[1][0] * R[2][2] - R[1][2] * R[2][0]) +
                 R[0][2] * (R[1][0] * R[2][1] - R[1][1] * R[2][0]);
    *qfac = det < 0 ? -1.0 : 1.0;
    if (det < 0)
        for (int r = 0; r < 3; ++r) R[r][2] = -R[r][2];
    double a, b, c, d;
    double tr = R[0][0] + R[1][1] + R[2][2];
    // Choose the largest of a, b, c, d as divisor for numerical stability.
    if (tr > 0) {
        a = 0.5 * std::sqrt(1.0 + tr);
        b = (R[2][1] - R[1][2]) / (4 * a);
        c = (R[0][2] - R[2][0]) / (4 * a);
        d = (R[1][0] - R[0][1]) / (4 * a);
    } else if (R[0][0] >= R[1][1] && R[0][0] >= R[2][2]) {
        b = 0.5 * std::sqrt(std::max(0.0, 1.0 + R[0][0] - R[1][1] - R[2][2]));
        a = (R[2][1] - R[1][2]) / (4 * b);
        c = (R[0][1] + R[1][0]) / (4 * b);
        d = (R[0][2] + R[2][0]) / (4 * b);
    } else if (R[1][1] >= R[2][2]) {
        c = 0.5 * std::sqrt(std::max(0.0, 1.0 + R[1][1] - R[0][0] - R[2][2]));
        a = (R[0][2] - R[2][0]) / (4 * c);
        b = (R[0][1] + R[1][0]) / (4 * c);
        d = (R[1][2] + R[2][1]) / (4 * c);
    } else {
        d = 0.5 * std::sqrt(std::max(0.0, 1.0 + R[2][2] - R[0][0] - R[1][1]));
        a = (R[1][0] - R[0][1]) / (4 * d);
        b = (R[0][2] + R[2][0]) / (4 * d);
        c = (R[1][2] + R[2][1]) / (4 * d);
    }
    // NIfTI stores only b, c, d and recomputes a >= 0.
    if (a < 0) {
        a = -a;
        b = -b;
        c = -c;
        d = -d;
    }
    q[0] = b;
    q[1] = c;
    q[2] = d;
}

template <typename T>
void put(std::vector<uint8_t>& b, size_t off, T v) {
    std::memcpy(b.data() + off, &v, sizeof(T));
}

}  // namespace

LoadedImage load_nifti(const std::string& path, const LoadOptions& options) {
    DataReader reader(path, 0);
    uint8_t magic2[2] = {0, 0};
    {
        // .nii.gz is recognised by content, so a misnamed compressed file still loads.
        std::FILE* f = std::fopen(path.c_str(), "rb");
        if (f) {
            if (std::fread(magic2, 1, 2, f) != 2) magic2[0] = magic2[1] = 0;
            std::fclose(f);
        }
    }
    bool gz = magic2[0] == 0x1f && magic2[1] == 0x8b;
    if (gz) reader.start_inflate();

    std::vector<uint8_t> hdr(540, 0);
    size_t got = reader.read(hdr.data(), 4);
    if (got < 4) fail(path + ": not a NIfTI file (too short for a header)");
    uint32_t sz;
    std::memcpy(&sz, hdr.data(), 4);
    // sizeof_hdr tells both the version and, read in the wrong order, the byte order.
    bool swap = sz != 348 && sz != 540;
    uint32_t native = swap ? swap32(sz) : sz;
    int version = native == 348 ? 1 : (native == 540 ? 2 : 0);
    if (version == 0)
        fail(path + ": not a NIfTI file (sizeof_hdr is " + std::to_string(sz) +
             ", expected 348 or 540)");
    size_t hsize = version == 1 ? 348 : 540;
    got = 4 + reader.read(hdr.data() + 4, hsize - 4);
    if (got < hsize)
        fail(path + ": truncated NIfTI header: expected " + std::to_string(hsize) +
             " bytes, found " + std::to_string(got));
    NiftiHeader H = parse_header(hdr.data(), hsize, version, swap);

    if (version == 1) {
        if (std::memcmp(H.magic, "n+1\0", 4) != 0) {
            if (std::memcmp(H.magic, "ni1\0", 4) == 0)
                fail(path +
                     ": NIfTI header of a .hdr/.img pair; only single-file .nii is "
                     "supported");
            fail(path + ": bad NIfTI-1 magic (expected \"n+1\")");
        }
    } else if (std::memcmp(H.magic, "n+2\0\r\n\032\n", 8) != 0) {
        fail(path + ": bad NIfTI-2 magic (expected \"n+2\")");
    }

    LoadedImage out;
    out.notes.push_back(std::string(version == 1 ? "NIfTI-1" : "NIfTI-2") +
                        (swap ? ", byte-swapped (big-endian) file" : ""));

    int ndim = static_cast<int>(H.dim[0]);
    if (ndim < 1 || ndim > 7)
        fail(path + ": invalid NIfTI dim[0] = " + std::to_string(H.dim[0]) + " (must be 1..7)");
    std::vector<int64_t> sizes(3, 1);
    for (int a = 0; a < 3 && a < ndim; ++a) sizes[a] = H.dim[a + 1];
    int64_t volumes = 1;
    for (int a = 3; a < ndim; ++a) {
        if (H.dim[a + 1] <= 0)
            fail(path + ": invalid NIfTI dim[" + std::to_string(a + 1) +
                 "] = " + std::to_string(H.dim[a + 1]));
        volumes *= H.dim[a + 1];
        if (volumes > (int64_t(1) << 40)) fail(path + ": absurd number of volumes");
    }

    ScalarType type;
    if (!datatype_to_scalar(H.datatype, &type))
        fail(path + ": unsupported NIfTI datatype " + std::to_string(H.datatype) + " (" +
             datatype_name(H.datatype) +
             "); supported: uint8, int8, int16, uint16, int32, uint32, float32, float64");
    size_t bytes = checked_block_bytes(path, sizes, scalar_size(type));
    for (int a = 0; a < 3; ++a)
        if (sizes[a] > std::numeric_limits<int>::max())
            fail(path + ": image dimension " + std::to_string(sizes[a]) + " too large");
    if (volumes > 1)
        out.notes.push_back(std::to_string(ndim) + "D image with " + std::to_string(volumes) +
                            " volumes: loaded the first volume only");

    // Geometry: the sform is the more general transform and wins when present.
    Mat4 ras;
    std::string codes = "(sform code " + std::to_string(H.sform_code) + ", qform code " +
                        std::to_string(H.qform_code) + ")";
    if (H.sform_code > 0) {
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 4; ++c) ras(r, c) = H.srow[r][c];
        out.notes.push_back("sform used " + codes);
    } else if (H.qform_code > 0) {
        ras = qform_matrix(H);
        out.notes.push_back("qform used " + codes);
    } else {
        for (int a = 0; a < 3; ++a) {
            double s = H.pixdim[a + 1];
            ras(a, a) = std::isfinite(s) && s > 0 ? s : 1.0;
        }
        out.notes.push_back("no sform or qform: pixdim scaling only " + codes);
    }

    // A zero sform column (2D files written without a third axis) would make the geometry
    // singular: use a unit vector orthogonal to the other two axes instead.
    for (int a = 0; a < 3; ++a) {
        Vec3 col{ras(0, a), ras(1, a), ras(2, a)};
        if (length(col) > 0) continue;
        Vec3 u{ras(0, (a + 1) % 3), ras(1, (a + 1) % 3), ras(2, (a + 1) % 3)};
        Vec3 v{ras(0, (a + 2) % 3), ras(1, (a + 2) % 3), ras(2, (a + 2) % 3)};
        Vec3 w = normalize(cross(u, v));
        if (length(w) == 0) w[a] = 1;
        for (int r = 0; r < 3; ++r) ras(r, a) = w[r];
        out.notes.push_back("axis " + std::to_string(a) +
                            " had no extent in the affine: unit axis orthogonal to the others");
    }

    // Data offset. Some writers leave vox_offset 0 in single files; the data then follows
    // the header and its 4 extension bytes, as the standard's minimum offset says.
    int64_t min_offset = static_cast<int64_t>(hsize) + 4;
    int64_t offset = H.vox_offset;
    if (offset < min_offset) {
        if (offset != 0 && offset != static_cast<int64_t>(hsize))
            fail(path + ": invalid vox_offset " + std::to_string(H.vox_offset));
        offset = min_offset;
    }
    uint64_t skipped = reader.skip(static_cast<uint64_t>(offset) - hsize);
    if (skipped < static_cast<uint64_t>(offset) - hsize)
        fail(path + ": truncated voxel data: expected " + std::to_string(bytes) +
             " bytes, found 0 (file ends before vox_offset " + std::to_string(offset) + ")");

    Grid& g = out.grid;
    g.dims = {static_cast<int>(sizes[0]), static_cast<int>(sizes[1]), static_cast<int>(sizes[2])};
    g.type = type;
    g.index_to_world = ras_lps_flip(ras);
    g.data = read_block(reader, bytes, path, options.progress);
    if (swap) swap_bytes(g.data->data(), g.voxel_count(), scalar_size(type));

    double slope = H.scl_slope, inter = H.scl_inter;
    if (!std::isfinite(slope) || slope == 0.0) {
        slope = 1.0;
        inter = 0.0;
    }
    if (!std::isfinite(inter)) inter = 0.0;
    g.rescale_slope = slope;
    g.rescale_intercept = inter;
    return out;
}

void save_nifti(const Grid& g, const std::string& path, const SaveOptions& options) {
    std::string lower = lowercase(path);
    bool gz = lower.size() >= 3 && lower.compare(lower.size() - 3, 3, ".gz") == 0;
    // NIfTI-1 stores sizes as int16; larger images need NIfTI-2 (which also keeps the
    // geometry in double precision).
    bool v2 = g.dims[0] > 32767 || g.dims[1] > 32767 || g.dims[2] > 32767;
    size_t hsize = v2 ? 540 : 348;
    size_t offset = hsize + 4;
    std::vector<uint8_t> h(offset, 0);

    Mat4 ras = ras_lps_flip(g.index_to_world);
    Vec3 sp = g.spacing();
    double R[3][3];
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) R[r][c] = sp[c] > 0 ? ras(r, c) / sp[c] : (r == c);
    double q[3], qfac;
    rotation_to_quaternion(R, q, &qfac);
    int dt = scalar_to_datatype(g.type);
    int bitpix = static_cast<int>(8 * scalar_size(g.type));
    // Code 2 "aligned to another file" would be a claim we cannot make; 1 is scanner space.
    const int code = 1;
    const int xyzt_units = 2;  // millimetres

    if (!v2) {
        put<int32_t>(h, 0, 348);
        int16_t dim[8] = {3,
                          static_cast<int16_t>(g.dims[0]),
                          static_cast<int16_t>(g.dims[1]),
                          static_cast<int16_t>(g.dims[2]),
                          1,
                          1,
                          1,
                          1};
        for (int i = 0; i < 8; ++i) put<int16_t>(h, 40 + 2 * i, dim[i]);
        put<int16_t>(h, 70, static_cast<int16_t>(dt));
        put<int16_t>(h, 72, static_cast<int16_t>(bitpix));
        float pixdim[8] = {static_cast<float>(qfac),
                           static_cast<float>(sp[0]),
                           static_cast<float>(sp[1]),
                           static_cast<float>(sp[2]),
                           1,
                           1,
                           1,
                           1};
        for (int i = 0; i < 8; ++i) put<float>(h, 76 + 4 * i, pixdim[i]);
        put<float>(h, 108, static_cast<float>(offset));
        put<float>(h, 112, static_cast<float>(g.rescale_slope));
        put<float>(h, 116, static_cast<float>(g.rescale_intercept));
        h[123] = xyzt_units;
        std::memcpy(h.data() + 148, "mvr", 3);
        put<int16_t>(h, 252, code);
        put<int16_t>(h, 254, code);
        for (int i = 0; i < 3; ++i) put<float>(h, 256 + 4 * i, static_cast<float>(q[i]));
        for (int i = 0; i < 3; ++i) put<float>(h, 268 + 4 * i, static_cast<float>(ras(i, 3)));
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 4; ++c)
                put<float>(h, 280 + 16 * r + 4 * c, static_cast<float>(ras(r, c)));
        std::memcpy(h.data() + 344, "n+1\0", 4);
    } else {
        put<int32_t>(h, 0, 540);
        std::memcpy(h.data() + 4, "n+2\0\r\n\032\n", 8);
        put<int16_t>(h, 12, static_cast<int16_t>(dt));
        put<int16_t>(h, 14, static_cast<int16_t>(bitpix));
        int64_t dim[8] = {3, g.dims[0], g.dims[1], g.dims[2], 1, 1, 1, 1};
        for (int i = 0; i < 8; ++i) put<int64_t>(h, 16 + 8 * i, dim[i]);
        double pixdim[8] = {qfac, sp[0], sp[1], sp[2], 1, 1, 1, 1};
        for (int i = 0; i < 8; ++i) put<double>(h, 104 + 8 * i, pixdim[i]);
        put<int64_t>(h, 168, static_cast<int64_t>(offset));
        put<double>(h, 176, g.rescale_slope);
        put<double>(h, 184, g.rescale_intercept);
        std::memcpy(h.data() + 240, "mvr", 3);
        put<int32_t>(h, 344, code);
        put<int32_t>(h, 348, code);
        for (int i = 0; i < 3; ++i) put<double>(h, 352 + 8 * i, q[i]);
        for (int i = 0; i < 3; ++i) put<double>(h, 376 + 8 * i, ras(i, 3));
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 4; ++c) put<double>(h, 400 + 32 * r + 8 * c, ras(r, c));
        put<int32_t>(h, 500, xyzt_units);
    }
    if (!host_is_little_endian())
        fail(path + ": writing NIfTI on a big-endian host is not supported");

    AtomicFile f(path);
    // The name decides: .nii.gz is always gzip, .nii never (options.compress is moot here).
    if (gz) f.begin_deflate(true);
    f.write(h.data(), h.size());
    f.write(g.data->data(), g.bytes());
    f.commit();
}

}  // namespace mvr::io_detail
