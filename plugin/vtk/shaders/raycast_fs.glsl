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
//   GRIDS     per CT grid used by a visible volume: its sampler3D mvrGrid<g> and its size.
//   MASKS     per mask atlas page: its sampler3D mvrMaskPage<p>; empty when no volume has a
//             mask.
//   VOLUMES   per visible, non-empty volume (volume.glsl "volume"): its uniforms, its per-ray
//             interval mvrSetup<v>() and its classifier mvrClassify<v>(). An invisible or
//             empty volume gets nothing here nor anywhere else.
//   MARCH     void mvrMarch(inout vec4 acc): march_single.glsl for one volume (no sample
//             array, no overlap code), march_subspace.glsl for several.
//   SETUP     one call mvrSetup<v>(origin, dir, tmax) per volume: every interval is computed
//             once per ray, before the march, never per sample.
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
uniform vec3 mvrCamPos;
uniform vec3 mvrCamForward;
uniform vec3 mvrCamRight;
uniform vec3 mvrCamUp;
uniform int mvrParallel;           // 1: parallel projection (origins on the camera plane)
uniform vec2 mvrViewportSize;      // pixels

// From the quad helper's vertex shader: 0..1 across the viewport, so texCoord * size is the
// pixel centre (x + 0.5, y + 0.5) relative to the viewport's lower left corner.
in vec2 texCoord;

// Opaque geometry: the depth buffer of the viewport as VTK drew it before the volume pass.
// A ray stops at the t where it meets the geometry (world position from the inverse of
// VTK's composite projection), as the CPU backend does with its per-pixel t_max.
uniform sampler2D mvrDepth;
uniform int mvrUseDepth;
uniform mat4 mvrNdcToWorld;

uniform float mvrDs;               // sample distance, world units
uniform float mvrTermination;      // stop a ray when its opacity reaches this

// Transfer-function tables of all volumes, one texture (see model.glsl mvrTableFetch).
uniform sampler2D mvrTables;
uniform int mvrTableWidth;

//MVR::MODEL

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
    vec3 origin, dir;
    if (mvrParallel != 0) {
        origin = mvrCamPos + mvrCamRight * ndc.x + mvrCamUp * ndc.y;
        dir = mvrCamForward;
    } else {
        origin = mvrCamPos;
        dir = normalize(mvrCamForward + mvrCamRight * ndc.x + mvrCamUp * ndc.y);
    }
    float tmax = MVR_FAR;
    if (mvrUseDepth != 0) {
        float d = texelFetch(mvrDepth, ivec2(pix), 0).r;
        if (d < 1.0) {
            vec4 p = mvrNdcToWorld * vec4(ndc, 2.0 * d - 1.0, 1.0);
            tmax = max(0.0, dot(p.xyz / p.w - origin, dir));
        }
    }
    //MVR::SETUP
    if (!mvrAnyHit) {
        discard;  // no volume on this ray: leave the framebuffer as it is
    }
    vec4 acc = vec4(0.0);
    mvrMarch(acc);
    // The same clamps as the CPU backend: finite, in [0, 1], colour never above opacity.
    acc = clamp(acc, 0.0, 1.0);
    acc.rgb = min(acc.rgb, vec3(acc.a));
    // Premultiplied; blended with (ONE, ONE_MINUS_SRC_ALPHA) over what VTK drew.
    gl_FragData[0] = acc;
}
