#include "plugin/vtk/depth_capture.h"

#include <vtk_glew.h>  // before any other GL header
#include <vtkOpenGLFramebufferObject.h>
#include <vtkOpenGLRenderWindow.h>
#include <vtkOpenGLState.h>
#include <vtkTextureObject.h>

#include <string>

#include "plugin/base/error.h"

namespace mvr::vtkgl {

namespace {

constexpr int kDepthStencil = 1000;

// The depth format of the framebuffer bound for reading, as a vtkTextureObject depth format
// (or kDepthStencil): a depth blit needs the same format on both sides.
int read_depth_format() {
    GLint binding = 0;
    glGetIntegerv(GL_READ_FRAMEBUFFER_BINDING, &binding);
    const GLenum att = binding == 0 ? GL_DEPTH : GL_DEPTH_ATTACHMENT;
    GLint type = 0, bits = 0, stencil = 0;
    glGetFramebufferAttachmentParameteriv(GL_READ_FRAMEBUFFER, att, GL_FRAMEBUFFER_ATTACHMENT_COMPONENT_TYPE, &type);
    glGetFramebufferAttachmentParameteriv(GL_READ_FRAMEBUFFER, att, GL_FRAMEBUFFER_ATTACHMENT_DEPTH_SIZE, &bits);
    glGetFramebufferAttachmentParameteriv(GL_READ_FRAMEBUFFER, att, GL_FRAMEBUFFER_ATTACHMENT_STENCIL_SIZE, &stencil);
    if (stencil > 0) return kDepthStencil;
    if (type == GL_FLOAT) return vtkTextureObject::Float32;
    if (bits >= 32) return vtkTextureObject::Fixed32;
    if (bits == 16) return vtkTextureObject::Fixed16;
    return vtkTextureObject::Fixed24;
}

void check_gl(const char* what) {
    const GLenum e = glGetError();
    if (e != GL_NO_ERROR)
        fail(std::string("mapper: could not ") + what + " (OpenGL error " + std::to_string(e) + ")");
}

}  // namespace

DepthCapture::DepthCapture() = default;
DepthCapture::~DepthCapture() = default;

int DepthCapture::framebuffer_samples() {
    GLint samples = 0;
    glGetIntegerv(GL_SAMPLES, &samples);
    return samples;
}

vtkTextureObject* DepthCapture::capture(vtkOpenGLRenderWindow* win, int x0, int y0, int w, int h) {
    while (glGetError() != GL_NO_ERROR) {
    }
    resolved_ = framebuffer_samples() > 0;
    const int format = resolved_ ? read_depth_format() : static_cast<int>(vtkTextureObject::Float32);
    if (!texture_ || window_ != win || format_ != format || texture_->GetWidth() != static_cast<unsigned>(w) ||
        texture_->GetHeight() != static_cast<unsigned>(h)) {
        if (window_ == win) release(win);
        texture_ = vtkSmartPointer<vtkTextureObject>::New();
        texture_->SetContext(win);
        const bool ok = format == kDepthStencil ? texture_->AllocateDepthStencil(w, h)
                                                : texture_->AllocateDepth(w, h, format);
        if (!ok) fail("mapper: could not allocate the depth texture");
        fbo_ = nullptr;
        window_ = win;
        format_ = format;
    }
    if (!resolved_) {  // single-sampled: copied straight from the framebuffer
        texture_->CopyFromFrameBuffer(x0, y0, 0, 0, w, h);
        check_gl("copy the depth buffer");
        return texture_;
    }
    vtkOpenGLState* gs = win->GetState();
    gs->PushFramebufferBindings();
    if (!fbo_) {
        fbo_ = vtkSmartPointer<vtkOpenGLFramebufferObject>::New();
        fbo_->SetContext(win);
        fbo_->Bind(GL_DRAW_FRAMEBUFFER);
        fbo_->AddDepthAttachment(texture_);
    } else {
        fbo_->Bind(GL_DRAW_FRAMEBUFFER);
    }
    // Same rectangle size on both sides: a multisample resolve allows no scaling.
    gs->vtkglBlitFramebuffer(x0, y0, x0 + w, y0 + h, 0, 0, w, h, GL_DEPTH_BUFFER_BIT, GL_NEAREST);
    gs->PopFramebufferBindings();
    check_gl("resolve the multisampled depth buffer");
    return texture_;
}

void DepthCapture::read(vtkOpenGLRenderWindow* win, int x0, int y0, int w, int h, std::vector<float>* out) {
    out->assign(static_cast<size_t>(w) * h, 1.0f);
    vtkOpenGLState* gs = win->GetState();
    gs->vtkglPixelStorei(GL_PACK_ALIGNMENT, 4);
    while (glGetError() != GL_NO_ERROR) {
    }
    if (framebuffer_samples() == 0) {
        glReadPixels(x0, y0, w, h, GL_DEPTH_COMPONENT, GL_FLOAT, out->data());
    } else {
        capture(win, x0, y0, w, h);
        gs->PushFramebufferBindings();
        fbo_->Bind(GL_READ_FRAMEBUFFER);
        glReadPixels(0, 0, w, h, GL_DEPTH_COMPONENT, GL_FLOAT, out->data());
        gs->PopFramebufferBindings();
    }
    check_gl("read the depth buffer");
}

void DepthCapture::release(vtkWindow* win) {
    if (fbo_) fbo_->ReleaseGraphicsResources(win);
    if (texture_) texture_->ReleaseGraphicsResources(win);
    fbo_ = nullptr;
    texture_ = nullptr;
    window_ = nullptr;
    format_ = -1;
}

}  // namespace mvr::vtkgl
