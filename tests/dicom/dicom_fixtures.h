// Helpers shared by the DICOM tests: test grids with oblique geometry, pydicom's real files,
// and byte-level damage (truncation, flipped bytes, cutting off the pixel data).
#pragma once

#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "loaders/dicom/dicom.h"
#include "loaders/image_io.h"
#include "loaders/phantom/phantom.h"
#include "plugin/base/error.h"
#include "tests/test_util.h"

namespace mvr::dicom_test {

namespace fs = std::filesystem;

// Debian's python3-pydicom test files (see its README.txt).
inline std::string pydicom(const std::string& name) {
    return "/usr/lib/python3/dist-packages/pydicom/data/test_files/" + name;
}
inline bool have_pydicom(const std::string& name) {
    return mvr::testing::require_file(pydicom(name), "python3-pydicom");
}

inline std::string notes_of(const LoadedImage& li) {
    std::string s;
    for (const auto& n : li.notes) s += n + "\n";
    return s;
}
inline bool has_note(const LoadedImage& li, const std::string& part) {
    return notes_of(li).find(part) != std::string::npos;
}

inline std::string error_of(const std::string& path, const LoadOptions& o = {}) {
    try {
        load_image(path, o);
    } catch (const Error& e) {
        return e.what();
    }
    return "(no error)";
}

#define EXPECT_CONTAINS(text, part) \
    EXPECT_NE(std::string(text).find(part), std::string::npos) << "text: " << (text)

// A rotation about an oblique axis: no axis of the volume is along a patient axis.
inline Mat4 oblique_matrix(Vec3 spacing, Vec3 origin, bool reverse_slices) {
    Mat4 r = Mat4::rotate(25.0, {1, 2, 3});
    Vec3 ax[3] = {r.vector({1, 0, 0}) * spacing.x, r.vector({0, 1, 0}) * spacing.y,
                  r.vector({0, 0, 1}) * (reverse_slices ? -spacing.z : spacing.z)};
    Mat4 m;
    for (int row = 0; row < 3; ++row) {
        for (int c = 0; c < 3; ++c) m(row, c) = ax[c][row];
        m(row, 3) = origin[row];
    }
    return m;
}

// The pelvis phantom, CT and labels on one oblique grid whose slice axis runs against the
// slice normal (so the slice order in the files is reversed).
inline Phantom oblique_phantom(int size) {
    PhantomOptions po;
    po.size = size;
    po.threads = 2;
    Phantom ph = make_pelvis_phantom(po);
    Mat4 m = oblique_matrix({0.8, 0.9, 1.5}, {-120.5, 40.25, 310.0}, true);
    ph.ct.index_to_world = m;
    ph.labels.index_to_world = m;
    return ph;
}

// A small int16 test volume whose every voxel value is distinct (value = f(i, j, k)).
inline Grid ramp_grid(int w, int h, int n, Vec3 spacing = {0.7, 0.6, 2.0},
                      Vec3 origin = {-10, 20, -30}) {
    Grid g;
    g.dims = {w, h, n};
    g.type = ScalarType::Int16;
    g.set_geometry(origin, spacing, {1, 0, 0, 0, 1, 0, 0, 0, 1});
    g.allocate();
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < h; ++j)
            for (int i = 0; i < w; ++i)
                g.set_stored(g.index(i, j, k), -700 + i + 29 * j + 997 * (k % 3) + 13 * k);
    return g;
}

// Slices [k0, k1) of a grid, with the origin moved to slice k0.
inline Grid sub_grid(const Grid& g, int k0, int k1) {
    Grid s = g;
    s.dims[2] = k1 - k0;
    Vec3 o = g.index_to_world.point({0, 0, static_cast<double>(k0)});
    for (int r = 0; r < 3; ++r) s.index_to_world(r, 3) = o[r];
    size_t slice = static_cast<size_t>(g.dims[0]) * g.dims[1] * scalar_size(g.type);
    s.data =
        std::make_shared<std::vector<uint8_t>>(g.data->begin() + static_cast<long>(k0 * slice),
                                               g.data->begin() + static_cast<long>(k1 * slice));
    return s;
}

inline std::vector<uint8_t> read_bytes(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::vector<uint8_t>((std::istreambuf_iterator<char>(in)),
                                std::istreambuf_iterator<char>());
}
inline void write_bytes(const std::string& path, const std::vector<uint8_t>& b) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
}

// Cuts the file where its top-level Pixel Data element (7FE0,0010, explicit VR little endian
// "OW"/"OB") starts: a well-formed data set without pixel data.
inline bool strip_pixel_data(const std::string& path) {
    std::vector<uint8_t> b = read_bytes(path);
    const uint8_t tag[4] = {0xE0, 0x7F, 0x10, 0x00};
    // The first match: everything before the pixel data is the header.
    for (size_t i = 132; i + 12 < b.size(); ++i) {
        if (std::equal(tag, tag + 4, b.begin() + static_cast<long>(i)) && b[i + 4] == 'O' &&
            (b[i + 5] == 'W' || b[i + 5] == 'B')) {
            b.resize(i);
            write_bytes(path, b);
            return true;
        }
    }
    return false;
}

}  // namespace mvr::dicom_test
