// The CPU ray caster's frame (raycaster.h): the volumes' set-up, the 16 x 16 pixel tiles each
// volume's projection touches, and the tiles shared out among the threads' tracers. The
// pieces: volume_setup.cpp, tables.cpp and bricks.cpp (set-up), tracer*.cpp (rays),
// scalar_kernel.cpp and kernel_simd.cpp (samples), worker_pool.cpp (threads).
#include "raycaster.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "plugin/core/footprint.h"
#include "plugin/core/kernel.h"
#include "plugin/core/tracer_internal.h"
#include "plugin/core/volume_setup_internal.h"
#include "plugin/core/worker_pool_internal.h"

namespace mvr {

namespace detail {

constexpr int kTile = 16;

// The pixel rectangle [x0, x1] x [y0, y1] (rows from the top) that can see a volume: its
// projected outline's bounding rectangle plus a pixel of margin; the whole image when the
// outline is unbounded (some corner behind the camera); empty (x1 < x0) when it is off screen
// or wholly behind the camera (a camera turned away, or flown past the volume).
struct PixelRect {
    int x0, x1, y0, y1;
};

PixelRect outline_rect(const Outline& o, int w, int h) {
    if (o.unbounded) return {0, w - 1, 0, h - 1};
    if (o.hull.empty()) return {0, -1, 0, -1};
    // The outline counts pixels from the lower left (pixel x's centre at x + 1/2), the image's
    // rows from the top. Clamped before the conversion (a corner near the camera's plane
    // projects far off screen).
    auto clampi = [](double v, int lo_, int hi_) {
        return static_cast<int>(std::clamp(v, static_cast<double>(lo_) - 1, static_cast<double>(hi_) + 1));
    };
    PixelRect q;
    q.x0 = std::max(0, clampi(std::floor(o.lo[0]) - 1, 0, w));
    q.x1 = std::min(w - 1, clampi(std::ceil(o.hi[0]) + 1, -1, w - 1));
    q.y0 = std::max(0, clampi(std::floor(h - o.hi[1]) - 1, 0, h));
    q.y1 = std::min(h - 1, clampi(std::ceil(h - o.lo[1]) + 1, -1, h - 1));
    return q;
}

// The tile lists of a frame: per tile the volumes whose rectangle touches it, the tiles whose
// list is not empty, what to do per tile and the tiles to do. Kept between frames with their
// capacity (a list per tile allocated and freed every frame took 3 us of a 100 us frame at 3
// cubes 8 apart): only the tiles listed in the last frame are emptied.
struct TileLists {
    std::vector<std::vector<int>> tile_volumes;
    std::vector<int> listed, todo;
    // Per tile: 1 = traced, 2 = to clear (drawn before, no volume now), 0 = nothing to do.
    std::vector<uint8_t> work;
    // The tiles listed in the frame before; whether drawn is known to be 1 on those only (it
    // is all 1 in a new image).
    std::vector<int> listed_before;
    bool known = false;

    // Lists the tiles of a tw x th grid that each volume's rectangle touches.
    void list(const std::vector<PixelRect>& rects, int tw, int th) {
        if (tile_volumes.size() != static_cast<size_t>(tw) * th) {
            tile_volumes.assign(static_cast<size_t>(tw) * th, {});
            listed.clear();
            known = false;
        }
        std::vector<int>& before = listed_before;  // the tiles drawn in the frame before
        before.swap(listed);
        for (int t : before) tile_volumes[static_cast<size_t>(t)].clear();
        listed.clear();
        for (int i = 0; i < static_cast<int>(rects.size()); ++i) {
            const PixelRect& q = rects[static_cast<size_t>(i)];
            if (q.x1 < q.x0 || q.y1 < q.y0) continue;
            for (int ty = q.y0 / kTile; ty <= q.y1 / kTile; ++ty)
                for (int tx = q.x0 / kTile; tx <= q.x1 / kTile; ++tx) {
                    std::vector<int>& l = tile_volumes[static_cast<size_t>(ty) * tw + tx];
                    if (l.empty()) listed.push_back(ty * tw + tx);
                    l.push_back(i);
                }
        }
    }

    // The tiles with work (todo, work) from the lists and what the image's tiles hold
    // (drawn: 1 where a pixel may be non-zero, updated to this frame's).
    // The threads share out only the tiles with work (a small scene has a few dozen of the
    // 1024 of a 512 x 512 frame).
    // Once the image's tiles are known (after a first frame into it), only the tiles drawn
    // before and those listed now can have work: a pass over all 1024 tiles' lists took 2 us.
    void plan(std::vector<uint8_t>& drawn) {
        if (!known || work.size() != tile_volumes.size()) {
            work.assign(tile_volumes.size(), 0);
            todo.clear();
            for (size_t t = 0; t < work.size(); ++t) {
                const bool d = !tile_volumes[t].empty();
                work[t] = d ? 1 : drawn[t] ? 2 : 0;
                drawn[t] = d;
                if (work[t]) todo.push_back(static_cast<int>(t));
            }
            known = true;
            return;
        }
        for (int t : todo) work[static_cast<size_t>(t)] = 0;
        todo.clear();
        for (int t : listed_before)
            if (tile_volumes[static_cast<size_t>(t)].empty()) {
                work[static_cast<size_t>(t)] = 2;
                drawn[static_cast<size_t>(t)] = 0;
                todo.push_back(t);
            }
        for (int t : listed) {
            work[static_cast<size_t>(t)] = 1;
            drawn[static_cast<size_t>(t)] = 1;
            todo.push_back(t);
        }
        std::sort(todo.begin(), todo.end());  // (in rows: the threads take runs of them)
    }
};

// What every tile of a frame reads: the image, the settings, the volumes' rectangles and
// outlines, the tile lists, and the blocks of pixels the rays are traced in.
struct TilePlan {
    const RenderSettings& st;
    DepthLimit depth;
    Image& img;
    int tw = 0;  // tiles per row
    const std::vector<PixelRect>& rects;
    const std::vector<Outline>& outlines;
    const TileLists& tiles;
    bool packets = false;  // the packet path (tracer_packets.cpp), else ray by ray
    int bw = 1, bh = 1;    // the blocks of pixels, bw x bh
};

// The packet path (kernel.h) when every volume is on the vector path with the one-sample
// rule, of one voxel type, all with or all without a mask: blocks of pixels as many as the
// vector's lanes.
bool use_packets(const RenderSettings& st, const std::vector<kernel::VolumeSetup>& vs) {
    bool packets = !st.sample_array && kernel::simd_enabled() && st.integrator == Integrator::Exponential &&
                   !vs.empty() && kernel::packet_lanes() >= 4;
    for (const auto& v : vs)
        packets = packets && v.simd && v.seg == 0 && v.type == vs[0].type &&
                  (v.mask != nullptr) == (vs[0].mask != nullptr);
    return packets;
}

// Tile t, which no volume touches now but one did before: cleared. A run of tiles to clear in
// a tile row is cleared by its first tile, a row of pixels at a time (not 16 at a time).
void clear_tile(const TilePlan& p, int t) {
    const std::vector<uint8_t>& work = p.tiles.work;
    const int tx = t % p.tw, ty = t / p.tw;
    const int x0 = tx * kTile, y0 = ty * kTile, y1 = std::min(p.st.height, y0 + kTile);
    if (work[static_cast<size_t>(t)] == 0 || (tx > 0 && work[static_cast<size_t>(t) - 1] == 2)) return;
    int tx1 = tx + 1;
    while (tx1 < p.tw && work[static_cast<size_t>(ty) * p.tw + tx1] == 2) ++tx1;
    const int xe = std::min(p.st.width, tx1 * kTile);
    for (int y = y0; y < y1; ++y) std::fill(p.img.pixel(x0, y), p.img.pixel(x0, y) + 4 * (xe - x0), 0.0f);
}

// The pixels [x0, x1) x [y0, y1) of a tile inside some candidate's outline (grown by a pixel):
// bit x - x0 of in_row[y - y0].
void tile_spans(const TilePlan& p, const std::vector<int>& cand, int x0, int x1, int y0, int y1,
                uint32_t in_row[kTile]) {
    const RenderSettings& st = p.st;
    for (int y = y0; y < y1; ++y) {
        uint32_t m = 0;
        for (int c : cand) {
            const PixelRect& q = p.rects[static_cast<size_t>(c)];
            int a = std::max(q.x0, x0) - x0, e = std::min(q.x1, x1 - 1) - x0;
            if (y < q.y0 || y > q.y1 || a > e) continue;
            // The outline's rows count from the bottom; pixel x's centre is x + 1/2.
            // The span's ends are clamped to the tile before they become ints (a
            // corner near the camera's plane projects far off screen).
            double xa, xb;
            if (!p.outlines[static_cast<size_t>(c)].row_span(st.height - y - 0.5, 1.0, &xa, &xb)) continue;
            const double lo_x = x0 - 1.0, hi_x = x1;
            a = std::max(a, static_cast<int>(std::ceil(std::clamp(xa - 0.5, lo_x, hi_x))) - x0);
            e = std::min(e, static_cast<int>(std::floor(std::clamp(xb - 0.5, lo_x, hi_x))) - x0);
            if (a <= e) m |= ((2u << e) - 1) & ~((1u << a) - 1);
        }
        in_row[y - y0] = m;
    }
}

// Tile t with work on it (p.tiles.work: 1 traced, 2 cleared) by tracer tr: every pixel written,
// 0 unless a ray draws it.
void trace_tile(const TilePlan& p, Tracer& tr, int t) {
    if (p.tiles.work[static_cast<size_t>(t)] != 1) {
        clear_tile(p, t);
        return;
    }
    const RenderSettings& st = p.st;
    Image& img = p.img;
    const std::vector<int>& cand = p.tiles.tile_volumes[static_cast<size_t>(t)];
    const int tx = t % p.tw, ty = t / p.tw;
    const int x0 = tx * kTile, y0 = ty * kTile;
    const int x1 = std::min(st.width, x0 + kTile), y1 = std::min(st.height, y0 + kTile);
    const int bw = p.bw, bh = p.bh;
    uint64_t n = 0;
    // The tile's normalised pixel coordinates, and its pixels inside some candidate's
    // rectangle (bit x - x0 of row y - y0).
    double nxs[kTile], nys[kTile];
    uint32_t in_row[kTile];
    for (int x = x0; x < x1; ++x) nxs[x - x0] = 2.0 * (x + 0.5) / st.width - 1.0;
    for (int y = y0; y < y1; ++y) nys[y - y0] = 1.0 - 2.0 * (y + 0.5) / st.height;
    tile_spans(p, cand, x0, x1, y0, y1, in_row);
    // Every pixel is written: 0 unless a ray draws it (whole rows, before the rays).
    for (int y = y0; y < y1; ++y) std::fill(img.pixel(x0, y), img.pixel(x0, y) + 4 * (x1 - x0), 0.0f);
    // Blocks of bw x bh pixels: one packet each on the packet path, else one ray
    // at a time; only the pixels of the rows' spans (their bits, in order).
    const uint32_t bw_bits = bw >= 32 ? ~0u : (1u << bw) - 1;
    for (int by = y0; by < y1; by += bh)
        for (int bx = x0; bx < x1; bx += bw) {
            int nb = 0;
            kernel::RayBlock& b = tr.block;
            for (int y = by; y < std::min(y1, by + bh); ++y)
                for (uint32_t m = (in_row[y - y0] >> (bx - x0)) & bw_bits; m; m &= m - 1) {
                    const int x = bx + __builtin_ctz(m);  // (in_row has no bit at x1 or past it)
                    float* out = img.pixel(x, y);
                    ++n;
                    const double tmax = p.depth.t_max ? p.depth.t_max[static_cast<size_t>(y) * st.width + x]
                                                      : std::numeric_limits<double>::infinity();
                    if (!p.packets) {
                        tr.trace(nxs[x - x0], nys[y - y0], tmax, out, cand);
                        continue;
                    }
                    b.nx[nb] = nxs[x - x0];
                    b.ny[nb] = nys[y - y0];
                    b.t_max[nb] = tmax;
                    tr.block_out[nb++] = out;
                }
            if (p.packets) {
                b.n = nb;
                tr.trace_block(cand);
            }
        }
    // The blocks' rays fill packets in turn (not one packet per block, which at the
    // volumes' silhouettes would leave lanes empty); the last one is traced here.
    if (p.packets) {
        tr.finish_packet();
        tr.flush_queue();
    }
    tr.stats.pixels_traced += n;
}

}  // namespace detail

using detail::kTile;
using detail::PixelRect;
using detail::Tracer;
using kernel::VolumeSetup;

struct FrameBuffer::Scratch {
    std::vector<std::unique_ptr<Tracer>> tracers;  // one per thread of the last frames
    std::vector<VolumeSetup> setups;  // the frame's (the tracers point into it)
    std::vector<detail::KeptSetup> kept;  // what each set-up was made from
    detail::TileLists tiles;          // the tile lists of render_cpu
};
FrameBuffer::FrameBuffer() = default;
FrameBuffer::~FrameBuffer() = default;
FrameBuffer::FrameBuffer(FrameBuffer&&) noexcept = default;
FrameBuffer& FrameBuffer::operator=(FrameBuffer&&) noexcept = default;

Image FrameBuffer::take() {
    drawn_.clear();
    return std::move(image_);
}

Image render_cpu(const std::vector<RenderVolume>& volumes, const Camera& camera,
                 const RenderSettings& st, RenderStats* stats, DepthLimit depth,
                 const RenderProgress& progress) {
    FrameBuffer fb;
    render_cpu(fb, volumes, camera, st, stats, depth, progress);
    return fb.take();
}

const Image& render_cpu(FrameBuffer& fb, const std::vector<RenderVolume>& volumes,
                        const Camera& camera, const RenderSettings& st, RenderStats* stats,
                        DepthLimit depth, const RenderProgress& progress) {
    auto t0 = std::chrono::steady_clock::now();
    st.validate("render");
    detail::Frame fr = detail::camera_frame(camera, st.width, st.height);
    if (!fb.scratch_) fb.scratch_ = std::make_unique<FrameBuffer::Scratch>();
    FrameBuffer::Scratch& sc = *fb.scratch_;
    std::vector<VolumeSetup>& vs = sc.setups;
    detail::setup_volumes(volumes, st, vs, &sc.kept);
    const int tw = (st.width + kTile - 1) / kTile, th = (st.height + kTile - 1) / kTile;
    // Every pixel ends up written: the tiles a volume touches pixel by pixel below (zero where
    // no ray draws), the others cleared unless they are known to be zero from the frame before.
    Image& img = fb.image_;
    if (img.width != st.width || img.height != st.height ||
        fb.drawn_.size() != static_cast<size_t>(tw) * th) {
        img = Image(st.width, st.height, Image::kUninitialised);
        fb.drawn_.assign(static_cast<size_t>(tw) * th, 1);  // unknown contents
        sc.tiles.known = false;
    }
    int threads = detail::thread_count(st.threads);
    std::vector<std::unique_ptr<Tracer>>& kept = sc.tracers;
    while (static_cast<int>(kept.size()) < threads) kept.push_back(std::make_unique<Tracer>());
    std::vector<Tracer*> tracers;  // (each begins the frame on its thread, below)
    for (int i = 0; i < threads; ++i) tracers.push_back(kept[static_cast<size_t>(i)].get());
    // Tiles of 16 x 16 pixels, each with the volumes whose projected rectangle touches it:
    // a ray tests only those (cost follows the volumes on screen, not all of them), and a
    // tile no volume touches costs nothing.
    const bool packets = detail::use_packets(st, vs);
    const int lanes = packets ? kernel::packet_lanes() : 1;
    // Packet blocks two pixels wide (2 x 4 for 8 lanes, 2 x 8 for 16), as the share of the
    // packets' lane steps used measured. For 8 lanes (AVX2): at three cubes 8 apart 0.59 for
    // 2 x 4 against 0.48 for 4 x 2 (1 x 8: 0.66, but 0.83 against 0.89 on the atlas); on the
    // default scene, the atlas and two cubes touching 2 x 4 used as many or more (0.93, 0.89,
    // 0.88). For 16 (AVX-512), 2 x 8 against 4 x 4: three cubes 8 apart 0.75 against 0.63
    // (frames 0.143 -> 0.131 ms), 4 apart 0.78 against 0.74, two cubes touching or at 50%
    // overlap and the default scene the same (0.90, 0.92, 0.90), the atlas 0.80 against 0.84
    // (its frame 1% slower).
    const int bh = packets ? std::min(lanes / 2, 8) : 1, bw = packets ? lanes / bh : kTile;
    // Each volume's pixel rectangle, and its outline (the convex hull of its box's projected
    // corners, footprint.h): a tile row traces only the pixels where it crosses some
    // candidate's outline, grown by a pixel. A small or turned box fills half its rectangle or
    // less (at three cubes 8 apart half the rectangles' pixels met no volume).
    std::vector<PixelRect> rects;
    std::vector<Outline> outlines;
    if (!vs.empty())
        for (const auto& v : volumes)
            if (!v.crop.empty()) {
                double lo[3], hi[3];
                v.index_bounds(lo, hi);
                outlines.push_back(project_outline(camera, st.width, st.height, box_corners(v.index_to_world(), lo, hi)));
                rects.push_back(detail::outline_rect(outlines.back(), st.width, st.height));
            }
    sc.tiles.list(rects, tw, th);
    sc.tiles.plan(fb.drawn_);
    const std::vector<int>& todo = sc.tiles.todo;
    if (!todo.empty()) {
        const detail::TilePlan plan{st, depth, img, tw, rects, outlines, sc.tiles, packets, bw, bh};
        detail::parallel_rows(
            static_cast<int>(todo.size()), std::min(threads, static_cast<int>(todo.size())),
            [&](int id, int item) {
                detail::trace_tile(plan, *tracers[static_cast<size_t>(id)], todo[static_cast<size_t>(item)]);
            },
            progress, [&](int id) { tracers[static_cast<size_t>(id)]->begin_frame(vs, st, fr); });
    }
    if (stats) {
        *stats = RenderStats{};
        // (The tracers that began this frame: one per thread that ran.)
        const int ran = todo.empty() ? 0 : std::min(threads, static_cast<int>(todo.size()));
        for (int i = 0; i < ran; ++i) *stats += tracers[static_cast<size_t>(i)]->stats;
        bool any_simd = false;
        for (const auto& v : vs) any_simd |= v.simd;
        stats->simd = any_simd && kernel::simd_enabled() ? kernel::simd_target() : "scalar";
        stats->seconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }
    return img;
}

}  // namespace mvr
