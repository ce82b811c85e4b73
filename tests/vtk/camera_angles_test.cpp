// The config's camera "azimuth", "elevation" and "roll" follow vtkCamera::Azimuth, Elevation
// and Roll (applied in that order to the standard view), checked against VTK itself.
#include <gtest/gtest.h>
#include <vtkCamera.h>
#include <vtkNew.h>

#include <cmath>

#include "ui/scene/scene.h"

using namespace mvr;

namespace {

struct Pose {
    Vec3 dir, up;
};

Pose mvr_pose(const std::string& view, double az, double el, double roll) {
    CameraDesc c;
    c.view = view;
    c.azimuth = az;
    c.elevation = el;
    c.roll = roll;
    Camera cam = scene_camera(c, {}, 1.0);  // no volumes: the unit box about the origin
    return {normalize(cam.focal_point - cam.position), normalize(cam.view_up)};
}

Pose vtk_pose(const std::string& view, double az, double el, double roll) {
    // The standard view with no angles, as mvr sets it up.
    Pose p0 = mvr_pose(view, 0, 0, 0);
    vtkNew<vtkCamera> cam;
    cam->SetFocalPoint(0, 0, 0);
    cam->SetPosition(-p0.dir.x * 10, -p0.dir.y * 10, -p0.dir.z * 10);
    cam->SetViewUp(p0.up.x, p0.up.y, p0.up.z);
    cam->Azimuth(az);
    cam->Elevation(el);
    cam->OrthogonalizeViewUp();
    cam->Roll(roll);
    double d[3], u[3];
    cam->GetDirectionOfProjection(d);
    cam->GetViewUp(u);
    return {normalize(Vec3{d[0], d[1], d[2]}), normalize(Vec3{u[0], u[1], u[2]})};
}

}  // namespace

TEST(CameraAngles, FollowVtkCamera) {
    for (const char* view : {"anterior", "left", "superior"})
        for (double az : {0.0, 30.0, -75.0})
            for (double el : {0.0, 10.0, 60.0, -40.0})
                for (double roll : {0.0, 25.0}) {
                    Pose m = mvr_pose(view, az, el, roll), v = vtk_pose(view, az, el, roll);
                    SCOPED_TRACE(std::string(view) + " azimuth " + std::to_string(az) + " elevation " +
                                 std::to_string(el) + " roll " + std::to_string(roll));
                    EXPECT_LT(length(m.dir - v.dir), 1e-9);
                    EXPECT_LT(length(m.up - v.up), 1e-9);
                }
    // The case: elevation 60 on the anterior view looks down on the patient (camera
    // above the focal point, z up in LPS), as VTK's Elevation(60) does.
    EXPECT_LT(mvr_pose("anterior", 0, 60, 0).dir.z, -0.8);
}
