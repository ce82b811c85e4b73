// JPEG 2000 frames through openjp2 (DCMTK's free edition has no JPEG 2000 codec). Decoding
// reads one frame's code stream from memory; encoding (for the test writer) produces a
// lossless J2K code stream of one grey-scale frame.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "loaders/dicom/dicom_internal.h"
#include "plugin/base/error.h"

#ifdef MVR_HAVE_OPENJPEG
#include <openjpeg.h>
#endif

namespace mvr::dicom::detail {

#ifdef MVR_HAVE_OPENJPEG

bool j2k_available() { return true; }

namespace {

struct MemStream {
    const uint8_t* data = nullptr;
    size_t size = 0, pos = 0;
    std::vector<uint8_t>* out = nullptr;  // encoding
};

OPJ_SIZE_T mem_read(void* buf, OPJ_SIZE_T n, void* user) {
    auto* m = static_cast<MemStream*>(user);
    if (m->pos >= m->size) return static_cast<OPJ_SIZE_T>(-1);  // end of stream
    size_t k = std::min<size_t>(n, m->size - m->pos);
    std::memcpy(buf, m->data + m->pos, k);
    m->pos += k;
    return k;
}

OPJ_OFF_T mem_skip(OPJ_OFF_T n, void* user) {
    auto* m = static_cast<MemStream*>(user);
    if (m->out) {  // writing: skipping forward extends the buffer
        if (n < 0) return -1;
        m->pos += static_cast<size_t>(n);
        if (m->out->size() < m->pos) m->out->resize(m->pos);
        return n;
    }
    if (n < 0) {
        size_t back = static_cast<size_t>(-n);
        if (back > m->pos) return -1;
        m->pos -= back;
        return n;
    }
    size_t k = std::min<size_t>(static_cast<size_t>(n), m->size - m->pos);
    m->pos += k;
    return static_cast<OPJ_OFF_T>(k);
}

OPJ_BOOL mem_seek(OPJ_OFF_T n, void* user) {
    auto* m = static_cast<MemStream*>(user);
    if (n < 0) return OPJ_FALSE;
    if (m->out) {
        m->pos = static_cast<size_t>(n);
        if (m->out->size() < m->pos) m->out->resize(m->pos);
        return OPJ_TRUE;
    }
    if (static_cast<size_t>(n) > m->size) return OPJ_FALSE;
    m->pos = static_cast<size_t>(n);
    return OPJ_TRUE;
}

OPJ_SIZE_T mem_write(void* buf, OPJ_SIZE_T n, void* user) {
    auto* m = static_cast<MemStream*>(user);
    if (m->out->size() < m->pos + n) m->out->resize(m->pos + n);
    std::memcpy(m->out->data() + m->pos, buf, n);
    m->pos += n;
    return n;
}

void on_error(const char* msg, void* user) {
    auto* s = static_cast<std::string*>(user);
    if (s->empty()) {
        *s = msg ? msg : "error";
        while (!s->empty() && (s->back() == '\n' || s->back() == ' ')) s->pop_back();
    }
}
void on_quiet(const char*, void*) {}

// Owns the openjp2 objects of one call.
struct Codec {
    opj_codec_t* codec = nullptr;
    opj_stream_t* stream = nullptr;
    opj_image_t* image = nullptr;
    ~Codec() {
        if (image) opj_image_destroy(image);
        if (stream) opj_stream_destroy(stream);
        if (codec) opj_destroy_codec(codec);
    }
};

}  // namespace

void j2k_decode(const uint8_t* data, size_t size, const std::string& file, int frame,
                const PixelFormat& px, int64_t* out) {
    std::string where = file + ": JPEG 2000 frame " + std::to_string(frame + 1);
    if (size < 4) fail(where + ": empty code stream");
    // A bare code stream starts with SOC (FF 4F); some writers wrap it in a JP2 file
    // (signature box 00 00 00 0C 6A 50 20 20), which the standard does not allow but exists.
    bool jp2 = size >= 12 && std::memcmp(data, "\x00\x00\x00\x0cjP  ", 8) == 0;
    Codec c;
    std::string err;
    c.codec = opj_create_decompress(jp2 ? OPJ_CODEC_JP2 : OPJ_CODEC_J2K);
    if (!c.codec) fail(where + ": cannot create the decoder");
    opj_set_error_handler(c.codec, on_error, &err);
    opj_set_warning_handler(c.codec, on_quiet, nullptr);
    opj_set_info_handler(c.codec, on_quiet, nullptr);
    opj_dparameters_t params;
    opj_set_default_decoder_parameters(&params);
    if (!opj_setup_decoder(c.codec, &params)) fail(where + ": cannot set up the decoder");
    MemStream ms;
    ms.data = data;
    ms.size = size;
    c.stream = opj_stream_create(1 << 16, OPJ_TRUE);
    opj_stream_set_user_data(c.stream, &ms, nullptr);
    opj_stream_set_user_data_length(c.stream, size);
    opj_stream_set_read_function(c.stream, mem_read);
    opj_stream_set_skip_function(c.stream, mem_skip);
    opj_stream_set_seek_function(c.stream, mem_seek);
    if (!opj_read_header(c.stream, c.codec, &c.image) || !c.image)
        fail(where + ": corrupt code stream header (" + (err.empty() ? "openjp2" : err) + ")");
    if (!opj_decode(c.codec, c.stream, c.image) || !opj_end_decompress(c.codec, c.stream))
        fail(where + ": corrupt code stream (" + (err.empty() ? "openjp2" : err) + ")");
    if (c.image->numcomps != 1)
        fail(where + ": " + std::to_string(c.image->numcomps) +
             " components; only grey-scale images are read");
    const opj_image_comp_t& comp = c.image->comps[0];
    if (static_cast<int>(comp.w) != px.columns || static_cast<int>(comp.h) != px.rows ||
        comp.dx != 1 || comp.dy != 1 || !comp.data)
        fail(where + ": code stream is " + std::to_string(comp.w) + "x" + std::to_string(comp.h) +
             " but the header says " + std::to_string(px.columns) + "x" + std::to_string(px.rows));
    // When the code stream's sign agrees with PixelRepresentation its values are used as
    // decoded: a lossy stream may overshoot BitsStored a little, and masking would wrap those
    // values. When they disagree (pydicom's J2K_pixelrep_mismatch.dcm: an unsigned 13-bit
    // stream in a signed image) the DICOM header decides: the values are re-read as
    // BitsStored-bit patterns.
    const bool is_signed = px.pixel_representation == 1;
    const size_t n = px.frame_pixels();
    if ((comp.sgnd != 0) == is_signed) {
        for (size_t i = 0; i < n; ++i) out[i] = comp.data[i];
        return;
    }
    const int bits = px.bits_stored;
    const uint64_t mask = (1ull << bits) - 1;
    for (size_t i = 0; i < n; ++i) {
        uint64_t v = static_cast<uint64_t>(static_cast<int64_t>(comp.data[i])) & mask;
        if (is_signed && ((v >> (bits - 1)) & 1u))
            out[i] = static_cast<int64_t>(v) - static_cast<int64_t>(1ull << bits);
        else
            out[i] = static_cast<int64_t>(v);
    }
}

std::vector<uint8_t> j2k_encode_lossless(const int64_t* pixels, int columns, int rows, int bits,
                                         bool is_signed, const std::string& file) {
    opj_image_cmptparm_t cp;
    std::memset(&cp, 0, sizeof cp);
    cp.dx = cp.dy = 1;
    cp.w = static_cast<OPJ_UINT32>(columns);
    cp.h = static_cast<OPJ_UINT32>(rows);
    cp.prec = static_cast<OPJ_UINT32>(bits);
    cp.sgnd = is_signed ? 1 : 0;
    Codec c;
    c.image = opj_image_create(1, &cp, OPJ_CLRSPC_GRAY);
    if (!c.image) fail(file + ": cannot create a JPEG 2000 image");
    c.image->x0 = c.image->y0 = 0;
    c.image->x1 = cp.w;
    c.image->y1 = cp.h;
    size_t n = static_cast<size_t>(columns) * static_cast<size_t>(rows);
    for (size_t i = 0; i < n; ++i) c.image->comps[0].data[i] = static_cast<OPJ_INT32>(pixels[i]);
    opj_cparameters_t params;
    opj_set_default_encoder_parameters(&params);
    params.tcp_numlayers = 1;
    params.tcp_rates[0] = 0;  // lossless
    params.cp_disto_alloc = 1;
    params.irreversible = 0;
    params.numresolution = std::max(
        1, std::min(6, 1 + static_cast<int>(std::log2(std::max(1, std::min(columns, rows))))));
    std::string err;
    c.codec = opj_create_compress(OPJ_CODEC_J2K);
    opj_set_error_handler(c.codec, on_error, &err);
    opj_set_warning_handler(c.codec, on_quiet, nullptr);
    opj_set_info_handler(c.codec, on_quiet, nullptr);
    if (!opj_setup_encoder(c.codec, &params, c.image))
        fail(file + ": cannot set up the JPEG 2000 encoder (" + err + ")");
    std::vector<uint8_t> out;
    MemStream ms;
    ms.out = &out;
    c.stream = opj_stream_create(1 << 16, OPJ_FALSE);
    opj_stream_set_user_data(c.stream, &ms, nullptr);
    opj_stream_set_write_function(c.stream, mem_write);
    opj_stream_set_skip_function(c.stream, mem_skip);
    opj_stream_set_seek_function(c.stream, mem_seek);
    if (!opj_start_compress(c.codec, c.image, c.stream) || !opj_encode(c.codec, c.stream) ||
        !opj_end_compress(c.codec, c.stream))
        fail(file + ": JPEG 2000 encoding failed (" + err + ")");
    return out;
}

#else  // no openjp2

bool j2k_available() { return false; }

void j2k_decode(const uint8_t*, size_t, const std::string& file, int, const PixelFormat&,
                int64_t*) {
    fail(file + ": JPEG 2000 pixel data, but this build has no JPEG 2000 decoder (openjp2)");
}

std::vector<uint8_t> j2k_encode_lossless(const int64_t*, int, int, int, bool,
                                         const std::string& file) {
    fail(file + ": this build has no JPEG 2000 encoder (openjp2)");
}

#endif

}  // namespace mvr::dicom::detail
