#!/usr/bin/env bash
# Installs every Debian package mvr needs to build, render and test.
# Idempotent and non-interactive: packages already present are skipped.
set -euo pipefail

PACKAGES=(
  # toolchain
  build-essential cmake pkg-config git
  # de_DE.UTF-8 for the locale test (tests/base: numbers under a comma locale)
  locales
  # rendering and VTK adapter (VTK 9.1; X only, so tests run under Xvfb)
  libvtk9-dev xvfb xauth
  # SIMD with run-time dispatch (Highway) for the CPU kernel
  libhwy-dev
  # image stacks (PNG/TIFF/BMP slices) and PNG output
  libopencv-imgcodecs-dev libopencv-imgproc-dev libopencv-core-dev
  # .nii.gz and gzip-encoded NRRD
  zlib1g-dev
  # tests
  libgtest-dev
  # the viewer (GLFW + Dear ImGui)
  libglfw3-dev libimgui-dev
  # the viewer's turntable videos (OpenCV VideoWriter)
  libopencv-videoio-dev
  # the viewer's real-input test (X events into the window under Xvfb)
  xdotool
  # DICOM (CT series, DICOMDIR, SEG; JPEG, JPEG-LS, RLE decoders) -- see docs/dicom.md
  libdcmtk-dev
  # JPEG 2000 DICOM frames (DCMTK's free edition has no JPEG 2000 codec) -- see docs/dicom.md
  libopenjp2-7-dev
  # real medical files used by the tests (NIfTI from nibabel, MR NIfTI + label maps from ITK,
  # DICOM in many transfer syntaxes from pydicom)
  python3-nibabel insighttoolkit5-examples python3-pydicom
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if ((${#missing[@]} == 0)); then
  echo "install_deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi

echo "install_deps: installing ${#missing[@]} packages: ${missing[*]}"
SUDO=""
if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
echo "install_deps: done"
