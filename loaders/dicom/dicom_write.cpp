// Writing DICOM through DCMTK: CT series (classic or one Enhanced CT multi-frame file, in any
// transfer syntax DCMTK or openjp2 can encode), DICOMDIRs, SEG files (dcmseg) and transfer
// syntax conversion. The tests use these to make DICOM from the phantom; the reader never
// depends on them.
#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcddirif.h>
#include <dcmtk/dcmdata/dcpxitem.h>
#include <dcmtk/dcmdata/dcrleerg.h>
#include <dcmtk/dcmdata/dctk.h>
#include <dcmtk/dcmfg/fgderimg.h>
#include <dcmtk/dcmfg/fgfracon.h>
#include <dcmtk/dcmfg/fgpixmsr.h>
#include <dcmtk/dcmfg/fgplanor.h>
#include <dcmtk/dcmfg/fgplanpo.h>
#include <dcmtk/dcmiod/iodmacro.h>
#include <dcmtk/dcmiod/modequipment.h>
#include <dcmtk/dcmjpeg/djencode.h>
#include <dcmtk/dcmjpeg/djrplol.h>
#include <dcmtk/dcmjpls/djencode.h>
#include <dcmtk/dcmseg/segdoc.h>
#include <dcmtk/dcmseg/segment.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <memory>
#include <mutex>
#include <numeric>
#include <random>

#include "loaders/dicom/dicom_internal.h"
#include "plugin/base/error.h"

namespace fs = std::filesystem;

namespace mvr::dicom {

namespace {

using namespace detail;

void init_encoders() {
    static std::once_flag once;
    std::call_once(once, [] {
        DcmRLEEncoderRegistration::registerCodecs();
        // Keep the SOP Instance UIDs: the tests compare re-encoded copies of one image.
        DJEncoderRegistration::registerCodecs(ECC_lossyYCbCr, EUC_never);
        DJLSEncoderRegistration::registerCodecs(0, 0, 0, 0, OFTrue, 0, OFTrue, EJLSUC_never);
    });
}

std::string new_uid() {
    char buf[100];
    dcmGenerateUniqueIdentifier(buf, SITE_INSTANCE_UID_ROOT);
    return buf;
}

std::string num(double v) {
    // DS values hold at most 16 characters.
    char buf[32];
    for (int prec = 15; prec >= 6; --prec) {
        std::snprintf(buf, sizeof buf, "%.*g", prec, v);
        if (std::strlen(buf) <= 16) break;
    }
    return buf;
}

std::string nums(std::initializer_list<double> v) {
    std::string s;
    for (double x : v) s += (s.empty() ? "" : "\\") + num(x);
    return s;
}

void check(OFCondition c, const std::string& what) {
    if (c.bad()) fail(what + ": " + c.text());
}

E_TransferSyntax xfer_of(const std::string& uid, const std::string& file) {
    DcmXfer x(uid.c_str());
    if (x.getXfer() == EXS_Unknown) fail(file + ": unknown transfer syntax " + uid);
    return x.getXfer();
}

bool is_j2k(const std::string& uid) { return uid == ts::kJ2kLossless || uid == ts::kJ2k; }

// Saves `ff` in transfer syntax `uid`: DCMTK's encoders, or openjp2 for JPEG 2000.
void save_as(DcmFileFormat& ff, const std::string& path, const std::string& uid,
             const PixelFormat& px) {
    init_encoders();
    DcmDataset* ds = ff.getDataset();
    E_TransferSyntax xfer = xfer_of(uid, path);
    if (is_j2k(uid)) {
        if (uid != ts::kJ2kLossless)
            fail(path + ": the writer only makes lossless JPEG 2000 (" + ts::kJ2kLossless + ")");
        DcmElement* el = nullptr;
        check(ds->findAndGetElement(DCM_PixelData, el), path + ": no pixel data");
        Uint16* words = nullptr;
        Uint8* bytes = nullptr;
        if (px.bits_allocated == 16)
            check(el->getUint16Array(words), path + ": pixel data");
        else
            check(el->getUint8Array(bytes), path + ": pixel data");
        const size_t n = px.frame_pixels();
        auto* seq = new DcmPixelSequence(DcmTag(DCM_PixelData, EVR_OB));
        auto* table = new DcmPixelItem(DcmTag(DCM_Item, EVR_OB));
        seq->insert(table);
        std::vector<Uint32> offsets;
        Uint32 offset = 0;
        std::vector<int64_t> frame(n);
        for (int64_t f = 0; f < px.frames; ++f) {
            for (size_t i = 0; i < n; ++i) {
                if (words) {
                    uint16_t w = words[f * n + i];
                    frame[i] = px.pixel_representation ? static_cast<int16_t>(w) : w;
                } else {
                    uint8_t b = bytes[f * n + i];
                    frame[i] = px.pixel_representation ? static_cast<int8_t>(b) : b;
                }
            }
            std::vector<uint8_t> cs =
                j2k_encode_lossless(frame.data(), px.columns, px.rows, px.bits_stored,
                                    px.pixel_representation == 1, path);
            if (cs.size() & 1u) cs.push_back(0);  // fragments have even length
            auto* item = new DcmPixelItem(DcmTag(DCM_Item, EVR_OB));
            check(item->putUint8Array(cs.data(), static_cast<unsigned long>(cs.size())),
                  path + ": fragment");
            seq->insert(item);
            offsets.push_back(offset);
            offset += 8 + static_cast<Uint32>(cs.size());
        }
        if (px.frames > 1) {
            std::vector<Uint8> bot(offsets.size() * 4);
            for (size_t i = 0; i < offsets.size(); ++i)
                for (int b = 0; b < 4; ++b)
                    bot[4 * i + b] = static_cast<Uint8>(offsets[i] >> (8 * b));
            check(table->putUint8Array(bot.data(), static_cast<unsigned long>(bot.size())),
                  path + ": offset table");
        }
        DcmPixelData* pd = OFstatic_cast(DcmPixelData*, el);
        pd->putOriginalRepresentation(xfer, nullptr, seq);
    } else if (DcmXfer(xfer).isEncapsulated()) {
        DJ_RPLossless lossless;
        const DcmRepresentationParameter* param = nullptr;
        if (uid == ts::kJpegLossless || uid == ts::kJpegLosslessSV1) param = &lossless;
        check(ds->chooseRepresentation(xfer, param), path + ": cannot encode as " + uid);
        if (!ds->canWriteXfer(xfer)) fail(path + ": cannot write transfer syntax " + uid);
    }
    check(ff.saveFile(OFFilename(path.c_str()), xfer, EET_ExplicitLength, EGL_recalcGL,
                      EPD_noChange, 0, 0, EWM_updateMeta),
          path + ": cannot write");
}

void put(DcmItem* it, const DcmTagKey& tag, const std::string& v) {
    check(it->putAndInsertString(tag, v.c_str()), "DICOM writer");
}

DcmItem* new_item(DcmItem* parent, const DcmTagKey& seq, long index = -2) {
    DcmItem* item = nullptr;
    check(parent->findOrCreateSequenceItem(seq, item, index), "DICOM writer: sequence");
    return item;
}

struct Geometry {
    Vec3 row, col, normal;
    double row_spacing, col_spacing;
};

Geometry geometry_of(const Grid& g) {
    Geometry out;
    Vec3 a{g.index_to_world(0, 0), g.index_to_world(1, 0), g.index_to_world(2, 0)};
    Vec3 b{g.index_to_world(0, 1), g.index_to_world(1, 1), g.index_to_world(2, 1)};
    out.col_spacing = length(a);
    out.row_spacing = length(b);
    out.row = normalize(a);
    out.col = normalize(b);
    out.normal = normalize(cross(out.row, out.col));
    return out;
}

}  // namespace

std::vector<std::string> write_series(const Grid& ct, const std::string& dir,
                                      const SeriesWriteOptions& o) {
    init_dcmtk();
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (!fs::is_directory(dir)) fail(dir + ": cannot create the folder");
    const int W = ct.dims[0], H = ct.dims[1], N = ct.dims[2];
    if (W < 1 || H < 1 || N < 1 || W > 65535 || H > 65535) fail(dir + ": bad grid size");
    Geometry geo = geometry_of(ct);
    const std::string study = o.study_uid.empty() ? new_uid() : o.study_uid;
    const std::string series = o.series_uid.empty() ? new_uid() : o.series_uid;
    const std::string frame_ref =
        o.frame_of_reference_uid.empty() ? new_uid() : o.frame_of_reference_uid;
    const double lo = o.unsigned_pixels ? 0.0 : -32768.0;
    const double hi = o.unsigned_pixels ? 65535.0 : 32767.0;

    // Stored values of every slice.
    const size_t npx = static_cast<size_t>(W) * H;
    std::vector<Uint16> stored(npx * N);
    for (size_t v = 0; v < ct.voxel_count(); ++v) {
        double s = std::round((ct.value(v) - o.rescale_intercept) / o.rescale_slope);
        if (!(s >= lo && s <= hi))
            fail(dir + ": value " + num(ct.value(v)) +
                 " does not fit the stored type with "
                 "slope " +
                 num(o.rescale_slope) + " and intercept " + num(o.rescale_intercept));
        stored[v] = o.unsigned_pixels ? static_cast<Uint16>(s)
                                      : static_cast<Uint16>(static_cast<int16_t>(s));
    }
    PixelFormat px;
    px.rows = H;
    px.columns = W;
    px.bits_allocated = 16;
    px.bits_stored = 16;
    px.high_bit = 15;
    px.pixel_representation = o.unsigned_pixels ? 0 : 1;

    auto common = [&](DcmDataset* ds) {
        put(ds, DCM_SpecificCharacterSet, "ISO_IR 100");
        put(ds, DCM_PatientName, "MVR^Phantom");
        put(ds, DCM_PatientID, "MVR0001");
        put(ds, DCM_PatientBirthDate, "");
        put(ds, DCM_PatientSex, "O");
        put(ds, DCM_StudyInstanceUID, study);
        put(ds, DCM_StudyDate, "20240101");
        put(ds, DCM_StudyTime, "120000");
        put(ds, DCM_StudyID, "1");
        put(ds, DCM_AccessionNumber, "");
        put(ds, DCM_ReferringPhysicianName, "");
        put(ds, DCM_StudyDescription, "mvr phantom");
        put(ds, DCM_SeriesInstanceUID, series);
        put(ds, DCM_SeriesNumber, std::to_string(o.series_number));
        put(ds, DCM_SeriesDescription, o.series_description);
        put(ds, DCM_Modality, o.modality);
        put(ds, DCM_FrameOfReferenceUID, frame_ref);
        put(ds, DCM_PositionReferenceIndicator, "");
        put(ds, DCM_Manufacturer, "mvr");
        put(ds, DCM_PatientPosition, "HFS");
        check(ds->putAndInsertUint16(DCM_SamplesPerPixel, 1), dir);
        put(ds, DCM_PhotometricInterpretation, "MONOCHROME2");
        check(ds->putAndInsertUint16(DCM_Rows, static_cast<Uint16>(H)), dir);
        check(ds->putAndInsertUint16(DCM_Columns, static_cast<Uint16>(W)), dir);
        check(ds->putAndInsertUint16(DCM_BitsAllocated, 16), dir);
        check(ds->putAndInsertUint16(DCM_BitsStored, 16), dir);
        check(ds->putAndInsertUint16(DCM_HighBit, 15), dir);
        check(ds->putAndInsertUint16(DCM_PixelRepresentation, o.unsigned_pixels ? 0 : 1), dir);
        put(ds, DCM_KVP, "120");
    };
    const double thickness = ct.spacing().z;
    std::vector<std::string> files;

    if (o.enhanced) {
        DcmFileFormat ff;
        DcmDataset* ds = ff.getDataset();
        const std::string sop = new_uid();
        put(ds, DCM_SOPClassUID, UID_EnhancedCTImageStorage);
        put(ds, DCM_SOPInstanceUID, sop);
        common(ds);
        put(ds, DCM_InstanceNumber, std::to_string(o.first_instance));
        put(ds, DCM_ImageType, "ORIGINAL\\PRIMARY\\AXIAL\\NONE");
        put(ds, DCM_ContentDate, "20240101");
        put(ds, DCM_ContentTime, "120000");
        put(ds, DCM_NumberOfFrames, std::to_string(N));
        DcmItem* shared = new_item(ds, DCM_SharedFunctionalGroupsSequence, 0);
        put(new_item(shared, DCM_PlaneOrientationSequence, 0), DCM_ImageOrientationPatient,
            nums({geo.row.x, geo.row.y, geo.row.z, geo.col.x, geo.col.y, geo.col.z}));
        DcmItem* meas = new_item(shared, DCM_PixelMeasuresSequence, 0);
        put(meas, DCM_PixelSpacing, nums({geo.row_spacing, geo.col_spacing}));
        put(meas, DCM_SliceThickness, num(thickness));
        DcmItem* pv = new_item(shared, DCM_PixelValueTransformationSequence, 0);
        put(pv, DCM_RescaleIntercept, num(o.rescale_intercept));
        put(pv, DCM_RescaleSlope, num(o.rescale_slope));
        put(pv, DCM_RescaleType, "HU");
        // Frames in reverse order when asked: the reader must place them by position.
        std::vector<int> order(N);
        std::iota(order.begin(), order.end(), 0);
        if (o.reverse_instance_numbers) std::reverse(order.begin(), order.end());
        std::vector<Uint16> pixels(npx * N);
        for (int f = 0; f < N; ++f) {
            int k = order[f];
            DcmItem* pf = new_item(ds, DCM_PerFrameFunctionalGroupsSequence, f);
            Vec3 p = ct.index_to_world.point({0, 0, static_cast<double>(k)});
            put(new_item(pf, DCM_PlanePositionSequence, 0), DCM_ImagePositionPatient,
                nums({p.x, p.y, p.z}));
            DcmItem* fc = new_item(pf, DCM_FrameContentSequence, 0);
            check(fc->putAndInsertUint32(DCM_DimensionIndexValues, static_cast<Uint32>(f + 1)),
                  dir);
            std::copy(stored.begin() + static_cast<long>(k * npx),
                      stored.begin() + static_cast<long>((k + 1) * npx),
                      pixels.begin() + static_cast<long>(f * npx));
        }
        check(ds->putAndInsertUint16Array(DCM_PixelData, pixels.data(),
                                          static_cast<unsigned long>(pixels.size())),
              dir);
        px.frames = N;
        std::string path = (fs::path(dir) / (o.file_prefix + "000001")).string();
        save_as(ff, path, o.transfer_syntax, px);
        files.push_back(path);
    } else {
        std::vector<int> names(N);
        std::iota(names.begin(), names.end(), 0);
        if (o.shuffle_seed) std::shuffle(names.begin(), names.end(), std::mt19937(o.shuffle_seed));
        for (int k = 0; k < N; ++k) {
            DcmFileFormat ff;
            DcmDataset* ds = ff.getDataset();
            put(ds, DCM_SOPClassUID, UID_CTImageStorage);
            put(ds, DCM_SOPInstanceUID, new_uid());
            common(ds);
            int instance =
                o.reverse_instance_numbers ? o.first_instance + (N - 1 - k) : o.first_instance + k;
            put(ds, DCM_InstanceNumber, std::to_string(instance));
            put(ds, DCM_ImageType, "ORIGINAL\\PRIMARY\\AXIAL");
            Vec3 p = ct.index_to_world.point({0, 0, static_cast<double>(k)});
            put(ds, DCM_ImagePositionPatient, nums({p.x, p.y, p.z}));
            put(ds, DCM_ImageOrientationPatient,
                nums({geo.row.x, geo.row.y, geo.row.z, geo.col.x, geo.col.y, geo.col.z}));
            put(ds, DCM_PixelSpacing, nums({geo.row_spacing, geo.col_spacing}));
            put(ds, DCM_SliceThickness, num(thickness));
            put(ds, DCM_SliceLocation, num(dot(p, geo.normal)));
            put(ds, DCM_RescaleIntercept, num(o.rescale_intercept));
            put(ds, DCM_RescaleSlope, num(o.rescale_slope));
            put(ds, DCM_RescaleType, "HU");
            check(ds->putAndInsertUint16Array(DCM_PixelData, stored.data() + k * npx,
                                              static_cast<unsigned long>(npx)),
                  dir);
            char name[32];
            std::snprintf(name, sizeof name, "%06d", names[k] + o.first_instance);
            std::string path = (fs::path(dir) / (o.file_prefix + name)).string();
            save_as(ff, path, o.transfer_syntax, px);
            files.push_back(path);
        }
    }

    if (o.write_dicomdir) {
        DicomDirInterface dd;
        dd.disableTransferSyntaxCheck();
        std::string dd_path = (fs::path(dir) / "DICOMDIR").string();
        check(dd.createNewDicomDir(DicomDirInterface::AP_GeneralPurpose,
                                   OFFilename(dd_path.c_str()), "MVRTEST"),
              dd_path + ": cannot create");
        for (const auto& f : files)
            check(dd.addDicomFile(OFFilename(fs::path(f).filename().string().c_str()),
                                  OFFilename(dir.c_str())),
                  dd_path + ": cannot add " + f);
        check(dd.writeDicomDir(), dd_path + ": cannot write");
    }
    return files;
}

void write_seg(const Grid& labels, const std::vector<LabelInfo>& segments, const std::string& path,
               const SegWriteOptions& o) {
    init_dcmtk();
    const int W = labels.dims[0], H = labels.dims[1], N = labels.dims[2];
    if (segments.empty()) fail(path + ": no segments to write");
    if (W > 65535 || H > 65535) fail(path + ": grid too large for DICOM");
    Geometry geo = geometry_of(labels);
    IODGeneralEquipmentModule::EquipmentInfo eq("mvr", "mvr test writer", "1", "0.1");
    ContentIdentificationMacro ci("1", "MVR_SEG", "mvr test segmentation", "MVR^Writer");
    DcmSegmentation* raw = nullptr;
    if (o.fractional)
        check(DcmSegmentation::createFractionalSegmentation(
                  raw, static_cast<Uint16>(H), static_cast<Uint16>(W), DcmSegTypes::SFT_PROBABILITY,
                  255, eq, ci),
              path + ": dcmseg");
    else
        check(DcmSegmentation::createBinarySegmentation(raw, static_cast<Uint16>(H),
                                                        static_cast<Uint16>(W), eq, ci),
              path + ": dcmseg");
    std::unique_ptr<DcmSegmentation> seg(raw);
    {
        // Patient, study and frame of reference come from a minimal "source image".
        DcmItem src;
        put(&src, DCM_PatientName, "MVR^Phantom");
        put(&src, DCM_PatientID, "MVR0001");
        put(&src, DCM_StudyInstanceUID, o.study_uid.empty() ? new_uid() : o.study_uid);
        put(&src, DCM_StudyDate, "20240101");
        put(&src, DCM_StudyTime, "120000");
        put(&src, DCM_StudyID, "1");
        put(&src, DCM_PatientBirthDate, "");
        put(&src, DCM_PatientSex, "O");
        put(&src, DCM_AccessionNumber, "");
        put(&src, DCM_ReferringPhysicianName, "");
        put(&src, DCM_PositionReferenceIndicator, "");
        put(&src, DCM_FrameOfReferenceUID,
            o.frame_of_reference_uid.empty() ? new_uid() : o.frame_of_reference_uid);
        check(seg->importFromSourceImage(src), path + ": dcmseg import");
    }
    check(seg->getSeries().setSeriesInstanceUID(o.series_uid.empty() ? new_uid() : o.series_uid),
          path + ": series UID");
    check(seg->getSegmentationSeriesModule().setSeriesNumber("99"), path + ": series number");
    std::map<int, Uint16> number;  // label value -> segment number
    for (const auto& s : segments) {
        DcmSegment* sg = nullptr;
        CodeSequenceMacro category("85756007", "SCT", "Tissue");
        // The label's own terminology code when it has one ("SCT:10200004"), else "Tissue"
        // with the name as its meaning.
        const size_t colon = s.code.find(':');
        const bool coded = colon != std::string::npos && colon > 0 && colon + 1 < s.code.size();
        const std::string meaning = !s.code_meaning.empty() ? s.code_meaning : s.name.empty() ? "Tissue" : s.name;
        CodeSequenceMacro type(coded ? s.code.substr(colon + 1).c_str() : "85756007",
                               coded ? s.code.substr(0, colon).c_str() : "SCT", meaning.c_str());
        check(DcmSegment::create(sg, s.name.empty() ? "segment" : s.name.c_str(), category, type,
                                 DcmSegTypes::SAT_MANUAL),
              path + ": segment " + s.name);
        auto lab = rgb_to_cielab(s.color);
        sg->setRecommendedDisplayCIELabValue(lab[0], lab[1], lab[2]);
        Uint16 n = 0;
        check(seg->addSegment(sg, n), path + ": add segment " + s.name);
        number[s.value] = n;
    }
    FGPlaneOrientationPatient* ori = FGPlaneOrientationPatient::createMinimal(
        num(geo.row.x).c_str(), num(geo.row.y).c_str(), num(geo.row.z).c_str(),
        num(geo.col.x).c_str(), num(geo.col.y).c_str(), num(geo.col.z).c_str());
    std::unique_ptr<FGPlaneOrientationPatient> ori_owner(ori);
    check(seg->addForAllFrames(*ori), path + ": orientation");
    FGPixelMeasures meas;
    check(meas.setPixelSpacing(nums({geo.row_spacing, geo.col_spacing}).c_str()), path);
    check(meas.setSliceThickness(num(labels.spacing().z).c_str()), path);
    check(meas.setSpacingBetweenSlices(num(labels.spacing().z).c_str()), path);
    check(seg->addForAllFrames(meas), path + ": pixel measures");

    // Frames are indexed by segment and position (as dcmqi does).
    const std::string dim_uid = new_uid();
    check(seg->getDimensions().addDimensionIndex(DCM_ReferencedSegmentNumber, dim_uid.c_str(),
                                                 DCM_SegmentIdentificationSequence,
                                                 "ReferencedSegmentNumber"),
          path + ": dimension index");
    check(seg->getDimensions().addDimensionIndex(DCM_ImagePositionPatient, dim_uid.c_str(),
                                                 DCM_PlanePositionSequence, "ImagePositionPatient"),
          path + ": dimension index");
    std::vector<Uint8> frame(static_cast<size_t>(W) * H);
    size_t frames = 0;
    for (const auto& s : segments) {
        auto cov = o.covers.find(s.value);
        std::vector<int> values = cov != o.covers.end() ? cov->second : std::vector<int>{s.value};
        for (int k = 0; k < N; ++k) {
            bool any = false;
            for (int y = 0; y < H; ++y)
                for (int x = 0; x < W; ++x) {
                    int lab = static_cast<int>(labels.stored(labels.index(x, y, k)));
                    bool on = std::find(values.begin(), values.end(), lab) != values.end();
                    frame[static_cast<size_t>(y) * W + x] = on ? (o.fractional ? 255 : 1) : 0;
                    any = any || on;
                }
            if (!any && o.skip_empty_frames) continue;
            Vec3 p = labels.index_to_world.point({0, 0, static_cast<double>(k)});
            FGPlanePosPatient* pos = FGPlanePosPatient::createMinimal(
                num(p.x).c_str(), num(p.y).c_str(), num(p.z).c_str());
            std::unique_ptr<FGPlanePosPatient> pos_owner(pos);
            FGFrameContent content;
            check(content.setDimensionIndexValues(number[s.value], 0), path + ": index");
            check(content.setDimensionIndexValues(static_cast<Uint32>(k + 1), 1), path + ": index");
            OFVector<FGBase*> per;
            per.push_back(pos);
            per.push_back(&content);
            check(seg->addFrame(frame.data(), number[s.value], per), path + ": add frame");
            ++frames;
        }
    }
    if (!frames) fail(path + ": all segments are empty");
    DcmFileFormat ff;
    seg->setCheckDimensionsOnWrite(OFFalse);
    check(seg->writeDataset(*ff.getDataset()), path + ": dcmseg write");
    DcmDataset* ds = ff.getDataset();
    if (!o.referenced_series_uid.empty()) {
        DcmItem* rs = new_item(ds, DCM_ReferencedSeriesSequence, 0);
        put(rs, DCM_SeriesInstanceUID, o.referenced_series_uid);
    }
    PixelFormat px;
    px.rows = H;
    px.columns = W;
    px.bits_allocated = o.fractional ? 8 : 1;
    px.bits_stored = px.bits_allocated;
    px.frames = static_cast<int64_t>(frames);
    if (is_j2k(o.transfer_syntax)) fail(path + ": SEG files are not written as JPEG 2000");
    save_as(ff, path, o.transfer_syntax, px);
}

void convert_file(const std::string& in, const std::string& out, const std::string& ts_uid) {
    init_dcmtk();
    init_encoders();
    DcmFileFormat ff;
    OFCondition c = ff.loadFile(OFFilename(in.c_str()));
    if (c.bad()) fail(in + ": cannot read (" + std::string(c.text()) + ")");
    DcmDataset* ds = ff.getDataset();
    // Decompress first when needed: DCMTK converts between compressed syntaxes through the
    // uncompressed representation.
    if (DcmXfer(ds->getOriginalXfer()).isEncapsulated())
        check(ds->chooseRepresentation(EXS_LittleEndianExplicit, nullptr),
              in + ": cannot decompress");
    DcmHeader h = read_header(in);
    save_as(ff, out, ts_uid, h.px);
}

}  // namespace mvr::dicom
