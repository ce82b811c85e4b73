# mvr_dicom: DICOM CT series, enhanced multi-frame CT, DICOM SEG, DICOMDIR (docs/dicom.md).
# DCMTK is linked privately: dicom.h does not include it. JPEG 2000 is decoded with openjp2
# when it is found (DCMTK's free edition has no JPEG 2000 codec); without it, JPEG 2000 files
# get a clear error.
find_package(DCMTK CONFIG QUIET)
if(DCMTK_FOUND AND TARGET DCMTK::dcmdata)
  set(MVR_DCMTK_LIBS DCMTK::dcmdata DCMTK::dcmimgle DCMTK::dcmjpeg DCMTK::dcmjpls
      DCMTK::dcmseg DCMTK::dcmfg DCMTK::dcmiod DCMTK::oflog DCMTK::ofstd)
else()
  # Fallback: the libraries by hand (older Debian configs were broken).
  find_path(MVR_DCMTK_INCLUDE dcmtk/dcmdata/dctk.h REQUIRED)
  set(MVR_DCMTK_LIBS)
  foreach(m dcmseg dcmfg dcmiod dcmjpls dcmtkcharls dcmjpeg ijg8 ijg12 ijg16 dcmimage dcmimgle
            dcmdata oflog ofstd)
    find_library(MVR_DCMTK_${m} ${m} REQUIRED)
    list(APPEND MVR_DCMTK_LIBS ${MVR_DCMTK_${m}})
  endforeach()
endif()

find_path(MVR_OPENJPEG_INCLUDE openjpeg.h PATH_SUFFIXES openjpeg-2.5 openjpeg-2.4 openjpeg-2.3)
find_library(MVR_OPENJPEG_LIB openjp2)

file(GLOB MVR_DICOM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(mvr_dicom STATIC ${MVR_DICOM_SOURCES})
target_link_libraries(mvr_dicom PUBLIC mvr_core mvr_base PRIVATE ${MVR_DCMTK_LIBS} ZLIB::ZLIB)
if(MVR_DCMTK_INCLUDE)
  target_include_directories(mvr_dicom SYSTEM PRIVATE ${MVR_DCMTK_INCLUDE})
endif()
if(MVR_OPENJPEG_INCLUDE AND MVR_OPENJPEG_LIB)
  target_include_directories(mvr_dicom SYSTEM PRIVATE ${MVR_OPENJPEG_INCLUDE})
  target_link_libraries(mvr_dicom PRIVATE ${MVR_OPENJPEG_LIB})
  target_compile_definitions(mvr_dicom PRIVATE MVR_HAVE_OPENJPEG=1)
else()
  message(STATUS "mvr_dicom: openjp2 not found; JPEG 2000 DICOM files will be refused")
endif()
