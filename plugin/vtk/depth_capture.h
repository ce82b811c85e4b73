// The depth of the opaque geometry VTK drew before the volume pass, over the viewport: what
// stops mvr's rays. VTK's windows are multisampled by default (vtkRenderWindow's
// MultiSamples, 8 on Debian's VTK), and a multisampled depth buffer can be neither read with
// glReadPixels nor copied into a texture: both fail with an OpenGL error and leave zeros,
// which put every ray's end at the near plane and drew nothing. The capture resolves such a
// buffer into a single-sampled depth texture of the same format first (a depth blit).
#pragma once

#include <vtkSmartPointer.h>

#include <vector>

class vtkOpenGLFramebufferObject;
class vtkOpenGLRenderWindow;
class vtkTextureObject;
class vtkWindow;

namespace mvr::vtkgl {

class DepthCapture {
  public:
    DepthCapture();
    ~DepthCapture();
    // Copies the depth of the viewport (x0, y0, w, h) of the framebuffer bound for reading
    // into a w x h depth texture (kept between frames) and returns it. Throws mvr::Error
    // where OpenGL refuses.
    vtkTextureObject* capture(vtkOpenGLRenderWindow* win, int x0, int y0, int w, int h);
    // The depth of the viewport (x0, y0, w, h) of the framebuffer bound for reading, on the
    // host: w * h values in [0, 1], row 0 at the bottom.
    void read(vtkOpenGLRenderWindow* win, int x0, int y0, int w, int h, std::vector<float>* out);
    // Samples per pixel of the framebuffer bound for drawing (0: single-sampled).
    static int framebuffer_samples();
    void release(vtkWindow* win);

  private:
    vtkSmartPointer<vtkTextureObject> texture_;
    vtkSmartPointer<vtkOpenGLFramebufferObject> fbo_;  // holds texture_ for the blit and reads
    vtkOpenGLRenderWindow* window_ = nullptr;
    int format_ = -1;  // the texture's depth format (vtkTextureObject's, or kDepthStencil)
    bool resolved_ = false;  // the last capture went through the blit
};

}  // namespace mvr::vtkgl
