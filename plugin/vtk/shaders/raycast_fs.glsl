// The fragment shader of mvr's GLSL backend: the subspace multi-volume ray caster of
// DESIGN.md, one program per render plan. One fragment = one ray through the centre of its
// pixel, exactly as plugin/core's RayGenerator shoots it, with samples at t_k = k * ds.
//
// This header is documentation only: the generator (plugin/vtk/gl/shader_source.cpp) emits
// the sections of a file, never the text before the first section marker.
//
// Template language (all files in this folder):
//   a line "//@section NAME"   starts a section; a file is a set of named sections
//   a line "//MVR::SLOT"       is a slot: replaced by generated text, indented like the marker;
//                              a slot left unfilled is an error when the source is generated
//   "{{KEY}}" in a line        is replaced by a value (volume index, grid index, ...)
//
// Slots of section "main":
//   DEFINES   #defines of the plan: MVR_NUM_VOLUMES, constants, per-grid conversion factors,
//             and MVR_K for several volumes. Nothing else depends on the scene's contents.
//   MODEL     the numerical model and sampling helpers (model.glsl), the same for all plans;
//             after the uniforms, which its helpers read (mvrDs, mvrTables).
//   PREINTEGRATION  the pre-integration lookup (preintegration.glsl), only when some
//             volume is pre-integrated; empty otherwise.
//   GRIDS     per CT grid used by a visible volume: its sampler3D mvrGrid<g> and its size.
//   MASKS     per mask atlas page: its sampler3D mvrMaskPage<p>; empty when no volume has a
//             mask.
//   VOLUMES   per visible, non-empty volume (volume.glsl "volume"): its uniforms, its per-ray
//             interval mvrSetup<v>() and its classifier mvrClassify<v>(). An invisible or
//             empty volume gets nothing here nor anywhere else.
//   MARCH     void mvrMarch(): composites the ray's samples into the accumulator of
//             model.glsl (mvrAccumulate): march_single.glsl for one volume (no sample array,
//             no overlap code), march_subspace.glsl for several, generic.glsl for many
//             (one loop over the volumes: the source does not grow with their number).
//   SETUP     one call mvrSetup<v>(woff, dir, tmin, tmax) per volume (generic: one loop):
//             every interval is computed once per ray, before the march, never per sample.
//
// Uniforms set per frame by the renderer (none of them recompiles the program): the camera,
// the viewport, the depth of opaque geometry, ds, the termination opacity, and every
// volume's matrix, box, table rows and table mapping. A transfer-function edit rewrites
// rows of mvrTables and the volume's mvrLut<v>; the program stays.

//@section main
//VTK::System::Dec
//VTK::Output::Dec

// Generated for this scene's plan.
//MVR::DEFINES

// Camera: pixel (x, y) of the viewport, counted from its lower left corner, shoots the ray
// of RayGenerator::ray(x, h - y): nx, ny in [-1, 1] scale mvrCamRight and mvrCamUp, which
// hold the camera's right and up vectors times the half width and half height of the view.
//
// Precision: t_k = k ds is counted from the camera, which may be 1e8 voxels away from the
// volumes (a parallel camera far out, spacings from 1e-3 to 1e3 mm), and float positions
// and t there lose every digit the step needs. So nothing large reaches the shader: the
// host picks the reference sample k_ref near the volumes, t_ref = k_ref ds (mvrTRef, in
// double), and the shader works with t' = t - t_ref, samples k' = k - k_ref (the same
// positions: sample k' is at t' = k' ds), and each ray's point at t_ref, given per volume as
// mvrRayO<v> (the index position of mvrCamPos + t_ref F, computed on the host in double)
// plus the index image of this ray's small world offset from that point.
uniform vec3 mvrCamForward;        // F, unit
uniform vec3 mvrCamRight;
uniform vec3 mvrCamUp;
uniform int mvrParallel;           // 1: parallel projection (origins on the camera plane)
uniform vec2 mvrViewportSize;      // pixels
uniform float mvrTRef;             // t of the reference sample k_ref (the camera: t = 0)

// From the quad helper's vertex shader: 0..1 across the viewport, so texCoord * size is the
// pixel centre (x + 0.5, y + 0.5) relative to the viewport's lower left corner.
in vec2 texCoord;

// Opaque geometry: the depth buffer of the viewport as VTK drew it before the volume pass.
// A ray stops at the t where it meets the geometry (world position from the inverse of
// VTK's composite projection), as the CPU backend does with its per-pixel t_max.
uniform sampler2D mvrDepth;
uniform int mvrUseDepth;
uniform mat4 mvrNdcToCamera;       // NDC -> world position relative to the camera position

uniform float mvrDs;               // sample distance, world units
uniform float mvrTauStop;          // -ln(1 - termination): stop a ray at this optical depth

// Transfer-function tables of all volumes, one texture (see model.glsl mvrTableFetch).
uniform sampler2D mvrTables;
uniform int mvrTableWidth;

//MVR::MODEL
//MVR::PREINTEGRATION

//MVR::GRIDS
//MVR::MASKS
// True once some volume's interval on this ray is not empty.
bool mvrAnyHit = false;

//MVR::VOLUMES

//MVR::MARCH

void main()
{
    // Pixel centre within the viewport, from its lower left corner.
    vec2 pix = texCoord * mvrViewportSize;
    vec2 ndc = 2.0 * pix / mvrViewportSize - 1.0;
    // The ray's direction and its point at t_ref as a world offset woff from
    // mvrCamPos + t_ref F: R nx + U ny for a parallel camera; t_ref (d - F) for a perspective
    // one, with d - F = w / s - F |w|^2 / (s (1 + s)), s = |F + w| (w is orthogonal to F), which
    // keeps its relative precision where d - F is small (no cancellation of d and F).
    vec3 w = mvrCamRight * ndc.x + mvrCamUp * ndc.y;
    vec3 dir, woff;
    if (mvrParallel != 0) {
        dir = mvrCamForward;
        woff = w;
    } else {
        float q = dot(w, w);
        float s = sqrt(1.0 + q);
        dir = (mvrCamForward + w) / s;
        woff = mvrTRef * (w / s - mvrCamForward * (q / (s * (1.0 + s))));
    }
    // t' = t - t_ref from here on: the camera is at t' = -t_ref.
    float tmin = -mvrTRef;
    float tmax = MVR_FAR;
    if (mvrUseDepth != 0) {
        float d = texelFetch(mvrDepth, ivec2(pix), 0).r;
        if (d < 1.0) {
            vec4 p = mvrNdcToCamera * vec4(ndc, 2.0 * d - 1.0, 1.0);
            tmax = max(0.0, dot(p.xyz / p.w, dir)) - mvrTRef;
        }
    }
    //MVR::SETUP
    if (!mvrAnyHit) {
        discard;  // no volume on this ray: leave the framebuffer as it is
    }
    mvrMarch();
    vec4 acc = mvrResult();
    // The same clamps as the CPU backend: finite, in [0, 1], colour never above opacity.
    acc = clamp(acc, 0.0, 1.0);
    acc.rgb = min(acc.rgb, vec3(acc.a));
    // Premultiplied; blended with (ONE, ONE_MINUS_SRC_ALPHA) over what VTK drew.
    gl_FragData[0] = acc;
}
